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
    let c = serde_json::json!({
        "label": "exports", "env": "point-mass-continuous", "selector": {"name": "uniform"},
        "loop": {"iterations": 6, "eval_episodes": 1, "budget": {"kind": "constant", "per_iteration": 3}},
        "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [16, 8]},
                    "head": {"kind": "gaussian", "max_action": [1.0, 1.0], "loss": "mse"}}
    });
    let out = finished_run("exports", &c, 1);
    let dir = out.parent().unwrap().to_path_buf();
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

/// The folder of one finished run of `config` (a run config as JSON), seed `seed`, inside a fresh
/// temporary folder named after `name`.
fn finished_run(name: &str, config: &serde_json::Value, seed: u64) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("qe-xtask-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let file = dir.join("run.json");
    std::fs::write(&file, config.to_string()).unwrap();
    let out = dir.join("run");
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "run",
            "--seed",
            &seed.to_string(),
            "--config",
            file.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    out
}

#[test]
fn learner_health_reads_the_same_errors_and_variances_as_the_learner_predicts() {
    // Nothing but the comparison is asserted here, so without numpy there is nothing to run.
    if !has_numpy() {
        eprintln!("skipped: python3 with numpy is not available here");
        return;
    }
    let c = serde_json::json!({
        "label": "health", "env": "point-mass-continuous", "selector": {"name": "uniform"},
        "loop": {"iterations": 8, "eval_episodes": 1, "budget": {"kind": "constant", "per_iteration": 4}},
        "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [16, 8]},
                    "head": {"kind": "gaussian", "max_action": [1.0, 1.0], "loss": "heteroscedastic"},
                    "dropout": {"kind": "concrete", "init_rate": 0.1, "temperature": 0.1, "length_scale": 5e-7}}
    });
    let out = finished_run("health", &c, 2);
    // The labels as the run wrote them, and the learner's deterministic predictions of them.
    let (mut states, mut labels) = (Vec::new(), Vec::new());
    for line in std::fs::read_to_string(out.join("queries.jsonl")).unwrap().lines() {
        let q: serde_json::Value = serde_json::from_str(line).unwrap();
        let floats = |v: &serde_json::Value| -> Vec<f32> {
            v.as_array()
                .unwrap()
                .iter()
                .map(|x| x.as_f64().unwrap() as f32)
                .collect()
        };
        states.push(Observation::vector(floats(&q["obs"])));
        labels.push(floats(&q["action"]));
    }
    let learner = NetLearner::load(out.join("learner.bin")).unwrap();
    let refs: Vec<&Observation> = states.iter().collect();
    let p = learner.predict(&refs).unwrap();
    let log_vars = p.log_vars.clone().expect("a heteroscedastic head");
    let n = states.len();
    let (mut err, mut wrong_lv, mut wrong_n, mut right_lv, mut right_n) =
        ([0.0f64; 2], [0.0f64; 2], [0usize; 2], [0.0f64; 2], [0usize; 2]);
    for (i, label) in labels.iter().enumerate() {
        for d in 0..2 {
            let e = (p.values[i * 2 + d] - label[d]).abs();
            err[d] += e as f64 / n as f64;
            if e > 0.1 {
                wrong_lv[d] += log_vars[i * 2 + d] as f64;
                wrong_n[d] += 1;
            } else {
                right_lv[d] += log_vars[i * 2 + d] as f64;
                right_n[d] += 1;
            }
        }
    }
    let script = Path::new(env!("CARGO_MANIFEST_DIR")).join("../python/learner_health.py");
    let o = Command::new("python3")
        .arg(&script)
        .arg(&out)
        .arg("--json")
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let h: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(h["labels"].as_u64().unwrap() as usize, n);
    let close = |got: &serde_json::Value, want: f64, what: &str| {
        let got = got.as_f64().unwrap_or_else(|| panic!("{what}: {got}"));
        assert!((got - want).abs() < 1e-4, "{what}: python {got}, rust {want}");
    };
    for d in 0..2 {
        close(&h["mean_abs_error"][d], err[d], "mean |error|");
        if wrong_n[d] > 0 {
            close(
                &h["log_var_where_error_over_0.1"][d],
                wrong_lv[d] / wrong_n[d] as f64,
                "log-var, wrong",
            );
        }
        if right_n[d] > 0 {
            close(
                &h["log_var_elsewhere"][d],
                right_lv[d] / right_n[d] as f64,
                "log-var, right",
            );
        }
    }
    let dead = h["dead_units"].as_array().unwrap();
    assert_eq!(dead.len(), 2);
    assert!(dead[0].as_u64().unwrap() <= 16 && dead[1].as_u64().unwrap() <= 8);
    std::fs::remove_dir_all(out.parent().unwrap()).unwrap();
}
