//! `cargo xtask expert-eval`: run an expert for N seeded episodes and summarise how it does.

use std::time::{Duration, Instant};

use anyhow::bail;
use il_core::EpisodeLimits;
use il_envs::BoxedExpert;
use il_experts::{Counting, ExternalExpert, ExternalExpertOptions};

use crate::experts::{ExpertEpisodes, run_expert_episodes};
use crate::stats::{mean, median, share_at_least};

/// The built-in experts `--expert` can name.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum BuiltIn {
    /// The env's built-in expert (the LunarLander heuristic, the scripted Fetch controllers, ...).
    Heuristic,
}

/// Arguments of `expert-eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Registered environment name (e.g. `lunar-lander`, `lunar-lander-continuous`).
    #[arg(long)]
    pub env: String,
    /// Number of episodes; episode i uses seed `seed + i`.
    #[arg(long, default_value_t = 100)]
    pub episodes: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Built-in expert to evaluate (the default when `--expert-cmd` is not given).
    #[arg(long, value_enum, conflicts_with = "expert_cmd")]
    pub expert: Option<BuiltIn>,
    /// External expert: a command line that answers JSON lines (see il-experts' README).
    #[arg(long)]
    pub expert_cmd: Option<String>,
    /// Seconds to wait for each answer of an external expert.
    #[arg(long, default_value_t = 10.0)]
    pub timeout: f64,
    /// Print one JSON object instead of a summary line.
    #[arg(long)]
    pub json: bool,
}

/// Runs `expert-eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.episodes == 0 {
        bail!("--episodes must be at least 1, got 0");
    }
    if args.seed.checked_add(args.episodes - 1).is_none() {
        bail!(
            "--seed {} with --episodes {} runs past the largest seed",
            args.seed,
            args.episodes
        );
    }
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds, got {}", args.timeout);
    }
    let task = il_envs::task(&args.env)?;
    let mut env = task.env();
    let (expert, expert_name): (BoxedExpert, String) = match &args.expert_cmd {
        Some(cmd) => {
            let options = ExternalExpertOptions {
                timeout: Duration::from_secs_f64(args.timeout),
            };
            (
                Box::new(ExternalExpert::spawn(cmd, options)?),
                format!("external `{cmd}`"),
            )
        }
        None => (task.expert(), "heuristic".to_string()),
    };
    let mut expert = Counting::new(expert);
    let start = Instant::now();
    let episodes = run_expert_episodes(
        env.as_mut(),
        &mut expert,
        args.seed,
        args.episodes,
        EpisodeLimits::default(),
    )
    // LoopError's message already names its cause: a fresh message keeps the line short.
    .map_err(|e| anyhow::anyhow!("expert-eval of {expert_name} on `{}` failed: {e}", args.env))?;
    let ExpertEpisodes {
        returns,
        lengths,
        terminated,
        ..
    } = &episodes;
    let successes: Vec<bool> = episodes.successes.iter().map(|s| s.unwrap_or(false)).collect();
    let wall = start.elapsed().as_secs_f64();
    let success_rate = episodes.success_rate();
    let lengths_f: Vec<f64> = lengths.iter().map(|&l| l as f64).collect();
    let summary = Summary {
        mean_return: mean(returns),
        median_return: median(returns),
        share_200: share_at_least(returns, 200.0),
        success_rate,
        mean_length: mean(&lengths_f),
    };
    if args.json {
        let out = serde_json::json!({
            "env": args.env,
            "expert": expert_name,
            "episodes": args.episodes,
            "seed": args.seed,
            "returns": returns,
            "lengths": lengths,
            "successes": successes,
            "terminated": terminated,
            "mean_return": summary.mean_return,
            "median_return": summary.median_return,
            "share_return_at_least_200": summary.share_200,
            "success_rate": summary.success_rate,
            "mean_length": summary.mean_length,
            "queries": expert.answered(),
            "wall_seconds": wall,
        });
        println!("{out}");
    } else {
        println!(
            "{} with {expert_name}, {} episodes from seed {}: mean return {:.1}, median {:.1}, >= 200: {:.1}%, \
             success {:.1}%, mean length {:.1}, {} queries, {wall:.1}s",
            args.env,
            args.episodes,
            args.seed,
            summary.mean_return,
            summary.median_return,
            100.0 * summary.share_200,
            100.0 * summary.success_rate,
            summary.mean_length,
            expert.answered(),
        );
    }
    Ok(())
}

struct Summary {
    mean_return: f64,
    median_return: f64,
    share_200: f64,
    success_rate: f64,
    mean_length: f64,
}
