//! What a finished run leaves for Python: `policy.safetensors` that `python/rebuild_policy.py`
//! rebuilds into the same actions as the learner on 100 states, and `labels.npz` with the run's
//! labels. The Python half runs where `python3` with numpy is available and says it skipped where
//! not.

use std::path::Path;
use std::process::Command;

use il_core::rand::{RngExt, SeedableRng};
use il_core::{Learner, Observation};
use il_nets::NetLearner;

fn has_numpy() -> bool {
    Command::new("python3")
        .args(["-c", "import numpy"])
        .output()
        .is_ok_and(|o| o.status.success())
}

#[test]
fn a_finished_run_exports_a_policy_python_rebuilds_and_its_labels() {
    let dir = std::env::temp_dir().join(format!("qe-xtask-exports-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("run.json");
    let c = serde_json::json!({
        "label": "exports", "env": "point-mass-continuous", "selector": {"name": "uniform"},
        "loop": {"iterations": 6, "eval_episodes": 1, "budget": {"kind": "constant", "per_iteration": 3}},
        "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [16, 8]},
                    "head": {"kind": "gaussian", "max_action": [1.0, 1.0], "loss": "mse"}}
    });
    std::fs::write(&config, c.to_string()).unwrap();
    let out = dir.join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "run",
            "--seed",
            "1",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    for file in ["policy.safetensors", "policy.json", "labels.npz", "learner.bin"] {
        assert!(out.join(file).is_file(), "{file} is written");
    }
    let records = std::fs::read_to_string(out.join("records.jsonl")).unwrap();
    let queries: u64 =
        serde_json::from_str::<serde_json::Value>(records.lines().last().unwrap()).unwrap()["total_queries"]
            .as_u64()
            .unwrap();
    let npz = std::fs::read(out.join("labels.npz")).unwrap();
    // A stored zip whose obs array holds one row of 4 float32 per query.
    let at = npz.windows(7).position(|w| w == b"obs.npy").expect("an obs.npy entry");
    let header_at = at + npz[at..].windows(6).position(|w| w == b"\x93NUMPY").unwrap();
    let header = String::from_utf8_lossy(&npz[header_at..header_at + 128]).to_string();
    assert!(header.contains(&format!("'shape': ({queries}, 4)")), "{header}");

    let mut learner = NetLearner::load(out.join("learner.bin")).unwrap();
    let mut rng = il_core::SeededRng::seed_from_u64(3);
    let states: Vec<Vec<f32>> = (0..100)
        .map(|_| (0..4).map(|_| rng.random_range(0.0..1.0)).collect())
        .collect();
    let want: Vec<Vec<f32>> = states
        .iter()
        .map(|s| match learner.act_eval(&Observation::vector(s.clone())).unwrap() {
            il_core::Action::Continuous(v) => v,
            il_core::Action::Discrete(_) => unreachable!(),
        })
        .collect();
    if !has_numpy() {
        eprintln!("skipped the Python half: python3 with numpy is not available here");
        std::fs::remove_dir_all(&dir).unwrap();
        return;
    }
    let states_file = dir.join("states.json");
    std::fs::write(&states_file, serde_json::to_string(&states).unwrap()).unwrap();
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../python/rebuild_policy.py");
    let o = Command::new("python3")
        .arg(&script)
        .arg(out.join("policy.safetensors"))
        .arg(&states_file)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let got: Vec<Vec<f32>> = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(got.len(), 100);
    for (g, w) in got.iter().zip(&want) {
        for (a, b) in g.iter().zip(w) {
            assert!((a - b).abs() < 1e-5, "python {g:?}, rust {w:?}");
        }
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
