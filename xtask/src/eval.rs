//! `cargo xtask eval`: a trained learner (a run folder's, or any saved one) acting alone for N
//! seeded episodes, summarised as `expert-eval` summarises an expert, on the same seeds.

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use il_core::{EpisodeLimits, Learner, LoopError};
use il_envs::{BoxedEnv, ExternalEnv};
use il_nets::NetLearner;

use crate::experiment::{CheckedRun, ENV_TIMEOUT_S, RunConfig};
use crate::experts::run_episodes;
use crate::results::RunDir;

/// Arguments of `eval`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run folder: its `config.json` gives the env, its `learner.bin` the learner.
    #[arg(long, required_unless_present = "learner")]
    pub run: Option<PathBuf>,
    /// A saved learner (`learner.bin`, or a checkpoint's `learner-*.bin`); with `--run`, it
    /// replaces the run's final learner; without it, give `--env` or `--env-cmd`.
    #[arg(long)]
    pub learner: Option<PathBuf>,
    /// Registered environment name, for `--learner` without `--run`.
    #[arg(long, conflicts_with_all = ["run", "env_cmd"])]
    pub env: Option<String>,
    /// External environment command (docs/EXTERNAL.md), for `--learner` without `--run`.
    #[arg(long, conflicts_with = "run")]
    pub env_cmd: Option<String>,
    /// Number of episodes; episode i uses seed `seed + i` (as in `expert-eval`).
    #[arg(long, default_value_t = 100)]
    pub episodes: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of a summary line.
    #[arg(long)]
    pub json: bool,
}

/// The checked config of run folder `dir`, and its final learner, or the saved learner `learner`
/// in its place, with that learner's path.
pub fn run_learner(dir: &Path, learner: Option<&Path>) -> anyhow::Result<(CheckedRun, NetLearner, PathBuf)> {
    let run_dir = RunDir::new(dir.to_path_buf());
    let run = RunConfig::read_checked(&run_dir.config_path())?;
    let path = learner.map_or_else(|| run_dir.final_learner_path(), Path::to_path_buf);
    if !path.exists() {
        bail!(
            "{} does not exist: the run has not finished (give --learner with one of its checkpoint learners)",
            path.display()
        );
    }
    Ok((run, NetLearner::load(&path)?, path))
}

/// The env, the learner, the run's episode cap and a name for the learner.
fn parts(args: &Args) -> anyhow::Result<(BoxedEnv, NetLearner, EpisodeLimits, String, String)> {
    match (&args.run, &args.env, &args.env_cmd) {
        (Some(dir), _, _) => {
            let (run, learner, learner_path) = run_learner(dir, args.learner.as_deref())?;
            // The run's own episode rules, as its evaluations used them.
            let limits = EpisodeLimits {
                success_hold: run.params().success_hold,
                max_steps: run.params().max_episode_steps,
            };
            let env_name = run.config().env.to_string();
            Ok((
                run.task().env()?,
                learner,
                limits,
                learner_path.display().to_string(),
                env_name,
            ))
        }
        (None, env, env_cmd) => {
            let Some(learner_path) = &args.learner else {
                bail!("give --run DIR, or --learner FILE with --env or --env-cmd")
            };
            let learner = NetLearner::load(learner_path)?;
            let (env, env_name): (BoxedEnv, String) = match (env, env_cmd) {
                (Some(name), None) => (il_envs::task(name)?.env(), name.clone()),
                (None, Some(cmd)) => (
                    Box::new(ExternalEnv::spawn(cmd, Duration::from_secs_f64(ENV_TIMEOUT_S))?),
                    cmd.clone(),
                ),
                _ => bail!("--learner without --run needs --env NAME or --env-cmd COMMAND"),
            };
            Ok((
                env,
                learner,
                EpisodeLimits::default(),
                learner_path.display().to_string(),
                env_name,
            ))
        }
    }
}

/// Runs `eval`.
pub fn run(args: Args) -> anyhow::Result<()> {
    crate::experts::check_episodes(args.seed, args.episodes)?;
    let (mut env, mut learner, limits, learner_name, env_name) = parts(&args)?;
    let actor = format!("learner {learner_name}");
    let start = Instant::now();
    let episodes = run_episodes(env.as_mut(), args.seed, args.episodes, limits, |view, context| {
        learner.act_eval(view.obs).map_err(|source| LoopError::Learner {
            context: format!("{context}, step {}", view.step),
            source,
        })
    })
    .with_context(|| format!("eval of {actor} on {env_name}"))?;
    let wall = start.elapsed().as_secs_f64();
    let extra = serde_json::json!({"learner": learner_name, "wall_seconds": wall});
    let mut line = episodes.report(&actor, &env_name, args.seed, extra, args.json);
    if !args.json {
        line.push_str(&format!(", {wall:.1}s"));
    }
    println!("{line}");
    Ok(())
}
