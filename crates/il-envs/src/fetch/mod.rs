//! FetchReach, FetchPush and FetchPickAndPlace on rapier3d, ported from Gymnasium-Robotics' MuJoCo v4 tasks.
//!
//! The learner and the expert see `observation ++ desired_goal` (13 values for Reach, 28 for
//! Push and PickAndPlace), with the original's `observation` layout (see [`observation`]). The
//! action is `[dx, dy, dz, grip]` in `[-1, 1]`: a relative position target of `0.05 m * a[0..3]`
//! for the gripper, renewed every step from its current position, and for PickAndPlace the finger
//! servos' target `q + a[3]`. Finite out-of-range values are clipped as the original clips them;
//! a wrong length or a NaN is an error. Each step runs 20 physics substeps of 2 ms. The reward is
//! `-1` while the goal is farther than 0.05 m and `0` within it, `success` is the original's
//! `is_success`, and the episode is truncated after 50 steps; it never terminates on its own
//! unless [`FetchEnv::with_success_hold`] asks for the thesis's early end.

mod constants;
mod expert;
mod goals;
mod gripper;
mod observation;
mod render;
mod scene;

#[cfg(test)]
mod tests;

use il_core::rand::SeedableRng;
use il_core::{Action, Env, EnvError, Observation, Reset, SeededRng, Space, SpaceError, Step};

use constants::{ACTION_SCALE, DISTANCE_THRESHOLD, FINGER_CTRL_RANGE, MAX_STEPS, N_SUBSTEPS};
use gripper::GripperServo;
use observation::RobotState;
#[cfg(test)]
use scene::BlockState;
use scene::Scene;

pub use expert::FetchExpert;
pub(crate) use render::draw;

/// Which of the three tasks.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash)]
pub enum FetchTask {
    /// Move the grip site to a goal in the air; no block, gripper blocked closed.
    Reach,
    /// Push the block to a goal on the table; gripper blocked closed.
    Push,
    /// Pick the block up and place it at a goal, half of them in the air; finger servos.
    PickAndPlace,
}

impl FetchTask {
    /// The three tasks.
    pub const ALL: [FetchTask; 3] = [FetchTask::Reach, FetchTask::Push, FetchTask::PickAndPlace];

    /// The registered name (`fetch-reach`, ...).
    pub fn name(self) -> &'static str {
        match self {
            FetchTask::Reach => "fetch-reach",
            FetchTask::Push => "fetch-push",
            FetchTask::PickAndPlace => "fetch-pick-and-place",
        }
    }

    /// Whether the task has a block.
    pub fn has_object(self) -> bool {
        !matches!(self, FetchTask::Reach)
    }

    /// Whether the fingers are blocked closed (Reach, Push) rather than servoed.
    pub fn block_gripper(self) -> bool {
        !matches!(self, FetchTask::PickAndPlace)
    }

    /// Whether half the goals are lifted into the air.
    pub fn target_in_the_air(self) -> bool {
        matches!(self, FetchTask::PickAndPlace)
    }

    /// The grip site's position after the original's setup, where every episode starts.
    pub fn initial_gripper_pos(self) -> [f64; 3] {
        match self {
            FetchTask::Reach => [1.341835, 0.749101, 0.534724],
            FetchTask::Push => [1.345541, 0.749024, 0.413617],
            FetchTask::PickAndPlace => [1.341935, 0.749101, 0.534724],
        }
    }

    /// Length of the original's `observation` (without the goal).
    pub fn observation_len(self) -> usize {
        if self.has_object() {
            observation::OBJECT_OBS
        } else {
            observation::REACH_OBS
        }
    }

    /// Length of what the learner and the expert see: `observation ++ desired_goal`.
    pub fn input_len(self) -> usize {
        self.observation_len() + 3
    }
}

/// One of the Fetch tasks, after Gymnasium-Robotics' `Fetch*-v4`.
pub struct FetchEnv {
    task: FetchTask,
    success_hold: Option<usize>,
    scene: Scene,
    gripper: GripperServo,
    goal: [f64; 3],
    t: usize,
    held: usize,
    running: bool,
    obs_space: Space,
    action_space: Space,
}

impl FetchEnv {
    /// The task, not yet reset (call [`Env::reset`] before stepping).
    pub fn new(task: FetchTask) -> Self {
        let grip = task.initial_gripper_pos();
        let n = task.input_len();
        FetchEnv {
            task,
            success_hold: None,
            scene: Scene::new(grip, None, false),
            gripper: GripperServo::at_rest(grip),
            goal: grip,
            t: 0,
            held: 0,
            running: false,
            obs_space: Space::Box {
                shape: vec![n],
                low: vec![f32::NEG_INFINITY; n],
                high: vec![f32::INFINITY; n],
            },
            action_space: Space::Box {
                shape: vec![4],
                low: vec![-1.0; 4],
                high: vec![1.0; 4],
            },
        }
    }

    /// FetchReach.
    pub fn reach() -> Self {
        Self::new(FetchTask::Reach)
    }

    /// FetchPush.
    pub fn push() -> Self {
        Self::new(FetchTask::Push)
    }

    /// FetchPickAndPlace.
    pub fn pick_and_place() -> Self {
        Self::new(FetchTask::PickAndPlace)
    }

    /// Ends episodes (`terminated`) once success has held for `steps` consecutive steps, the
    /// thesis's early-termination rule (it used 5). The original never terminates; the loop's
    /// `EpisodeLimits::success_hold` gives the same rule without this option.
    pub fn with_success_hold(mut self, steps: usize) -> Self {
        self.success_hold = Some(steps.max(1));
        self
    }

    /// Which task this is.
    pub fn task(&self) -> FetchTask {
        self.task
    }

    /// The grip site's position.
    pub fn grip_pos(&self) -> [f64; 3] {
        self.gripper.pos
    }

    /// The block's centre, if the task has one.
    pub fn object_pos(&self) -> Option<[f64; 3]> {
        self.scene.block().map(|b| b.pos)
    }

    /// The finger joint positions `[right, left]` (0 when blocked).
    pub fn finger_qpos(&self) -> [f64; 2] {
        self.scene.fingers().0
    }

    /// The original's `achieved_goal`: the grip site (Reach) or the block's centre.
    pub fn achieved_goal(&self) -> [f64; 3] {
        self.object_pos().unwrap_or(self.gripper.pos)
    }

    /// The original's `desired_goal`.
    pub fn desired_goal(&self) -> [f64; 3] {
        self.goal
    }

    /// The original's `observation` (10 or 25 values, without the goal), in f64.
    pub fn observation(&self) -> Vec<f64> {
        let (finger_q, finger_qd) = self.scene.fingers();
        let robot = RobotState {
            grip_pos: self.gripper.pos,
            grip_vel: self.gripper.vel,
            finger_q,
            finger_qd,
        };
        observation::observation(&robot, self.scene.block().as_ref())
    }

    /// The block's full state (pose and velocities), if the task has one.
    #[cfg(test)]
    pub(crate) fn block_state(&self) -> Option<BlockState> {
        self.scene.block()
    }

    /// Distance from the achieved to the desired goal.
    pub fn goal_distance(&self) -> f64 {
        let a = self.achieved_goal();
        ((a[0] - self.goal[0]).powi(2) + (a[1] - self.goal[1]).powi(2) + (a[2] - self.goal[2]).powi(2)).sqrt()
    }

    /// Whether the achieved goal is within 0.05 m of the desired goal (`is_success`).
    pub fn is_success(&self) -> bool {
        self.goal_distance() < DISTANCE_THRESHOLD
    }

    /// Bits of the physics state and the goal, for determinism checks.
    #[cfg(test)]
    pub(crate) fn state_bits(&self) -> Vec<u64> {
        let mut bits: Vec<u64> = self.scene.state_bits().into_iter().map(u64::from).collect();
        bits.extend(
            self.gripper
                .pos
                .iter()
                .chain(&self.gripper.vel)
                .chain(&self.goal)
                .map(|x| x.to_bits()),
        );
        bits
    }

    /// Resets as [`Env::reset`] does with `seed` (the same goal), but with the block resting at
    /// `block_xy` instead of where the seed puts it: a chosen start, for probes and for comparing
    /// with the original from the same state. An error names the value if the task has no block,
    /// or if the block would not lie wholly on the table.
    pub fn reset_with_block(&mut self, seed: u64, block_xy: [f64; 2]) -> Result<Reset, EnvError> {
        if !self.task.has_object() {
            return Err(EnvError::Other(format!(
                "reset_with_block: {} has no block to place",
                self.task.name()
            )));
        }
        for (k, axis) in ["x", "y"].iter().enumerate() {
            let (centre, half) = (
                constants::TABLE_CENTRE[k],
                constants::TABLE_HALF[k] - constants::BLOCK_HALF,
            );
            // Written so that a NaN is refused too.
            if !(block_xy[k] - centre).abs().le(&half) {
                return Err(EnvError::Other(format!(
                    "reset_with_block: block {axis} = {} is not on the table ({} to {})",
                    block_xy[k],
                    centre - half,
                    centre + half
                )));
            }
        }
        let episode = goals::Episode {
            block_xy: Some(block_xy),
            ..self.draw(seed)
        };
        Ok(self.start(episode))
    }

    /// The block and goal `seed` gives, drawn as the original does.
    fn draw(&self, seed: u64) -> goals::Episode {
        let mut rng = SeededRng::seed_from_u64(seed);
        let grip = self.task.initial_gripper_pos();
        goals::sample(&mut rng, grip, self.task.has_object(), self.task.target_in_the_air())
    }

    fn start(&mut self, episode: goals::Episode) -> Reset {
        let grip = self.task.initial_gripper_pos();
        self.scene = Scene::new(grip, episode.block_xy, !self.task.block_gripper());
        self.gripper = GripperServo::at_rest(grip);
        self.goal = episode.goal;
        self.t = 0;
        self.held = 0;
        self.running = true;
        Reset::new(self.input())
    }

    fn input(&self) -> Observation {
        let mut v: Vec<f32> = self.observation().into_iter().map(|x| x as f32).collect();
        v.extend(self.goal.map(|x| x as f32));
        Observation::vector(v)
    }

    fn parse_action(action: &Action) -> Result<[f64; 4], EnvError> {
        let v = match action {
            Action::Continuous(v) if v.len() == 4 => v,
            Action::Continuous(v) => {
                return Err(SpaceError::OutOfSpace(format!(
                    "Fetch action {v:?} has {} values, it needs 4 [dx, dy, dz, grip]",
                    v.len()
                ))
                .into());
            }
            Action::Discrete(a) => {
                return Err(SpaceError::OutOfSpace(format!(
                    "discrete action {a} given to a Fetch task, which takes 4 continuous values"
                ))
                .into());
            }
        };
        if let Some(index) = v.iter().position(|x| !x.is_finite()) {
            return Err(SpaceError::NotFinite { index, value: v[index] }.into());
        }
        Ok([0, 1, 2, 3].map(|k| f64::from(v[k]).clamp(-1.0, 1.0)))
    }
}

impl std::fmt::Debug for FetchEnv {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("FetchEnv")
            .field("task", &self.task)
            .field("t", &self.t)
            .field("grip_pos", &self.gripper.pos)
            .field("goal", &self.goal)
            .finish_non_exhaustive()
    }
}

impl Env for FetchEnv {
    fn observation_space(&self) -> &Space {
        &self.obs_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn render(&self) -> Option<il_core::Frame> {
        Some(self.frame())
    }

    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        let episode = self.draw(seed);
        Ok(self.start(episode))
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        if !self.running {
            return Err(EnvError::NotRunning);
        }
        let a = Self::parse_action(action)?;
        let target = [0, 1, 2].map(|k| self.gripper.pos[k] + ACTION_SCALE * a[k]);
        let (q, _) = self.scene.fingers();
        if !self.task.block_gripper() {
            self.scene
                .set_finger_targets(q.map(|qi| (qi + a[3]).clamp(FINGER_CTRL_RANGE[0], FINGER_CTRL_RANGE[1])));
        }
        for _ in 0..N_SUBSTEPS {
            let (q, _) = self.scene.fingers();
            let now = self.gripper.pos;
            self.gripper.substep(target, q[0] + q[1]);
            self.scene.substep(now, self.gripper.pos);
        }
        if self.task.block_gripper() {
            self.scene.close_fingers();
        }
        self.t += 1;
        let success = self.is_success();
        self.held = if success { self.held + 1 } else { 0 };
        let terminated = self.success_hold.is_some_and(|k| self.held >= k);
        let truncated = !terminated && self.t >= MAX_STEPS;
        self.running = !(terminated || truncated);
        let reward = if self.goal_distance() > DISTANCE_THRESHOLD {
            -1.0
        } else {
            0.0
        };
        Ok(Step::new(self.input(), reward, terminated, truncated).with_success(success))
    }
}

/// Height of the block's centre resting on the table in our scene (the original's is
/// [`HEIGHT_OFFSET`](constants::HEIGHT_OFFSET), 0.3 mm lower from MuJoCo's soft contact).
#[cfg(test)]
pub(crate) const BLOCK_REST_Z: f64 = constants::TABLE_TOP + constants::BLOCK_HALF;
