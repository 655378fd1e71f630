//! Nothing computed is lost: runs killed with SIGKILL at random points and rerun, and shards run
//! at once on one results folder (some killed midway), write what one uninterrupted process
//! writes.

mod common;

use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};
use std::time::Duration;

fn xtask() -> Command {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
}

fn output(mut c: Command) -> Output {
    c.output().expect("the xtask binary runs")
}

/// A seeded xorshift, so the kill points are the same on every run of the test.
struct Draws(u64);

impl Draws {
    fn below(&mut self, n: u64) -> u64 {
        self.0 ^= self.0 << 13;
        self.0 ^= self.0 >> 7;
        self.0 ^= self.0 << 17;
        self.0 % n
    }
}

/// A whole run config of PointMass: small, and with many iterations to kill.
fn point_mass_config(dir: &Path) -> PathBuf {
    let path = dir.join("point-mass.json");
    let config = serde_json::json!({
        "label": "crash test",
        "env": "point-mass",
        "selector": {"name": "uniform"},
        "score_with": {"name": "qbc"},
        "loop": {"iterations": 40, "budget": {"kind": "constant", "per_iteration": 2}, "eval_episodes": 2, "eval_every": 4},
        "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [16, 16]}, "head": {"kind": "categorical", "classes": 4},
                    "training": {"max_steps": 5}}
    });
    std::fs::write(&path, serde_json::to_string_pretty(&config).unwrap()).unwrap();
    path
}

/// `cargo xtask run` of `config` into `out`, seed 3.
fn run_command(config: &Path, out: &Path) -> Command {
    common::run_command(config, out, 3)
}

/// The two tests spawn many processes; one at a time keeps each one's timing its own.
static ONE_AT_A_TIME: std::sync::Mutex<()> = std::sync::Mutex::new(());

#[test]
fn runs_killed_at_random_points_and_rerun_write_what_an_uninterrupted_run_writes() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let kills: u64 = if std::env::var_os("QE_SLOW_TESTS").is_some() {
        50
    } else {
        12
    };
    let dir = common::temp_dir("crash", "kill");
    let config = point_mass_config(&dir);
    let whole = dir.join("whole");
    let o = output(run_command(&config, &whole));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let total = common::records(&whole).len() as u64;

    // Each kill lands while the run writes: once its records reach a random later line, after a
    // random few hundred microseconds more (inside an iteration, a record or a checkpoint). A
    // round kills one run folder until the run is done, then checks it; rounds go on until
    // `kills` kills have landed.
    let mut draws = Draws(0x9E37_79B9_7F4A_7C15);
    let (mut landed, mut round) = (0, 0);
    while landed < kills {
        assert!(round < 4 * kills, "kills do not land: {landed} in {round} rounds");
        let killed = dir.join(format!("killed-{round}"));
        for spawned in 0.. {
            assert!(
                spawned <= 2 * total,
                "round {round}: the run does not progress between kills"
            );
            let done = common::records(&killed).len() as u64;
            if done >= total {
                break;
            }
            // At least one more record before the kill, so that every round ends.
            let target = done + 1 + draws.below(total - done);
            let mut child = run_command(&config, &killed).spawn().unwrap();
            while (common::records(&killed).len() as u64) < target && child.try_wait().unwrap().is_none() {
                std::thread::sleep(Duration::from_micros(200));
            }
            std::thread::sleep(Duration::from_micros(draws.below(800)));
            let _ = child.kill(); // SIGKILL; the run may have finished already
            landed += u64::from(!child.wait().unwrap().success());
            assert!(
                common::records(&whole).starts_with(&common::records(&killed)),
                "after a kill the records are a prefix of the uninterrupted run's"
            );
        }
        let o = output(run_command(&config, &killed));
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        assert_eq!(
            common::records(&killed),
            common::records(&whole),
            "round {round}: records, wall times aside"
        );
        let queries = |d: &Path| std::fs::read_to_string(d.join("queries.jsonl")).unwrap();
        assert_eq!(
            queries(&killed),
            queries(&whole),
            "round {round}: every query once, in order"
        );
        let left: Vec<_> = std::fs::read_dir(&killed)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
            .filter(|n| n.contains("unreadable") || n.contains(".tmp-"))
            .collect();
        assert!(left.is_empty(), "round {round}: left behind {left:?}");
        round += 1;
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

fn quick(out: &Path, more: &[&str]) -> Command {
    let mut c = xtask();
    c.args([
        "reproduce-figures",
        "--quick",
        "--figure",
        "lunar-lander",
        "--jobs",
        "1",
        "--out",
    ])
    .arg(out)
    .args(more)
    .stdout(Stdio::null())
    .stderr(Stdio::piped());
    c
}

fn run_records(out: &Path) -> Vec<(String, Vec<String>)> {
    let runs = out.join("runs/lunar-lander");
    let mut all = Vec::new();
    for method in std::fs::read_dir(&runs).unwrap() {
        let method = method.unwrap().path();
        let name = method.file_name().unwrap().to_string_lossy().to_string();
        all.push((name, common::records(&method.join("seed-0"))));
    }
    all.sort();
    all
}

/// The report, without what depends on how long things took: the lines that state wall or
/// compute times, and the wall-time column of the endings table.
fn report_without_times(out: &Path) -> String {
    std::fs::read_to_string(out.join("REPRODUCTION.md"))
        .unwrap()
        .lines()
        .filter(|l| !l.contains("wall time") && !l.contains("compute time") && !l.contains("ran at commit"))
        .map(|l| match l.strip_suffix(" s |").and_then(|r| r.rsplit_once("| ")) {
            Some((rest, seconds)) if seconds.chars().all(|c| c.is_ascii_digit()) => format!("{rest}|"),
            _ => l.to_string(),
        })
        .collect::<Vec<_>>()
        .join("\n")
}

/// Fails naming the first method and line where two results differ (not the whole records).
fn assert_same_runs(got: &[(String, Vec<String>)], want: &[(String, Vec<String>)]) {
    let names = |r: &[(String, Vec<String>)]| r.iter().map(|(m, _)| m.clone()).collect::<Vec<_>>();
    assert_eq!(names(got), names(want), "the methods run");
    for ((method, a), (_, b)) in got.iter().zip(want) {
        if let Some(k) = (0..a.len().max(b.len())).find(|&k| a.get(k) != b.get(k)) {
            panic!(
                "{method}: {} records against {}; first difference at line {}:\n  got  {:?}\n  want {:?}",
                a.len(),
                b.len(),
                k + 1,
                a.get(k),
                b.get(k)
            );
        }
    }
}

#[test]
fn shards_run_at_once_on_one_folder_some_killed_write_what_one_process_writes() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = common::temp_dir("crash", "shards");
    let single = dir.join("single");
    let o = output(quick(&single, &[]));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    // Eight processes at once on one folder: four shards, each started twice (an array task
    // resubmitted while its first attempt still runs); two of them are killed midway.
    let shared = dir.join("shared");
    let shards = ["1/4", "2/4", "3/4", "4/4", "1/4", "2/4", "3/4", "4/4"];
    let mut children: Vec<_> = shards
        .iter()
        .map(|s| quick(&shared, &["--shard", s]).spawn().unwrap())
        .collect();
    std::thread::sleep(Duration::from_millis(1500));
    let _ = children[1].kill();
    let _ = children[6].kill();
    for mut c in children {
        let _ = c.wait().unwrap();
    }
    // Rerun every shard (what a resubmitted array does), then merge.
    for s in &shards[..4] {
        let o = output(quick(&shared, &["--shard", s]));
        assert!(o.status.success(), "shard {s}: {}", String::from_utf8_lossy(&o.stderr));
    }
    let o = output(quick(&shared, &[]));
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{e}");
    assert!(e.contains("9 finished already, 0 to do"), "{e}");
    assert_same_runs(&run_records(&shared), &run_records(&single));
    assert_eq!(
        report_without_times(&shared),
        report_without_times(&single),
        "the merged report is the single process's, times aside"
    );
    for panel in ["reward", "reward-zoom"] {
        let svg = |out: &Path| std::fs::read(out.join(format!("figures/lunar-lander-{panel}.svg"))).unwrap();
        assert!(svg(&shared) == svg(&single), "the {panel} figure differs");
    }
    assert_eq!(
        std::fs::read_to_string(shared.join("expert/lunar-lander.json")).unwrap(),
        std::fs::read_to_string(single.join("expert/lunar-lander.json")).unwrap()
    );
    let invocations = std::fs::read_dir(shared.join("invocations")).unwrap().count();
    assert!(
        invocations >= 4,
        "one file per invocation that ran something: {invocations}"
    );
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn an_invocation_killed_before_any_of_its_runs_finished_still_names_its_commit() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let out = common::temp_dir("crash", "invocation");
    // One FetchPush uncertainty run (shard 4 of the quick figure's 8 jobs): 200 iterations,
    // each with a committee, so it is killed well before it ends.
    let mut child = xtask()
        .args([
            "reproduce-figures",
            "--quick",
            "--figure",
            "fetch-push",
            "--shard",
            "4/8",
            "--jobs",
            "1",
            "--out",
        ])
        .arg(&out)
        .stdout(Stdio::null())
        .stderr(Stdio::null())
        .spawn()
        .unwrap();
    let run = out.join("runs/fetch-push/uncertainty/seed-0");
    let started = std::time::Instant::now();
    // The runner creates `records.jsonl` empty before its first iteration: wait for a record.
    let records = run.join("records.jsonl");
    while std::fs::metadata(&records).map_or(true, |m| m.len() == 0) {
        assert!(
            started.elapsed() < Duration::from_secs(300),
            "the run never wrote a record"
        );
        std::thread::sleep(Duration::from_millis(20));
    }
    child.kill().unwrap();
    child.wait().unwrap();
    assert!(
        !run.join("done.json").exists(),
        "the run was to be killed before it finished"
    );

    let files: Vec<_> = std::fs::read_dir(out.join("invocations"))
        .unwrap()
        .map(|e| e.unwrap().path())
        .collect();
    assert_eq!(files.len(), 1, "{files:?}");
    let line: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(&files[0]).unwrap()).unwrap();
    assert_eq!(line["shard"], "4/8");
    assert_eq!(line["figures"], serde_json::json!(["fetch-push"]));
    let commit = line["commit"].as_str().unwrap_or_default();
    assert!(!commit.is_empty(), "{line}");
    std::fs::remove_dir_all(&out).unwrap();
}

/// The complete lines of a run's records (a full disk may leave the last one cut short), wall
/// times aside.
fn complete_records(dir: &Path) -> Vec<String> {
    let text = std::fs::read_to_string(dir.join("records.jsonl")).unwrap_or_default();
    text.split_inclusive('\n')
        .filter(|l| l.ends_with('\n'))
        .map(|l| l.split(",\"wall_seconds\"").next().unwrap().to_string())
        .collect()
}

/// After a run into `out` was stopped (`what` says how): the records it left are a prefix of the
/// uninterrupted run `whole`'s, and a rerun finishes with the same records, no torn checkpoint
/// reported and no temporary file left.
fn rerun_finishes_what_was_stopped(config: &Path, out: &Path, whole: &Path, what: &str) {
    assert!(
        complete_records(whole).starts_with(&complete_records(out)),
        "{what}: the records written are the uninterrupted run's"
    );
    let o = output(run_command(config, out));
    let e = String::from_utf8_lossy(&o.stderr).to_string();
    assert!(o.status.success(), "{what}, rerun: {e}");
    assert!(!e.contains("unreadable"), "{what}: a checkpoint was torn: {e}");
    assert_eq!(common::records(out), common::records(whole), "{what}, rerun: records");
    let left: Vec<_> = std::fs::read_dir(out)
        .unwrap()
        .map(|e| e.unwrap().file_name().to_string_lossy().to_string())
        .filter(|n| n.contains(".tmp-"))
        .collect();
    assert!(left.is_empty(), "{what}: left behind {left:?}");
}

/// The bytes an uninterrupted run of the PointMass config (`config`, written by
/// [`point_mass_config`]) writes, found by bisection: the smallest disk it fits on (runs differ
/// only in their wall times, a few bytes of the records). Found once per test binary: every
/// test that asks writes the same config.
fn bytes_a_run_writes(config: &Path, dir: &Path) -> u64 {
    static TOTAL: std::sync::OnceLock<u64> = std::sync::OnceLock::new();
    *TOTAL.get_or_init(|| bisect_bytes_written(config, dir))
}

fn bisect_bytes_written(config: &Path, dir: &Path) -> u64 {
    let fits = |bytes: u64| {
        let out = dir.join(format!("probe-{bytes}"));
        let ok = run_on_a_disk_of(config, &out, bytes).status.success();
        std::fs::remove_dir_all(&out).unwrap();
        ok
    };
    let (mut small, mut large) = (0u64, 1u64 << 26);
    assert!(fits(large), "the run fits on 64 MiB");
    while large - small > 1 {
        let mid = (small + large) / 2;
        if fits(mid) { large = mid } else { small = mid }
    }
    assert!(large > 50_000, "the run writes checkpoints: {large} bytes");
    large
}

/// Byte counts at which to stop a run of `whole`'s config that writes `total` bytes: inside its
/// config, its first record, its first checkpoint (the learner, then `checkpoint.bin`, which holds
/// the config and so has more than 200 bytes), the final learner and `done.json` (the last file
/// written), and `random` more drawn from `draws`.
fn stop_points(whole: &Path, total: u64, random: usize, draws: &mut Draws) -> Vec<u64> {
    let size = |name: &str| std::fs::metadata(whole.join(name)).unwrap().len();
    let (config, done, learner) = (size("config.json"), size("done.json"), size("learner.bin"));
    let first_record = std::fs::read_to_string(whole.join("records.jsonl"))
        .unwrap()
        .lines()
        .next()
        .unwrap()
        .len() as u64
        + 1;
    let first_checkpoint = config + first_record + learner;
    let mut points = vec![
        0,
        config / 2,
        config + first_record / 2,
        config + first_record + learner / 2,
        first_checkpoint + 200,
        total - done / 2,
        total - done - learner / 2,
    ];
    points.extend((0..random).map(|_| draws.below(total - done - learner)));
    points
}

/// Runs the PointMass config into `out` with the disk full after `bytes` bytes.
fn run_on_a_disk_of(config: &Path, out: &Path, bytes: u64) -> Output {
    let mut c = run_command(config, out);
    c.env("QE_TEST_DISK_FULL_AFTER_BYTES", bytes.to_string());
    output(c)
}

#[test]
fn a_full_disk_at_any_write_stops_the_run_with_one_line_naming_the_file_and_loses_nothing() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = common::temp_dir("crash", "disk-full");
    let config = point_mass_config(&dir);
    let whole = dir.join("whole");
    let o = output(run_command(&config, &whole));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));

    let total = bytes_a_run_writes(&config, &dir);
    let sizes = stop_points(&whole, total, 12, &mut Draws(0x2545_F491_4F6C_DD1D));
    for bytes in sizes {
        let out = dir.join(format!("full-at-{bytes}"));
        let o = run_on_a_disk_of(&config, &out, bytes);
        let e = String::from_utf8_lossy(&o.stderr).to_string();
        assert!(!o.status.success(), "disk of {bytes} bytes: the run cannot finish");
        assert_eq!(e.lines().count(), 1, "disk of {bytes} bytes: one line\n{e}");
        assert!(
            e.starts_with("error: cannot ")
                && e.contains(out.to_str().unwrap())
                && e.contains("no space left on device"),
            "disk of {bytes} bytes: the error names the file and the cause: {e}"
        );
        rerun_finishes_what_was_stopped(&config, &out, &whole, &format!("disk of {bytes} bytes"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn runs_stopped_inside_every_kind_of_write_and_rerun_write_what_an_uninterrupted_run_writes() {
    let _one = ONE_AT_A_TIME.lock().unwrap_or_else(|e| e.into_inner());
    let dir = common::temp_dir("crash", "inside-writes");
    let config = point_mass_config(&dir);
    let whole = dir.join("whole");
    let o = output(run_command(&config, &whole));
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let total = bytes_a_run_writes(&config, &dir);
    let random = if std::env::var_os("QE_SLOW_TESTS").is_some() {
        43
    } else {
        13
    };
    for bytes in stop_points(&whole, total, random, &mut Draws(0x5851_F42D_4C95_7F2D)) {
        let out = dir.join(format!("stopped-at-{bytes}"));
        let mut c = run_command(&config, &out);
        c.env("QE_TEST_CRASH_AFTER_BYTES", bytes.to_string());
        let o = output(c);
        assert_eq!(
            o.status.code(),
            Some(86),
            "stopped at byte {bytes}: {}",
            String::from_utf8_lossy(&o.stderr)
        );
        rerun_finishes_what_was_stopped(&config, &out, &whole, &format!("stopped at byte {bytes}"));
    }
    std::fs::remove_dir_all(&dir).unwrap();
}
