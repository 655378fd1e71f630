//! A figure file (`figure.json`): one thesis figure's methods, shared defaults, seeds, panels,
//! thresholds and the thesis's numbers to compare with; read with its method files and checked
//! in full before anything runs. Every error names the file, field and value.

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

use anyhow::Context;
use il_core::{Check, ConfigError, FieldPath};
use serde::{Deserialize, Serialize};

use super::{CheckedRun, ProtocolName, Protocols, RunConfig, experiments_dir};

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

    /// The values the metric can take: a success rate lies in `[0, 1]`, a utility is not negative.
    pub fn range(self) -> (f64, f64) {
        match self {
            Metric::EvalSuccess => (0.0, 1.0),
            Metric::MeanUtility => (0.0, f64::INFINITY),
            Metric::EvalReturn | Metric::TrainReturn => (f64::NEG_INFINITY, f64::INFINITY),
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
    /// What is known to cause a disagreement with the thesis, by method id, written after a run
    /// found it; the report prints it next to a disagreeing verdict, or says that none was found.
    #[serde(default)]
    pub causes: BTreeMap<String, String>,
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
    /// What is known to cause a disagreement, written after a run found it (the report says
    /// "none found" otherwise).
    #[serde(default)]
    pub cause: Option<String>,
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
    /// The env of every method and of the expert baseline.
    pub env: String,
    /// Method files in this folder, in legend order.
    pub methods: Vec<String>,
    /// The method the others are compared with (the thesis: DAgger).
    pub baseline: String,
    /// Controls by method id: `{"uniform-concrete": "uncertainty"}` says that `uniform-concrete`
    /// runs uniform selection with `uncertainty`'s learner, to separate the learner's effect from
    /// the selector's. The check holds the two learners equal; the report says which is which.
    #[serde(default)]
    pub controls: BTreeMap<String, String>,
    /// References by method id, with what each is: methods that are not the thesis's (such as
    /// a behaviour-cloning ceiling), shown for scale and left out of the comparison with the
    /// baseline.
    #[serde(default)]
    pub references: BTreeMap<String, String>,
    /// References that stand for a line of the thesis run another way, by reference id:
    /// `{"uniform-2-epochs": "uniform"}` compares `uniform-2-epochs` with the thesis's numbers
    /// for `uniform` (its row gets a verdict, but no disagreement of the figure).
    #[serde(default)]
    pub thesis_line_of: BTreeMap<String, String>,
    /// Differences from the original that no run config shows (such as settings of the runs the
    /// thesis's plot reads that this figure does not follow), listed in the report's deviations
    /// with the generated ones.
    #[serde(default)]
    pub deviations: Vec<DeclaredDeviation>,
    /// What every method's run config starts from: `loop` and `learner`, which each method file
    /// patches with its `overrides` (see il-experiments).
    pub defaults: serde_json::Value,
    /// The plots.
    pub panels: Vec<Panel>,
    /// The report's "queries to reach" columns.
    #[serde(default)]
    pub thresholds: Vec<Threshold>,
    /// The thesis's ordering of the methods at the end, where it gives one.
    #[serde(default)]
    pub final_order: Option<FinalOrder>,
    /// What the report should say about the figure's settings (choices the configs alone do not
    /// explain).
    #[serde(default)]
    pub notes: Vec<String>,
    /// The `thesis`, `budget` and `quick` protocols.
    pub protocols: Protocols,
    /// Whether a run without `--figure` includes this figure (default: yes).
    #[serde(default = "yes")]
    pub in_default_run: bool,
}

/// A difference from the original that a figure states (see [`FigureConfig::deviations`]).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct DeclaredDeviation {
    /// What differs, e.g. `DAgger's epochs per update`.
    pub what: String,
    /// The original's behaviour, and where it is read from.
    pub original: String,
    /// Ours.
    pub ours: String,
    /// The method ids it concerns; empty for every method.
    #[serde(default)]
    pub methods: Vec<String>,
    /// Why ours differs.
    pub why: String,
}

fn yes() -> bool {
    true
}

impl FigureConfig {
    /// Whether method `id` is a reference (shown for scale, not one of the thesis's methods).
    pub fn is_reference(&self, id: &str) -> bool {
        self.references.contains_key(id)
    }

    /// The method whose thesis numbers method `id`'s row is compared with: its own, or for a
    /// reference in [`FigureConfig::thesis_line_of`] that line's.
    pub fn thesis_line<'a>(&'a self, id: &'a str) -> &'a str {
        self.thesis_line_of.get(id).map_or(id, String::as_str)
    }

    /// The method ids: the stems of the method files.
    pub fn method_ids(&self) -> Vec<String> {
        self.methods
            .iter()
            .map(|f| f.strip_suffix(".json").unwrap_or(f).to_string())
            .collect()
    }
}

impl Check for FigureConfig {
    type Checked = ();

    fn check_at(&self, at: &FieldPath) -> Result<(), ConfigError> {
        if self.methods.is_empty() {
            return Err(at
                .field("methods")
                .error("[]", "a figure needs at least one method file"));
        }
        let ids = self.method_ids();
        for (i, file) in self.methods.iter().enumerate() {
            if !file.ends_with(".json") {
                return Err(at
                    .field("methods")
                    .index(i)
                    .error(format!("{file:?}"), "must name a .json file"));
            }
            if ids[..i].contains(&ids[i]) {
                return Err(at
                    .field("methods")
                    .index(i)
                    .error(format!("{file:?}"), "is listed twice"));
            }
        }
        let known = |field: FieldPath, id: &str| {
            if ids.iter().any(|m| m == id) {
                Ok(())
            } else {
                Err(field.error(format!("{id:?}"), format!("no method file `{id}.json` in `methods`")))
            }
        };
        known(at.field("baseline"), &self.baseline)?;
        for method in self.references.keys() {
            known(at.field("references").field(method), method)?;
        }
        for (reference, line) in &self.thesis_line_of {
            let at = at.field("thesis_line_of").field(reference);
            known(at.clone(), reference)?;
            known(at.clone(), line)?;
            if !self.is_reference(reference) {
                return Err(at.error(format!("{reference:?}"), "is no reference (`references`)"));
            }
            if self.is_reference(line) {
                return Err(at.error(format!("{line:?}"), "is a reference, not a line of the thesis"));
            }
        }
        for (i, d) in self.deviations.iter().enumerate() {
            let at = at.field("deviations").index(i);
            for (field, text) in [
                ("what", &d.what),
                ("original", &d.original),
                ("ours", &d.ours),
                ("why", &d.why),
            ] {
                if text.trim().is_empty() {
                    return Err(at.field(field).error(format!("{text:?}"), "must not be empty"));
                }
            }
            for (j, method) in d.methods.iter().enumerate() {
                known(at.field("methods").index(j), method)?;
            }
        }
        for (control, of) in &self.controls {
            known(at.field("controls").field(control), control)?;
            known(at.field("controls").field(control), of)?;
        }
        for name in [ProtocolName::Thesis, ProtocolName::Budget, ProtocolName::Quick] {
            let p = self.protocols.get(name);
            let at = at.field("protocols").field(name.as_str());
            for (field, value) in [
                ("seeds", Some(p.seeds)),
                ("expert_episodes", Some(p.expert_episodes)),
                ("eval_every", p.eval_every),
                ("max_steps", p.max_steps),
                ("max_episode_steps", p.max_episode_steps),
            ] {
                if value == Some(0) {
                    return Err(at.field(field).error(0, "must be at least 1"));
                }
            }
            for (method, &queries) in &p.max_queries {
                if method != "default" {
                    known(at.field("max_queries").field(method), method)?;
                }
                if queries == 0 {
                    return Err(at.field("max_queries").field(method).error(0, "must be at least 1"));
                }
            }
            if let Some(method) = ids.iter().find(|m| p.max_queries_of(m).is_none()) {
                return Err(at.field("max_queries").error(
                    format!("{:?}", p.max_queries.keys().collect::<Vec<_>>()),
                    format!("names no limit for method `{method}`: add it or a `default`"),
                ));
            }
        }
        if let Some(order) = &self.final_order {
            for (i, method) in order.thesis.iter().enumerate() {
                known(at.field("final_order").field("thesis").index(i), method)?;
            }
            if order.last == 0 {
                return Err(at.field("final_order").field("last").error(0, "must be at least 1"));
            }
        }
        for (i, panel) in self.panels.iter().enumerate() {
            if panel.smooth == 0 {
                return Err(at
                    .field("panels")
                    .index(i)
                    .field("smooth")
                    .error(0, "must be at least 1"));
            }
        }
        for (i, t) in self.thresholds.iter().enumerate() {
            for method in t.thesis.keys() {
                let at = at.field("thresholds").index(i).field("thesis").field(method);
                known(at.clone(), method)?;
                if self.is_reference(method) {
                    return Err(at.error(
                        format!("{method:?}"),
                        "is a reference (`references`), not a line of the thesis: it has no thesis number",
                    ));
                }
            }
            for method in t.causes.keys() {
                known(at.field("thresholds").index(i).field("causes").field(method), method)?;
            }
        }
        Ok(())
    }
}

/// A figure file with its methods' run configs, read but not yet checked: settings such as
/// `--quick` change [`Figure::runs`] before [`Figure::check`].
#[derive(Clone, Debug)]
pub struct Figure {
    /// The figure file.
    pub config: FigureConfig,
    /// Each method's id, file and merged run config, in legend order.
    pub runs: Vec<(String, PathBuf, RunConfig)>,
}

/// A figure whose file and runs passed every check.
#[derive(Clone, Debug)]
pub struct CheckedFigure {
    /// The figure file.
    pub config: FigureConfig,
    /// Its runs, in legend order.
    pub runs: Vec<CheckedRun>,
}

impl Figure {
    /// Reads `<dir>/figure.json` and every method file it lists (checking the figure file).
    pub fn read(dir: &Path) -> anyhow::Result<Figure> {
        let path = dir.join("figure.json");
        let config: FigureConfig = crate::files::read_json(&path)?;
        let at = || path.display().to_string();
        let folder = dir.file_name().and_then(|s| s.to_str()).unwrap_or_default();
        if config.id != folder {
            return Err(FieldPath::root().field("id").error(
                format!("{:?}", config.id),
                format!("must match its folder name `{folder}`"),
            ))
            .with_context(at);
        }
        config.check().with_context(at)?;
        let mut runs = Vec::new();
        for (id, file) in config.method_ids().into_iter().zip(&config.methods) {
            let source = dir.join(file);
            let run = RunConfig::read(&source).with_context(|| format!("{}: method `{id}`", at()))?;
            runs.push((id, source, run));
        }
        Ok(Figure { config, runs })
    }

    /// Applies `change` to every run config, given its method id.
    pub fn map_runs(&mut self, change: impl Fn(&str, RunConfig) -> RunConfig) {
        for (method, _, run) in &mut self.runs {
            *run = change(method, run.clone());
        }
    }

    /// Checks every run config, and that each control has the learner of the method it controls.
    pub fn check(self) -> anyhow::Result<CheckedFigure> {
        let learner = |id: &str| self.runs.iter().find(|(m, _, _)| m == id).map(|(_, _, r)| &r.learner);
        for (control, of) in &self.config.controls {
            if learner(control) != learner(of) {
                anyhow::bail!(
                    "figure `{}`: `controls.{control}`: the control's learner differs from `{of}`'s; a \
                     control changes only the selector",
                    self.config.id
                );
            }
        }
        let figure = self.config.id.clone();
        let runs = self
            .runs
            .into_iter()
            .map(|(id, source, run)| Ok(run.check_as(&id, &source)?.in_figure(&figure)))
            .collect::<anyhow::Result<Vec<_>>>()?;
        Ok(CheckedFigure {
            config: self.config,
            runs,
        })
    }
}

/// The ids of every figure in `data/experiments/`, in the thesis's order, with whether a run
/// without `--figure` includes it.
pub fn figure_ids() -> anyhow::Result<Vec<(String, bool)>> {
    let dir = experiments_dir();
    let mut figures = Vec::new();
    for entry in std::fs::read_dir(&dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let path = entry?.path().join("figure.json");
        if path.is_file() {
            let config: FigureConfig = crate::files::read_json(&path)?;
            figures.push((config.thesis_figure.clone(), config.id, config.in_default_run));
        }
    }
    figures.sort();
    Ok(figures.into_iter().map(|(_, id, default)| (id, default)).collect())
}
