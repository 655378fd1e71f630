//! One seeded run of a run config in its own folder, with records written as they come,
//! periodic checkpoints, and an exact resume; also `cargo xtask run`.
//!
//! A run folder holds `config.json` (the config as run), `records.jsonl` (one
//! [`IterationRecord`] per line, appended and flushed after every iteration), `checkpoint.bin`
//! with the `learner-<iteration>.bin` it names (while the run is unfinished), and at the end
//! `done.json` and `learner.bin` (the final policy). A rerun of a finished run does nothing; a
//! rerun of an unfinished one continues from its checkpoint and writes what an uninterrupted run
//! would have written (wall times aside).

use std::io::Write;
use std::path::{Path, PathBuf};
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use il_core::{
    IterationRecord, Learner, LoopParams, Pool, QeDagger, SeedStreams, SeededRng, SelectError, Selection, Selector,
    Stream,
};
use il_nets::NetLearner;
use il_select::{BoxedSelector, SelectorConfig, Utility};
use serde::{Deserialize, Serialize};

use crate::checkpoint::{self, Header, write_atomically};
use crate::experiment::{RunConfig, read_json};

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
}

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

/// Reads a run's records (complete lines only; a line cut short by a kill is dropped).
pub fn read_records(path: &Path) -> anyhow::Result<Vec<IterationRecord>> {
    Ok(read_record_lines(path)?.into_iter().map(|(r, _)| r).collect())
}

/// The records with their lines as written (a parsed float is not always re-printed the same, so
/// a resume copies kept lines verbatim).
fn read_record_lines(path: &Path) -> anyhow::Result<Vec<(IterationRecord, String)>> {
    let text = match std::fs::read_to_string(path) {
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

/// Whether the run in `dir` has finished.
pub fn is_done(dir: &Path) -> bool {
    dir.join("done.json").is_file()
}

/// Wraps a selector without utilities so that its picks are scored by a utility (Fig. 3.9b).
struct Scored {
    inner: BoxedSelector,
    utility: Box<dyn Utility + Send>,
}

impl Selector for Scored {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn select(
        &mut self,
        pool: &Pool,
        learner: &mut dyn Learner,
        budget: usize,
        rng: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        let mut selection = self.inner.select(pool, learner, budget, rng)?;
        let picked = selection.indices();
        if !picked.is_empty() && selection.picks.iter().all(|p| p.utility.is_none()) {
            let utilities = self.utility.utilities(pool, &picked, learner, rng)?;
            for (pick, u) in selection.picks.iter_mut().zip(utilities) {
                pick.utility = Some(u);
            }
        }
        Ok(selection)
    }

    fn labels_everything(&self) -> bool {
        self.inner.labels_everything()
    }
}

/// The utility a `score_with` config names.
pub fn build_utility(config: &SelectorConfig) -> anyhow::Result<Box<dyn Utility + Send>> {
    match config {
        SelectorConfig::Qbc { measure } => Ok(Box::new(il_select::Qbc::new(*measure))),
        SelectorConfig::Uncertainty { rule } => Ok(Box::new(il_select::Uncertainty::new(*rule))),
        other => bail!(
            "`score_with.name` = \"{}\": scoring supports qbc and uncertainty",
            other.name()
        ),
    }
}

fn build_selector(config: &RunConfig) -> anyhow::Result<BoxedSelector> {
    let inner = il_select::build(&config.selector).context("`selector`")?;
    Ok(match &config.score_with {
        Some(score) => Box::new(Scored {
            inner,
            utility: build_utility(score)?,
        }),
        None => inner,
    })
}

/// Runs (or resumes, or skips if finished) seed `seed` of `config` in `dir`.
///
/// `checkpoint_every` is how often the checkpoint is rewritten; a kill loses at most that much
/// work. `on_progress` is called after every iteration, once its record is written; returning
/// `false` stops the run there as a kill would (no checkpoint), and `run` returns `Ok(None)`.
pub fn run(
    config: &RunConfig,
    params: &LoopParams,
    seed: u64,
    dir: &Path,
    checkpoint_every: Duration,
    on_progress: &mut dyn FnMut(&Progress) -> bool,
) -> anyhow::Result<Option<Summary>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let config_json = serde_json::to_string_pretty(config)?;
    let config_path = dir.join("config.json");
    match std::fs::read_to_string(&config_path) {
        Ok(old) if old != config_json => bail!(
            "{} holds a run of a different config; give another --out or remove that folder",
            dir.display()
        ),
        Ok(_) => {}
        Err(_) => write_atomically(&config_path, config_json.as_bytes())?,
    }
    let done_path = dir.join("done.json");
    if done_path.is_file() {
        return read_json(&done_path).map(Some);
    }

    let env = il_envs::make_env(&config.env)?;
    let expert = il_experts::make_expert(&config.env)?;
    let selector = build_selector(config)?;
    let checkpoint_path = dir.join("checkpoint.bin");
    let records_path = dir.join("records.jsonl");

    let (learner, resume) = if checkpoint_path.is_file() {
        let bytes =
            std::fs::read(&checkpoint_path).with_context(|| format!("cannot read {}", checkpoint_path.display()))?;
        let (header, labelled) = checkpoint::decode(&checkpoint_path, &bytes)?;
        if header.config != config_json {
            bail!("{} was made with a different config", checkpoint_path.display());
        }
        let learner = NetLearner::load(dir.join(&header.learner_file))?;
        (learner, Some((header.state, labelled)))
    } else {
        (NetLearner::new(config.learner.clone(), learner_seed(seed))?, None)
    };
    let done_iterations = resume.as_ref().map_or(0, |(s, _)| s.iteration);
    let mut lines = read_record_lines(&records_path)?;
    lines.retain(|(r, _)| r.iteration <= done_iterations);
    let text: String = lines.iter().map(|(_, line)| line.as_str()).collect();
    write_atomically(&records_path, text.as_bytes())?;
    let mut records: Vec<IterationRecord> = lines.into_iter().map(|(r, _)| r).collect();

    let mut dagger = QeDagger::new(params.clone(), seed, env, expert, learner, selector);
    if let Some((state, labelled)) = resume {
        dagger = dagger.resume(state, labelled);
    }
    let mut out = std::fs::OpenOptions::new()
        .append(true)
        .open(&records_path)
        .with_context(|| format!("cannot open {}", records_path.display()))?;
    let mut last_checkpoint = Instant::now();
    let mut last_eval = records.iter().rev().find_map(|r| r.eval_mean_return);
    let limit_fraction = |r: &IterationRecord| {
        let by_iterations = r.iteration as f64 / params.iterations as f64;
        let by_queries = params.max_queries.map_or(0.0, |m| r.total_queries as f64 / m as f64);
        by_iterations.max(by_queries).min(1.0)
    };
    while !dagger.is_finished() {
        let record = dagger.iterate().with_context(|| format!("run {}", dir.display()))?;
        out.write_all((record.to_json_line() + "\n").as_bytes())
            .and_then(|()| out.flush())
            .with_context(|| format!("cannot append to {}", records_path.display()))?;
        last_eval = record.eval_mean_return.or(last_eval);
        let go_on = on_progress(&Progress {
            fraction: limit_fraction(&record),
            iteration: record.iteration,
            total_queries: record.total_queries,
            last_eval,
        });
        records.push(record);
        if !go_on {
            return Ok(None);
        }
        if last_checkpoint.elapsed() >= checkpoint_every && !dagger.is_finished() {
            save_checkpoint(&dagger, &config_json, dir)?;
            last_checkpoint = Instant::now();
        }
    }

    let state = dagger.state();
    let last = records.iter().rev().find(|r| r.eval_mean_return.is_some());
    let summary = Summary {
        label: config.label.clone(),
        seed,
        iterations: state.iteration,
        total_queries: state.total_queries,
        wall_seconds: state.elapsed_seconds,
        final_eval_return: last.and_then(|r| r.eval_mean_return),
        final_eval_success: last.and_then(|r| r.eval_success_rate),
    };
    save_learner(dagger.learner(), &dir.join("learner.bin"))?;
    write_atomically(&done_path, serde_json::to_string_pretty(&summary)?.as_bytes())?;
    remove_checkpoints(dir, None)?;
    Ok(Some(summary))
}

type Dagger = QeDagger<il_envs::BoxedEnv, il_experts::BoxedExpert, NetLearner, BoxedSelector>;

fn save_checkpoint(dagger: &Dagger, config_json: &str, dir: &Path) -> anyhow::Result<()> {
    let state = dagger.state();
    let learner_file = format!("learner-{}.bin", state.iteration);
    save_learner(dagger.learner(), &dir.join(&learner_file))?;
    // Checkpoints are taken between iterations, so the labelled set holds exactly the labels of
    // the finished ones.
    let labelled = dagger.labelled();
    let header = Header {
        config: config_json.to_string(),
        state,
        learner_file: learner_file.clone(),
        labels: labelled.len(),
    };
    write_atomically(&dir.join("checkpoint.bin"), &checkpoint::encode(&header, labelled))?;
    remove_checkpoints(dir, Some(&learner_file))
}

/// Saves `learner` at `path` through a temporary file and a rename, like [`write_atomically`].
fn save_learner(learner: &NetLearner, path: &Path) -> anyhow::Result<()> {
    let tmp = checkpoint::tmp_path(path);
    learner.save(&tmp)?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot move {} to {}", tmp.display(), path.display()))
}

/// Removes the checkpoint files of `dir`, but the learner file `keep`.
fn remove_checkpoints(dir: &Path, keep: Option<&str>) -> anyhow::Result<()> {
    if keep.is_none() {
        let _ = std::fs::remove_file(dir.join("checkpoint.bin"));
    }
    for entry in std::fs::read_dir(dir)? {
        let name = entry?.file_name();
        let name = name.to_string_lossy();
        if name.starts_with("learner-") && name.ends_with(".bin") && Some(name.as_ref()) != keep {
            let _ = std::fs::remove_file(dir.join(name.as_ref()));
        }
    }
    Ok(())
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
}

/// `cargo xtask run`.
pub fn run_cli(args: Args) -> anyhow::Result<()> {
    let run_config = RunConfig::load(&args.config)?;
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
    let summary = run(
        &run_config.config,
        &run_config.params,
        args.seed,
        &args.out,
        Duration::from_secs_f64(args.checkpoint_secs),
        &mut |p| {
            bar.set_position((p.fraction * 1000.0) as u64);
            bar.set_message(progress_message(p));
            true
        },
    )?
    .context("the run stopped before its end")?;
    bar.finish_and_clear();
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
    use il_core::LoopConfig;
    use il_nets::NetConfig;

    use super::*;

    fn point_mass_run() -> (RunConfig, LoopParams) {
        let mut learner = NetConfig::categorical(4, 4, vec![16, 16]);
        learner.training.max_steps = Some(5);
        let mut loop_config = LoopConfig::qe_dagger(12, 2);
        loop_config.eval_episodes = 2;
        loop_config.eval_every = 3;
        let config = RunConfig {
            label: "test".into(),
            env: "point-mass".into(),
            selector: SelectorConfig::Uniform,
            score_with: Some(SelectorConfig::Qbc {
                measure: il_select::QbcMeasure::JensenShannon,
            }),
            loop_config,
            learner,
        };
        let params = config.check().unwrap();
        (config, params)
    }

    fn without_wall_time(records: Vec<IterationRecord>) -> Vec<IterationRecord> {
        records
            .into_iter()
            .map(|r| IterationRecord { wall_seconds: 0.0, ..r })
            .collect()
    }

    fn temp_dir(name: &str) -> PathBuf {
        let dir = std::env::temp_dir().join(format!("qe-xtask-{name}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    #[test]
    fn a_run_killed_midway_and_rerun_writes_what_an_uninterrupted_run_writes() {
        let (config, params) = point_mass_run();
        let whole = temp_dir("whole");
        let summary = run(&config, &params, 5, &whole, Duration::ZERO, &mut |_| true)
            .unwrap()
            .unwrap();
        assert_eq!(summary.iterations, 12);
        assert!(whole.join("done.json").is_file() && whole.join("learner.bin").is_file());
        assert!(
            !whole.join("checkpoint.bin").exists(),
            "a finished run keeps no checkpoint"
        );

        // Killed after iteration 7's record is written: the checkpoint holds iteration 6.
        let killed = temp_dir("killed");
        let stopped = run(&config, &params, 5, &killed, Duration::ZERO, &mut |p| p.iteration < 4).unwrap();
        assert!(stopped.is_none());
        let stopped = run(&config, &params, 5, &killed, Duration::ZERO, &mut |p| p.iteration < 7).unwrap();
        assert!(stopped.is_none());
        assert_eq!(read_records(&killed.join("records.jsonl")).unwrap().len(), 7);
        // A kill can also cut the last line short.
        let mut f = std::fs::OpenOptions::new()
            .append(true)
            .open(killed.join("records.jsonl"))
            .unwrap();
        f.write_all(b"{\"iteration\": 8, \"tot").unwrap();
        drop(f);
        let resumed = run(&config, &params, 5, &killed, Duration::ZERO, &mut |_| true)
            .unwrap()
            .unwrap();
        assert_eq!(resumed.total_queries, summary.total_queries);
        let text = |d: &Path| {
            let t = std::fs::read_to_string(d.join("records.jsonl")).unwrap();
            t.lines()
                .map(|l| l.split(",\"wall_seconds\"").next().unwrap().to_string())
                .collect::<Vec<_>>()
        };
        assert_eq!(text(&whole), text(&killed), "the files, byte for byte but wall times");
        let a = without_wall_time(read_records(&whole.join("records.jsonl")).unwrap());
        let b = without_wall_time(read_records(&killed.join("records.jsonl")).unwrap());
        assert_eq!(a.len(), 12);
        assert_eq!(a, b);
        // Uniform picks are scored with the QBC utility (Fig. 3.9b).
        assert!(a.iter().skip(1).all(|r| r.mean_utility.is_some()), "{a:?}");

        // A finished run is skipped, and a different config in the same folder is refused.
        let again = run(&config, &params, 5, &whole, Duration::ZERO, &mut |_| panic!("reran")).unwrap();
        assert_eq!(again, Some(summary));
        let mut other = config.clone();
        other.label = "other".into();
        let e = run(&other, &params, 5, &whole, Duration::ZERO, &mut |_| true)
            .unwrap_err()
            .to_string();
        assert!(e.contains("different config"), "{e}");
        for d in [whole, killed] {
            std::fs::remove_dir_all(d).unwrap();
        }
    }
}
