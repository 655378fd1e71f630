//! PointMass: a tiny goal-reaching task in the unit square, fast enough for end-to-end tests.

mod expert;

pub use expert::PointMassExpert;

use il_core::rand::{RngExt, SeedableRng};
use il_core::{Action, Env, EnvError, Observation, Reset, SeededRng, Space, Step};

/// Distance moved by a full action along one axis.
pub(crate) const STEP_SIZE: f32 = 0.1;
/// The episode ends successfully when the point is this close to the goal.
pub(crate) const GOAL_RADIUS: f32 = 0.1;
/// Time limit in steps.
pub(crate) const MAX_STEPS: usize = 60;

/// A point in `[-1, 1]^2` that must reach a goal.
///
/// Observation `[x, y, goal_x, goal_y]`. The discrete variant has 4 actions (0: +x, 1: -x,
/// 2: +y, 3: -y), each moving 0.1; the continuous one takes `a` in `[-1, 1]^2` and moves
/// `0.1 * a`. The reward is minus the distance to the goal after the step; the episode
/// terminates with success within 0.1 of the goal, and is truncated after 60 steps. Start and goal are drawn uniformly from `[-0.9, 0.9]^2`, at least 0.8
/// apart.
#[derive(Clone, Debug)]
pub struct PointMass {
    pos: [f32; 2],
    goal: [f32; 2],
    t: usize,
    running: bool,
    obs_space: Space,
    action_space: Space,
}

impl PointMass {
    /// The discrete variant (4 actions).
    pub fn discrete() -> Self {
        Self::with_actions(Space::Discrete { n: 4 })
    }

    /// The continuous variant (2 values in `[-1, 1]`).
    pub fn continuous() -> Self {
        Self::with_actions(Space::Box {
            shape: vec![2],
            low: vec![-1.0; 2],
            high: vec![1.0; 2],
        })
    }

    fn with_actions(action_space: Space) -> Self {
        PointMass {
            pos: [0.0; 2],
            goal: [0.0; 2],
            t: 0,
            running: false,
            obs_space: Space::Box {
                shape: vec![4],
                low: vec![-1.0; 4],
                high: vec![1.0; 4],
            },
            action_space,
        }
    }

    fn obs(&self) -> Observation {
        Observation::vector(vec![self.pos[0], self.pos[1], self.goal[0], self.goal[1]])
    }

    fn distance(&self) -> f32 {
        ((self.pos[0] - self.goal[0]).powi(2) + (self.pos[1] - self.goal[1]).powi(2)).sqrt()
    }
}

/// The square [-1, 1]^2 at 100 pixels per unit with the point at `pos` and the goal at `goal`.
pub(crate) fn draw(pos: [f32; 2], goal: [f32; 2]) -> il_core::Frame {
    let px = |p: [f32; 2]| (f64::from(p[0] + 1.0) * 100.0, f64::from(1.0 - p[1]) * 100.0);
    let mut c = crate::draw::Canvas::new(200, 200, [240, 240, 240]);
    c.disc(px(goal), f64::from(GOAL_RADIUS) * 100.0, [245, 180, 180]);
    c.disc(px(goal), 2.0, [200, 30, 30]);
    c.disc(px(pos), 4.0, [40, 90, 200]);
    c.into_frame()
}

impl Env for PointMass {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    /// The square [-1, 1]^2 at 100 pixels per unit: the goal's success radius in light red, its
    /// centre in red, the point in blue.
    fn render(&self) -> Option<il_core::Frame> {
        Some(draw(self.pos, self.goal))
    }

    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        let mut rng = SeededRng::seed_from_u64(seed);
        loop {
            self.pos = [rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9)];
            self.goal = [rng.random_range(-0.9..0.9), rng.random_range(-0.9..0.9)];
            if self.distance() >= 0.8 {
                break;
            }
        }
        self.t = 0;
        self.running = true;
        Ok(Reset::new(self.obs()))
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        self.action_space.check_action(action)?;
        let delta = match action {
            Action::Discrete(0) => [STEP_SIZE, 0.0],
            Action::Discrete(1) => [-STEP_SIZE, 0.0],
            Action::Discrete(2) => [0.0, STEP_SIZE],
            Action::Discrete(_) => [0.0, -STEP_SIZE],
            Action::Continuous(a) => [STEP_SIZE * a[0], STEP_SIZE * a[1]],
        };
        for (p, d) in self.pos.iter_mut().zip(delta) {
            *p = (*p + d).clamp(-1.0, 1.0);
        }
        self.t += 1;
        let distance = self.distance();
        let success = distance < GOAL_RADIUS;
        let truncated = !success && self.t >= MAX_STEPS;
        self.running = !(success || truncated);
        Ok(Step::new(self.obs(), -f64::from(distance), success, truncated).with_success(success))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn moves_by_the_step_size_and_stays_in_the_square() {
        let mut env = PointMass::discrete();
        let start = env.reset(3).unwrap().obs.to_vec();
        let after = env.step(&Action::Discrete(0)).unwrap().obs.to_vec();
        assert!((after[0] - (start[0] + STEP_SIZE).min(1.0)).abs() < 1e-6);
        assert_eq!(after[1], start[1]);
        for _ in 0..30 {
            if env.step(&Action::Discrete(0)).unwrap().done() {
                break;
            }
        }
        assert!(env.obs().to_vec()[0] <= 1.0);
    }

    #[test]
    fn resets_are_determined_by_the_seed() {
        let mut env = PointMass::continuous();
        let a = env.reset(11).unwrap().obs;
        let b = env.reset(11).unwrap().obs;
        let c = env.reset(12).unwrap().obs;
        assert_eq!(a, b);
        assert_ne!(a, c);
        let v = a.to_vec();
        assert!(((v[0] - v[2]).powi(2) + (v[1] - v[3]).powi(2)).sqrt() >= 0.8);
    }

    #[test]
    fn stepping_a_finished_episode_is_an_error() {
        let mut env = PointMass::discrete();
        assert!(matches!(env.step(&Action::Discrete(0)), Err(EnvError::NotRunning)));
        env.reset(0).unwrap();
        assert!(env.step(&Action::Discrete(7)).is_err());
    }
}
