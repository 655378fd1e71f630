//! Reproduces the solver-settings table of the il-envs README: the discrete heuristic on
//! LunarLander under each solver setting, over seeds 0..EPISODES.
//!
//! `cargo run -p il-envs --example lunar_solver_sweep -- [EPISODES]` (default 100).

use il_core::{EpisodeLimits, Expert, run_episode};
use il_envs::{LunarLander, LunarLanderHeuristic, SolverSettings};

fn main() {
    let episodes: u64 = match std::env::args().nth(1).map(|s| s.parse()) {
        None => 100,
        Some(Ok(n)) if n > 0 => n,
        Some(_) => {
            eprintln!("error: EPISODES must be a positive whole number");
            std::process::exit(2);
        }
    };
    let base = SolverSettings::default();
    let rows = [
        (
            "4 substeps, 1 PGS, 60 Hz, damping 10",
            SolverSettings {
                contact_damping_ratio: 10.0,
                ..base
            },
        ),
        (
            "8 substeps, 1 PGS, 60 Hz, damping 10",
            SolverSettings {
                substeps: 8,
                contact_damping_ratio: 10.0,
                ..base
            },
        ),
        (
            "4 substeps, 2 PGS, 60 Hz, damping 10",
            SolverSettings {
                pgs_iterations: 2,
                contact_damping_ratio: 10.0,
                ..base
            },
        ),
        (
            "4 substeps, 1 PGS, 120 Hz, damping 10",
            SolverSettings {
                contact_frequency: 120.0,
                contact_damping_ratio: 10.0,
                ..base
            },
        ),
        ("4 substeps, 1 PGS, 60 Hz, damping 1 (default)", base),
        (
            "4 substeps, 1 PGS, 30 Hz, damping 1",
            SolverSettings {
                contact_frequency: 30.0,
                ..base
            },
        ),
    ];
    println!("| settings | mean return | landed at rest | time limits |");
    println!("| --- | --- | --- | --- |");
    for (name, settings) in rows {
        let mut env = LunarLander::with_settings(false, settings).unwrap_or_else(|e| panic!("{name}: {e}"));
        let mut expert = LunarLanderHeuristic::Discrete;
        let (mut total, mut landed, mut time_limits) = (0.0, 0, 0);
        for seed in 0..episodes {
            let ep = run_episode(&mut env, seed, EpisodeLimits::default(), "sweep", |v| {
                Ok(expert.label(v.query()).expect("heuristic labels every state"))
            })
            .unwrap_or_else(|e| panic!("{name}, seed {seed}: {e}"));
            total += ep.total_reward;
            landed += usize::from(ep.success == Some(true));
            time_limits += usize::from(!ep.terminated);
        }
        let n = episodes as f64;
        println!(
            "| {name} | {:.1} | {:.0}% | {time_limits} |",
            total / n,
            100.0 * landed as f64 / n
        );
    }
}
