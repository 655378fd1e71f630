//! Seeded episodes of an expert acting alone, the one loop behind `expert-eval` and the report's
//! expert baselines: episode `i` uses seed `first_seed + i`.

use il_core::{Env, EpisodeLimits, Expert, LoopError, run_episode};

use crate::curves::mean_ci;
use crate::results::ExpertBaseline;

/// What each episode gave.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ExpertEpisodes {
    /// Each episode's return.
    pub returns: Vec<f64>,
    /// Each episode's length in steps.
    pub lengths: Vec<usize>,
    /// Each episode's success flag, for envs that have one.
    pub successes: Vec<Option<bool>>,
    /// Whether each episode terminated (rather than being cut by a time limit).
    pub terminated: Vec<bool>,
}

/// Runs `expert` on `env` for `episodes` episodes from seed `first_seed` on.
pub fn run_expert_episodes(
    env: &mut dyn Env,
    expert: &mut dyn Expert,
    first_seed: u64,
    episodes: u64,
    limits: EpisodeLimits,
) -> Result<ExpertEpisodes, LoopError> {
    let mut out = ExpertEpisodes::default();
    for i in 0..episodes {
        let seed = first_seed + i;
        let context = format!("episode {i} (seed {seed})");
        let episode = run_episode(env, seed, limits, &context, |view| {
            expert.label(view.query()).map_err(|source| LoopError::Expert {
                context: format!("{context}, step {}", view.step),
                source,
            })
        })?;
        out.returns.push(episode.total_reward);
        out.lengths.push(episode.length);
        out.successes.push(episode.success);
        out.terminated.push(episode.terminated);
    }
    Ok(out)
}

impl ExpertEpisodes {
    /// The share of episodes that succeeded, counting an episode without a flag as a failure.
    pub fn success_rate(&self) -> f64 {
        let n = self.successes.len().max(1);
        self.successes.iter().filter(|s| **s == Some(true)).count() as f64 / n as f64
    }

    /// The summary the report compares the learners with.
    pub fn baseline(&self) -> ExpertBaseline {
        let (mean_return, return_ci) = mean_ci(&self.returns);
        let flagged = self.successes.iter().any(Option::is_some);
        let episodes = self.returns.len();
        ExpertBaseline {
            episodes,
            mean_return,
            return_ci,
            success_rate: flagged.then(|| self.success_rate()),
            mean_length: self.lengths.iter().sum::<usize>() as f64 / episodes.max(1) as f64,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn episodes_use_consecutive_seeds_and_the_baseline_summarises_them() {
        let task = il_envs::task("point-mass").unwrap();
        let (mut env, mut expert) = (task.env(), task.expert());
        let all = run_expert_episodes(env.as_mut(), expert.as_mut(), 3, 4, EpisodeLimits::default()).unwrap();
        let (mut env, mut expert) = (task.env(), task.expert());
        let last = run_expert_episodes(env.as_mut(), expert.as_mut(), 6, 1, EpisodeLimits::default()).unwrap();
        assert_eq!(all.returns.len(), 4);
        assert_eq!(all.returns[3], last.returns[0], "episode 3 of seed 3 on is seed 6");
        let b = all.baseline();
        assert_eq!(b.episodes, 4);
        assert_eq!(b.mean_return, all.returns.iter().sum::<f64>() / 4.0);
        assert_eq!(b.mean_length, all.lengths.iter().sum::<usize>() as f64 / 4.0);
    }
}
