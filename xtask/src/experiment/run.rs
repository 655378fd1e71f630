//! One run's config: env, selector, loop and learner, read from a method file (merged with its
//! figure's defaults) or a whole run config, and checked once into a [`CheckedRun`].

use std::collections::BTreeMap;
use std::path::Path;

use anyhow::Context;
use il_core::{Check, ConfigError, Env, FieldPath, LoopConfig, LoopParams};
use il_envs::{BoxedEnv, BoxedExpert};
use il_nets::{DropoutConfig, HeadConfig, NetConfig, NetLearner, NetParams};
use il_select::{BoxedSelector, SelectorConfig};
use serde::{Deserialize, Serialize};

use super::ProtocolConfig;
use super::task::{FIRST_REVISION, RunTask, Source};

/// One run: an env, its expert, a selector, the loop and the learner. This is what each run
/// folder's `config.json` holds, fully merged.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct RunConfig {
    /// The name in legends and tables, e.g. `QE-DAgger, uniform`.
    pub label: String,
    /// The environment: a registered task's name (see `cargo xtask expert-eval --help`), or an
    /// external program speaking the env protocol, `{"cmd": "...", "timeout_s": 30}`.
    pub env: Source,
    /// Who labels: absent, the built-in expert of the `env` task; a task's name, that task's
    /// built-in expert; or a program speaking the expert protocol, `{"cmd": "...", "timeout_s": 10}`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub expert: Option<Source>,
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
    /// The revision of each registered task the run uses (its env, its built-in expert; see
    /// `il_envs::Task::revision`). Filled in when the config is checked and written into the
    /// run folder's `config.json`, so a folder made with an older env or expert is never taken
    /// for a run of this build. A config may leave it out; one naming other revisions than
    /// this build's is refused.
    #[serde(default, skip_serializing_if = "BTreeMap::is_empty")]
    pub revisions: BTreeMap<String, u32>,
}

/// The key of the heteroscedastic head's log-variance bound in run folders written by builds
/// before commit 9f98e5e (2026-12-20): a one-sided smooth floor `f + (x + sqrt(x^2 + 4)) / 2`,
/// `x = raw - f`, whose raw output drifts without bound on exact labels (today's bound is
/// `il_nets::HeadConfig`'s `log_var_min`).
const OLD_FLOOR_KEY: &str = "log_var_floor";

/// Whether a run folder's `config.json` text is a heteroscedastic learner's run made with the
/// earlier log-variance floor ([`OLD_FLOOR_KEY`]): a run of another learner, to be run again.
pub fn made_with_the_old_floor(text: &str) -> bool {
    let Ok(value) = serde_json::from_str::<serde_json::Value>(text) else {
        return false;
    };
    let head = &value["learner"]["head"];
    head["loss"] == "heteroscedastic" && head.get(OLD_FLOOR_KEY).is_some()
}

/// Whether a run folder's `config.json` text is a concrete-dropout learner's run made before
/// `il_nets::DropoutConfig::Concrete` had `eps` (builds up to commit 10471e3, 2026-12-21): they
/// drew the relaxed masks from exact logits, without the original's 1e-7 inside the logarithms,
/// and their rates' gradients missed the keep indicator's part below drop probabilities of
/// 6e-8 (the rates' own range in the Fetch runs once they fall): a run of another learner, to be
/// run again.
pub fn made_before_concrete_eps(text: &str) -> bool {
    serde_json::from_str::<serde_json::Value>(text).is_ok_and(|value| lacks_concrete_eps(&value))
}

/// [`made_before_concrete_eps`] of a parsed config.
fn lacks_concrete_eps(value: &serde_json::Value) -> bool {
    let dropout = &value["learner"]["dropout"];
    dropout["kind"] == "concrete" && dropout.get("eps").is_none()
}

/// How a run folder's `config.json` text was made by a build whose learner this one no longer
/// has ([`made_before_concrete_eps`], [`made_with_the_old_floor`]), for the error that says so.
pub fn made_by_an_earlier_learner(text: &str) -> Option<&'static str> {
    if made_before_concrete_eps(text) {
        Some(
            "before concrete dropout's `eps` (the original's 1e-7 inside the relaxed mask's \
             logarithms, and the rates' whole gradient)",
        )
    } else if made_with_the_old_floor(text) {
        Some(
            "with the earlier log-variance floor (`log_var_floor`, whose raw output drifted \
             without bound on exact labels; this build bounds it with `log_var_min`)",
        )
    } else {
        None
    }
}

impl RunConfig {
    /// Reads a run config: a method file (no `env`; merged with the `figure.json` beside it) or
    /// a whole run config (with `env`, `loop` and `learner`).
    pub fn read(path: &Path) -> anyhow::Result<RunConfig> {
        let value = il_experiments::read(path)?;
        let value = if value.get("env").is_some() {
            value
        } else {
            let figure_path = path.with_file_name("figure.json");
            let figure = il_experiments::read(&figure_path).with_context(|| {
                format!(
                    "{}: a method file (without `env`) is merged with the figure.json beside it",
                    path.display()
                )
            })?;
            il_experiments::merge_method(&figure_path, &figure, path, value)?
        };
        crate::files::from_value(value).with_context(|| format!("{}: invalid config", path.display()))
    }

    /// Reads and checks the run config at `path` as the method named by its file stem (what
    /// `run` and `profile` take on their command line).
    pub fn read_checked(path: &Path) -> anyhow::Result<CheckedRun> {
        let method = path.file_stem().and_then(|s| s.to_str()).unwrap_or("run");
        RunConfig::read(path)?.check_as(method, path)
    }

    /// The config a run folder's `config.json` text holds, with its task revisions; a file
    /// written before revisions were recorded holds [`FIRST_REVISION`] of each task it names.
    /// A Gaussian head written with the earlier key [`OLD_FLOOR_KEY`] reads as today's only
    /// under the MSE loss, which has no log-variance; a heteroscedastic learner of that build
    /// had another log-variance (see [`made_with_the_old_floor`]) and is no run of this one; nor
    /// is a concrete-dropout learner written without `eps` ([`made_before_concrete_eps`]).
    /// `None` if the text is no run config.
    pub fn from_written(text: &str) -> Option<RunConfig> {
        let mut value: serde_json::Value = serde_json::from_str(text).ok()?;
        if lacks_concrete_eps(&value) {
            return None;
        }
        if let Some(head) = value
            .pointer_mut("/learner/head")
            .and_then(serde_json::Value::as_object_mut)
            && head.get("loss").and_then(serde_json::Value::as_str) == Some("mse")
            && let Some(unused) = head.remove(OLD_FLOOR_KEY)
        {
            head.insert("log_var_min".into(), unused);
        }
        let mut written: RunConfig = serde_json::from_value(value).ok()?;
        if written.revisions.is_empty() {
            written.revisions = [Some(&written.env), written.expert.as_ref()]
                .into_iter()
                .flatten()
                .filter_map(|s| match s {
                    Source::Task(name) => Some((name.clone(), FIRST_REVISION)),
                    Source::Program(_) => None,
                })
                .collect();
        }
        Some(written)
    }

    /// Whether a run of `self` is a run of `other`: every setting the same but the label, which
    /// names the method in legends and does not change the run (so a renamed method keeps its
    /// finished runs, and their `config.json` keeps the label they were run under).
    pub fn same_run_as(&self, other: &RunConfig) -> bool {
        RunConfig {
            label: other.label.clone(),
            ..self.clone()
        } == *other
    }

    /// The config as JSON, through its text so that f32 settings read as written (0.05, not
    /// 0.05000000074505806).
    pub fn as_written(&self) -> anyhow::Result<serde_json::Value> {
        Ok(serde_json::from_str(&serde_json::to_string(self)?)?)
    }

    /// The same run under `protocol` as method `method`: its query limit, and the protocol's
    /// evaluation, training cap and episode cap, which apply to every method alike.
    pub fn with_protocol(mut self, protocol: &ProtocolConfig, method: &str) -> RunConfig {
        let l = &mut self.loop_config;
        if let Some(q) = protocol.max_queries_of(method) {
            l.max_queries = Some(q);
        }
        if let Some(e) = protocol.eval_episodes {
            l.eval_episodes = e;
        }
        if let Some(e) = protocol.eval_every {
            l.eval_every = e;
        }
        if let Some(cap) = protocol.max_episode_steps {
            l.max_episode_steps = Some(l.max_episode_steps.map_or(cap, |m| m.min(cap)));
        }
        if let Some(steps) = protocol.max_steps {
            self.learner.training.max_steps = Some(steps);
        }
        self
    }

    /// Checks the config read from `source` as method `method`: the error names the file.
    pub fn check_as(mut self, method: &str, source: &Path) -> anyhow::Result<CheckedRun> {
        let checked = self.check().with_context(|| source.display().to_string())?;
        self.revisions = checked.task.revisions();
        Ok(CheckedRun {
            method: method.to_string(),
            figure: None,
            config: self,
            params: checked.params,
            learner: checked.learner,
            task: checked.task,
        })
    }
}

/// What checking a [`RunConfig`] gives.
pub struct CheckedParts {
    params: LoopParams,
    learner: NetParams,
    task: RunTask,
}

impl Check for RunConfig {
    type Checked = CheckedParts;

    /// Checks every part and that they fit together (the learner's input and output against the
    /// env's spaces, the selector against the learner), building each part with the code that
    /// builds it for the run.
    fn check_at(&self, at: &FieldPath) -> Result<CheckedParts, ConfigError> {
        if self.label.trim().is_empty() {
            return Err(at
                .field("label")
                .error(format!("{:?}", self.label), "must not be empty"));
        }
        let (task, env) = RunTask::check(&self.env, self.expert.as_ref(), at)?;
        let built = task.revisions();
        if !self.revisions.is_empty() && self.revisions != built {
            return Err(at.field("revisions").error(
                serde_json::to_string(&self.revisions).unwrap_or_default(),
                format!(
                    "this build's tasks are {}: the env or expert changed since this config was run; run it in a new folder",
                    serde_json::to_string(&built).unwrap_or_default()
                ),
            ));
        }
        let params = self.loop_config.check_at(&at.field("loop"))?;
        build_selector(&self.selector, self.score_with.as_ref(), at)?;
        let learner = self.learner.check_at(&at.field("learner"))?;
        learner_fits_env(&self.learner, env.as_ref(), &at.field("learner"))?;
        let needs_committee = self.selector.has_utility() || self.score_with.is_some();
        if needs_committee && self.learner.dropout == DropoutConfig::None {
            return Err(at.field("learner").field("dropout").error(
                "none",
                format!(
                    "selector `{}` ranks states by a dropout committee, which needs dropout",
                    self.score_with.as_ref().unwrap_or(&self.selector).name()
                ),
            ));
        }
        Ok(CheckedParts { params, learner, task })
    }
}

/// The run's selector, with its `score_with` scorer, built by il-select (which checks both).
fn build_selector(
    selector: &SelectorConfig,
    score_with: Option<&SelectorConfig>,
    at: &FieldPath,
) -> Result<BoxedSelector, ConfigError> {
    il_select::build_with_score(selector, score_with, at).map_err(|e| match e {
        il_select::BuildError::Config(c) => c,
        other => at
            .field("selector")
            .error(format!("{:?}", selector.name()), other.to_string()),
    })
}

fn learner_fits_env(learner: &NetConfig, env: &dyn Env, at: &FieldPath) -> Result<(), ConfigError> {
    let obs_len = env.observation_space().flat_dim();
    // The learner's own check has bounded the product.
    let learner_len: usize = learner.obs_shape.iter().product();
    if obs_len != learner_len {
        return Err(at.field("obs_shape").error(
            format!("{:?}", learner.obs_shape),
            format!("the env's observations have {obs_len} values"),
        ));
    }
    let actions = env.action_space();
    let head = at.field("head");
    match (&learner.head, actions.discrete_n()) {
        (HeadConfig::Categorical { classes }, Some(n)) if *classes == n => Ok(()),
        (HeadConfig::Categorical { classes }, Some(n)) => Err(head
            .field("classes")
            .error(classes, format!("the env has {n} discrete actions"))),
        (HeadConfig::Categorical { .. }, None) => Err(head
            .field("kind")
            .error("categorical", "the env's actions are continuous")),
        (HeadConfig::Gaussian { max_action, .. }, None) if max_action.len() == actions.flat_dim() => Ok(()),
        (HeadConfig::Gaussian { max_action, .. }, None) => Err(head.field("max_action").error(
            format!("{max_action:?}"),
            format!(
                "has {} values: the env's actions have {}",
                max_action.len(),
                actions.flat_dim()
            ),
        )),
        (HeadConfig::Gaussian { .. }, Some(_)) => {
            Err(head.field("kind").error("gaussian", "the env's actions are discrete"))
        }
    }
}

/// A run config that passed every check, with its method id. The runner takes only this.
#[derive(Clone, Debug)]
pub struct CheckedRun {
    method: String,
    /// The figure the run belongs to, when it was checked as part of one.
    figure: Option<String>,
    config: RunConfig,
    params: LoopParams,
    learner: NetParams,
    task: RunTask,
}

/// The parts of one run, freshly built.
pub struct Parts {
    /// The environment.
    pub env: BoxedEnv,
    /// The expert.
    pub expert: BoxedExpert,
    /// The selector (with its scorer).
    pub selector: BoxedSelector,
}

impl CheckedRun {
    /// The method id: the file stem (`dagger`, `uniform`, ...).
    pub fn method(&self) -> &str {
        &self.method
    }

    /// The same run as a method of figure `figure`.
    pub fn in_figure(mut self, figure: &str) -> CheckedRun {
        self.figure = Some(figure.to_string());
        self
    }

    /// The id each record line of seed `seed` carries: `lunar-lander/uniform/seed-0` for a
    /// figure's method, `uniform/seed-0` for a run config alone (its file stem).
    pub fn run_id(&self, seed: u64) -> String {
        match &self.figure {
            Some(figure) => format!("{figure}/{}/seed-{seed}", self.method),
            None => format!("{}/seed-{seed}", self.method),
        }
    }

    /// The config as checked (what `config.json` holds).
    pub fn config(&self) -> &RunConfig {
        &self.config
    }

    /// The checked loop parameters.
    pub fn params(&self) -> &LoopParams {
        &self.params
    }

    /// The env and the expert.
    pub fn task(&self) -> &RunTask {
        &self.task
    }

    /// Builds the env, expert and selector of one run, with the code that checked them.
    pub fn parts(&self) -> anyhow::Result<Parts> {
        let selector = build_selector(
            &self.config.selector,
            self.config.score_with.as_ref(),
            &FieldPath::root(),
        )?;
        Ok(Parts {
            env: self.task.env()?,
            expert: self.task.expert()?,
            selector,
        })
    }

    /// A fresh learner with weights drawn from `seed`.
    pub fn new_learner(&self, seed: u64) -> NetLearner {
        NetLearner::from_params(self.learner.clone(), seed)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::experiments_dir;

    fn lunar(method: &str) -> RunConfig {
        RunConfig::read(&experiments_dir().join("lunar-lander").join(format!("{method}.json"))).unwrap()
    }

    fn error(c: &RunConfig) -> String {
        format!("{:#}", c.check().err().expect("the check fails"))
    }

    #[test]
    fn a_method_file_is_its_figure_defaults_with_its_overrides() {
        let (dagger, uniform) = (lunar("dagger"), lunar("uniform"));
        assert_eq!(dagger.env, Source::Task("lunar-lander".into()));
        assert_eq!(dagger.expert, None, "the built-in heuristic labels");
        assert_eq!(dagger.selector, SelectorConfig::All);
        assert_eq!(
            dagger.learner.act_passes, 0,
            "dagger.json's override: classic DAgger acts deterministically"
        );
        assert_eq!(
            uniform.learner.act_passes, 32,
            "the figure's default: pool-mode roll-outs on 32 passes"
        );
        assert_eq!(uniform.learner.training.max_steps, None, "the original's full epochs");
        assert_eq!(dagger.learner.trunk, uniform.learner.trunk);
    }

    #[test]
    fn a_checked_run_carries_its_tasks_revisions_and_a_config_of_other_revisions_is_refused() {
        let run = lunar("uniform");
        let checked = run.clone().check_as("uniform", Path::new("uniform.json")).unwrap();
        let lander = il_envs::task("lunar-lander").unwrap().revision();
        assert_eq!(
            checked.config().revisions,
            BTreeMap::from([("lunar-lander".to_string(), lander)])
        );
        // Its own revisions pass; others are refused, naming the field and both.
        checked
            .config()
            .clone()
            .check_as("uniform", Path::new("uniform.json"))
            .unwrap();
        let mut old = run;
        old.revisions.insert("lunar-lander".into(), lander - 1);
        let e = format!(
            "{:#}",
            old.check_as("uniform", Path::new("uniform.json")).err().unwrap()
        );
        assert!(e.contains("revisions"), "{e}");
        assert!(e.contains(&format!("\"lunar-lander\":{}", lander - 1)), "{e}");
        assert!(
            e.contains(&format!("this build's tasks are {{\"lunar-lander\":{lander}}}")),
            "{e}"
        );
    }

    #[test]
    fn an_earlier_builds_mse_folder_is_reused_and_its_heteroscedastic_folder_is_not() {
        // Builds before commit 9f98e5e wrote the head's bound as `log_var_floor`, whatever the loss.
        let fetch = |method: &str| {
            let path = experiments_dir().join("fetch-reach").join(format!("{method}.json"));
            let checked = RunConfig::read(&path).unwrap().check_as(method, &path).unwrap();
            let text = serde_json::to_string_pretty(checked.config()).unwrap();
            assert!(text.contains("\"log_var_min\""), "{text}");
            (text.replace("\"log_var_min\"", "\"log_var_floor\""), text)
        };
        // An MSE learner has no log-variance: its old folder holds this build's run.
        let (old, new) = fetch("uniform");
        assert_eq!(
            RunConfig::from_written(&old).unwrap(),
            RunConfig::from_written(&new).unwrap()
        );
        assert!(!made_with_the_old_floor(&old));
        // A heteroscedastic learner of that build had another log-variance: not this build's run.
        let (old, new) = fetch("uncertainty");
        assert_eq!(RunConfig::from_written(&old), None);
        assert!(RunConfig::from_written(&new).is_some());
        assert!(made_with_the_old_floor(&old) && !made_with_the_old_floor(&new));
    }

    #[test]
    fn a_concrete_learners_folder_written_without_eps_is_not_reused() {
        // Builds up to commit 10471e3 drew concrete dropout's masks without the original's eps.
        let written = |method: &str| {
            let path = experiments_dir().join("fetch-push").join(format!("{method}.json"));
            let checked = RunConfig::read(&path).unwrap().check_as(method, &path).unwrap();
            serde_json::to_string_pretty(checked.config()).unwrap()
        };
        let new = written("uncertainty");
        assert!(new.contains("\"eps\": 1e-7"), "{new}");
        let old = new.replace(",\n      \"eps\": 1e-7", "");
        assert!(!old.contains("\"eps\""), "{old}");
        assert_eq!(RunConfig::from_written(&old), None);
        assert!(made_before_concrete_eps(&old) && !made_before_concrete_eps(&new));
        assert!(made_by_an_earlier_learner(&old).is_some_and(|why| why.contains("`eps`")));
        assert_eq!(made_by_an_earlier_learner(&new), None);
        assert!(RunConfig::from_written(&new).is_some());
        // A learner without concrete dropout has no eps to miss.
        let mse = written("uniform");
        assert!(!made_before_concrete_eps(&mse) && RunConfig::from_written(&mse).is_some());
    }

    #[test]
    fn a_whole_run_config_reads_as_it_was_written() {
        let c = lunar("qbc-density");
        let path = std::env::temp_dir().join(format!("qe-xtask-whole-{}.json", std::process::id()));
        std::fs::write(&path, serde_json::to_string_pretty(&c).unwrap()).unwrap();
        assert_eq!(RunConfig::read(&path).unwrap(), c);
        std::fs::remove_file(path).unwrap();
    }

    #[test]
    fn run_configs_that_do_not_fit_their_env_are_rejected_by_field() {
        let mut c = lunar("uniform");
        c.learner.obs_shape = vec![9];
        assert!(error(&c).contains("`learner.obs_shape` = [9]"), "{}", error(&c));

        let mut c = lunar("uniform");
        c.learner.head = HeadConfig::Categorical { classes: 3 };
        assert!(error(&c).contains("`learner.head.classes` = 3"), "{}", error(&c));

        let mut c = lunar("uniform");
        c.env = Source::Task("lunar-landr".into());
        assert!(error(&c).contains("`env` = \"lunar-landr\""), "{}", error(&c));

        let mut c = lunar("uniform");
        c.label = " ".into();
        assert!(error(&c).contains("`label`"), "{}", error(&c));

        let mut c = lunar("qbc");
        c.learner.dropout = DropoutConfig::None;
        assert!(error(&c).contains("`learner.dropout` = none"), "{}", error(&c));
    }

    #[test]
    fn selector_errors_name_their_field_once() {
        let mut c = lunar("qbc-density");
        let SelectorConfig::Density { weight, .. } = &mut c.selector else {
            panic!("qbc-density is a density selector")
        };
        *weight = -1.0;
        let e = error(&c);
        assert!(e.contains("`selector.weight` = -1"), "{e}");
        assert!(!e.contains("selector.selector") && !e.contains("`selector`: "), "{e}");

        let mut c = lunar("uniform");
        c.score_with = Some(SelectorConfig::Uniform);
        let e = error(&c);
        assert!(e.contains("`score_with.name`") && e.contains("uniform"), "{e}");
    }

    #[test]
    fn a_density_scorer_checks_and_builds() {
        let mut c = lunar("uniform");
        c.score_with = Some(lunar("qbc-density").selector);
        let run = c.check_as("uniform", Path::new("uniform.json")).unwrap();
        let parts = run.parts().unwrap();
        assert_eq!(parts.selector.name(), "uniform");
    }

    #[test]
    fn a_protocol_sets_the_query_limit_by_method_and_the_rest_for_every_method() {
        let protocol = ProtocolConfig {
            seeds: 1,
            expert_episodes: 5,
            max_queries: [("default".to_string(), 50), ("dagger".to_string(), 70)].into(),
            eval_episodes: Some(2),
            eval_every: Some(3),
            max_steps: Some(7),
            max_episode_steps: Some(100),
        };
        for (method, queries) in [("uniform", 50), ("dagger", 70)] {
            let q = lunar(method).with_protocol(&protocol, method);
            assert_eq!(q.loop_config.max_queries, Some(queries));
            assert_eq!(q.loop_config.eval_episodes, 2);
            assert_eq!(q.loop_config.eval_every, 3);
            assert_eq!(q.loop_config.max_episode_steps, Some(100));
            assert_eq!(q.learner.training.max_steps, Some(7));
        }
        let bare = ProtocolConfig {
            eval_episodes: None,
            eval_every: None,
            max_steps: None,
            max_episode_steps: None,
            ..protocol
        };
        let q = lunar("uniform").with_protocol(&bare, "uniform");
        assert_eq!(q.learner.training.max_steps, None, "the figure's full epochs stay");
        assert_eq!(q.loop_config.eval_every, lunar("uniform").loop_config.eval_every);
    }
}
