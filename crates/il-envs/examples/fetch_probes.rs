//! Runs the Fetch probes of `bench/fidelity/` on our ports: fixed action sequences from fixed starts.
//!
//! `cargo run -p il-envs --example fetch_probes -- bench/fidelity/fetch_probes.json > ours.jsonl`
//!
//! Each probe names a task (`fetch-reach`, ...), a block placement (`[dx, dy]` from the initial
//! grip position, the block resting on the table, or `null` for the seed's own) and a list of
//! `[action, repeats]`. The env is reset with seed 0 and the actions applied; one JSON line per
//! probe gives, after the reset and after every step, the grip position, the finger joint
//! positions, their velocities as observed (times dt) and the block position, as
//! `bench/fidelity/fetch_probes.py` writes them for the MuJoCo originals.

use il_core::{Action, Env};
use il_envs::{FetchEnv, FetchTask};
use serde_json::{Value, json};

fn main() {
    if let Err(e) = run() {
        eprintln!("error: {e}");
        std::process::exit(1);
    }
}

fn run() -> Result<(), String> {
    let path = std::env::args().nth(1).ok_or("usage: fetch_probes PROBES.json")?;
    let text = std::fs::read_to_string(&path).map_err(|e| format!("{path}: {e}"))?;
    let probes: Vec<Value> = serde_json::from_str(&text).map_err(|e| format!("{path}: {e}"))?;
    for (i, probe) in probes.iter().enumerate() {
        let line = run_probe(probe).map_err(|e| format!("{path}: probe {i}: {e}"))?;
        println!("{line}");
    }
    Ok(())
}

fn numbers(v: &Value, what: &str) -> Result<Vec<f64>, String> {
    v.as_array()
        .and_then(|a| a.iter().map(Value::as_f64).collect::<Option<Vec<_>>>())
        .ok_or(format!("`{what}` must be a list of numbers, got {v}"))
}

fn record(env: &FetchEnv) -> Value {
    let o = env.observation();
    let (q, qd) = match env.task() {
        FetchTask::Reach => (&o[3..5], &o[8..10]),
        _ => (&o[9..11], &o[23..25]),
    };
    json!({"grip": &o[0..3], "finger_q": q, "finger_qd": qd, "block": env.object_pos()})
}

fn run_probe(probe: &Value) -> Result<Value, String> {
    let task = probe["task"].as_str().ok_or("`task` must be a string")?;
    let task = FetchTask::ALL
        .into_iter()
        .find(|t| t.name() == task)
        .ok_or(format!("unknown task {task}"))?;
    let mut env = FetchEnv::new(task);
    if probe["block"].is_null() {
        env.reset(0).map_err(|e| e.to_string())?;
    } else {
        let d = numbers(&probe["block"], "block")?;
        let grip = task.initial_gripper_pos();
        let xy = [
            grip[0] + d.first().copied().unwrap_or(0.0),
            grip[1] + d.get(1).copied().unwrap_or(0.0),
        ];
        env.reset_with_block(0, xy).map_err(|e| e.to_string())?;
    }
    let mut steps = vec![record(&env)];
    for part in probe["actions"].as_array().ok_or("`actions` must be a list")? {
        let action = numbers(&part[0], "action")?;
        let repeats = part[1]
            .as_u64()
            .ok_or(format!("repeats must be a count, got {}", part[1]))?;
        let action = Action::Continuous(action.into_iter().map(|x| x as f32).collect());
        for _ in 0..repeats {
            env.step(&action).map_err(|e| e.to_string())?;
            steps.push(record(&env));
        }
    }
    Ok(json!({"name": probe["name"], "steps": steps}))
}
