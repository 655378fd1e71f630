//! The results folder and everything in it, in one place:
//!
//! ```text
//! <out>/
//!   invocations/<start>-<pid>.json   one file per invocation of reproduce-figures (shards that
//!                                    run at once each write their own)
//!   expert/<figure>.json             the figure's expert baseline
//!   runs/<figure>/<method>/seed-<s>/ one run (see RunDir)
//! ```
//!
//! and a run folder:
//!
//! ```text
//!   config.json          the merged, checked run config as run (its label as it was then:
//!                        a method renamed since keeps its runs)
//!   lock                 held (flock) by the process running it; free when that process ends
//!   records.jsonl        one IterationRecord per line, its run's id first ("run":
//!                        "<figure>/<method>/seed-<s>"), appended and flushed per iteration
//!   queries.jsonl        one line per expert query (number, iteration, driver, answer, state),
//!                        appended per iteration, rewritten from the checkpoint on a resume
//!   checkpoint.bin       while unfinished: loop counters and labelled set (see checkpoint.rs)
//!   learner-<i>.bin      while unfinished: the learner the checkpoint names
//!   policy.safetensors   at the end: the final policy's weights, for PyTorch or numpy
//!                        (`python/rebuild_policy.py`), with policy.json, its NetConfig
//!   labels.npz           at the end: the labelled set (obs, actions, iteration, driver)
//!   done.json            at the end: the run's Summary
//!   learner.bin          at the end: the final policy, for an exact resume or evaluation
//! ```

use std::path::{Path, PathBuf};

use anyhow::Context;
use il_core::IterationRecord;
use il_nets::NetLearner;
use serde::{Deserialize, Serialize};

use crate::files::{read_json, write_atomically, write_json};

/// A results folder.
#[derive(Clone, Debug)]
pub struct Results {
    root: PathBuf,
}

impl Results {
    /// The results folder at `root`.
    pub fn new(root: PathBuf) -> Results {
        Results { root }
    }

    /// Where it is.
    pub fn root(&self) -> &Path {
        &self.root
    }

    /// The folder of one run.
    pub fn run_dir(&self, figure: &str, method: &str, seed: u64) -> RunDir {
        RunDir::new(
            self.root
                .join("runs")
                .join(figure)
                .join(method)
                .join(format!("seed-{seed}")),
        )
    }

    /// The expert baseline file of a figure.
    pub fn expert_path(&self, figure: &str) -> PathBuf {
        self.root.join("expert").join(format!("{figure}.json"))
    }

    /// Reads the expert baseline of a figure.
    pub fn read_baseline(&self, figure: &str) -> anyhow::Result<ExpertBaseline> {
        read_json(&self.expert_path(figure))
    }

    /// Writes the expert baseline of a figure.
    pub fn write_baseline(&self, figure: &str, baseline: &ExpertBaseline) -> anyhow::Result<()> {
        let path = self.expert_path(figure);
        let dir = path.parent().unwrap_or(&self.root);
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
        write_json(&path, baseline)
    }

    fn invocations_dir(&self) -> PathBuf {
        self.root.join("invocations")
    }

    /// Writes `invocation` into its own file (rewritten as it goes), so that shards running at
    /// the same time never write the same file.
    pub fn log_invocation(&self, invocation: &Invocation) -> anyhow::Result<()> {
        let dir = self.invocations_dir();
        std::fs::create_dir_all(&dir).with_context(|| format!("cannot create {}", dir.display()))?;
        let name = format!("{}-{}.json", invocation.started_unix, invocation.pid);
        write_json(&dir.join(name), invocation)
    }

    /// The invocations that made these results (those that ran something), oldest first; the
    /// `invocations.jsonl` of older builds is read too.
    pub fn invocations(&self) -> Vec<Invocation> {
        let mut all: Vec<Invocation> = std::fs::read_dir(self.invocations_dir())
            .into_iter()
            .flatten()
            .filter_map(|e| read_json::<Invocation>(&e.ok()?.path()).ok())
            .collect();
        all.extend(
            std::fs::read_to_string(self.root.join("invocations.jsonl"))
                .unwrap_or_default()
                .lines()
                .filter_map(|l| serde_json::from_str::<Invocation>(l).ok()),
        );
        all.sort_by_key(|i| (i.started_unix, i.pid));
        all.into_iter().filter(|i| i.runs > 0).collect()
    }
}

/// The expert baseline of a figure, measured by this code.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ExpertBaseline {
    /// Episodes run.
    pub episodes: usize,
    /// Mean return.
    pub mean_return: f64,
    /// Half-width of its 95% interval.
    pub return_ci: f64,
    /// Success rate, for envs with a success flag.
    pub success_rate: Option<f64>,
    /// Mean episode length.
    pub mean_length: f64,
    /// The revisions of the registered tasks its env and expert came from (see
    /// `RunConfig::revisions`): a baseline of other revisions is measured again.
    #[serde(default, skip_serializing_if = "std::collections::BTreeMap::is_empty")]
    pub revisions: std::collections::BTreeMap<String, u32>,
}

impl ExpertBaseline {
    /// Whether it was measured with these task revisions (one written before revisions were
    /// recorded was measured with `FIRST_REVISION` of each task, as a run folder's config).
    pub fn is_of(&self, revisions: &std::collections::BTreeMap<String, u32>) -> bool {
        if self.revisions.is_empty() {
            revisions.values().all(|&r| r == crate::experiment::FIRST_REVISION)
        } else {
            self.revisions == *revisions
        }
    }
}

/// One invocation of `reproduce-figures` on a results folder.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Invocation {
    /// When it started, seconds since the Unix epoch (identifies it).
    pub started_unix: u64,
    /// Wall seconds it ran (up to its last finished run, if it was killed).
    pub elapsed_seconds: f64,
    /// Runs at a time.
    pub workers: usize,
    /// Runs it started (finished ones are skipped).
    pub runs: usize,
    /// Runs that failed.
    pub failed: usize,
    /// Its `--shard`, if any.
    pub shard: Option<String>,
    /// Its process id (with `started_unix`, it names the invocation's file).
    #[serde(default)]
    pub pid: u32,
    /// The commit its code was built from (`-dirty` with uncommitted changes outside `docs/` and
    /// `results/`).
    #[serde(default)]
    pub commit: Option<String>,
    /// The figures of the runs it started (empty in files of older builds: see
    /// [`Invocation::ran_any_of`]).
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub figures: Vec<String>,
}

impl Invocation {
    /// Whether it ran runs of one of `figures`; `None` for an invocation of an older build, which
    /// did not record its figures.
    pub fn ran_any_of(&self, figures: &[&str]) -> Option<bool> {
        if self.figures.is_empty() {
            return None;
        }
        Some(self.figures.iter().any(|f| figures.contains(&f.as_str())))
    }
}

/// What `done.json` says about a finished run.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    /// The run config's label.
    pub label: String,
    /// The seed.
    pub seed: u64,
    /// Iterations run.
    pub iterations: usize,
    /// Expert queries made.
    pub total_queries: u64,
    /// Wall seconds of the run, resumes included.
    pub wall_seconds: f64,
    /// The last evaluation's mean return.
    pub final_eval_return: Option<f64>,
    /// The last evaluation's success rate.
    pub final_eval_success: Option<f64>,
    /// When the run finished, seconds since the Unix epoch (absent in runs of older builds; a
    /// file's own time does not survive a git clone).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub finished_unix: Option<f64>,
}

/// One run's folder.
#[derive(Clone, Debug)]
pub struct RunDir {
    dir: PathBuf,
}

impl RunDir {
    /// The run folder at `dir`.
    pub fn new(dir: PathBuf) -> RunDir {
        RunDir { dir }
    }

    /// Where it is.
    pub fn path(&self) -> &Path {
        &self.dir
    }

    /// Takes the run's lock, or says which process holds it. The lock is an flock on the
    /// folder's `lock` file: the operating system releases it when its process ends, however it
    /// ends, so a run whose process was killed is taken over by the next one that asks.
    pub fn try_lock(&self) -> anyhow::Result<Result<RunLock, String>> {
        std::fs::create_dir_all(&self.dir).with_context(|| format!("cannot create {}", self.dir.display()))?;
        let path = self.dir.join("lock");
        let mut file = std::fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(&path)
            .with_context(|| format!("cannot open {}", path.display()))?;
        match file.try_lock() {
            Ok(()) => {
                use std::io::{Seek, Write};
                let me = format!("pid {}\n", std::process::id());
                file.set_len(0)
                    .and_then(|()| file.rewind())
                    .and_then(|()| file.write_all(me.as_bytes()))
                    .with_context(|| format!("cannot write {}", path.display()))?;
                Ok(Ok(RunLock { _file: file }))
            }
            Err(std::fs::TryLockError::WouldBlock) => {
                let holder = std::fs::read_to_string(&path).unwrap_or_default();
                Ok(Err(format!(
                    "{} is being run by another process ({})",
                    self.dir.display(),
                    holder.trim()
                )))
            }
            Err(std::fs::TryLockError::Error(e)) => Err(e).with_context(|| format!("cannot lock {}", path.display())),
        }
    }

    /// Removes the temporary files a killed writer left in the folder. Call it holding the
    /// run's lock: no other process writes there then.
    pub fn remove_stale_temporaries(&self, _lock: &RunLock) -> anyhow::Result<()> {
        let entries = std::fs::read_dir(&self.dir).with_context(|| format!("cannot read {}", self.dir.display()))?;
        for entry in entries {
            let entry = entry?;
            if entry.file_name().to_string_lossy().contains(".tmp-") {
                let _ = std::fs::remove_file(entry.path());
            }
        }
        Ok(())
    }

    /// `config.json`.
    pub fn config_path(&self) -> PathBuf {
        self.dir.join("config.json")
    }

    /// `records.jsonl`.
    pub fn records_path(&self) -> PathBuf {
        self.dir.join("records.jsonl")
    }

    /// `queries.jsonl`, one line per expert query (see queries.rs).
    pub fn queries_path(&self) -> PathBuf {
        self.dir.join("queries.jsonl")
    }

    /// `checkpoint.bin`.
    pub fn checkpoint_path(&self) -> PathBuf {
        self.dir.join("checkpoint.bin")
    }

    /// The learner file a checkpoint of iteration `iteration` names.
    pub fn checkpoint_learner_name(iteration: usize) -> String {
        format!("learner-{iteration}.bin")
    }

    /// `done.json`, written when the run has finished.
    pub fn done_path(&self) -> PathBuf {
        self.dir.join("done.json")
    }

    /// `learner.bin`, the final policy.
    pub fn final_learner_path(&self) -> PathBuf {
        self.dir.join("learner.bin")
    }

    /// Whether `config.json` holds a run of `config`, task revisions included (see
    /// `RunConfig::from_written`), whatever its label (`RunConfig::same_run_as`).
    pub fn holds_config(&self, config: &crate::experiment::RunConfig) -> bool {
        std::fs::read_to_string(self.config_path())
            .ok()
            .and_then(|text| crate::experiment::RunConfig::from_written(&text))
            .is_some_and(|written| written.same_run_as(config))
    }

    /// Whether the run has finished.
    pub fn is_done(&self) -> bool {
        self.done_path().is_file()
    }

    /// The finished run's summary.
    pub fn summary(&self) -> anyhow::Result<Summary> {
        read_json(&self.done_path()).with_context(|| format!("run {} has not finished", self.dir.display()))
    }

    /// Marks the run finished: the final learner, then `done.json`, then no checkpoints.
    pub fn finish(&self, learner: &NetLearner, summary: &Summary) -> anyhow::Result<()> {
        save_learner(learner, &self.final_learner_path())?;
        write_json(&self.done_path(), summary)?;
        self.remove_checkpoints(None)
    }

    /// Removes the checkpoint files but the learner file `keep` (and so `checkpoint.bin` too when
    /// `keep` is `None`).
    pub fn remove_checkpoints(&self, keep: Option<&str>) -> anyhow::Result<()> {
        if keep.is_none() {
            let _ = std::fs::remove_file(self.checkpoint_path());
        }
        let entries = std::fs::read_dir(&self.dir).with_context(|| format!("cannot read {}", self.dir.display()))?;
        for entry in entries {
            let name = entry?.file_name();
            let name = name.to_string_lossy();
            if name.starts_with("learner-") && name.ends_with(".bin") && Some(name.as_ref()) != keep {
                let _ = std::fs::remove_file(self.dir.join(name.as_ref()));
            }
        }
        Ok(())
    }

    /// The run's records (complete lines only; a line cut short by a kill is dropped).
    pub fn records(&self) -> anyhow::Result<Vec<IterationRecord>> {
        Ok(self.record_lines()?.into_iter().map(|(r, _)| r).collect())
    }

    /// The records with their lines as written (a parsed float is not always re-printed the
    /// same, so a resume copies kept lines verbatim).
    pub fn record_lines(&self) -> anyhow::Result<Vec<(IterationRecord, String)>> {
        let path = self.records_path();
        let text = match std::fs::read_to_string(&path) {
            Ok(t) => t,
            Err(e) if e.kind() == std::io::ErrorKind::NotFound => return Ok(Vec::new()),
            Err(e) => return Err(e).with_context(|| format!("cannot read {}", path.display())),
        };
        let mut records = Vec::new();
        for line in text.split_inclusive('\n') {
            if !line.ends_with('\n') {
                break;
            }
            let r: IterationRecord = serde_json::from_str(line.trim_end())
                .with_context(|| format!("{}: line {} is not a record", path.display(), records.len() + 1))?;
            records.push((r, line.to_string()));
        }
        Ok(records)
    }
}

/// A run's lock, held until dropped.
#[derive(Debug)]
pub struct RunLock {
    _file: std::fs::File,
}

/// Saves `learner` at `path`, atomically.
pub fn save_learner(learner: &NetLearner, path: &Path) -> anyhow::Result<()> {
    write_atomically(path, &learner.to_bytes()?)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::collections::BTreeMap;

    #[test]
    fn an_expert_baseline_is_of_the_revisions_it_was_measured_with_and_an_unrecorded_one_of_revision_1() {
        let measured = |revisions: &[(&str, u32)]| ExpertBaseline {
            episodes: 10,
            mean_return: 1.0,
            return_ci: 0.1,
            success_rate: None,
            mean_length: 5.0,
            revisions: revisions.iter().map(|&(t, r)| (t.to_string(), r)).collect(),
        };
        let now = BTreeMap::from([("lunar-lander".to_string(), 2)]);
        assert!(measured(&[("lunar-lander", 2)]).is_of(&now));
        assert!(!measured(&[("lunar-lander", 1)]).is_of(&now));
        assert!(!measured(&[]).is_of(&now), "written before revisions: revision 1");
        assert!(measured(&[]).is_of(&BTreeMap::from([("invaders".to_string(), 1)])));
        // Read from a file of the old format.
        let old: ExpertBaseline =
            serde_json::from_str(r#"{"episodes": 3, "mean_return": 1, "return_ci": 0, "mean_length": 2}"#).unwrap();
        assert!(old.revisions.is_empty());
    }

    #[test]
    fn an_invocation_counts_for_the_figures_it_ran_and_one_of_an_older_build_is_unattributed() {
        let new = Invocation {
            started_unix: 1000,
            elapsed_seconds: 100.0,
            workers: 1,
            runs: 1,
            failed: 0,
            shard: Some("3/26".into()),
            pid: 7,
            commit: None,
            figures: vec!["fetch-pick-and-place".into()],
        };
        assert_eq!(new.ran_any_of(&["lunar-lander", "fetch-pick-and-place"]), Some(true));
        assert_eq!(new.ran_any_of(&["lunar-lander"]), Some(false));
        // A file of an older build, without figures.
        let old: Invocation = serde_json::from_str(
            r#"{"started_unix": 1000, "elapsed_seconds": 100, "workers": 1, "runs": 1, "failed": 0, "shard": null}"#,
        )
        .unwrap();
        assert_eq!(old.ran_any_of(&["lunar-lander"]), None);
    }

    #[test]
    fn a_finished_run_records_when_it_ended_and_one_of_an_older_build_reads_without() {
        let old: Summary = serde_json::from_str(
            r#"{"label": "DAgger", "seed": 0, "iterations": 3, "total_queries": 9, "wall_seconds": 2.0,
                "final_eval_return": 1.0, "final_eval_success": null}"#,
        )
        .unwrap();
        assert_eq!(old.finished_unix, None);
        let new = Summary {
            finished_unix: Some(1.8e9),
            ..old
        };
        let back: Summary = serde_json::from_str(&serde_json::to_string(&new).unwrap()).unwrap();
        assert_eq!(back.finished_unix, Some(1.8e9));
    }
}
