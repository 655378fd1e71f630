//! One episode of any policy in any env, with the loop's checks and its early-termination rule.

use crate::env::Env;
use crate::error::LoopError;
use crate::expert::Query;
use crate::obs::Observation;
use crate::space::Action;

/// Limits on an episode beyond the env's own time limit.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct EpisodeLimits {
    /// End the episode once the success flag has held for this many consecutive steps.
    pub success_hold: Option<usize>,
    /// End the episode after this many steps.
    pub max_steps: Option<usize>,
}

/// What one episode gave.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Episode {
    /// Sum of rewards.
    pub total_reward: f64,
    /// Number of steps.
    pub length: usize,
    /// Success flag of the last state (true if the success-hold rule ended the episode); `None`
    /// for envs without a success flag.
    pub success: Option<bool>,
    /// The env ended the episode in a terminal state.
    pub terminated: bool,
}

/// The state an actor sees at each step.
#[derive(Clone, Copy, Debug)]
pub struct StepView<'a> {
    /// Step index within the episode, from 0.
    pub step: usize,
    /// What the learner sees.
    pub obs: &'a Observation,
    /// What the expert sees.
    pub expert_obs: &'a Observation,
}

impl<'a> StepView<'a> {
    /// The state as a query to an expert.
    pub fn query(&self) -> Query<'a> {
        Query {
            obs: self.obs,
            expert_obs: self.expert_obs,
        }
    }
}

/// Runs one episode from `env.reset(seed)`, asking `act` for each action.
///
/// Checks what the env returns (observation shape, finite values and rewards) and what `act`
/// returns (an action of the env's action space); `context` names the episode in errors
/// (e.g. `"iteration 3, rollout episode 0"`).
pub fn run_episode<E: Env + ?Sized>(
    env: &mut E,
    seed: u64,
    limits: EpisodeLimits,
    context: &str,
    mut act: impl FnMut(StepView<'_>) -> Result<Action, LoopError>,
) -> Result<Episode, LoopError> {
    let at = |step: Option<usize>| match step {
        None => format!("{context}, reset"),
        Some(s) => format!("{context}, step {s}"),
    };
    let reset = env.reset(seed).map_err(|source| LoopError::Env {
        context: at(None),
        source,
    })?;
    check_obs(env, &reset.obs, &reset.expert_obs, &at(None))?;
    let (mut obs, mut expert_obs) = (reset.obs, reset.expert_obs);
    let mut episode = Episode {
        total_reward: 0.0,
        length: 0,
        success: None,
        terminated: false,
    };
    let mut held = 0;
    loop {
        let step = episode.length;
        let action = act(StepView {
            step,
            obs: &obs,
            expert_obs: &expert_obs,
        })?;
        env.action_space()
            .check_action(&action)
            .map_err(|source| LoopError::BadAction {
                context: at(Some(step)),
                source,
            })?;
        let out = env.step(&action).map_err(|source| LoopError::Env {
            context: at(Some(step)),
            source,
        })?;
        check_obs(env, &out.obs, &out.expert_obs, &at(Some(step)))?;
        if !out.reward.is_finite() {
            return Err(LoopError::BadReward {
                reward: out.reward,
                context: at(Some(step)),
            });
        }
        episode.total_reward += out.reward;
        episode.length += 1;
        episode.success = out.success;
        held = if out.success == Some(true) { held + 1 } else { 0 };
        let hold_reached = limits.success_hold.is_some_and(|k| held >= k);
        let cap_reached = limits.max_steps.is_some_and(|m| episode.length >= m);
        if out.terminated || out.truncated || hold_reached || cap_reached {
            episode.terminated = out.terminated;
            return Ok(episode);
        }
        obs = out.obs;
        expert_obs = out.expert_obs;
    }
}

fn check_obs<E: Env + ?Sized>(
    env: &E,
    obs: &Observation,
    expert_obs: &Observation,
    context: &str,
) -> Result<(), LoopError> {
    env.observation_space()
        .check_observation(obs)
        .map_err(|source| LoopError::BadObservation {
            which: "observation",
            context: context.to_string(),
            source,
        })?;
    expert_obs.check_finite().map_err(|source| LoopError::BadObservation {
        which: "expert observation",
        context: context.to_string(),
        source,
    })
}
