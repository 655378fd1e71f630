//! The exact expert of the PointMass task: head straight for the goal.

use super::STEP_SIZE;
use il_core::{Action, Expert, ExpertError, Query};

/// PointMass's expert, for the discrete or the continuous variant.
///
/// Discrete: move along the axis where the goal is farthest (ties go to x). Continuous:
/// `clip((goal - position) / STEP_SIZE, -1, 1)`, which lands on the goal when it is one step away.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum PointMassExpert {
    /// For `PointMass::discrete()`.
    Discrete,
    /// For `PointMass::continuous()`.
    Continuous,
}

impl Expert for PointMassExpert {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        let v = query.expert_obs.to_vec();
        if v.len() != 4 {
            return Err(ExpertError::new(format!(
                "PointMass expert needs 4 values [x, y, goal_x, goal_y], got {v:?}"
            )));
        }
        let (dx, dy) = (v[2] - v[0], v[3] - v[1]);
        Ok(match self {
            PointMassExpert::Discrete if dx.abs() >= dy.abs() => Action::Discrete(if dx >= 0.0 { 0 } else { 1 }),
            PointMassExpert::Discrete => Action::Discrete(if dy >= 0.0 { 2 } else { 3 }),
            PointMassExpert::Continuous => Action::Continuous(vec![
                (dx / STEP_SIZE).clamp(-1.0, 1.0),
                (dy / STEP_SIZE).clamp(-1.0, 1.0),
            ]),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::PointMass;
    use il_core::{EpisodeLimits, Observation, run_episode};

    #[test]
    fn the_expert_always_reaches_the_goal() {
        for (mut env, mut expert) in [
            (PointMass::discrete(), PointMassExpert::Discrete),
            (PointMass::continuous(), PointMassExpert::Continuous),
        ] {
            for seed in 0..50 {
                let ep = run_episode(&mut env, seed, EpisodeLimits::default(), "test", |v| {
                    Ok(expert.label(v.query()).unwrap())
                })
                .unwrap();
                assert_eq!(ep.success, Some(true), "seed {seed} with {expert:?}");
                assert!(ep.length <= 36, "seed {seed}: {} steps", ep.length);
            }
        }
    }

    #[test]
    fn a_malformed_state_is_an_error_not_a_panic() {
        let obs = Observation::vector(vec![0.0; 3]);
        let err = PointMassExpert::Discrete
            .label(Query {
                obs: &obs,
                expert_obs: &obs,
            })
            .unwrap_err();
        assert!(err.to_string().contains("got [0.0, 0.0, 0.0]"), "{err}");
    }
}
