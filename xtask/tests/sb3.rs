//! `python/sb3_expert.py`: a Stable-Baselines3 policy as the expert. A PPO policy trained here on
//! Gymnasium's CartPole answers 100 states as `model.predict` does, one at a time and in one
//! batch, in lists and in compact arrays, and labels a `cargo xtask run`.
//!
//! torch from PyPI is several GB, so this test runs only with `QE_SB3=1`; it then makes its own
//! venv under the target folder from `python/requirements-sb3.txt` (or uses the Python named by
//! `QE_SB3_PYTHON`, which must have those packages). Without it, it says that it skipped.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

use il_core::{Action, Expert, Observation, Query};
use il_experts::{Encoding, ExternalExpert, ExternalExpertOptions};

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

fn run(c: &mut Command) {
    let o = c.output().unwrap_or_else(|e| panic!("{c:?}: {e}"));
    assert!(
        o.status.success(),
        "{c:?} failed: {}",
        String::from_utf8_lossy(&o.stderr).trim()
    );
}

/// A Python with stable-baselines3, or `None` after saying why the test is skipped.
fn sb3_python() -> Option<PathBuf> {
    if std::env::var_os("QE_SB3").is_none() {
        eprintln!("skipped the Stable-Baselines3 expert test: set QE_SB3=1 to run it (it installs torch, several GB)");
        return None;
    }
    if let Some(python) = std::env::var_os("QE_SB3_PYTHON") {
        return Some(python.into());
    }
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("sb3-venv");
    let python = venv.join("bin").join("python");
    let ready = venv.join("installed-requirements.txt");
    let requirements = workspace_root().join("python").join("requirements-sb3.txt");
    let wanted = std::fs::read_to_string(&requirements).unwrap();
    if std::fs::read_to_string(&ready).ok().as_deref() != Some(wanted.as_str()) {
        if venv.exists() {
            std::fs::remove_dir_all(&venv).unwrap();
        }
        run(Command::new("python3").args(["-m", "venv"]).arg(&venv));
        run(Command::new(&python)
            .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "-r"])
            .arg(&requirements));
        std::fs::write(&ready, wanted).unwrap();
    }
    Some(python)
}

/// Trains PPO on CartPole-v1 (seed 0, 2048 steps), saves it as `dir/ppo.zip`, and returns 100
/// states visited by random play with the policy's deterministic action in each.
const TRAIN: &str = r#"
import json, sys
import gymnasium, numpy as np
from stable_baselines3 import PPO
out = sys.argv[1]
env = gymnasium.make("CartPole-v1")
model = PPO("MlpPolicy", env, seed=0, n_steps=256, batch_size=64, device="cpu", verbose=0)
model.learn(total_timesteps=2048)
model.save(out + "/ppo.zip")
rng = np.random.default_rng(1)
states, obs = [], env.reset(seed=3)[0]
while len(states) < 100:
    states.append([float(x) for x in obs.astype(np.float32)])
    obs, _, term, trunc, _ = env.step(int(rng.integers(2)))
    if term or trunc:
        obs = env.reset(seed=len(states))[0]
actions, _ = model.predict(np.asarray(states, dtype=np.float32), deterministic=True)
json.dump({"states": states, "actions": [int(a) for a in actions]}, open(out + "/states.json", "w"))
"#;

#[test]
fn a_stable_baselines3_policy_answers_as_its_predict_does_and_labels_a_run() {
    let Some(python) = sb3_python() else { return };
    let dir = common::temp_dir("sb3", "cartpole");
    run(Command::new(&python).args(["-c", TRAIN]).arg(&dir));
    let expected: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("states.json")).unwrap()).unwrap();
    let states: Vec<Observation> = expected["states"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| Observation::vector(serde_json::from_value(s.clone()).unwrap()))
        .collect();
    let want: Vec<Action> = expected["actions"]
        .as_array()
        .unwrap()
        .iter()
        .map(|a| Action::Discrete(a.as_u64().unwrap() as usize))
        .collect();
    assert!(
        want.contains(&Action::Discrete(0)) && want.contains(&Action::Discrete(1)),
        "both actions among the expected answers: {want:?}"
    );

    let script = workspace_root().join("python").join("sb3_expert.py");
    let expert_cmd = format!(
        "{} {} {}",
        python.display(),
        script.display(),
        dir.join("ppo.zip").display()
    );
    let queries: Vec<Query<'_>> = states.iter().map(|o| Query { obs: o, expert_obs: o }).collect();
    for (batch, encoding) in [(false, Encoding::Lists), (true, Encoding::Compact)] {
        let options = ExternalExpertOptions {
            // torch takes seconds to import before the first answer.
            timeout: Duration::from_secs(120),
            batch,
            encoding,
            send_obs: true,
        };
        let mut expert = ExternalExpert::spawn(&expert_cmd, options).unwrap();
        let mut got = Vec::new();
        expert.label_batch(&queries, &mut got).unwrap();
        assert_eq!(got, want, "batch {batch}, {encoding:?}");
        // One at a time, after the batch, the same answers.
        assert_eq!(expert.label(queries[7]).unwrap(), want[7]);
    }

    // A run labelled by it: CartPole served compactly, the expert asked in batches.
    let root = workspace_root();
    let config = serde_json::json!({
        "label": "QE-DAgger, uniform, on Gymnasium's CartPole, labelled by PPO",
        "env": {"cmd": format!("{} {}/python/gym_env.py CartPole-v1 --compact", python.display(), root.display())},
        "expert": {"cmd": expert_cmd, "batch": true, "encoding": "compact", "send_obs": false, "timeout_s": 120},
        "selector": {"name": "uniform"},
        "loop": {"iterations": 6, "beta": {"kind": "constant", "beta": 0.0}, "budget": {"kind": "constant", "per_iteration": 4},
                 "eval_episodes": 2, "eval_every": 3},
        "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [16, 16]},
                    "head": {"kind": "categorical", "classes": 2}, "training": {"max_steps": 40}}
    });
    let path = dir.join("run.json");
    std::fs::write(&path, config.to_string()).unwrap();
    let out = dir.join("run");
    let o = common::run_command(&path, &out, 1).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let records = common::records(&out);
    assert_eq!(records.len(), 6);
    let text = std::fs::read_to_string(out.join("records.jsonl")).unwrap();
    let last: serde_json::Value = serde_json::from_str(text.lines().last().unwrap()).unwrap();
    assert_eq!(last["total_queries"], 24, "{last}");
    let queries = std::fs::read_to_string(out.join("queries.jsonl")).unwrap();
    assert_eq!(queries.lines().count(), 24);
    std::fs::remove_dir_all(&dir).unwrap();
}
