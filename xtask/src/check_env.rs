//! `cargo xtask check-env`: il-core's `check_env` on a registered env or an external program,
//! before a run trusts it (spaces, bounds, seeding bit for bit, episode ends).

use std::time::Duration;

use anyhow::bail;
use il_core::{EnvCheckOptions, check_env};
use il_envs::{BoxedEnv, ExternalEnv};

use crate::experiment::ENV_TIMEOUT_S;

/// Arguments of `check-env`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Registered environment name.
    #[arg(long, required_unless_present = "cmd", conflicts_with = "cmd")]
    pub env: Option<String>,
    /// External environment: a command line that speaks the env protocol (docs/EXTERNAL.md).
    #[arg(long)]
    pub cmd: Option<String>,
    /// Episodes to play (each twice, with the same random actions).
    #[arg(long, default_value_t = 3)]
    pub episodes: u64,
    /// Seed of the first episode.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Steps after which an episode is cut.
    #[arg(long, default_value_t = 1000)]
    pub max_steps: usize,
    /// Seconds an external env may take over each reply.
    #[arg(long, default_value_t = ENV_TIMEOUT_S)]
    pub timeout: f64,
}

/// Runs `check-env`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.timeout.is_finite() && args.timeout > 0.0) {
        bail!("--timeout must be a positive number of seconds, got {}", args.timeout);
    }
    let (mut env, name): (BoxedEnv, String) = match (&args.env, &args.cmd) {
        (_, Some(cmd)) => (
            Box::new(ExternalEnv::spawn(cmd, Duration::from_secs_f64(args.timeout))?),
            format!("`{cmd}`"),
        ),
        (Some(env), None) => (il_envs::task(env)?.env(), env.clone()),
        (None, None) => bail!("give --env NAME or --cmd COMMAND"),
    };
    let options = EnvCheckOptions {
        episodes: args.episodes,
        first_seed: args.seed,
        max_steps: args.max_steps,
    };
    let report = check_env(env.as_mut(), options).map_err(|e| anyhow::anyhow!("{name}: {e}"))?;
    println!(
        "{name} passes: {} episodes from seed {} played twice each ({} steps, {} ended before {} steps), \
         observations {:?}, actions {:?}, expert_obs of {} values, success flag: {}",
        report.episodes,
        args.seed,
        report.steps,
        report.ended,
        args.max_steps,
        shape_of(env.observation_space()),
        env.action_space(),
        report.expert_obs_len,
        if report.has_success { "yes" } else { "no" }
    );
    Ok(())
}

fn shape_of(space: &il_core::Space) -> Vec<usize> {
    match space {
        il_core::Space::Box { shape, .. } => shape.clone(),
        il_core::Space::Discrete { n } => vec![*n],
    }
}
