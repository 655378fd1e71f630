//! What the xtask integration tests that run whole runs share: fresh folders, `cargo xtask run` commands, records without wall times.

use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};

/// A fresh, empty folder for test `test`'s case `name`, unique to this process.
pub fn temp_dir(test: &str, name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qe-xtask-{test}-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// `cargo xtask run` of `config` with `seed` into `out`, checkpointing after every iteration;
/// stdout dropped, stderr kept.
pub fn run_command(config: &Path, out: &Path, seed: u64) -> Command {
    let mut c = Command::new(env!("CARGO_BIN_EXE_xtask"));
    c.args(["run", "--seed", &seed.to_string(), "--checkpoint-secs", "0", "--config"])
        .arg(config)
        .arg("--out")
        .arg(out)
        .stdout(Stdio::null())
        .stderr(Stdio::piped());
    c
}

/// A run's records without their wall times, line by line.
pub fn records(dir: &Path) -> Vec<String> {
    std::fs::read_to_string(dir.join("records.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| l.split(",\"wall_seconds\"").next().unwrap().to_string())
        .collect()
}
