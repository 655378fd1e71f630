//! A Gymnasium env and a Python expert in a real run: CartPole-v1 served by `python/gym_env.py`,
//! labelled by `python/cartpole_expert.py`, through `cargo xtask run`, and resumed after a kill
//! like a built-in run.
//!
//! The test makes its own venv (under the target folder) and installs `python/requirements.txt`
//! into it once. Without `python3` it is skipped with a message; so it is when the install fails,
//! unless `QE_REQUIRE_PYTHON=1` (set by CI where PyPI answers), where that is a failure.

mod common;

use std::path::{Path, PathBuf};
use std::process::Command;
use std::time::Duration;

fn workspace_root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The venv's python with gymnasium, or why there is none. The tests of this file run on
/// several threads; the first one to ask makes the venv and the others wait for it.
fn gym_python() -> Result<PathBuf, String> {
    static VENV: std::sync::OnceLock<Result<PathBuf, String>> = std::sync::OnceLock::new();
    VENV.get_or_init(make_gym_venv).clone()
}

fn make_gym_venv() -> Result<PathBuf, String> {
    let venv = Path::new(env!("CARGO_TARGET_TMPDIR")).join("gym-venv");
    let python = venv.join("bin").join("python");
    let ready = venv.join("installed-requirements.txt");
    let requirements = workspace_root().join("python").join("requirements.txt");
    let wanted = std::fs::read_to_string(&requirements).unwrap();
    if std::fs::read_to_string(&ready).ok().as_deref() == Some(wanted.as_str()) {
        return Ok(python);
    }
    let run = |c: &mut Command| -> Result<(), String> {
        let o = c.output().map_err(|e| format!("{c:?}: {e}"))?;
        if o.status.success() {
            Ok(())
        } else {
            Err(format!("{c:?} failed: {}", String::from_utf8_lossy(&o.stderr).trim()))
        }
    };
    if Command::new("python3").arg("--version").output().is_err() {
        return Err("python3 is not on PATH".into());
    }
    // A venv left half made by an interrupted install is made again from nothing.
    if venv.exists() {
        std::fs::remove_dir_all(&venv).map_err(|e| format!("removing {}: {e}", venv.display()))?;
    }
    run(Command::new("python3").args(["-m", "venv"]).arg(&venv))?;
    run(Command::new(&python)
        .args(["-m", "pip", "install", "--quiet", "--disable-pip-version-check", "-r"])
        .arg(&requirements))?;
    std::fs::write(&ready, wanted).unwrap();
    Ok(python)
}

/// The venv's python, or `None` after printing why the test is skipped.
fn python_or_skip(test: &str) -> Option<PathBuf> {
    match gym_python() {
        Ok(p) => Some(p),
        Err(why) if std::env::var_os("QE_REQUIRE_PYTHON").is_some() => {
            panic!("QE_REQUIRE_PYTHON is set and Python with gymnasium is not available: {why}")
        }
        Err(why) => {
            eprintln!("skipped {test}: Python with gymnasium is not available ({why})");
            None
        }
    }
}

/// A CartPole run config: QE-DAgger, uniform selection, 2 labels per iteration.
fn cartpole_config(dir: &Path, python: &Path) -> PathBuf {
    let root = workspace_root();
    let env = format!("{} {}/python/gym_env.py CartPole-v1", python.display(), root.display());
    let expert = format!("{} {}/python/cartpole_expert.py", python.display(), root.display());
    let config = serde_json::json!({
        "label": "QE-DAgger, uniform, on Gymnasium's CartPole",
        "env": {"cmd": env},
        "expert": {"cmd": expert},
        "selector": {"name": "uniform"},
        "loop": {"iterations": 16, "beta": {"kind": "constant", "beta": 0.0}, "budget": {"kind": "constant", "per_iteration": 4},
                 "eval_episodes": 3, "eval_every": 4},
        "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [16, 16]},
                    "head": {"kind": "categorical", "classes": 2}, "training": {"max_steps": 40}}
    });
    let path = dir.join("cartpole.json");
    std::fs::write(&path, serde_json::to_string_pretty(&config).unwrap()).unwrap();
    path
}

/// `cargo xtask run` of `config` into `out`, seed 1.
fn run_command(config: &Path, out: &Path) -> Command {
    common::run_command(config, out, 1)
}

/// The last record, whole.
fn last_record(dir: &Path) -> serde_json::Value {
    let text = std::fs::read_to_string(dir.join("records.jsonl")).unwrap();
    serde_json::from_str(text.lines().last().unwrap()).unwrap()
}

#[test]
fn a_gymnasium_env_with_a_python_expert_runs_and_resumes_after_a_kill_like_a_built_in_run() {
    let Some(python) = python_or_skip("the Gymnasium run") else {
        return;
    };
    let dir = common::temp_dir("gym", "cartpole");
    let config = cartpole_config(&dir, &python);

    let whole = dir.join("whole");
    let o = run_command(&config, &whole).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let all = common::records(&whole);
    assert_eq!(all.len(), 16, "one record per iteration");
    let last = last_record(&whole);
    assert_eq!(
        last["total_queries"], 64,
        "4 labels from the Python expert per iteration"
    );
    // The expert holds the pole for 500 steps; 64 of its labels already beat a random policy
    // (about 22 steps) by far.
    let reward = last["eval_mean_return"]
        .as_f64()
        .unwrap_or_else(|| panic!("no evaluation in {last}"));
    assert!(
        reward > 100.0,
        "the learner's held-out return after 64 labels: {reward}"
    );

    // The same env passes the env check, and the finished learner can be evaluated alone.
    let env_cmd = serde_json::from_str::<serde_json::Value>(&std::fs::read_to_string(&config).unwrap()).unwrap()["env"]
        ["cmd"]
        .as_str()
        .unwrap()
        .to_string();
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["check-env", "--episodes", "2", "--cmd", &env_cmd])
        .output()
        .unwrap();
    let said = String::from_utf8_lossy(&o.stdout);
    assert!(
        o.status.success() && said.contains("passes"),
        "{said} {}",
        String::from_utf8_lossy(&o.stderr)
    );
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["eval", "--episodes", "3", "--json", "--run"])
        .arg(&whole)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let e: serde_json::Value = serde_json::from_slice(&o.stdout).unwrap();
    assert_eq!(e["returns"].as_array().unwrap().len(), 3, "{e}");

    // Watched: the learner plays the env served with its frames (Gymnasium's rgb_array).
    let sheet = dir.join("cartpole.png");
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args([
            "render",
            "--frames",
            "30",
            "--env-cmd",
            &format!("{env_cmd} --render"),
            "--learner",
        ])
        .arg(whole.join("learner.bin"))
        .arg("--out")
        .arg(&sheet)
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let png = std::fs::read(&sheet).unwrap();
    assert!(png.starts_with(b"\x89PNG") && png.len() > 10_000, "{} bytes", png.len());
    let o = Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(["render", "--env-cmd", &env_cmd, "--learner"])
        .arg(whole.join("learner.bin"))
        .arg("--out")
        .arg(&sheet)
        .output()
        .unwrap();
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(
        !o.status.success() && err.contains(r#"must say `"render": true` in its hello"#),
        "{err}"
    );

    // Killed after its fifth record, then rerun: the same records as the uninterrupted run.
    let killed = dir.join("killed");
    let mut child = run_command(&config, &killed).spawn().unwrap();
    while common::records(&killed).len() < 5 && child.try_wait().unwrap().is_none() {
        std::thread::sleep(Duration::from_millis(5));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    let before = common::records(&killed);
    assert!(
        (5..16).contains(&before.len()),
        "killed midway: {} records",
        before.len()
    );
    let o = run_command(&config, &killed).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(
        common::records(&killed),
        all,
        "records after the kill and rerun, wall times aside"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_env_program_that_fails_mid_run_stops_it_with_the_step_and_keeps_the_records() {
    let Some(python) = python_or_skip("the failing env run") else {
        return;
    };
    let dir = common::temp_dir("gym", "dies");
    let config = cartpole_config(&dir, &python);
    // The env serves 300 requests, then crashes with a traceback (a shell loop passes them on
    // one at a time; `head` would hold them in its buffer).
    let mut c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&config).unwrap()).unwrap();
    let cmd = c["env"]["cmd"].as_str().unwrap().to_string();
    c["env"]["cmd"] = format!(
        "n=0; while [ $n -lt 300 ] && read -r l; do n=$((n+1)); printf '%s\\n' \"$l\"; done | {cmd}; \
         echo 'Traceback: the env died' >&2; exit 1"
    )
    .into();
    // Episodes of at most 50 steps: several iterations fit in 300 requests.
    c["loop"]["max_episode_steps"] = 50.into();
    std::fs::write(&config, c.to_string()).unwrap();
    let out = dir.join("run");
    let o = run_command(&config, &out).output().unwrap();
    assert!(!o.status.success());
    let err = String::from_utf8_lossy(&o.stderr);
    assert!(err.contains("reset(seed "), "names the request: {err}");
    assert!(
        err.contains("exited without answering") || err.contains("stopped reading its stdin"),
        "{err}"
    );
    assert!(err.contains("Traceback: the env died"), "quotes its stderr: {err}");
    let kept = common::records(&out);
    assert!(!kept.is_empty(), "the iterations before the crash are kept");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn compact_observations_and_batched_labels_give_the_records_of_lists_asked_one_at_a_time() {
    let Some(python) = python_or_skip("the compact run") else {
        return;
    };
    let dir = common::temp_dir("gym", "compact");
    let config = cartpole_config(&dir, &python);
    let plain = dir.join("plain");
    let o = run_command(&config, &plain).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // The env sends base64 float32 arrays; the expert gets each iteration's 4 picks in one line,
    // as base64 arrays, without the learner's `obs`.
    let mut c: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&config).unwrap()).unwrap();
    c["env"]["cmd"] = format!("{} --compact", c["env"]["cmd"].as_str().unwrap()).into();
    c["expert"]["batch"] = true.into();
    c["expert"]["encoding"] = "compact".into();
    c["expert"]["send_obs"] = false.into();
    std::fs::write(&config, c.to_string()).unwrap();
    let compact = dir.join("compact");
    let o = run_command(&config, &compact).output().unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    assert_eq!(common::records(&compact), common::records(&plain));
    assert_eq!(
        std::fs::read_to_string(compact.join("queries.jsonl")).unwrap(),
        std::fs::read_to_string(plain.join("queries.jsonl")).unwrap()
    );
    std::fs::remove_dir_all(&dir).unwrap();
}
