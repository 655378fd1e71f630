//! The loop's configuration, checked once into a [`LoopParams`] that cannot hold a bad value.

use serde::{Deserialize, Serialize};

use crate::check::{Check, FieldPath};
use crate::error::ConfigError;
use crate::schedule::{BetaSchedule, BudgetSchedule};

/// Settings of one DAgger / QE-DAgger run, as written in a config file.
///
/// Unknown fields are rejected, so a misspelt setting fails instead of silently keeping its
/// default. [`Check::check`] turns it into [`LoopParams`].
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct LoopConfig {
    /// Most iterations (policy updates) to run.
    pub iterations: usize,
    /// Stop once this many expert queries have been made (checked after each iteration).
    #[serde(default)]
    pub max_queries: Option<u64>,
    /// Rollout episodes per iteration (the thesis and the original code: 1).
    #[serde(default = "one")]
    pub episodes_per_iteration: usize,
    /// Probability that the expert acts at a step, per iteration.
    #[serde(default = "expert_first")]
    pub beta: BetaSchedule,
    /// Queries per iteration (ignored by the label-everything selector of classic DAgger).
    pub budget: BudgetSchedule,
    /// Held-out evaluation episodes of the greedy learner (0: no evaluation).
    #[serde(default = "five")]
    pub eval_episodes: usize,
    /// Evaluate every this many iterations (and after the first and the last).
    #[serde(default = "one")]
    pub eval_every: usize,
    /// End an episode once the env's success flag has held for this many consecutive steps
    /// (the thesis's Fetch rule: 5).
    #[serde(default)]
    pub success_hold: Option<usize>,
    /// A cap on episode length on top of the env's own time limit.
    #[serde(default)]
    pub max_episode_steps: Option<usize>,
}

fn one() -> usize {
    1
}
fn five() -> usize {
    5
}
fn expert_first() -> BetaSchedule {
    BetaSchedule::ExpertFirst
}

impl LoopConfig {
    /// QE-DAgger defaults with budget `b` per iteration for `iterations` iterations.
    pub fn qe_dagger(iterations: usize, b: usize) -> Self {
        LoopConfig {
            iterations,
            max_queries: None,
            episodes_per_iteration: 1,
            beta: BetaSchedule::ExpertFirst,
            budget: BudgetSchedule::Constant { per_iteration: b },
            eval_episodes: 5,
            eval_every: 1,
            success_hold: None,
            max_episode_steps: None,
        }
    }
}

impl Check for LoopConfig {
    type Checked = LoopParams;

    /// Checks every field once; the error names the first bad field (below `at`) and its value.
    fn check_at(&self, at: &FieldPath) -> Result<LoopParams, ConfigError> {
        if self.iterations == 0 {
            return Err(at.field("iterations").error(0, "must be at least 1"));
        }
        if self.max_queries == Some(0) {
            return Err(at
                .field("max_queries")
                .error(0, "must be at least 1 (or absent for no limit)"));
        }
        if self.episodes_per_iteration == 0 {
            return Err(at.field("episodes_per_iteration").error(0, "must be at least 1"));
        }
        if self.eval_every == 0 {
            return Err(at.field("eval_every").error(0, "must be at least 1"));
        }
        if self.success_hold == Some(0) {
            return Err(at.field("success_hold").error(0, "must be at least 1 step (or absent)"));
        }
        if self.max_episode_steps == Some(0) {
            return Err(at
                .field("max_episode_steps")
                .error(0, "must be at least 1 step (or absent)"));
        }
        self.beta.check_at(&at.field("beta"))?;
        self.budget.check_at(&at.field("budget"))?;
        Ok(LoopParams(self.clone()))
    }
}

/// A [`LoopConfig`] that passed its [`Check`].
#[derive(Clone, Debug, PartialEq)]
pub struct LoopParams(LoopConfig);

impl std::ops::Deref for LoopParams {
    type Target = LoopConfig;
    fn deref(&self) -> &LoopConfig {
        &self.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(json: &str, expected_error: Option<&str>) {
        let parsed: Result<LoopConfig, _> = serde_json::from_str(json);
        let result = parsed
            .map_err(|e| e.to_string())
            .and_then(|c| c.check().map_err(|e| e.to_string()));
        match (result, expected_error) {
            (Ok(_), None) => {}
            (Err(e), Some(want)) => assert!(e.contains(want), "error {e:?} does not contain {want:?}"),
            (Ok(_), Some(want)) => panic!("{json} was accepted, expected an error containing {want:?}"),
            (Err(e), None) => panic!("{json} was rejected: {e}"),
        }
    }

    #[test]
    fn configs_are_checked_with_errors_naming_field_and_value() {
        let budget = r#""budget": {"kind": "constant", "per_iteration": 1}"#;
        check(&format!(r#"{{"iterations": 10, {budget}}}"#), None);
        check(&format!(r#"{{"iterations": 0, {budget}}}"#), Some("`iterations` = 0"));
        check(
            &format!(r#"{{"iterations": 5, "eval_every": 0, {budget}}}"#),
            Some("`eval_every` = 0"),
        );
        check(
            &format!(r#"{{"iterations": 5, "success_hold": 0, {budget}}}"#),
            Some("`success_hold` = 0"),
        );
        check(
            &format!(r#"{{"iterations": 5, "beta": {{"kind": "constant", "beta": -0.5}}, {budget}}}"#),
            Some("`beta.beta` = -0.5"),
        );
        check(
            r#"{"iterations": 5, "budget": {"kind": "constant", "per_iteration": 0}}"#,
            Some("`budget.per_iteration` = 0"),
        );
        check(
            &format!(r#"{{"iterations": 5, "iteratoins": 6, {budget}}}"#),
            Some("unknown field `iteratoins`"),
        );
    }

    #[test]
    fn top_level_errors_are_pinned_and_nested_ones_sit_below_their_path() {
        let mut c = LoopConfig::qe_dagger(5, 1);
        c.budget = BudgetSchedule::LinearRamp {
            start: 0,
            end: 3,
            iterations: 4,
        };
        assert_eq!(
            c.check().unwrap_err().to_string(),
            "invalid config field `budget.start` = 0: a budget must be at least 1"
        );
        let nested = c.check_at(&FieldPath::root().field("loop")).unwrap_err();
        assert_eq!(nested.field, "loop.budget.start");
        assert_eq!(nested.value, "0");
        let mut c = LoopConfig::qe_dagger(5, 1);
        c.max_queries = Some(0);
        assert_eq!(
            c.check().unwrap_err().to_string(),
            "invalid config field `max_queries` = 0: must be at least 1 (or absent for no limit)"
        );
        c.max_queries = None;
        c.episodes_per_iteration = 0;
        assert_eq!(c.check().unwrap_err().field, "episodes_per_iteration");
        c.episodes_per_iteration = 1;
        c.max_episode_steps = Some(0);
        assert_eq!(c.check().unwrap_err().field, "max_episode_steps");
        c.max_episode_steps = None;
        let params = c.check().unwrap();
        assert_eq!(*params, c);
    }

    #[test]
    fn defaults_follow_the_thesis() {
        let c: LoopConfig =
            serde_json::from_str(r#"{"iterations": 3, "budget": {"kind": "constant", "per_iteration": 1}}"#).unwrap();
        assert_eq!(c, LoopConfig::qe_dagger(3, 1));
    }
}
