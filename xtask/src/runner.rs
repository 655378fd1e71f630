//! One seeded run of a checked run config in its own folder (see `results.rs` for what it
//! holds), with records written as they come, periodic checkpoints and an exact resume; also
//! `cargo xtask run`.
//!
//! A rerun of a finished run does nothing; a rerun of an unfinished one continues from its
//! checkpoint and writes what an uninterrupted run would have written (wall times aside).

use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use il_core::{IterationRecord, QeDagger, SeedStreams, Stream};
use il_nets::NetLearner;

use crate::checkpoint::{self, Header};
use crate::experiment::{CheckedRun, RunConfig};
use crate::files::{append, write_atomically};
use crate::results::{RunDir, Summary, save_learner};

/// Where a run stands, for progress bars.
#[derive(Clone, Copy, Debug)]
pub struct Progress {
    /// Share of the run done, from its iteration and query limits.
    pub fraction: f64,
    /// Iterations finished.
    pub iteration: usize,
    /// Queries so far.
    pub total_queries: u64,
    /// The latest evaluation's mean return.
    pub last_eval: Option<f64>,
}

/// The learner's weight seed for run seed `seed`.
pub fn learner_seed(seed: u64) -> u64 {
    SeedStreams::new(seed).seed(Stream::User(0), 0, 0)
}

/// Runs (or resumes, or skips if finished) seed `seed` of `run` in `dir`.
///
/// `checkpoint_every` is how often the checkpoint is rewritten; a kill loses at most that much
/// work. `on_progress` is called after every iteration, once its record is written; returning
/// `false` stops the run there as a kill would (no checkpoint), and `run` returns
/// [`Outcome::Stopped`]. A run another process is running (it holds the folder's lock) is left
/// to it: [`Outcome::Busy`]. A checkpoint that cannot be read (corrupt, cut short, from another
/// format) is reported by name and moved aside, and the run starts again from the beginning.
pub fn run(
    run: &CheckedRun,
    seed: u64,
    dir: &RunDir,
    checkpoint_every: Duration,
    eval_threads: usize,
    on_progress: &mut dyn FnMut(&Progress) -> bool,
) -> anyhow::Result<Outcome> {
    let path = dir.path();
    let lock = match dir.try_lock()? {
        Ok(lock) => lock,
        Err(holder) => return Ok(Outcome::Busy(holder)),
    };
    dir.remove_stale_temporaries(&lock)?;
    let config_json = serde_json::to_string_pretty(run.config())?;
    let config_path = dir.config_path();
    match std::fs::read_to_string(&config_path) {
        Ok(old) if !dir.holds_config(run.config()) => bail!("{}", different_config(path, &old, run.config())),
        Ok(_) => {}
        Err(_) => write_atomically(&config_path, config_json.as_bytes())?,
    }
    if dir.is_done() {
        return dir.summary().map(Outcome::Finished);
    }

    let mut parts = run.parts()?;
    warn_if_labels_may_not_fit(run, parts.env.as_mut(), seed, path)?;
    let checkpoint_path = dir.checkpoint_path();
    let resume = match read_checkpoint(dir, run.config()) {
        Ok(resume) => resume,
        Err(e) => {
            let aside = path.join("checkpoint.bin.unreadable");
            std::fs::rename(&checkpoint_path, &aside)
                .with_context(|| format!("cannot move {} aside", checkpoint_path.display()))?;
            eprintln!(
                "warning: {e:#}; moved it to {} and starting the run again from the beginning",
                aside.display()
            );
            None
        }
    };
    let (learner, resume) = match resume {
        Some((learner, state, labelled)) => (learner, Some((state, labelled))),
        None => (run.new_learner(learner_seed(seed)), None),
    };
    let done_iterations = resume.as_ref().map_or(0, |(s, _)| s.iteration);
    let mut lines = dir.record_lines()?;
    lines.retain(|(r, _)| r.iteration <= done_iterations);
    let text: String = lines.iter().map(|(_, line)| line.as_str()).collect();
    let records_path = dir.records_path();
    write_atomically(&records_path, text.as_bytes())?;

    let params = run.params();
    let run_id = run.run_id(seed);
    let mut dagger = QeDagger::new(params.clone(), seed, parts.env, parts.expert, learner, parts.selector);
    if let Some((state, labelled)) = resume {
        dagger = dagger.resume(state, labelled);
    }
    // Evaluation episodes on more threads, each with an env of its own (the records are the
    // same; learners whose evaluation draws random passes evaluate on one thread anyway).
    let extra = eval_threads.min(params.eval_episodes).saturating_sub(1);
    if extra > 0 {
        let envs = (0..extra)
            .map(|_| run.task().env())
            .collect::<anyhow::Result<Vec<_>>>()?;
        dagger = dagger.with_eval_envs(envs);
    }
    // The queries of the labels the run resumes with (none on a fresh start), then each
    // iteration's new ones: the same lines as an uninterrupted run writes.
    let queries_path = dir.queries_path();
    write_atomically(&queries_path, crate::queries::lines(dagger.labelled(), 0).as_bytes())?;
    let mut queries_out = std::fs::OpenOptions::new()
        .append(true)
        .open(&queries_path)
        .with_context(|| format!("cannot open {}", queries_path.display()))?;
    let mut out = std::fs::OpenOptions::new()
        .append(true)
        .open(&records_path)
        .with_context(|| format!("cannot open {}", records_path.display()))?;
    let mut last_checkpoint = Instant::now();
    let mut last_evaluated: Option<IterationRecord> = lines
        .into_iter()
        .rev()
        .map(|(r, _)| r)
        .find(|r| r.eval_mean_return.is_some());
    let limit_fraction = |r: &IterationRecord| {
        let by_iterations = r.iteration as f64 / params.iterations as f64;
        let by_queries = params.max_queries.map_or(0.0, |m| r.total_queries as f64 / m as f64);
        by_iterations.max(by_queries).min(1.0)
    };
    while !dagger.is_finished() {
        let asked_before = dagger.labelled().len();
        let record = dagger.iterate().with_context(|| format!("run {}", path.display()))?;
        let new_queries = crate::queries::lines(dagger.labelled(), asked_before);
        append(&mut queries_out, &queries_path, new_queries.as_bytes())?;
        append(&mut out, &records_path, record_line(&record, &run_id).as_bytes())?;
        let (fraction, iteration, total_queries) = (limit_fraction(&record), record.iteration, record.total_queries);
        if record.eval_mean_return.is_some() {
            last_evaluated = Some(record);
        }
        let go_on = on_progress(&Progress {
            fraction,
            iteration,
            total_queries,
            last_eval: last_evaluated.as_ref().and_then(|r| r.eval_mean_return),
        });
        if !go_on {
            return Ok(Outcome::Stopped);
        }
        if last_checkpoint.elapsed() >= checkpoint_every && !dagger.is_finished() {
            // The records the checkpoint covers reach the disk before it does.
            out.sync_data()
                .with_context(|| format!("cannot flush {}", records_path.display()))?;
            queries_out
                .sync_data()
                .with_context(|| format!("cannot flush {}", queries_path.display()))?;
            save_checkpoint(&dagger, &config_json, dir)?;
            last_checkpoint = Instant::now();
        }
    }

    let state = dagger.state();
    let summary = Summary {
        label: run.config().label.clone(),
        seed,
        iterations: state.iteration,
        total_queries: state.total_queries,
        wall_seconds: state.elapsed_seconds,
        final_eval_return: last_evaluated.as_ref().and_then(|r| r.eval_mean_return),
        final_eval_success: last_evaluated.as_ref().and_then(|r| r.eval_success_rate),
        // Whole microseconds: a 16-digit decimal, which serde_json reads back to the same f64
        // (a 17-digit one, as `as_secs_f64` can give, it may read one ulp off), so a finished
        // run's summary read from done.json equals the one it returned.
        finished_unix: std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .ok()
            .map(|d| d.as_micros() as f64 / 1e6),
    };
    out.sync_data()
        .with_context(|| format!("cannot flush {}", records_path.display()))?;
    queries_out
        .sync_data()
        .with_context(|| format!("cannot flush {}", queries_path.display()))?;
    crate::export::write_exports(dir.path(), dagger.learner(), dagger.labelled())?;
    dir.finish(dagger.learner(), &summary)?;
    Ok(Outcome::Finished(summary))
}

/// One line of `records.jsonl`: the record with the run's id first (`{"run":"lunar-lander/uniform/seed-0",...}`),
/// so that concatenated files stay readable; readers of records ignore the field.
fn record_line(record: &IterationRecord, run_id: &str) -> String {
    let line = record.to_json_line();
    let id = serde_json::to_string(run_id).expect("a string serialises");
    format!("{{\"run\":{id},{}\n", &line[1..])
}

/// How a call of [`run`] ended.
#[derive(Clone, Debug, PartialEq)]
pub enum Outcome {
    /// The run is finished (now or before).
    Finished(Summary),
    /// `on_progress` stopped it.
    Stopped,
    /// Another process holds the run's lock; the message says which.
    Busy(String),
}

/// Why the folder at `path`, whose `config.json` holds `old`, cannot take the run of `config`.
fn different_config(path: &Path, old: &str, config: &RunConfig) -> String {
    if let Some(old) = RunConfig::from_written(old)
        && old.revisions != config.revisions
        && (RunConfig {
            revisions: config.revisions.clone(),
            ..old.clone()
        }) == *config
    {
        return format!(
            "{} holds this run made with task revisions {} and this build's are {} (the env or expert changed \
             since): remove that folder to run it again, or give another --out",
            path.display(),
            serde_json::to_string(&old.revisions).unwrap_or_default(),
            serde_json::to_string(&config.revisions).unwrap_or_default()
        );
    }
    if let Some(earlier) = crate::experiment::made_by_an_earlier_learner(old) {
        return format!(
            "{} holds this learner's run made {earlier}: remove that folder to run it again, or give \
             another --out",
            path.display()
        );
    }
    format!(
        "{} holds a run of a different config; give another --out or remove that folder",
        path.display()
    )
}

/// The learner, loop state and labels of the run's checkpoint, if it has one; an error if it
/// has one that cannot be trusted.
fn read_checkpoint(
    dir: &RunDir,
    config: &RunConfig,
) -> anyhow::Result<Option<(NetLearner, il_core::LoopState, il_core::LabelledSet)>> {
    let checkpoint_path = dir.checkpoint_path();
    if !checkpoint_path.is_file() {
        return Ok(None);
    }
    let bytes =
        std::fs::read(&checkpoint_path).with_context(|| format!("cannot read {}", checkpoint_path.display()))?;
    let (header, labelled) = checkpoint::decode(&checkpoint_path, &bytes)?;
    if !RunConfig::from_written(&header.config).is_some_and(|written| written.same_run_as(config)) {
        bail!("{} was made with a different config", checkpoint_path.display());
    }
    let learner = NetLearner::load(dir.path().join(&header.learner_file))?;
    Ok(Some((learner, header.state, labelled)))
}

/// Prints a warning when the run's query budget, at the bytes one label of its env takes, would
/// fill more than half of the machine's memory (`cargo xtask bench-memory` measures the sizes).
fn warn_if_labels_may_not_fit(
    run: &CheckedRun,
    env: &mut dyn il_core::Env,
    seed: u64,
    path: &std::path::Path,
) -> anyhow::Result<()> {
    let (Some(max_labels), Some(memory)) = (run.params().max_queries, crate::bench_memory::machine_memory()) else {
        return Ok(());
    };
    let bytes = crate::bench_memory::env_bytes_per_label(env, seed)
        .with_context(|| format!("run {}: reset", path.display()))?;
    if let Some(warning) = crate::bench_memory::memory_warning(path, max_labels, bytes, memory) {
        eprintln!("{warning}");
    }
    Ok(())
}

type Dagger = QeDagger<il_envs::BoxedEnv, il_envs::BoxedExpert, NetLearner, il_select::BoxedSelector>;

fn save_checkpoint(dagger: &Dagger, config_json: &str, dir: &RunDir) -> anyhow::Result<()> {
    let state = dagger.state();
    let learner_file = RunDir::checkpoint_learner_name(state.iteration);
    save_learner(dagger.learner(), &dir.path().join(&learner_file))?;
    // Checkpoints are taken between iterations, so the labelled set holds exactly the labels of
    // the finished ones.
    let labelled = dagger.labelled();
    let header = Header {
        config: config_json.to_string(),
        state,
        learner_file: learner_file.clone(),
        labels: labelled.len(),
    };
    write_atomically(&dir.checkpoint_path(), &checkpoint::encode(&header, labelled))?;
    dir.remove_checkpoints(Some(&learner_file))
}

/// Arguments of `cargo xtask run`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A run config (see `data/experiments/*/*.json`).
    #[arg(long)]
    pub config: PathBuf,
    /// The run's seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// The run folder (records, checkpoint, final learner); rerunning resumes it.
    #[arg(long)]
    pub out: PathBuf,
    /// Seconds between checkpoints.
    #[arg(long, default_value_t = 30.0)]
    pub checkpoint_secs: f64,
    /// Threads for the evaluation episodes (default: the CPU cores); the records do not depend
    /// on it.
    #[arg(long)]
    pub eval_threads: Option<usize>,
}

/// The CPU cores of this machine (1 where unknown).
pub fn cores() -> usize {
    std::thread::available_parallelism().map_or(1, usize::from)
}

/// `cargo xtask run`.
pub fn run_cli(args: Args) -> anyhow::Result<()> {
    let run = RunConfig::read_checked(&args.config)?;
    if !(args.checkpoint_secs.is_finite() && args.checkpoint_secs >= 0.0) {
        bail!(
            "--checkpoint-secs {}: must be a number of seconds >= 0",
            args.checkpoint_secs
        );
    }
    let bar = indicatif::ProgressBar::new(1000);
    bar.set_style(
        indicatif::ProgressStyle::with_template("{bar:40} {percent:>3}% {elapsed_precise} eta {eta} {msg}")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar()),
    );
    let summary = self::run(
        &run,
        args.seed,
        &RunDir::new(args.out.clone()),
        Duration::from_secs_f64(args.checkpoint_secs),
        args.eval_threads.unwrap_or_else(cores).max(1),
        &mut |p| {
            bar.set_position((p.fraction * 1000.0) as u64);
            bar.set_message(progress_message(p));
            true
        },
    )?;
    bar.finish_and_clear();
    let summary = match summary {
        Outcome::Finished(summary) => summary,
        Outcome::Busy(holder) => bail!("{holder}; rerun when it has finished"),
        Outcome::Stopped => bail!("the run stopped before its end"),
    };
    println!("{}", serde_json::to_string(&summary)?);
    Ok(())
}

/// The text after a progress bar.
pub fn progress_message(p: &Progress) -> String {
    let eval = p.last_eval.map_or(String::new(), |e| format!(", eval {e:.1}"));
    format!("it {} q {}{eval}", p.iteration, p.total_queries)
}

#[cfg(test)]
mod tests {
    use std::io::Write;
    use std::path::Path;

    use il_core::LoopConfig;
    use il_nets::NetConfig;
    use il_select::SelectorConfig;

    use super::*;
    use crate::results::RunDir;

    fn point_mass_config() -> RunConfig {
        let mut learner = NetConfig::categorical(4, 4, vec![16, 16]);
        learner.training.max_steps = Some(5);
        let mut loop_config = LoopConfig::qe_dagger(12, 2);
        loop_config.eval_episodes = 2;
        loop_config.eval_every = 3;
        RunConfig {
            label: "test".into(),
            env: crate::experiment::Source::Task("point-mass".into()),
            expert: None,
            selector: SelectorConfig::Uniform,
            score_with: Some(SelectorConfig::Qbc {
                measure: il_select::QbcMeasure::JensenShannon,
            }),
            loop_config,
            learner,
            revisions: Default::default(),
        }
    }

    fn point_mass_run() -> CheckedRun {
        point_mass_config().check_as("test", Path::new("test.json")).unwrap()
    }

    fn without_wall_time(records: Vec<IterationRecord>) -> Vec<IterationRecord> {
        records
            .into_iter()
            .map(|r| IterationRecord { wall_seconds: 0.0, ..r })
            .collect()
    }

    fn temp_dir(name: &str) -> RunDir {
        let dir = std::env::temp_dir().join(format!("qe-xtask-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        RunDir::new(dir)
    }

    #[test]
    fn evaluation_on_more_threads_writes_the_same_records_and_learner() {
        // MC dropout evaluates the deterministic net, so its episodes can go to other threads.
        let mut c = point_mass_config();
        c.loop_config.eval_episodes = 7;
        c.loop_config.eval_every = 2;
        let run = c.check_as("test", Path::new("test.json")).unwrap();
        let (one, three) = (temp_dir("eval-one"), temp_dir("eval-three"));
        for (dir, threads) in [(&one, 1), (&three, 3)] {
            let outcome = self::run(&run, 4, dir, Duration::ZERO, threads, &mut |_| true).unwrap();
            assert!(matches!(outcome, Outcome::Finished(_)));
        }
        let evaluated = one
            .records()
            .unwrap()
            .iter()
            .filter(|r| r.eval_mean_return.is_some())
            .count();
        assert!(evaluated >= 6, "every other iteration of 12 is evaluated: {evaluated}");
        assert_eq!(
            without_wall_time(one.records().unwrap()),
            without_wall_time(three.records().unwrap())
        );
        assert_eq!(
            std::fs::read(one.final_learner_path()).unwrap(),
            std::fs::read(three.final_learner_path()).unwrap(),
            "the learner is left as the one-thread run leaves it"
        );
        for dir in [one, three] {
            std::fs::remove_dir_all(dir.path()).unwrap();
        }
    }

    #[test]
    fn a_run_killed_midway_and_rerun_writes_what_an_uninterrupted_run_writes() {
        let config = point_mass_run();
        let whole = temp_dir("whole");
        let Outcome::Finished(summary) = run(&config, 5, &whole, Duration::ZERO, 1, &mut |_| true).unwrap() else {
            panic!("the run finishes")
        };
        assert_eq!(summary.iterations, 12);
        assert!(whole.is_done() && whole.final_learner_path().is_file());
        let text = std::fs::read_to_string(whole.records_path()).unwrap();
        assert!(
            text.lines()
                .all(|l| l.starts_with(r#"{"run":"test/seed-5","iteration":"#)),
            "every record line names its run: {text}"
        );
        let figure_run = point_mass_config()
            .check_as("uniform", Path::new("uniform.json"))
            .unwrap()
            .in_figure("point-mass-test");
        assert_eq!(figure_run.run_id(2), "point-mass-test/uniform/seed-2");
        assert!(!whole.checkpoint_path().exists(), "a finished run keeps no checkpoint");

        // Killed after iteration 7's record is written: the checkpoint holds iteration 6.
        let killed = temp_dir("killed");
        let stopped = run(&config, 5, &killed, Duration::ZERO, 1, &mut |p| p.iteration < 4).unwrap();
        assert_eq!(stopped, Outcome::Stopped);
        let stopped = run(&config, 5, &killed, Duration::ZERO, 1, &mut |p| p.iteration < 7).unwrap();
        assert_eq!(stopped, Outcome::Stopped);
        assert_eq!(killed.records().unwrap().len(), 7);
        // A kill can also cut the last line short.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(killed.records_path())
            .unwrap();
        f.write_all(b"{\"iteration\": 8, \"tot").unwrap();
        drop(f);
        let Outcome::Finished(resumed) = run(&config, 5, &killed, Duration::ZERO, 1, &mut |_| true).unwrap() else {
            panic!("the resumed run finishes")
        };
        assert_eq!(resumed.total_queries, summary.total_queries);
        let text = |d: &RunDir| {
            let t = std::fs::read_to_string(d.records_path()).unwrap();
            t.lines()
                .map(|l| l.split(",\"wall_seconds\"").next().unwrap().to_string())
                .collect::<Vec<_>>()
        };
        assert_eq!(text(&whole), text(&killed), "the files, byte for byte but wall times");
        let a = without_wall_time(whole.records().unwrap());
        let b = without_wall_time(killed.records().unwrap());
        assert_eq!(a.len(), 12);
        assert_eq!(a, b);
        // Uniform picks are scored with the QBC utility (Fig. 3.9b).
        assert!(a.iter().skip(1).all(|r| r.mean_utility.is_some()), "{a:?}");

        // A finished run is skipped, also under a new label (a label names the method, it does
        // not change the run), and a different config in the same folder is refused.
        let again = run(&config, 5, &whole, Duration::ZERO, 1, &mut |_| panic!("reran")).unwrap();
        assert_eq!(again, Outcome::Finished(summary.clone()));
        let mut renamed = point_mass_config();
        renamed.label = "renamed".into();
        let renamed = renamed.check_as("renamed", Path::new("renamed.json")).unwrap();
        let again = run(&renamed, 5, &whole, Duration::ZERO, 1, &mut |_| panic!("reran")).unwrap();
        assert_eq!(again, Outcome::Finished(summary.clone()));
        let mut other = point_mass_config();
        other.loop_config.eval_episodes = 3;
        let other = other.check_as("other", Path::new("other.json")).unwrap();
        let e = run(&other, 5, &whole, Duration::ZERO, 1, &mut |_| true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("different config"), "{e}");
        // A folder written before revisions were recorded holds revision 1 of its tasks.
        let mut unrecorded = config.config().clone();
        unrecorded.revisions.clear();
        std::fs::write(whole.config_path(), serde_json::to_string_pretty(&unrecorded).unwrap()).unwrap();
        assert!(
            !std::fs::read_to_string(whole.config_path())
                .unwrap()
                .contains("revisions")
        );
        let again = run(&config, 5, &whole, Duration::ZERO, 1, &mut |_| panic!("reran")).unwrap();
        assert_eq!(again, Outcome::Finished(summary.clone()));
        // A folder of the same config run with another revision of its env names both.
        let mut older = config.config().clone();
        older.revisions.insert("point-mass".into(), 0);
        std::fs::write(killed.config_path(), serde_json::to_string_pretty(&older).unwrap()).unwrap();
        let e = run(&config, 5, &killed, Duration::ZERO, 1, &mut |_| true)
            .unwrap_err()
            .to_string();
        assert!(
            e.contains(r#"made with task revisions {"point-mass":0} and this build's are {"point-mass":1}"#),
            "{e}"
        );
        for d in [whole, killed] {
            std::fs::remove_dir_all(d.path()).unwrap();
        }
    }

    #[test]
    fn a_run_held_by_another_process_is_left_to_it_and_taken_over_when_it_ends() {
        let config = point_mass_run();
        let dir = temp_dir("locked");
        let holder = dir.try_lock().unwrap().unwrap();
        let busy = run(&config, 5, &dir, Duration::ZERO, 1, &mut |_| panic!("ran a held run")).unwrap();
        let Outcome::Busy(message) = busy else {
            panic!("{busy:?}")
        };
        assert!(
            message.contains("being run by another process") && message.contains("pid"),
            "{message}"
        );
        drop(holder);
        assert!(matches!(
            run(&config, 5, &dir, Duration::ZERO, 1, &mut |_| true).unwrap(),
            Outcome::Finished(_)
        ));
        std::fs::remove_dir_all(dir.path()).unwrap();
    }

    #[test]
    fn a_corrupt_checkpoint_restarts_the_run_and_it_ends_as_an_uninterrupted_one() {
        let config = point_mass_run();
        let whole = temp_dir("whole-for-corrupt");
        run(&config, 7, &whole, Duration::ZERO, 1, &mut |_| true).unwrap();
        let dir = temp_dir("corrupt");
        run(&config, 7, &dir, Duration::ZERO, 1, &mut |p| p.iteration < 6).unwrap();
        let mut bytes = std::fs::read(dir.checkpoint_path()).unwrap();
        let middle = bytes.len() / 2;
        bytes[middle] ^= 0xff;
        std::fs::write(dir.checkpoint_path(), bytes).unwrap();
        let Outcome::Finished(s) = run(&config, 7, &dir, Duration::ZERO, 1, &mut |_| true).unwrap() else {
            panic!("the run finishes")
        };
        assert_eq!(s.iterations, 12);
        assert!(dir.path().join("checkpoint.bin.unreadable").is_file());
        assert_eq!(
            without_wall_time(dir.records().unwrap()),
            without_wall_time(whole.records().unwrap())
        );
        for d in [whole, dir] {
            std::fs::remove_dir_all(d.path()).unwrap();
        }
    }
}
