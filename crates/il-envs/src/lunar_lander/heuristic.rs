//! The LunarLander heuristic of Gymnasium (`heuristic(env, s)`), as a pure function of the
//! 8-value observation, evaluated in f32 like the original.

use il_core::{Action, Expert, ExpertError, Query};

/// The hand-written LunarLander controller, for the discrete or the continuous variant.
///
/// It steers the angle toward a target that brings the lander over the pad and holds a hover
/// height that shrinks with the distance to the pad; once a leg touches it only brakes the fall.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LunarLanderHeuristic {
    /// For `LunarLander::discrete()`: 0 nothing, 1 left engine, 2 main engine, 3 right engine.
    Discrete,
    /// For `LunarLander::continuous()`: `[main throttle, side throttle]` in `[-1, 1]`.
    Continuous,
}

/// The heuristic's two control signals `(angle_todo, hover_todo)` for state `s`.
fn heuristic_todo(s: &[f32; 8]) -> (f32, f32) {
    let angle_targ = (s[0] * 0.5 + s[2] * 1.0).clamp(-0.4, 0.4);
    let hover_targ = 0.55 * s[0].abs();
    let mut angle_todo = (angle_targ - s[4]) * 0.5 - s[5] * 1.0;
    let mut hover_todo = (hover_targ - s[1]) * 0.5 - s[3] * 0.5;
    if s[6] != 0.0 || s[7] != 0.0 {
        angle_todo = 0.0;
        hover_todo = -s[3] * 0.5;
    }
    (angle_todo, hover_todo)
}

/// The discrete heuristic's action for state `s`.
fn heuristic_discrete(s: &[f32; 8]) -> usize {
    let (angle_todo, hover_todo) = heuristic_todo(s);
    if hover_todo > angle_todo.abs() && hover_todo > 0.05 {
        2
    } else if angle_todo < -0.05 {
        3
    } else if angle_todo > 0.05 {
        1
    } else {
        0
    }
}

/// The continuous heuristic's action for state `s`.
fn heuristic_continuous(s: &[f32; 8]) -> [f32; 2] {
    let (angle_todo, hover_todo) = heuristic_todo(s);
    [
        (hover_todo * 20.0 - 1.0).clamp(-1.0, 1.0),
        (-angle_todo * 20.0).clamp(-1.0, 1.0),
    ]
}

impl Expert for LunarLanderHeuristic {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        let v = query.expert_obs.to_vec();
        let s: [f32; 8] = v.as_slice().try_into().map_err(|_| {
            ExpertError::new(format!(
                "LunarLander heuristic needs the 8-value LunarLander observation, got {} values {v:?}",
                v.len()
            ))
        })?;
        if let Some(i) = s.iter().position(|x| !x.is_finite()) {
            return Err(ExpertError::new(format!(
                "LunarLander heuristic got a non-finite value {} at index {i} of {v:?}",
                s[i]
            )));
        }
        Ok(match self {
            LunarLanderHeuristic::Discrete => Action::Discrete(heuristic_discrete(&s)),
            LunarLanderHeuristic::Continuous => Action::Continuous(heuristic_continuous(&s).to_vec()),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::LunarLander;
    use il_core::{Env, EpisodeLimits, Observation, run_episode};

    fn label(expert: LunarLanderHeuristic, s: [f32; 8]) -> Action {
        let obs = Observation::vector(s.to_vec());
        let mut e = expert;
        e.label(Query {
            obs: &obs,
            expert_obs: &obs,
        })
        .unwrap()
    }

    #[test]
    fn known_states_get_the_original_actions() {
        // Falling fast above the pad: main engine.
        let falling = [0.0, 0.1, 0.0, -0.5, 0.0, 0.0, 0.0, 0.0];
        assert_eq!(label(LunarLanderHeuristic::Discrete, falling), Action::Discrete(2));
        // Tilted left (positive angle) and hovering high: fire the right engine (3) to turn back.
        let tilted = [0.0, 1.0, 0.0, 0.0, 0.5, 0.0, 0.0, 0.0];
        assert_eq!(label(LunarLanderHeuristic::Discrete, tilted), Action::Discrete(3));
        let tilted_right = [0.0, 1.0, 0.0, 0.0, -0.5, 0.0, 0.0, 0.0];
        assert_eq!(label(LunarLanderHeuristic::Discrete, tilted_right), Action::Discrete(1));
        // On the ground and still: nothing.
        let rest = [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0];
        assert_eq!(label(LunarLanderHeuristic::Discrete, rest), Action::Discrete(0));
        // Continuous: full throttle and full side engine, clipped.
        assert_eq!(
            label(
                LunarLanderHeuristic::Continuous,
                [0.0, 0.1, 0.0, -0.5, 0.5, 0.0, 0.0, 0.0]
            ),
            Action::Continuous(vec![1.0, 1.0])
        );
        assert_eq!(
            label(LunarLanderHeuristic::Continuous, rest),
            Action::Continuous(vec![-1.0, 0.0])
        );
    }

    #[test]
    fn a_malformed_state_is_an_error_not_a_panic() {
        let obs = Observation::vector(vec![0.0; 4]);
        let err = LunarLanderHeuristic::Discrete
            .label(Query {
                obs: &obs,
                expert_obs: &obs,
            })
            .unwrap_err()
            .to_string();
        assert!(err.contains("got 4 values"), "{err}");
        let obs = Observation::vector(vec![0.0, f32::NAN, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0]);
        let err = LunarLanderHeuristic::Continuous
            .label(Query {
                obs: &obs,
                expert_obs: &obs,
            })
            .unwrap_err()
            .to_string();
        assert!(err.contains("index 1"), "{err}");
    }

    fn mean_return(env: &mut LunarLander, mut expert: LunarLanderHeuristic, seeds: std::ops::Range<u64>) -> f64 {
        let n = seeds.end - seeds.start;
        let mut total = 0.0;
        for seed in seeds {
            let ep = run_episode(env, seed, EpisodeLimits::default(), "heuristic", |v| {
                Ok(expert.label(v.query()).unwrap())
            })
            .unwrap();
            total += ep.total_reward;
        }
        total / n as f64
    }

    #[test]
    fn the_discrete_heuristic_averages_above_200_over_100_seeds() {
        let mean = mean_return(&mut LunarLander::discrete(), LunarLanderHeuristic::Discrete, 0..100);
        assert!(mean > 200.0, "mean return {mean} over seeds 0..100");
    }

    #[test]
    fn a_heuristic_landing_rests_on_the_pad_on_both_legs() {
        let mut env = LunarLander::discrete();
        let mut expert = LunarLanderHeuristic::Discrete;
        let (mut landed, mut on_pad) = (0, 0);
        for seed in 0..10 {
            let ep = run_episode(&mut env, seed, EpisodeLimits::default(), "landing", |v| {
                Ok(expert.label(v.query()).unwrap())
            })
            .unwrap();
            if ep.success != Some(true) {
                continue;
            }
            landed += 1;
            assert!(ep.terminated, "seed {seed}");
            let state = env.lander_state().unwrap();
            assert!(state.asleep && !state.game_over, "seed {seed}: {state:?}");
            // Both legs stand on the ground. Their flags are the contact listener's (see
            // `contacts`): a leg that slid onto a newer edge rests without its flag, as in Box2D.
            let w = env.world.as_ref().unwrap();
            for leg in super::super::physics::LEGS {
                let touching = (0..super::super::contacts::EDGES).any(|e| w.sim.touching(leg, e));
                assert!(touching, "seed {seed}: leg {leg} is off the ground");
            }
            assert!(state.leg_contact.contains(&true), "seed {seed}: {state:?}");
            // Resting off the pad also ends the episode with +100, as in the original; the
            // heuristic aims for the pad and mostly gets there.
            if (8.0..=12.0).contains(&state.position[0]) {
                on_pad += 1;
            }
            let speed = (state.velocity[0].powi(2) + state.velocity[1].powi(2)).sqrt();
            assert!(speed < 0.05, "seed {seed}: still moving at {speed} m/s");
        }
        assert!(landed >= 7, "only {landed} of 10 episodes landed");
        assert!(on_pad >= 6, "only {on_pad} of {landed} landings rest on the pad");
    }

    #[test]
    fn the_continuous_heuristic_lands() {
        let mut env = LunarLander::continuous();
        assert_eq!(env.action_space().flat_dim(), 2);
        let mean = mean_return(&mut env, LunarLanderHeuristic::Continuous, 0..20);
        // Measured 269.2 over these seeds (2026-12-15). 250 leaves room for small changes in
        // the physics and fails a heuristic that crashes one landing in ten (a crash scores
        // about -100 instead of about +270, which lowers the mean by about 37).
        assert!(mean > 250.0, "mean return {mean} over seeds 0..20 (measured 269.2)");
    }
}
