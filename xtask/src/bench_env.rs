//! `cargo xtask bench-env`: single-thread environment throughput, resets timed separately.

use std::time::Instant;

use anyhow::{Context, bail};
use il_core::rand::SeedableRng;
use il_core::{Expert, Query, SeededRng};

/// The policy that picks the actions.
#[derive(Clone, Copy, Debug, PartialEq, Eq, clap::ValueEnum)]
pub enum Policy {
    /// Uniform random actions from the action space (seeded).
    Random,
    /// The env's built-in expert (its time is not counted as env time).
    Expert,
}

/// Arguments of `bench-env`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Registered environment name.
    #[arg(long)]
    pub env: String,
    /// Number of env steps to time.
    #[arg(long, default_value_t = 100_000)]
    pub steps: u64,
    /// Which policy acts.
    #[arg(long, value_enum, default_value_t = Policy::Random)]
    pub policy: Policy,
    /// Seed of the first episode (and of the random policy).
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Print one JSON object instead of a summary line.
    #[arg(long)]
    pub json: bool,
}

/// Runs `bench-env`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if args.steps == 0 {
        bail!("--steps must be at least 1, got 0");
    }
    let task = il_envs::task(&args.env)?;
    let mut env = task.env();
    let mut expert = match args.policy {
        Policy::Expert => Some(task.expert()),
        Policy::Random => None,
    };
    let space = env.action_space().clone();
    let mut rng = SeededRng::seed_from_u64(args.seed);
    let (mut step_s, mut reset_s) = (0.0f64, 0.0f64);
    let mut seed = args.seed;
    let t = Instant::now();
    let mut reset = env.reset(seed).with_context(|| format!("reset with seed {seed}"))?;
    reset_s += t.elapsed().as_secs_f64();
    let (mut obs, mut expert_obs) = (reset.obs, reset.expert_obs);
    let mut resets = 1u64;
    for _ in 0..args.steps {
        let action = match expert.as_mut() {
            Some(x) => x.label(Query {
                obs: &obs,
                expert_obs: &expert_obs,
            })?,
            None => space.sample(&mut rng),
        };
        let t = Instant::now();
        let step = env
            .step(&action)
            .with_context(|| format!("step of the episode with seed {seed}"))?;
        step_s += t.elapsed().as_secs_f64();
        if step.done() {
            seed += 1;
            let t = Instant::now();
            reset = env.reset(seed).with_context(|| format!("reset with seed {seed}"))?;
            reset_s += t.elapsed().as_secs_f64();
            resets += 1;
            (obs, expert_obs) = (reset.obs, reset.expert_obs);
        } else {
            (obs, expert_obs) = (step.obs, step.expert_obs);
        }
    }
    let steps = args.steps as f64;
    let steps_per_second = steps / step_s;
    let with_resets = steps / (step_s + reset_s);
    let reset_us = 1e6 * reset_s / resets as f64;
    let policy = format!("{:?}", args.policy).to_lowercase();
    if args.json {
        let out = serde_json::json!({
            "env": args.env,
            "policy": policy,
            "steps": args.steps,
            "resets": resets,
            "step_seconds": step_s,
            "reset_seconds": reset_s,
            "steps_per_second": steps_per_second,
            "steps_per_second_with_resets": with_resets,
            "mean_reset_microseconds": reset_us,
        });
        println!("{out}");
    } else {
        println!(
            "{} with {policy} actions: {} steps in {step_s:.3}s = {steps_per_second:.0} steps/s; {resets} resets, \
             {reset_us:.1} us each; {with_resets:.0} steps/s with resets",
            args.env, args.steps
        );
    }
    Ok(())
}
