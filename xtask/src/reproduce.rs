//! `cargo xtask reproduce-figures`: every run of the chosen figures, in parallel, resumable and
//! shardable, then the plots and the generated report.
//!
//! The plan: read the figures, apply the settings (`--quick`, `--original-training`) to the
//! unchecked run configs, check once, list the jobs (expert baselines, then seeds x methods),
//! keep this shard's unfinished ones, run them on the worker pool, and write the report.

use std::path::PathBuf;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use il_core::EpisodeLimits;
use indicatif::ProgressBar;

use crate::experiment::{CheckedFigure, CheckedRun, ProtocolName};
use crate::experts::run_expert_episodes;
use crate::files::ensure_writable_dir;
use crate::plan::{Plan, PlanArgs};
use crate::results::{ExpertBaseline, Invocation, Results, RunDir};
use crate::runner;
use crate::workers::{self, Work};

/// Arguments of `reproduce-figures`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// What to run: figures, seeds and settings.
    #[command(flatten)]
    pub plan: PlanArgs,
    /// Runs in parallel (default: the number of CPU cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Run only slice i of n of the run list (1 <= i <= n), e.g. one task of a Slurm job array;
    /// the plots and report are made by a final run without --shard.
    #[arg(long, value_name = "i/n")]
    pub shard: Option<String>,
    /// Where the report and the SVGs go (default: `docs/` for the default run, the results
    /// folder for --quick and --original-training runs).
    #[arg(long)]
    pub docs: Option<PathBuf>,
    /// Seconds between checkpoints of a run.
    #[arg(long, default_value_t = 30.0)]
    pub checkpoint_secs: f64,
    /// Threads for each run's evaluation episodes (default: the CPU cores the `--jobs` runs at
    /// once leave, at least 1); the records do not depend on it.
    #[arg(long)]
    pub eval_threads: Option<usize>,
    /// Run nothing: make the report from the runs that have finished, the methods whose seeds have
    /// not all finished marked in progress (to follow a sharded run, or to look before it ends).
    #[arg(long, conflicts_with_all = ["shard", "jobs", "eval_threads"])]
    pub report_only: bool,
}

/// One unit of work.
enum Job<'a> {
    /// A figure's expert baseline.
    Expert {
        figure: &'a CheckedFigure,
        episodes: u64,
        results: &'a Results,
    },
    /// One seed of one method.
    Run {
        figure: &'a str,
        run: &'a CheckedRun,
        seed: u64,
        dir: RunDir,
        checkpoint_every: Duration,
        /// Threads for its evaluation episodes.
        eval_threads: usize,
    },
}

impl Job<'_> {
    /// The id of the figure the job belongs to.
    fn figure_id(&self) -> &str {
        match self {
            Job::Expert { figure, .. } => &figure.config.id,
            Job::Run { figure, .. } => figure,
        }
    }

    /// Whether the job's results are there, for this job's settings: an expert baseline of as
    /// many episodes, a finished run of the same config. A finished run of another config is not
    /// done: the runner then refuses its folder, naming it, rather than the report reading it.
    fn is_done(&self) -> bool {
        match self {
            Job::Expert {
                figure,
                results,
                episodes,
            } => results
                .read_baseline(&figure.config.id)
                .is_ok_and(|b| b.episodes as u64 == *episodes && b.is_of(&figure.runs[0].task().revisions())),
            Job::Run { dir, run, .. } => dir.is_done() && dir.holds_config(run.config()),
        }
    }
}

impl Work for Job<'_> {
    fn name(&self) -> String {
        match self {
            Job::Expert { figure, .. } => format!("{}/expert", figure.config.id),
            Job::Run { figure, run, seed, .. } => format!("{figure}/{}/seed-{seed}", run.method()),
        }
    }

    fn run(&self, bar: &ProgressBar) -> anyhow::Result<Option<String>> {
        match self {
            Job::Expert {
                figure,
                episodes,
                results,
            } => {
                bar.set_message(format!("{episodes} episodes"));
                let first = figure.runs[0].params();
                let limits = EpisodeLimits {
                    success_hold: first.success_hold,
                    max_steps: first.max_episode_steps,
                };
                // The runs' env and expert (the figure's built-in one, or --expert-cmd's).
                let task = figure.runs[0].task();
                let (mut env, mut expert) = (task.env()?, task.expert()?);
                let episodes = run_expert_episodes(env.as_mut(), expert.as_mut(), 0, *episodes, limits)
                    .map_err(|e| anyhow::anyhow!("expert baseline of {}: {e}", figure.config.env))?;
                let baseline = ExpertBaseline {
                    revisions: task.revisions(),
                    ..episodes.baseline()
                };
                results.write_baseline(&figure.config.id, &baseline)?;
                Ok(None)
            }
            Job::Run {
                run,
                seed,
                dir,
                checkpoint_every,
                eval_threads,
                ..
            } => {
                let outcome = runner::run(run, *seed, dir, *checkpoint_every, *eval_threads, &mut |p| {
                    bar.set_position((p.fraction * 1000.0) as u64);
                    bar.set_message(runner::progress_message(p));
                    true
                })?;
                Ok(match outcome {
                    runner::Outcome::Busy(why) => Some(why),
                    runner::Outcome::Finished(_) | runner::Outcome::Stopped => None,
                })
            }
        }
    }
}

/// `i/n` of `--shard`, checked.
fn parse_shard(s: &str) -> anyhow::Result<(usize, usize)> {
    let bad = || anyhow::anyhow!("--shard {s}: expected i/n with 1 <= i <= n, e.g. 2/8");
    let (i, n) = s.split_once('/').ok_or_else(bad)?;
    let (i, n): (usize, usize) = (
        i.trim().parse().map_err(|_| bad())?,
        n.trim().parse().map_err(|_| bad())?,
    );
    if n == 0 || i == 0 || i > n {
        return Err(bad());
    }
    Ok((i, n))
}

/// Slice `i` of `n` (1-based) of a job list: every n-th job from the i-th on.
fn shard<T>(jobs: Vec<T>, (i, n): (usize, usize)) -> Vec<T> {
    jobs.into_iter()
        .enumerate()
        .filter(|(k, _)| k % n == i - 1)
        .map(|(_, j)| j)
        .collect()
}

/// Every job of the plan: the expert baselines, then for each figure seeds x methods.
fn jobs_of(plan: &Plan, checkpoint_every: Duration) -> Vec<Job<'_>> {
    let mut jobs = Vec::new();
    for figure in &plan.figures {
        let episodes = figure.config.protocols.get(plan.protocol).expert_episodes;
        jobs.push(Job::Expert {
            figure,
            episodes: episodes as u64,
            results: &plan.results,
        });
    }
    for (figure, &seeds) in plan.figures.iter().zip(&plan.seeds) {
        for seed in 0..seeds as u64 {
            for run in &figure.runs {
                jobs.push(Job::Run {
                    figure: &figure.config.id,
                    run,
                    seed,
                    dir: plan.results.run_dir(&figure.config.id, run.method(), seed),
                    checkpoint_every,
                    eval_threads: 1,
                });
            }
        }
    }
    jobs
}

/// Warns when the runs that may go at once could hold more labels than half the memory (each run
/// warns for itself as it starts; this is for `--jobs` of them together).
fn warn_if_workers_may_not_fit(todo: &[Job], workers: usize) -> anyhow::Result<()> {
    let Some(memory) = crate::bench_memory::machine_memory() else {
        return Ok(());
    };
    let mut per_label: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    let mut needs = Vec::new();
    for job in todo {
        let Job::Run { run, seed, .. } = job else { continue };
        let Some(max) = run.params().max_queries else { continue };
        // Figures run registered tasks only (a figure's `env` is a task name).
        let crate::experiment::Source::Task(env) = &run.config().env else {
            continue;
        };
        let bytes = match per_label.get(env.as_str()) {
            Some(&b) => b,
            None => {
                let b = crate::bench_memory::env_bytes_per_label(run.task().env()?.as_mut(), *seed)
                    .with_context(|| format!("{env}: reset"))?;
                per_label.insert(env, b);
                b
            }
        };
        needs.push(max.saturating_mul(bytes as u64));
    }
    if let Some(w) = crate::bench_memory::workers_memory_warning(needs, workers, memory) {
        eprintln!("{w}");
    }
    Ok(())
}

/// `cargo xtask reproduce-figures`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let started = Instant::now();
    if !(args.checkpoint_secs.is_finite() && args.checkpoint_secs >= 0.0) {
        bail!(
            "--checkpoint-secs {}: must be a number of seconds >= 0",
            args.checkpoint_secs
        );
    }
    let shard_of = args.shard.as_deref().map(parse_shard).transpose()?;
    if args.jobs == Some(0) {
        bail!("--jobs 0: must be at least 1");
    }
    let plan = Plan::new(&args.plan)?;
    ensure_writable_dir(plan.results.root())?;
    let docs = match (&args.docs, plan.protocol) {
        (Some(d), _) => d.clone(),
        (None, ProtocolName::Thesis) => crate::project_root().join("docs"),
        (None, _) => plan.results.root().to_path_buf(),
    };
    if shard_of.is_none() {
        ensure_writable_dir(&docs.join("figures"))?;
    }

    if args.report_only {
        return report_only(plan, &docs);
    }
    let all = jobs_of(&plan, Duration::from_secs_f64(args.checkpoint_secs));
    let mine = match shard_of {
        Some(s) => shard(all, s),
        None => all,
    };
    let listed = mine.len();
    let mut todo: Vec<Job> = mine.into_iter().filter(|j| !j.is_done()).collect();
    let todo_count = todo.len();
    let workers = args.jobs.unwrap_or_else(runner::cores).min(todo_count.max(1));
    // The cores the runs at once leave free go to their evaluation episodes.
    let threads = args.eval_threads.unwrap_or((runner::cores() / workers).max(1)).max(1);
    for job in &mut todo {
        if let Job::Run { eval_threads, .. } = job {
            *eval_threads = threads;
        }
    }
    warn_if_workers_may_not_fit(&todo, workers)?;
    let started_unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    let commit = crate::commit();
    let mut figures_run: Vec<String> = todo.iter().map(|j| j.figure_id().to_string()).collect();
    figures_run.sort_unstable();
    figures_run.dedup();
    // The invocation's line is written before the first run starts (so that even one killed
    // before any run finished names its commit) and rewritten after every finished run, so a
    // kill loses little of it.
    let log = |failed: usize| {
        plan.results.log_invocation(&Invocation {
            started_unix,
            elapsed_seconds: started.elapsed().as_secs_f64(),
            workers,
            runs: todo_count,
            failed,
            shard: args.shard.clone(),
            pid: std::process::id(),
            commit: Some(commit.clone()),
            figures: figures_run.clone(),
        })
    };
    eprintln!(
        "{listed} runs in {} ({} finished already, {todo_count} to do, {workers} at a time){}",
        plan.results.root().display(),
        listed - todo_count,
        shard_of.map_or(String::new(), |(i, n)| format!(", shard {i} of {n}"))
    );
    log(0)?;
    let unfinished = workers::run_all(todo, listed, workers, &|failed, lines| {
        if let Err(e) = log(failed) {
            lines.say(&format!("warning: {}", crate::error_line(&e)));
        }
    });
    log(unfinished.failed.len())?;
    if !unfinished.failed.is_empty() {
        bail!(
            "{} of {listed} runs failed (finished runs are kept; rerun to resume): {}",
            unfinished.failed.len(),
            unfinished.failed.join("; ")
        );
    }
    if !unfinished.left.is_empty() && shard_of.is_none() {
        bail!(
            "{} of {listed} runs are being run by other processes; rerun once they have finished to \
             make the report: {}",
            unfinished.left.len(),
            unfinished.left.join("; ")
        );
    }
    if shard_of.is_some() {
        eprintln!("shard done; run once more without --shard to merge and make the report");
        return Ok(());
    }
    let written = crate::report::write(&plan, &docs)?;
    eprintln!("wrote {}", written.display());
    Ok(())
}

/// `--report-only`: the report of what has finished; a figure without its expert baseline is left
/// out (its runs compare with it).
fn report_only(mut plan: Plan, docs: &std::path::Path) -> anyhow::Result<()> {
    let jobs = jobs_of(&plan, Duration::ZERO);
    let total = jobs.len();
    let done = jobs.iter().filter(|j| j.is_done()).count();
    let no_baseline: Vec<String> = jobs
        .iter()
        .filter_map(|j| match j {
            Job::Expert { figure, .. } if !j.is_done() => Some(figure.config.id.clone()),
            _ => None,
        })
        .collect();
    drop(jobs);
    if no_baseline.len() == plan.figures.len() {
        bail!(
            "--report-only: no figure has its expert baseline yet ({}): run `reproduce-figures` (or one of \
             its shards) first",
            no_baseline.join(", ")
        );
    }
    let (figures, seeds) = std::mem::take(&mut plan.figures)
        .into_iter()
        .zip(std::mem::take(&mut plan.seeds))
        .filter(|(f, _)| !no_baseline.contains(&f.config.id))
        .unzip();
    (plan.figures, plan.seeds) = (figures, seeds);
    eprintln!(
        "{done} of {total} runs (expert baselines included) in {} have finished; nothing is run",
        plan.results.root().display()
    );
    if !no_baseline.is_empty() {
        eprintln!("left out, no expert baseline yet: {}", no_baseline.join(", "));
    }
    let written = crate::report::write(&plan, docs)?;
    eprintln!("wrote {}", written.display());
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn shards_are_checked_and_one_based() {
        assert_eq!(parse_shard("1/4").unwrap(), (1, 4));
        assert_eq!(parse_shard("4/4").unwrap(), (4, 4));
        for bad in ["0/4", "5/4", "1/0", "x/2", "3"] {
            let e = parse_shard(bad).unwrap_err().to_string();
            assert!(e.contains(bad), "{e}");
        }
    }

    fn quick_lunar_lander() -> Plan {
        Plan::new(&PlanArgs {
            figures: vec!["lunar-lander".into()],
            seeds: None,
            protocol: ProtocolName::Quick,
            quick: false,
            out: None,
            expert_cmd: None,
            expert_batch: false,
            expert_compact: false,
            expert_timeout_s: None,
        })
        .unwrap()
    }

    #[test]
    fn a_finished_run_counts_as_done_only_for_the_config_it_ran() {
        let out = std::env::temp_dir().join(format!("qe-done-{}", std::process::id()));
        let mut plan = quick_lunar_lander();
        plan.results = Results::new(out.clone());
        let run = &plan.figures[0].runs[1];
        let dir = plan.results.run_dir("lunar-lander", run.method(), 0);
        std::fs::create_dir_all(dir.config_path().parent().unwrap()).unwrap();
        std::fs::write(dir.done_path(), "{}").unwrap();
        let job = |plan: &Plan| {
            jobs_of(plan, Duration::ZERO)
                .into_iter()
                .find(|j| j.name() == format!("lunar-lander/{}/seed-0", run.method()))
                .unwrap()
                .is_done()
        };
        std::fs::write(dir.config_path(), "{\"an\": \"older config\"}").unwrap();
        assert!(
            !job(&plan),
            "a run of another config must be rerun or refused, not reported"
        );
        std::fs::write(dir.config_path(), serde_json::to_string_pretty(run.config()).unwrap()).unwrap();
        assert!(job(&plan));
        std::fs::remove_dir_all(out).unwrap();
    }

    #[test]
    fn the_shards_of_a_plan_cover_its_jobs_once() {
        let p = quick_lunar_lander();
        let all: Vec<String> = jobs_of(&p, Duration::ZERO).iter().map(Job::name).collect();
        assert_eq!(all.len(), 1 + 8, "the expert baseline and one seed of eight methods");
        let mut merged: Vec<String> = (1..=3)
            .flat_map(|i| shard(jobs_of(&p, Duration::ZERO), (i, 3)))
            .map(|j| j.name())
            .collect();
        assert_eq!(shard(jobs_of(&p, Duration::ZERO), (1, 3)).len(), 3);
        merged.sort();
        let mut sorted = all.clone();
        sorted.sort();
        assert_eq!(merged, sorted);
    }
}
