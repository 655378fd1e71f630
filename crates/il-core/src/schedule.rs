//! Beta (mixing) schedules and budget schedules, per iteration i = 1, 2, ...

use serde::{Deserialize, Serialize};

use crate::check::{Check, FieldPath};
use crate::error::ConfigError;

/// Probability beta_i that the expert, not the learner, acts at a step of iteration i.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BetaSchedule {
    /// beta_1 = 1 and beta_i = 0 afterwards: the expert drives (and labels) the first episode
    /// only. The thesis's setting for the Fetch tasks (LunarLander and Invaders start with the
    /// learner driving, `Constant { beta: 0.0 }`).
    ExpertFirst,
    /// The same beta every iteration (0 = the learner always drives).
    Constant {
        /// The probability.
        beta: f64,
    },
    /// From `start` at i = 1 linearly to `end` at i = `iterations`, then `end`.
    Linear {
        /// beta_1.
        start: f64,
        /// beta from iteration `iterations` on.
        end: f64,
        /// Length of the ramp, at least 2.
        iterations: usize,
    },
    /// beta_i = p^(i-1), as in Ross et al.'s DAgger.
    Exponential {
        /// The decay p in [0, 1].
        p: f64,
    },
}

impl BetaSchedule {
    /// beta_i for iteration `i` (1-based).
    pub fn beta(&self, i: usize) -> f64 {
        let i = i.max(1);
        match *self {
            BetaSchedule::ExpertFirst => f64::from(u8::from(i == 1)),
            BetaSchedule::Constant { beta } => beta,
            BetaSchedule::Linear { start, end, iterations } => {
                let t = ((i - 1) as f64 / (iterations - 1) as f64).min(1.0);
                start + (end - start) * t
            }
            BetaSchedule::Exponential { p } => p.powi(i32::try_from(i - 1).unwrap_or(i32::MAX)),
        }
    }
}

impl Check for BetaSchedule {
    type Checked = ();

    /// Checks the parameters; `at` is the schedule's path in the config.
    fn check_at(&self, at: &FieldPath) -> Result<(), ConfigError> {
        let prob = |name: &str, v: f64| {
            if (0.0..=1.0).contains(&v) {
                Ok(())
            } else {
                Err(at.field(name).error(v, "must be a probability in [0, 1]"))
            }
        };
        match *self {
            BetaSchedule::ExpertFirst => Ok(()),
            BetaSchedule::Constant { beta } => prob("beta", beta),
            BetaSchedule::Linear { start, end, iterations } => {
                prob("start", start)?;
                prob("end", end)?;
                if iterations < 2 {
                    return Err(at
                        .field("iterations")
                        .error(iterations, "a ramp needs at least 2 iterations"));
                }
                Ok(())
            }
            BetaSchedule::Exponential { p } => prob("p", p),
        }
    }
}

/// Number of states B_i a selector may label in iteration i.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum BudgetSchedule {
    /// B states every iteration (the thesis: B = 1, or 30 for Space Invaders).
    Constant {
        /// The budget, at least 1.
        per_iteration: usize,
    },
    /// From `start` at i = 1 linearly to `end` at i = `iterations` (rounded), then `end`: more
    /// queries per episode later in training, when the learner visits more relevant states.
    LinearRamp {
        /// B_1, at least 1.
        start: usize,
        /// B from iteration `iterations` on, at least 1.
        end: usize,
        /// Length of the ramp, at least 2.
        iterations: usize,
    },
}

impl BudgetSchedule {
    /// B_i for iteration `i` (1-based).
    pub fn budget(&self, i: usize) -> usize {
        let i = i.max(1);
        match *self {
            BudgetSchedule::Constant { per_iteration } => per_iteration,
            BudgetSchedule::LinearRamp { start, end, iterations } => {
                let t = ((i - 1) as f64 / (iterations - 1) as f64).min(1.0);
                (start as f64 + (end as f64 - start as f64) * t).round() as usize
            }
        }
    }
}

impl Check for BudgetSchedule {
    type Checked = ();

    /// Checks the parameters; `at` is the schedule's path in the config.
    fn check_at(&self, at: &FieldPath) -> Result<(), ConfigError> {
        let positive = |name: &str, v: usize| {
            if v >= 1 {
                Ok(())
            } else {
                Err(at.field(name).error(v, "a budget must be at least 1"))
            }
        };
        match *self {
            BudgetSchedule::Constant { per_iteration } => positive("per_iteration", per_iteration),
            BudgetSchedule::LinearRamp { start, end, iterations } => {
                positive("start", start)?;
                positive("end", end)?;
                if iterations < 2 {
                    return Err(at
                        .field("iterations")
                        .error(iterations, "a ramp needs at least 2 iterations"));
                }
                Ok(())
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check_beta(s: BetaSchedule, expected: &[f64]) {
        let got: Vec<f64> = (1..=expected.len()).map(|i| s.beta(i)).collect();
        for (g, e) in got.iter().zip(expected) {
            assert!((g - e).abs() < 1e-12, "{s:?}: got {got:?}, expected {expected:?}");
        }
    }

    #[test]
    fn beta_schedules() {
        check_beta(BetaSchedule::ExpertFirst, &[1.0, 0.0, 0.0]);
        check_beta(BetaSchedule::Constant { beta: 0.3 }, &[0.3, 0.3]);
        check_beta(
            BetaSchedule::Linear {
                start: 1.0,
                end: 0.0,
                iterations: 3,
            },
            &[1.0, 0.5, 0.0, 0.0],
        );
        check_beta(BetaSchedule::Exponential { p: 0.5 }, &[1.0, 0.5, 0.25, 0.125]);
    }

    #[test]
    fn budget_schedules() {
        assert_eq!(BudgetSchedule::Constant { per_iteration: 1 }.budget(9), 1);
        let ramp = BudgetSchedule::LinearRamp {
            start: 1,
            end: 5,
            iterations: 5,
        };
        assert_eq!(
            (1..=7).map(|i| ramp.budget(i)).collect::<Vec<_>>(),
            vec![1, 2, 3, 4, 5, 5, 5]
        );
    }

    #[test]
    fn bad_parameters_name_the_field() {
        let beta = FieldPath::root().field("beta");
        let err = BetaSchedule::Constant { beta: 1.5 }.check_at(&beta).unwrap_err();
        assert_eq!(err.field, "beta.beta");
        assert_eq!(err.value, "1.5");
        let err = BudgetSchedule::Constant { per_iteration: 0 }
            .check_at(&FieldPath::root().field("budget"))
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid config field `budget.per_iteration` = 0: a budget must be at least 1"
        );
        let err = BetaSchedule::Linear {
            start: 1.0,
            end: 0.0,
            iterations: 1,
        }
        .check_at(&beta)
        .unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid config field `beta.iterations` = 1: a ramp needs at least 2 iterations"
        );
        let err = BetaSchedule::Exponential { p: -0.1 }
            .check_at(&FieldPath::root().field("loop").field("beta"))
            .unwrap_err();
        assert_eq!(err.field, "loop.beta.p");
        // A schedule checked on its own names its fields from the root.
        assert_eq!(BetaSchedule::Constant { beta: 2.0 }.check().unwrap_err().field, "beta");
        assert!(BetaSchedule::ExpertFirst.check().is_ok());
        assert!(
            BudgetSchedule::LinearRamp {
                start: 1,
                end: 4,
                iterations: 2
            }
            .check()
            .is_ok()
        );
    }

    #[test]
    fn schedules_read_from_json() {
        let s: BetaSchedule = serde_json::from_str(r#"{"kind": "expert_first"}"#).unwrap();
        assert_eq!(s, BetaSchedule::ExpertFirst);
        let b: BudgetSchedule = serde_json::from_str(r#"{"kind": "constant", "per_iteration": 30}"#).unwrap();
        assert_eq!(b.budget(1), 30);
        assert!(serde_json::from_str::<BudgetSchedule>(r#"{"kind": "constant", "per_iter": 30}"#).is_err());
    }
}
