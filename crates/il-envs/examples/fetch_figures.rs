//! Measures the Fetch figures of the il-envs README: scripted-expert success, episode lengths, steps/s.
//!
//! `cargo run --release -p il-envs --example fetch_figures -- [EPISODES]` (default 500 seeds,
//! 0..EPISODES). Success is the original's: `is_success` at the end of the 50-step episode. The
//! early-end length is the episode length with the thesis's rule (success held 5 steps).

use std::time::Instant;

use il_core::{Env, Expert, Query};
use il_envs::{FetchEnv, FetchExpert, FetchTask};

fn main() {
    let episodes: u64 = std::env::args()
        .nth(1)
        .map_or(500, |s| s.parse().expect("EPISODES must be a number"));
    for task in FetchTask::ALL {
        let mut env = FetchEnv::new(task);
        let mut expert = FetchExpert::new(task);
        let (mut wins, mut steps, mut first_success, mut early_len) = (0u64, 0u64, 0u64, 0u64);
        let mut failed = vec![];
        let mut physics = std::time::Duration::ZERO;
        for seed in 0..episodes {
            let mut obs = env.reset(seed).expect("reset").expert_obs;
            let (mut first, mut held, mut early, mut success) = (None, 0, None, false);
            for t in 1..=50u64 {
                let a = expert
                    .label(Query {
                        obs: &obs,
                        expert_obs: &obs,
                    })
                    .expect("label");
                let started = Instant::now();
                let s = env.step(&a).expect("step");
                physics += started.elapsed();
                steps += 1;
                success = s.success == Some(true);
                if success {
                    first.get_or_insert(t);
                    held += 1;
                } else {
                    held = 0;
                }
                if held == 5 {
                    early.get_or_insert(t);
                }
                obs = s.expert_obs;
                if s.truncated {
                    break;
                }
            }
            if success {
                wins += 1;
            } else {
                failed.push(seed);
            }
            first_success += first.unwrap_or(50);
            early_len += early.unwrap_or(50);
        }
        let n = episodes as f64;
        println!(
            "{}: success {:.1}% ({wins}/{episodes}), mean steps to first success {:.1}, mean length with the \
             5-step early end {:.1}, env steps/s {:.0} (step only, expert excluded); failed seeds {failed:?}",
            task.name(),
            100.0 * wins as f64 / n,
            first_success as f64 / n,
            early_len as f64 / n,
            steps as f64 / physics.as_secs_f64(),
        );
    }
}
