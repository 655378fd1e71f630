//! Scripted experts of the Fetch tasks: pure functions of `observation ++ desired_goal`.
//!
//! Each decides from the state alone which part of its script applies (no phase memory), so a
//! stored state can be labelled in hindsight. Positions are read from the original's layout:
//! grip `[0..3]`, and with a block: block `[3..6]`, block minus grip `[6..9]`, finger joints
//! `[9..11]`; the goal is the last 3 values.

use super::FetchTask;
use super::constants::{ACTION_SCALE, BLOCK_HALF, FINGER_HALF};
use il_core::{Action, Expert, ExpertError, Query};

/// Action per metre of position error: the gripper covers about 65% of its step target per
/// step, so this closes about 0.65 * 0.6 = 40% of the error each step without overshooting.
const GAIN: f64 = 0.6 / ACTION_SCALE;
/// Height of the pre-push and pre-grasp waypoints above the block's centre.
const CLEAR: f64 = 0.08;

fn clip(x: f64) -> f32 {
    x.clamp(-1.0, 1.0) as f32
}

fn towards(grip: [f64; 3], target: [f64; 3], grip_action: f64) -> [f32; 4] {
    [
        clip(GAIN * (target[0] - grip[0])),
        clip(GAIN * (target[1] - grip[1])),
        clip(GAIN * (target[2] - grip[2])),
        clip(grip_action),
    ]
}

fn vec3(v: &[f64], at: usize) -> [f64; 3] {
    [v[at], v[at + 1], v[at + 2]]
}

/// FetchReach: proportional control of the grip site towards the goal.
fn reach_action(v: &[f64]) -> [f32; 4] {
    towards(vec3(v, 0), vec3(v, 10), 0.0)
}

/// FetchPush: go behind the block on the line from the goal through the block, above it;
/// lower onto the table; push along the line, re-aiming at the block's centre every step.
fn push_action(v: &[f64]) -> [f32; 4] {
    let (grip, block, goal) = (vec3(v, 0), vec3(v, 3), vec3(v, 25));
    let d = [goal[0] - block[0], goal[1] - block[1]];
    let dist = d[0].hypot(d[1]);
    if dist < 0.01 {
        return [0.0; 4];
    }
    let u = [d[0] / dist, d[1] / dist];
    let rel = [grip[0] - block[0], grip[1] - block[1]];
    let along = rel[0] * u[0] + rel[1] * u[1];
    let lateral = -rel[0] * u[1] + rel[1] * u[0];
    // Centre distance at contact: block half-size plus the closed fingers' half-extent along u.
    let contact = BLOCK_HALF + u[0].abs() * FINGER_HALF[0] + u[1].abs() * (2.0 * FINGER_HALF[1] + 0.0009);
    let behind = along < -(contact - 0.005) && lateral.abs() < 0.01;
    let low = grip[2] < block[2] + 0.015;
    let at = |s: f64, z: f64| [block[0] + u[0] * s, block[1] + u[1] * s, z];
    if behind && low {
        // Push towards where the gripper is when the block reaches the goal, a little beyond it.
        towards(grip, at(dist - contact + 0.01, block[2] - 0.03), 0.0)
    } else if behind {
        towards(grip, at(-(contact + 0.01), block[2] - 0.03), 0.0)
    } else if grip[2] < block[2] + CLEAR - 0.02 && rel[0].hypot(rel[1]) < 0.12 {
        // Low near the block: rise straight up before moving around or over it.
        towards(grip, [grip[0], grip[1], block[2] + CLEAR], 0.0)
    } else {
        towards(grip, at(-(contact + 0.02), block[2] + CLEAR), 0.0)
    }
}

/// FetchPickAndPlace: open above the block, descend, close, then carry the block to the goal.
fn pick_and_place_action(v: &[f64]) -> [f32; 4] {
    let (grip, block, rel, goal) = (vec3(v, 0), vec3(v, 3), vec3(v, 6), vec3(v, 25));
    let gap = v[9] + v[10];
    let rel_xy = rel[0].hypot(rel[1]);
    let grasped = rel_xy < 0.02 && rel[2].abs() < 0.02 && (0.035..0.065).contains(&gap);
    if grasped {
        // Keep the block off the table while carrying it; goals on the table are reached anyway.
        let z = goal[2].max(block[2].min(goal[2]) + 0.02);
        return towards(grip, [goal[0] - rel[0], goal[1] - rel[1], z - rel[2]], -1.0);
    }
    let near = rel_xy < 0.012;
    if near && rel[2].abs() < 0.012 {
        if gap < 0.03 {
            // Closed on nothing: rise, then the script opens and tries again.
            return towards(grip, [block[0], block[1], block[2] + CLEAR], -1.0);
        }
        return towards(grip, block, -1.0);
    }
    if near && gap > 0.08 {
        return towards(grip, block, 1.0);
    }
    if near {
        return towards(grip, [block[0], block[1], grip[2].max(block[2] + 0.02)], 1.0);
    }
    if grip[2] < block[2] + 0.04 && rel_xy < 0.07 {
        return towards(grip, [grip[0], grip[1], block[2] + CLEAR], 1.0);
    }
    towards(grip, [block[0], block[1], block[2] + CLEAR], 1.0)
}

/// The scripted expert of one Fetch task.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct FetchExpert {
    task: FetchTask,
}

impl FetchExpert {
    /// The expert of `task`.
    pub fn new(task: FetchTask) -> Self {
        FetchExpert { task }
    }

    /// The action for `observation ++ desired_goal`.
    pub fn action(&self, v: &[f64]) -> Result<[f32; 4], ExpertError> {
        let n = self.task.input_len();
        if v.len() != n {
            return Err(ExpertError::new(format!(
                "{} expert needs {n} values (observation ++ desired_goal), got {}",
                self.task.name(),
                v.len()
            )));
        }
        if let Some(i) = v.iter().position(|x| !x.is_finite()) {
            return Err(ExpertError::new(format!(
                "{} expert got a non-finite value {} at index {i}",
                self.task.name(),
                v[i]
            )));
        }
        Ok(match self.task {
            FetchTask::Reach => reach_action(v),
            FetchTask::Push => push_action(v),
            FetchTask::PickAndPlace => pick_and_place_action(v),
        })
    }
}

impl Expert for FetchExpert {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        let v: Vec<f64> = query.expert_obs.to_vec().into_iter().map(f64::from).collect();
        Ok(Action::Continuous(self.action(&v)?.to_vec()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::FetchEnv;
    use il_core::{Env, EpisodeLimits, Observation, run_episode};

    /// Success rate of the expert over `seeds`, and the mean episode length with the thesis's
    /// early end (success held 5 steps).
    fn success_rate(task: FetchTask, seeds: std::ops::Range<u64>) -> (f64, f64, Vec<u64>) {
        let mut env = FetchEnv::new(task);
        let mut expert = FetchExpert::new(task);
        let limits = EpisodeLimits {
            success_hold: Some(5),
            max_steps: None,
        };
        let (mut wins, mut steps, mut failed) = (0, 0, vec![]);
        let n = seeds.end - seeds.start;
        for seed in seeds {
            let ep = run_episode(&mut env, seed, limits, "expert test", |v| {
                Ok(expert.label(v.query()).unwrap())
            })
            .unwrap();
            steps += ep.length;
            if ep.success == Some(true) {
                wins += 1;
            } else {
                failed.push(seed);
            }
        }
        (wins as f64 / n as f64, steps as f64 / n as f64, failed)
    }

    fn slow() -> bool {
        std::env::var("QE_SLOW_TESTS").is_ok_and(|v| v == "1")
    }

    fn seeds() -> std::ops::Range<u64> {
        if slow() { 0..500 } else { 0..30 }
    }

    /// Asserts the expert's successes on [`seeds`] against what was measured (2026-12-16, task
    /// revision 2: Reach and PickAndPlace 500 of seeds 0..500, Push 498, failing seeds 242 and
    /// 452; all 30 of seeds 0..30). Over 500 seeds, 4 more failures than measured are allowed, which still
    /// fails the solver setting the README rejects (Push at 96.6%, 17 failures); the 30 fast
    /// seeds allow one failure, a smoke test that cannot tell 99% from 96.6%.
    fn assert_successes(task: FetchTask, failures_in_500: usize) {
        let (rate, len, failed) = success_rate(task, seeds());
        let allowed = if slow() { failures_in_500 + 4 } else { 1 };
        assert!(
            failed.len() <= allowed,
            "{task:?}: success {rate}, mean length {len}, failed seeds {failed:?} (at most {allowed} may fail)"
        );
    }

    #[test]
    fn the_reach_expert_succeeds() {
        assert_successes(FetchTask::Reach, 0);
    }

    #[test]
    fn the_push_expert_succeeds() {
        assert_successes(FetchTask::Push, 2);
    }

    #[test]
    fn the_pick_and_place_expert_succeeds() {
        assert_successes(FetchTask::PickAndPlace, 0);
    }

    #[test]
    fn labels_depend_only_on_the_state() {
        // Label a trajectory, then the same states again in reverse order: the same actions.
        for task in FetchTask::ALL {
            let mut env = FetchEnv::new(task);
            let mut expert = FetchExpert::new(task);
            let mut states = vec![env.reset(1).unwrap().expert_obs];
            let mut labels = vec![];
            for _ in 0..30 {
                let obs = states.last().unwrap().clone();
                let a = expert
                    .label(Query {
                        obs: &obs,
                        expert_obs: &obs,
                    })
                    .unwrap();
                labels.push(a.clone());
                states.push(env.step(&a).unwrap().expert_obs);
            }
            for (obs, a) in states.iter().zip(&labels).rev() {
                assert_eq!(&expert.label(Query { obs, expert_obs: obs }).unwrap(), a, "{task:?}");
            }
        }
    }

    #[test]
    fn malformed_states_are_errors_not_panics() {
        let mut expert = FetchExpert::new(FetchTask::Push);
        let short = Observation::vector(vec![0.0; 13]);
        let err = expert
            .label(Query {
                obs: &short,
                expert_obs: &short,
            })
            .unwrap_err()
            .to_string();
        assert!(err.contains("needs 28") && err.contains("got 13"), "{err}");
        let mut nan = vec![0.0; 28];
        nan[4] = f32::NAN;
        let nan = Observation::vector(nan);
        let err = expert
            .label(Query {
                obs: &nan,
                expert_obs: &nan,
            })
            .unwrap_err()
            .to_string();
        assert!(err.contains("index 4"), "{err}");
    }
}
