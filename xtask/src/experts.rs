//! Seeded episodes of one actor alone (an expert, or a trained learner), the one loop behind
//! `expert-eval`, `eval` and the report's expert baselines: episode `i` uses seed `first_seed + i`.

use il_core::{Action, Env, EpisodeLimits, Expert, LoopError, StepView, run_episode};

use crate::curves::mean_ci;
use crate::results::ExpertBaseline;
use crate::stats::{mean, median, share_at_least};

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

/// Checks the `--seed` and `--episodes` of a command that plays `episodes` episodes from seed
/// `first_seed` on.
pub fn check_episodes(first_seed: u64, episodes: u64) -> anyhow::Result<()> {
    if episodes == 0 {
        anyhow::bail!("--episodes must be at least 1, got 0");
    }
    if first_seed.checked_add(episodes - 1).is_none() {
        anyhow::bail!("--seed {first_seed} with --episodes {episodes} runs past the largest seed");
    }
    Ok(())
}

/// Runs `expert` on `env` for `episodes` episodes from seed `first_seed` on.
pub fn run_expert_episodes(
    env: &mut dyn Env,
    expert: &mut dyn Expert,
    first_seed: u64,
    episodes: u64,
    limits: EpisodeLimits,
) -> Result<ExpertEpisodes, LoopError> {
    run_episodes(env, first_seed, episodes, limits, |view, context| {
        expert.label(view.query()).map_err(|source| LoopError::Expert {
            context: format!("{context}, step {}", view.step),
            source,
        })
    })
}

/// Runs the actor `act` (given each step's view and the episode's context for errors) on `env`
/// for `episodes` episodes from seed `first_seed` on.
pub fn run_episodes(
    env: &mut dyn Env,
    first_seed: u64,
    episodes: u64,
    limits: EpisodeLimits,
    mut act: impl FnMut(&StepView<'_>, &str) -> Result<Action, LoopError>,
) -> Result<ExpertEpisodes, LoopError> {
    let mut out = ExpertEpisodes::default();
    for i in 0..episodes {
        let seed = first_seed + i;
        let context = format!("episode {i} (seed {seed})");
        let episode = run_episode(env, seed, limits, &context, |view| act(&view, &context))?;
        out.returns.push(episode.total_reward);
        out.lengths.push(episode.length);
        out.successes.push(episode.success);
        out.terminated.push(episode.terminated);
    }
    Ok(out)
}

impl ExpertEpisodes {
    /// The summary `expert-eval` and `eval` print: as one JSON object (with every episode's
    /// values) or one line. `actor` and `env` name what ran; `extra` adds fields to the JSON.
    pub fn report(&self, actor: &str, env: &str, seed: u64, extra: serde_json::Value, json: bool) -> String {
        let lengths: Vec<f64> = self.lengths.iter().map(|&l| l as f64).collect();
        let (mean_return, median_return) = (mean(&self.returns), median(&self.returns));
        let share_200 = share_at_least(&self.returns, 200.0);
        let flagged = self.successes.iter().any(Option::is_some);
        let success_rate = self.success_rate();
        let mean_length = mean(&lengths);
        if json {
            let successes: Vec<bool> = self.successes.iter().map(|s| s.unwrap_or(false)).collect();
            let mut out = serde_json::json!({
                "env": env,
                "actor": actor,
                "episodes": self.returns.len(),
                "seed": seed,
                "returns": self.returns,
                "lengths": self.lengths,
                "successes": successes,
                "terminated": self.terminated,
                "mean_return": mean_return,
                "median_return": median_return,
                "share_return_at_least_200": share_200,
                "success_rate": flagged.then_some(success_rate),
                "mean_length": mean_length,
            });
            if let (Some(out), serde_json::Value::Object(extra)) = (out.as_object_mut(), extra) {
                out.extend(extra);
            }
            out.to_string()
        } else {
            let success = if flagged {
                format!("{:.1}%", 100.0 * success_rate)
            } else {
                "not flagged by this env".to_string()
            };
            format!(
                "{env} with {actor}, {} episodes from seed {seed}: mean return {mean_return:.1}, median \
                 {median_return:.1}, >= 200: {:.1}%, success {success}, mean length {mean_length:.1}",
                self.returns.len(),
                100.0 * share_200,
            )
        }
    }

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
            revisions: Default::default(),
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
