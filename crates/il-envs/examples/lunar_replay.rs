//! Replays Gymnasium's LunarLander episodes on this port from the same random draws, for the side-by-side harness of `bench/fidelity/`.
//!
//! `cargo run -p il-envs --example lunar_replay [-- OPTIONS] < episodes.jsonl > replays.jsonl`
//!
//! The options `--velocity-iterations N`, `--position-iterations N` and `--velocity-tolerance T`
//! replace those of the default solver settings, to compare them.
//!
//! Each input line is one episode recorded on Gymnasium: `{"continuous": bool, "draws": [...],
//! "actions": [...]}`, where `draws` are the values of the original's `np_random.uniform` calls
//! in order (see `LunarLander::reset_replaying`) and `actions` the actions Gymnasium's
//! heuristic took (integers, or pairs for the continuous variant). Each output line has, for
//! that episode on this port:
//! - `open_loop`: the observations (the reset's first) and rewards when the same actions are
//!   replayed, and how the episode ended (`rest`, `crash`, `out`, `time`, or `actions` when the
//!   actions ran out first);
//! - `closed_loop`: the return, length and end of this port's heuristic on the same draws, and
//!   the first step after which both legs touch (`null` if they never do).

use std::io::{BufRead, Write};

use il_core::{Action, Env, Expert, Observation, Query, Step};
use il_envs::{LunarLander, LunarLanderHeuristic, SolverSettings};
use serde_json::{Value, json};

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let mut settings = SolverSettings::default();
    let mut args = std::env::args().skip(1);
    while let Some(flag) = args.next() {
        let value = args.next().ok_or(format!("{flag} needs a value"))?;
        let bad = || format!("{flag} {value}: not a number of the right kind");
        match flag.as_str() {
            "--velocity-iterations" => settings.velocity_iterations = value.parse().map_err(|_| bad())?,
            "--position-iterations" => settings.position_iterations = value.parse().map_err(|_| bad())?,
            "--velocity-tolerance" => settings.velocity_tolerance = value.parse().map_err(|_| bad())?,
            _ => return Err(format!("unknown option {flag}")),
        }
    }
    let stdin = std::io::stdin();
    let mut out = std::io::BufWriter::new(std::io::stdout());
    for (n, line) in stdin.lock().lines().enumerate() {
        let line = line.map_err(|e| format!("reading line {}: {e}", n + 1))?;
        let episode: Value = serde_json::from_str(&line).map_err(|e| format!("line {}: {e}", n + 1))?;
        let replay = replay(&episode, settings).map_err(|e| format!("line {}: {e}", n + 1))?;
        writeln!(out, "{replay}").map_err(|e| format!("writing: {e}"))?;
    }
    out.flush().map_err(|e| format!("writing: {e}"))
}

fn replay(episode: &Value, settings: SolverSettings) -> Result<Value, String> {
    let continuous = episode["continuous"]
        .as_bool()
        .ok_or("`continuous` must be true or false")?;
    let draws: Vec<f64> = episode["draws"]
        .as_array()
        .ok_or("`draws` must be an array of numbers")?
        .iter()
        .map(|d| d.as_f64().ok_or(format!("`draws` holds {d}, not a number")))
        .collect::<Result<_, _>>()?;
    let actions: Vec<Action> = episode["actions"]
        .as_array()
        .ok_or("`actions` must be an array")?
        .iter()
        .map(|a| action(a, continuous))
        .collect::<Result<_, _>>()?;
    let mut env = LunarLander::with_settings(continuous, settings).map_err(|e| e.to_string())?;

    let reset = env.reset_replaying(draws.clone()).map_err(|e| e.to_string())?;
    let mut observations = vec![values(&reset.obs)];
    let mut rewards = vec![];
    let mut end = "actions";
    for a in &actions {
        let step = env.step(a).map_err(|e| e.to_string())?;
        observations.push(values(&step.obs));
        rewards.push(step.reward);
        if step.done() {
            end = ending(&step);
            break;
        }
    }

    let mut expert = if continuous {
        LunarLanderHeuristic::Continuous
    } else {
        LunarLanderHeuristic::Discrete
    };
    let mut obs = env.reset_replaying(draws).map_err(|e| e.to_string())?.obs;
    let (mut total, mut length) = (0.0, 0);
    let mut both_legs_down = None;
    let closed_end = loop {
        let a = expert
            .label(Query {
                obs: &obs,
                expert_obs: &obs,
            })
            .map_err(|e| e.to_string())?;
        let step = env.step(&a).map_err(|e| e.to_string())?;
        total += step.reward;
        length += 1;
        let v = values(&step.obs);
        if both_legs_down.is_none() && v[6] > 0.5 && v[7] > 0.5 {
            both_legs_down = Some(length);
        }
        if step.done() {
            break ending(&step);
        }
        obs = step.obs;
    };
    Ok(json!({
        "open_loop": {"observations": observations, "rewards": rewards, "end": end},
        "closed_loop": {"return": total, "length": length, "end": closed_end, "both_legs_down": both_legs_down},
    }))
}

fn action(a: &Value, continuous: bool) -> Result<Action, String> {
    if continuous {
        let pair = a
            .as_array()
            .filter(|p| p.len() == 2)
            .ok_or(format!("action {a} is not a pair"))?;
        let v = pair
            .iter()
            .map(|x| {
                x.as_f64()
                    .map(|x| x as f32)
                    .ok_or(format!("action {a} holds a non-number"))
            })
            .collect::<Result<_, _>>()?;
        Ok(Action::Continuous(v))
    } else {
        let k = a
            .as_u64()
            .filter(|&k| k < 4)
            .ok_or(format!("action {a} is not 0, 1, 2 or 3"))?;
        Ok(Action::Discrete(k as usize))
    }
}

fn values(obs: &Observation) -> Vec<f32> {
    obs.as_slice().expect("LunarLander observations are vectors").to_vec()
}

/// How a finished episode ended, in the harness's words.
fn ending(step: &Step) -> &'static str {
    if step.truncated {
        "time"
    } else if step.success == Some(true) {
        "rest"
    } else if values(&step.obs)[0].abs() >= 1.0 {
        "out"
    } else {
        "crash"
    }
}
