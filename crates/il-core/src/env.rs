//! The environment contract, after Gymnasium: `reset(seed)` and `step(action)`.

use crate::error::EnvError;
use crate::frame::Frame;
use crate::obs::Observation;
use crate::space::{Action, Space};

/// What `reset` returns: the first observation, as the learner and as the expert see it.
#[derive(Clone, Debug)]
pub struct Reset {
    /// What the learner sees.
    pub obs: Observation,
    /// What the expert labels from: the same vector for most envs, the privileged state for
    /// pixel envs.
    pub expert_obs: Observation,
}

impl Reset {
    /// A reset whose expert sees what the learner sees.
    pub fn new(obs: Observation) -> Self {
        Reset {
            expert_obs: obs.clone(),
            obs,
        }
    }

    /// Replaces the expert's view.
    pub fn with_expert_obs(mut self, expert_obs: Observation) -> Self {
        self.expert_obs = expert_obs;
        self
    }
}

/// What `step` returns, with Gymnasium's `terminated` / `truncated` split.
#[derive(Clone, Debug)]
pub struct Step {
    /// What the learner sees after the step.
    pub obs: Observation,
    /// What the expert labels from after the step.
    pub expert_obs: Observation,
    /// The reward of this step.
    pub reward: f64,
    /// The episode reached a terminal state of the task (crash, landing).
    pub terminated: bool,
    /// The episode was cut short from outside the task (time limit).
    pub truncated: bool,
    /// Whether the task counts as solved in this state, for envs that define success
    /// (Fetch's `is_success`, LunarLander's landing at rest).
    pub success: Option<bool>,
}

impl Step {
    /// A step whose expert sees what the learner sees, with no success flag.
    pub fn new(obs: Observation, reward: f64, terminated: bool, truncated: bool) -> Self {
        Step {
            expert_obs: obs.clone(),
            obs,
            reward,
            terminated,
            truncated,
            success: None,
        }
    }

    /// Sets the success flag.
    pub fn with_success(mut self, success: bool) -> Self {
        self.success = Some(success);
        self
    }

    /// Replaces the expert's view.
    pub fn with_expert_obs(mut self, expert_obs: Observation) -> Self {
        self.expert_obs = expert_obs;
        self
    }

    /// Whether the episode is over.
    pub fn done(&self) -> bool {
        self.terminated || self.truncated
    }
}

/// An environment.
///
/// `reset(seed)` must fully determine the episode: the same seed and the same actions give the
/// same observations and rewards, bit for bit.
pub trait Env {
    /// The space of `obs` (always a box).
    fn observation_space(&self) -> &Space;
    /// The space of actions.
    fn action_space(&self) -> &Space;
    /// Starts a new episode from `seed`.
    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError>;
    /// Applies `action` and advances one step.
    fn step(&mut self, action: &Action) -> Result<Step, EnvError>;
    /// A picture of the current state for people (`cargo xtask render`, labelling by hand), or
    /// `None` for an env that cannot draw itself (the default) or has not been reset.
    fn render(&self) -> Option<Frame> {
        None
    }
}

impl<E: Env + ?Sized> Env for Box<E> {
    fn observation_space(&self) -> &Space {
        (**self).observation_space()
    }
    fn action_space(&self) -> &Space {
        (**self).action_space()
    }
    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        (**self).reset(seed)
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        (**self).step(action)
    }
    fn render(&self) -> Option<Frame> {
        (**self).render()
    }
}
