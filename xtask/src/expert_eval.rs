//! `cargo xtask expert-eval`: run an expert for N seeded episodes and summarise how it does.

use std::time::{Duration, Instant};

use anyhow::{anyhow, bail};
use il_core::EpisodeLimits;
use il_envs::{BoxedEnv, BoxedExpert, ExternalEnv};
use il_experts::{Counting, ExternalExpert, ExternalExpertOptions};

use crate::experiment::{ENV_TIMEOUT_S, built_in_expert_for};
use crate::experts::run_expert_episodes;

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
    #[arg(long, required_unless_present = "env_cmd", conflicts_with = "env_cmd")]
    pub env: Option<String>,
    /// External environment: a command line that speaks the env protocol (docs/EXTERNAL.md),
    /// e.g. `python3 python/gym_env.py CartPole-v1`; it needs `--expert-cmd` or `--expert-of`.
    #[arg(long)]
    pub env_cmd: Option<String>,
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
    #[arg(long, conflicts_with = "expert_of")]
    pub expert_cmd: Option<String>,
    /// The built-in expert of another registered task (its actions must be the env's): the
    /// LunarLander heuristic on Gymnasium's own LunarLander-v3 through `--env-cmd`, say.
    #[arg(long, conflicts_with = "expert")]
    pub expert_of: Option<String>,
    /// Seconds to wait for each answer of an external expert.
    #[arg(long, default_value_t = 10.0)]
    pub timeout: f64,
    /// Print one JSON object instead of a summary line.
    #[arg(long)]
    pub json: bool,
}

/// Runs `expert-eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    crate::experts::check_episodes(args.seed, args.episodes)?;
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds, got {}", args.timeout);
    }
    let timeout = Duration::from_secs_f64(args.timeout);
    let (mut env, task, env_name): (BoxedEnv, _, String) = match (&args.env, &args.env_cmd) {
        (_, Some(cmd)) => (
            Box::new(ExternalEnv::spawn(
                cmd,
                timeout.max(Duration::from_secs_f64(ENV_TIMEOUT_S)),
            )?),
            None,
            cmd.clone(),
        ),
        (Some(name), None) => {
            let task = il_envs::task(name)?;
            (task.env(), Some(task), name.clone())
        }
        (None, None) => bail!("give --env NAME or --env-cmd COMMAND"),
    };
    let (expert, expert_name): (BoxedExpert, String) = match (&args.expert_cmd, &args.expert_of, task) {
        (Some(cmd), _, _) => (
            Box::new(ExternalExpert::spawn(
                cmd,
                ExternalExpertOptions {
                    timeout,
                    ..Default::default()
                },
            )?),
            format!("external `{cmd}`"),
        ),
        (None, Some(name), _) => {
            let other =
                built_in_expert_for(name, env.action_space()).map_err(|why| anyhow!("--expert-of {name}: {why}"))?;
            (other.expert(), format!("the built-in expert of {name}"))
        }
        (None, None, Some(task)) => (task.expert(), "heuristic".to_string()),
        (None, None, None) => bail!("an external env has no built-in expert: give --expert-cmd or --expert-of"),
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
    .map_err(|e| anyhow::anyhow!("expert-eval of {expert_name} on {env_name} failed: {e}"))?;
    let wall = start.elapsed().as_secs_f64();
    let queries = expert.answered();
    let extra = serde_json::json!({"expert": expert_name, "queries": queries, "wall_seconds": wall});
    let mut line = episodes.report(&expert_name, &env_name, args.seed, extra, args.json);
    if !args.json {
        line.push_str(&format!(", {queries} queries, {wall:.1}s"));
    }
    println!("{line}");
    Ok(())
}
