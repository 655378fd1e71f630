//! Experiment files of `data/experiments/`: one run config per method, one figure file per figure.
//!
//! A *run config* (`dagger.json`, `uniform.json`, ...) is everything one DAgger / QE-DAgger run
//! needs: env, selector, loop and learner. A *figure file* (`figure.json`) lists the run configs
//! of one thesis figure, its seeds, panels, thresholds and the thesis's numbers to compare with.
//! Both are checked in full before anything runs; every error names the file, field and value.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use il_core::{Env, LoopConfig, LoopParams};
use il_nets::{HeadConfig, NetConfig};
use il_select::SelectorConfig;
use serde::{Deserialize, Serialize};

/// One run: an env, its built-in expert, a selector, the loop and the learner.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The name in legends and tables, e.g. `QE-DAgger, uniform`.
    pub label: String,
    /// Registered environment name (see `cargo xtask expert-eval --help`); its built-in expert labels.
    pub env: String,
    /// The query selector (`{"name": "all"}` is classic DAgger).
    pub selector: SelectorConfig,
    /// Measure the selected states' utility with this utility selector even when `selector` has
    /// none (the thesis's Fig. 3.9b logs the QBC utility of uniformly picked states too).
    #[serde(default)]
    pub score_with: Option<SelectorConfig>,
    /// The loop: iterations, query limit, beta and budget schedules, evaluation.
    #[serde(rename = "loop")]
    pub loop_config: LoopConfig,
    /// The learner.
    pub learner: NetConfig,
}

/// A run config that passed every check, with its file.
#[derive(Clone, Debug)]
pub struct CheckedRun {
    /// Where it was read from.
    pub path: PathBuf,
    /// The method id: the file stem (`dagger`, `uniform`, ...).
    pub method: String,
    /// The config.
    pub config: RunConfig,
    /// Its checked loop parameters.
    pub params: LoopParams,
}

impl RunConfig {
    /// Reads and checks a run config.
    pub fn load(path: &Path) -> anyhow::Result<CheckedRun> {
        let config: RunConfig = read_json(path)?;
        let method = path
            .file_stem()
            .and_then(|s| s.to_str())
            .with_context(|| format!("{}: the file name is not valid UTF-8", path.display()))?
            .to_string();
        let params = config.check().with_context(|| format!("{}", path.display()))?;
        Ok(CheckedRun {
            path: path.to_path_buf(),
            method,
            config,
            params,
        })
    }

    /// Checks every part and that they fit together (the learner's input and output against the
    /// env's spaces, the selector against the learner).
    pub fn check(&self) -> anyhow::Result<LoopParams> {
        if self.label.trim().is_empty() {
            bail!("`label` = \"{}\": must not be empty", self.label);
        }
        let env = il_envs::make_env(&self.env).context("`env`")?;
        il_experts::make_expert(&self.env).context("`env`")?;
        let params = self.loop_config.clone().check().context("`loop`")?;
        il_select::build(&self.selector).context("`selector`")?;
        if let Some(score) = &self.score_with {
            if !score.has_utility() {
                bail!(
                    "`score_with.name` = \"{}\": must be a selector with a utility (qbc, uncertainty, density)",
                    score.name()
                );
            }
            il_select::build(score).context("`score_with`")?;
        }
        self.learner.clone().check().context("`learner`")?;
        check_learner_fits_env(&self.learner, env.as_ref())?;
        let needs_committee = self.selector.has_utility() || self.score_with.is_some();
        if needs_committee && self.learner.dropout == il_nets::DropoutConfig::None {
            bail!(
                "`learner.dropout` = none: selector `{}` ranks states by a dropout committee, which needs dropout",
                self.selector.name()
            );
        }
        Ok(params)
    }

    /// The same run, shrunk by a figure's quick settings.
    pub fn quick(&self, quick: &QuickConfig) -> RunConfig {
        let mut c = self.clone();
        let l = &mut c.loop_config;
        l.max_queries = Some(l.max_queries.map_or(quick.max_queries, |m| m.min(quick.max_queries)));
        l.eval_episodes = l.eval_episodes.min(quick.eval_episodes);
        if let Some(cap) = quick.max_episode_steps {
            l.max_episode_steps = Some(l.max_episode_steps.map_or(cap, |m| m.min(cap)));
        }
        c
    }

    /// The same run with the original code's training: every update trains all its epochs.
    pub fn original_training(&self) -> RunConfig {
        let mut c = self.clone();
        c.learner.training.max_steps = None;
        c
    }
}

fn check_learner_fits_env(learner: &NetConfig, env: &dyn Env) -> anyhow::Result<()> {
    let obs_len = env.observation_space().flat_dim();
    let learner_len: usize = learner.obs_shape.iter().product();
    if obs_len != learner_len {
        bail!(
            "`learner.obs_shape` = {:?}: the env's observations have {obs_len} values",
            learner.obs_shape
        );
    }
    let actions = env.action_space();
    match (&learner.head, actions.discrete_n()) {
        (HeadConfig::Categorical { classes }, Some(n)) if *classes == n => Ok(()),
        (HeadConfig::Categorical { classes }, Some(n)) => {
            bail!("`learner.head.classes` = {classes}: the env has {n} discrete actions")
        }
        (HeadConfig::Categorical { .. }, None) => {
            bail!("`learner.head.kind` = categorical: the env's actions are continuous")
        }
        (HeadConfig::Gaussian { max_action, .. }, None) if max_action.len() == actions.flat_dim() => Ok(()),
        (HeadConfig::Gaussian { max_action, .. }, None) => bail!(
            "`learner.head.max_action` has {} values: the env's actions have {}",
            max_action.len(),
            actions.flat_dim()
        ),
        (HeadConfig::Gaussian { .. }, Some(_)) => {
            bail!("`learner.head.kind` = gaussian: the env's actions are discrete")
        }
    }
}

/// What a panel plots on its y axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Metric {
    /// Mean return of the held-out evaluation of the greedy learner.
    EvalReturn,
    /// Success rate of that evaluation (Fetch).
    EvalSuccess,
    /// Mean utility of the states selected in an iteration.
    MeanUtility,
    /// Return of the iteration's training rollout (the thesis's Invaders "reward per episode").
    TrainReturn,
}

impl Metric {
    /// The value of this metric in a record, if the record has one.
    pub fn of(self, r: &il_core::IterationRecord) -> Option<f64> {
        match self {
            Metric::EvalReturn => r.eval_mean_return,
            Metric::EvalSuccess => r.eval_success_rate,
            Metric::MeanUtility => r.mean_utility,
            Metric::TrainReturn => Some(r.train_return),
        }
    }

    /// How the metric reads in tables.
    pub fn describe(self) -> &'static str {
        match self {
            Metric::EvalReturn => "evaluation reward",
            Metric::EvalSuccess => "evaluation success rate",
            Metric::MeanUtility => "mean selected utility",
            Metric::TrainReturn => "training episode reward",
        }
    }
}

/// The x axis of a panel.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum XAxis {
    /// Expert queries so far (the thesis's x axis).
    #[default]
    Queries,
    /// Iterations (episodes).
    Iteration,
}

/// A horizontal reference line.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Level {
    /// A fixed value, e.g. LunarLander's 200 "solved" line.
    Fixed {
        /// The value.
        value: f64,
    },
    /// A fraction of the expert's measured mean of the panel's metric (1.0: expert level).
    Expert {
        /// The fraction.
        #[serde(default = "one")]
        fraction: f64,
    },
}

fn one() -> f64 {
    1.0
}

/// A reference line of a panel.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RefLine {
    /// Legend text.
    pub label: String,
    /// Where it lies.
    pub level: Level,
}

/// One plot (one SVG).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Panel {
    /// File name part: `docs/figures/<figure>-<id>.svg`.
    pub id: String,
    /// Caption, e.g. `(a) Episode reward`.
    pub title: String,
    /// The y metric.
    pub metric: Metric,
    /// The x axis.
    #[serde(default)]
    pub x: XAxis,
    /// Moving-average window over each seed's points before averaging (1: none).
    #[serde(default = "one_usize")]
    pub smooth: usize,
    /// Only plot x up to this value (a zoomed panel).
    #[serde(default)]
    pub x_max: Option<f64>,
    /// Reference lines.
    #[serde(default)]
    pub lines: Vec<RefLine>,
}

fn one_usize() -> usize {
    1
}

/// What the thesis reports for one method at one threshold.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum ThesisValue {
    /// Reached after about this many queries.
    Reached {
        /// Queries.
        queries: f64,
    },
    /// Not reached within this many queries.
    NotReached {
        /// The queries the thesis ran to.
        not_reached_by: f64,
    },
}

/// "Queries needed to reach <level> on <metric>", the report's table rows.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Threshold {
    /// Column text, e.g. `90% success`.
    pub label: String,
    /// The metric.
    pub metric: Metric,
    /// The level to reach.
    pub level: Level,
    /// The thesis's numbers by method id; methods the thesis does not state are left out.
    #[serde(default)]
    pub thesis: BTreeMap<String, ThesisValue>,
}

/// "Which method ends best": the thesis's ordering at the end of its runs, compared with ours.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FinalOrder {
    /// The metric.
    pub metric: Metric,
    /// Each seed's value is the mean of its last this many points.
    #[serde(default = "one_usize")]
    pub last: usize,
    /// Method ids, best first, as the thesis reports them.
    pub thesis: Vec<String>,
}

/// How `--quick` shrinks a figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct QuickConfig {
    /// Seeds per method.
    pub seeds: usize,
    /// Query limit of every run.
    pub max_queries: u64,
    /// Evaluation episodes (at most).
    pub eval_episodes: usize,
    /// Episodes of the expert baseline.
    pub expert_episodes: usize,
    /// A cap on episode length (for long-episode games).
    #[serde(default)]
    pub max_episode_steps: Option<usize>,
}

/// One thesis figure.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct FigureConfig {
    /// The id on the command line (`--figure lunar-lander`); must match the folder name.
    pub id: String,
    /// The thesis's figure number, e.g. `3.8`.
    pub thesis_figure: String,
    /// Title of the report section.
    pub title: String,
    /// The env of the expert baseline (every run must use it too).
    pub env: String,
    /// Run config files in this folder, in legend order.
    pub runs: Vec<String>,
    /// Seeds per method (seeds 0..n).
    pub seeds: usize,
    /// Episodes of the expert baseline.
    pub expert_episodes: usize,
    /// The plots.
    pub panels: Vec<Panel>,
    /// The report's "queries to reach" columns.
    #[serde(default)]
    pub thresholds: Vec<Threshold>,
    /// The thesis's ordering of the methods at the end, where it gives one.
    #[serde(default)]
    pub final_order: Option<FinalOrder>,
    /// How the default settings differ from the thesis's protocol, said in the report.
    #[serde(default)]
    pub notes: Vec<String>,
    /// The `--quick` settings.
    pub quick: QuickConfig,
    /// Whether a run without `--figure` includes this figure (default: yes).
    #[serde(default = "yes")]
    pub in_default_run: bool,
}

fn yes() -> bool {
    true
}

/// A figure with its checked run configs.
#[derive(Clone, Debug)]
pub struct Figure {
    /// The figure file.
    pub config: FigureConfig,
    /// Its runs, in legend order.
    pub runs: Vec<CheckedRun>,
}

impl Figure {
    /// Reads `<dir>/figure.json` and every run config it lists, checking them all.
    pub fn load(dir: &Path) -> anyhow::Result<Figure> {
        let path = dir.join("figure.json");
        let config: FigureConfig = read_json(&path)?;
        let at = || path.display().to_string();
        let folder = dir.file_name().and_then(|s| s.to_str()).unwrap_or_default();
        if config.id != folder {
            bail!(
                "{}: `id` = \"{}\": must match its folder name `{folder}`",
                at(),
                config.id
            );
        }
        il_experts::make_expert(&config.env).with_context(|| format!("{}: `env`", at()))?;
        for (field, value) in [
            ("seeds", config.seeds),
            ("expert_episodes", config.expert_episodes),
            ("quick.seeds", config.quick.seeds),
            ("quick.eval_episodes", config.quick.eval_episodes),
            ("quick.expert_episodes", config.quick.expert_episodes),
        ] {
            if value == 0 {
                bail!("{}: `{field}` = 0: must be at least 1", at());
            }
        }
        if config.quick.max_queries == 0 {
            bail!("{}: `quick.max_queries` = 0: must be at least 1", at());
        }
        if config.runs.is_empty() {
            bail!("{}: `runs` is empty: a figure needs at least one run config", at());
        }
        let mut runs = Vec::new();
        for name in &config.runs {
            let run = RunConfig::load(&dir.join(name)).with_context(|| format!("{}: run `{name}`", at()))?;
            if run.config.env != config.env {
                bail!(
                    "{}: `env` = \"{}\": figure `{}` is about `{}`",
                    run.path.display(),
                    run.config.env,
                    config.id,
                    config.env
                );
            }
            if runs.iter().any(|r: &CheckedRun| r.method == run.method) {
                bail!("{}: `runs` lists `{name}` twice", at());
            }
            runs.push(run);
        }
        if let Some(order) = &config.final_order {
            for method in &order.thesis {
                if !runs.iter().any(|r| &r.method == method) {
                    bail!("{}: `final_order.thesis`: no run `{method}.json` in `runs`", at());
                }
            }
            if order.last == 0 {
                bail!("{}: `final_order.last` = 0: must be at least 1", at());
            }
        }
        for (i, panel) in config.panels.iter().enumerate() {
            if panel.smooth == 0 {
                bail!("{}: `panels[{i}].smooth` = 0: must be at least 1", at());
            }
        }
        for (i, t) in config.thresholds.iter().enumerate() {
            for method in t.thesis.keys() {
                if !runs.iter().any(|r| &r.method == method) {
                    bail!(
                        "{}: `thresholds[{i}].thesis.{method}`: no run `{method}.json` in `runs`",
                        at()
                    );
                }
            }
        }
        Ok(Figure { config, runs })
    }
}

/// The folder of the experiment files.
pub fn experiments_dir() -> PathBuf {
    crate::project_root().join("data").join("experiments")
}

/// The ids of every figure in `data/experiments/`, in the thesis's order, with whether a run
/// without `--figure` includes it.
pub fn figure_ids() -> anyhow::Result<Vec<(String, bool)>> {
    let dir = experiments_dir();
    let mut figures = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let entry = entry?;
        if entry.path().join("figure.json").is_file() {
            let config: FigureConfig = read_json(&entry.path().join("figure.json"))?;
            figures.push((config.thesis_figure.clone(), config.id, config.in_default_run));
        }
    }
    figures.sort();
    Ok(figures.into_iter().map(|(_, id, default)| (id, default)).collect())
}

/// Reads a JSON file into `T`, with the file, line and column in the error.
pub fn read_json<T: serde::de::DeserializeOwned>(path: &Path) -> anyhow::Result<T> {
    let text = std::fs::read_to_string(path).with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{}: invalid config", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_shipped_figure_and_run_config_checks() {
        let ids: Vec<String> = figure_ids().unwrap().into_iter().map(|(id, _)| id).collect();
        assert!(ids.contains(&"lunar-lander".to_string()), "{ids:?}");
        for id in ids {
            let figure = Figure::load(&experiments_dir().join(&id)).unwrap();
            assert!(!figure.runs.is_empty());
        }
    }

    fn lunar_uniform() -> RunConfig {
        read_json(&experiments_dir().join("lunar-lander").join("uniform.json")).unwrap()
    }

    #[test]
    fn run_configs_that_do_not_fit_their_env_are_rejected_by_field() {
        let mut c = lunar_uniform();
        c.learner.obs_shape = vec![9];
        let e = format!("{:#}", c.check().unwrap_err());
        assert!(e.contains("`learner.obs_shape` = [9]"), "{e}");

        let mut c = lunar_uniform();
        c.learner.head = HeadConfig::Categorical { classes: 3 };
        let e = format!("{:#}", c.check().unwrap_err());
        assert!(e.contains("`learner.head.classes` = 3"), "{e}");

        let mut c = lunar_uniform();
        c.env = "lunar-landr".into();
        let e = format!("{:#}", c.check().unwrap_err());
        assert!(e.contains("`env`") && e.contains("lunar-landr"), "{e}");

        let mut c = lunar_uniform();
        c.selector = SelectorConfig::Qbc {
            measure: il_select::QbcMeasure::JensenShannon,
        };
        c.learner.dropout = il_nets::DropoutConfig::None;
        let e = format!("{:#}", c.check().unwrap_err());
        assert!(e.contains("`learner.dropout`"), "{e}");
    }

    #[test]
    fn misspelt_fields_are_rejected_with_the_file_and_field() {
        let dir = std::env::temp_dir().join(format!("qe-xtask-cfg-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("bad.json");
        let text = serde_json::to_string(&lunar_uniform())
            .unwrap()
            .replace("\"label\"", "\"lable\"");
        std::fs::write(&path, text).unwrap();
        let e = format!("{:#}", RunConfig::load(&path).unwrap_err());
        assert!(e.contains("bad.json") && e.contains("unknown field `lable`"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn quick_runs_shrink_the_query_limit_and_evaluation() {
        let quick = QuickConfig {
            seeds: 1,
            max_queries: 50,
            eval_episodes: 2,
            expert_episodes: 5,
            max_episode_steps: None,
        };
        let q = lunar_uniform().quick(&quick);
        assert_eq!(q.loop_config.max_queries, Some(50));
        assert_eq!(q.loop_config.eval_episodes, 2);
    }
}
