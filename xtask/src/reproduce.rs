//! `cargo xtask reproduce-figures`: every run of the chosen figures, in parallel, resumable and
//! shardable, then the plots and the generated report.

use std::collections::VecDeque;
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::time::{Duration, Instant};

use anyhow::{Context, bail};
use il_core::{EpisodeLimits, LoopParams, SeedStreams, Stream, run_episode};
use indicatif::{MultiProgress, ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};

use crate::checkpoint::write_atomically;
use crate::curves::mean_ci;
use crate::experiment::{Figure, RunConfig, experiments_dir, figure_ids, read_json};
use crate::runner;

/// Arguments of `reproduce-figures`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// Figures to run (repeatable): fetch-reach, fetch-pick-and-place, fetch-push, lunar-lander,
    /// invaders, invaders-pixels. Default: every figure of `data/experiments/` but invaders-pixels.
    #[arg(long = "figure", value_name = "ID")]
    pub figures: Vec<String>,
    /// Seeds per method (default: each figure's `seeds`, or its `quick.seeds` with --quick).
    #[arg(long)]
    pub seeds: Option<usize>,
    /// Runs in parallel (default: the number of CPU cores).
    #[arg(long)]
    pub jobs: Option<usize>,
    /// Shrink every figure (fewer queries, seeds, evaluation episodes): a smoke test, marked as such.
    #[arg(long)]
    pub quick: bool,
    /// Results folder (default: `results/reproduction`, or `results/quick` with --quick).
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Run only slice i of n of the run list (1 <= i <= n), e.g. one task of a Slurm job array;
    /// the plots and report are made by a final run without --shard.
    #[arg(long, value_name = "i/n")]
    pub shard: Option<String>,
    /// Train every update for all its epochs, as the original code (slow); results go to their
    /// own folder unless --out is given.
    #[arg(long)]
    pub original_training: bool,
    /// Where the report and the SVGs go (default: `docs/` for the default run, the results
    /// folder for --quick and --original-training runs).
    #[arg(long)]
    pub docs: Option<PathBuf>,
    /// Seconds between checkpoints of a run.
    #[arg(long, default_value_t = 30.0)]
    pub checkpoint_secs: f64,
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
}

/// One unit of work.
#[derive(Clone, Debug)]
enum Job {
    Expert {
        figure: String,
        env: String,
        episodes: usize,
        limits: EpisodeLimits,
        path: PathBuf,
    },
    Run {
        figure: String,
        method: String,
        config: Box<RunConfig>,
        params: LoopParams,
        seed: u64,
        dir: PathBuf,
    },
}

impl Job {
    fn name(&self) -> String {
        match self {
            Job::Expert { figure, .. } => format!("{figure}/expert"),
            Job::Run {
                figure, method, seed, ..
            } => format!("{figure}/{method}/seed-{seed}"),
        }
    }
    fn is_done(&self) -> bool {
        match self {
            Job::Expert { path, .. } => path.is_file(),
            Job::Run { dir, .. } => runner::is_done(dir),
        }
    }
}

/// The chosen figures with their settings applied, and where their results live.
pub struct Plan {
    /// The figures, with quick / original-training settings applied to their runs.
    pub figures: Vec<Figure>,
    /// Seeds per figure.
    pub seeds: Vec<usize>,
    /// The results folder.
    pub out: PathBuf,
    /// Whether this is a `--quick` run.
    pub quick: bool,
    /// Whether the runs use the original full-epoch training.
    pub original_training: bool,
}

impl Plan {
    /// The folder of one run.
    pub fn run_dir(&self, figure: &str, method: &str, seed: u64) -> PathBuf {
        self.out
            .join("runs")
            .join(figure)
            .join(method)
            .join(format!("seed-{seed}"))
    }
    /// The expert baseline file of a figure.
    pub fn expert_path(&self, figure: &str) -> PathBuf {
        self.out.join("expert").join(format!("{figure}.json"))
    }
}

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

/// Loads and checks the chosen figures and applies the run settings.
pub fn plan(args: &Args) -> anyhow::Result<Plan> {
    let listed = figure_ids()?;
    let known: Vec<String> = listed.iter().map(|(id, _)| id.clone()).collect();
    let ids: Vec<String> = if args.figures.is_empty() {
        listed
            .iter()
            .filter(|(_, default)| *default)
            .map(|(id, _)| id.clone())
            .collect()
    } else {
        for id in &args.figures {
            if !known.contains(id) {
                bail!("unknown figure `{id}`; known figures: {}", known.join(", "));
            }
        }
        known.iter().filter(|k| args.figures.contains(k)).cloned().collect()
    };
    if args.seeds == Some(0) {
        bail!("--seeds 0: must be at least 1");
    }
    let mut figures = Vec::new();
    let mut seeds = Vec::new();
    for id in ids {
        let mut figure = Figure::load(&experiments_dir().join(&id))?;
        for run in &mut figure.runs {
            let mut c = run.config.clone();
            if args.quick {
                c = c.quick(&figure.config.quick);
            }
            if args.original_training {
                c = c.original_training();
            }
            run.params = c.check().with_context(|| run.path.display().to_string())?;
            run.config = c;
        }
        seeds.push(args.seeds.unwrap_or(if args.quick {
            figure.config.quick.seeds
        } else {
            figure.config.seeds
        }));
        figures.push(figure);
    }
    let default_out = match (args.quick, args.original_training) {
        (true, false) => "results/quick",
        (true, true) => "results/quick-original-training",
        (false, false) => "results/reproduction",
        (false, true) => "results/original-training",
    };
    let out = args
        .out
        .clone()
        .unwrap_or_else(|| crate::project_root().join(default_out));
    Ok(Plan {
        figures,
        seeds,
        out,
        quick: args.quick,
        original_training: args.original_training,
    })
}

fn jobs_of(plan: &Plan) -> Vec<Job> {
    let mut jobs = Vec::new();
    for figure in &plan.figures {
        let id = &figure.config.id;
        let first = &figure.runs[0].params;
        jobs.push(Job::Expert {
            figure: id.clone(),
            env: figure.config.env.clone(),
            episodes: if plan.quick {
                figure.config.quick.expert_episodes
            } else {
                figure.config.expert_episodes
            },
            limits: EpisodeLimits {
                success_hold: first.success_hold,
                max_steps: first.max_episode_steps,
            },
            path: plan.expert_path(id),
        });
    }
    for (figure, &seeds) in plan.figures.iter().zip(&plan.seeds) {
        for seed in 0..seeds as u64 {
            for run in &figure.runs {
                jobs.push(Job::Run {
                    figure: figure.config.id.clone(),
                    method: run.method.clone(),
                    config: Box::new(run.config.clone()),
                    params: run.params.clone(),
                    seed,
                    dir: plan.run_dir(&figure.config.id, &run.method, seed),
                });
            }
        }
    }
    jobs
}

/// Runs the expert of `env` for `episodes` held-out episodes.
pub fn expert_baseline(env: &str, episodes: usize, limits: EpisodeLimits) -> anyhow::Result<ExpertBaseline> {
    let mut e = il_envs::make_env(env)?;
    let mut expert = il_experts::make_expert(env)?;
    let seeds = SeedStreams::new(0);
    let (mut returns, mut lengths, mut successes) = (Vec::new(), 0usize, Vec::new());
    for ep in 0..episodes {
        let seed = seeds.seed(Stream::User(1), 0, ep as u64);
        let context = format!("expert baseline of {env}, episode {ep}");
        let episode = run_episode(e.as_mut(), seed, limits, &context, |view| {
            expert.label(view.query()).map_err(|source| il_core::LoopError::Expert {
                context: format!("{context}, step {}", view.step),
                source,
            })
        })?;
        returns.push(episode.total_reward);
        lengths += episode.length;
        successes.extend(episode.success);
    }
    let (mean_return, return_ci) = mean_ci(&returns);
    Ok(ExpertBaseline {
        episodes,
        mean_return,
        return_ci,
        success_rate: (!successes.is_empty())
            .then(|| successes.iter().filter(|&&s| s).count() as f64 / successes.len() as f64),
        mean_length: lengths as f64 / episodes.max(1) as f64,
    })
}

fn run_job(job: &Job, checkpoint_every: Duration, bar: &ProgressBar) -> anyhow::Result<()> {
    match job {
        Job::Expert {
            env,
            episodes,
            limits,
            path,
            ..
        } => {
            bar.set_message(format!("{} episodes", episodes));
            let baseline = expert_baseline(env, *episodes, *limits)?;
            std::fs::create_dir_all(path.parent().unwrap_or(Path::new(".")))?;
            write_atomically(path, serde_json::to_string_pretty(&baseline)?.as_bytes())
        }
        Job::Run {
            config,
            params,
            seed,
            dir,
            ..
        } => {
            runner::run(config, params, *seed, dir, checkpoint_every, &mut |p| {
                bar.set_position((p.fraction * 1000.0) as u64);
                bar.set_message(runner::progress_message(p));
                true
            })?;
            Ok(())
        }
    }
}

fn check_writable(dir: &Path) -> anyhow::Result<()> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create the output folder {}", dir.display()))?;
    let probe = dir.join(".write-test");
    std::fs::write(&probe, b"ok").with_context(|| format!("cannot write in the output folder {}", dir.display()))?;
    let _ = std::fs::remove_file(probe);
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
    let shard = args.shard.as_deref().map(parse_shard).transpose()?;
    if args.jobs == Some(0) {
        bail!("--jobs 0: must be at least 1");
    }
    let plan = plan(&args)?;
    check_writable(&plan.out)?;
    let docs = match (&args.docs, plan.quick || plan.original_training) {
        (Some(d), _) => d.clone(),
        (None, false) => crate::project_root().join("docs"),
        (None, true) => plan.out.clone(),
    };
    if shard.is_none() {
        check_writable(&docs.join("figures"))?;
    }

    let all = jobs_of(&plan);
    let mine: Vec<Job> = match shard {
        Some((i, n)) => all
            .into_iter()
            .enumerate()
            .filter(|(k, _)| k % n == i - 1)
            .map(|(_, j)| j)
            .collect(),
        None => all,
    };
    let todo: VecDeque<Job> = mine.iter().filter(|j| !j.is_done()).cloned().collect();
    let todo_count = todo.len();
    let workers = args
        .jobs
        .unwrap_or_else(|| std::thread::available_parallelism().map_or(1, |n| n.get()))
        .min(todo.len().max(1));
    let started_unix = std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0, |d| d.as_secs());
    // The invocation's line is rewritten after every finished run, so a kill loses little of it.
    let log = |failed: usize| {
        log_invocation(
            &plan.out,
            &Invocation {
                started_unix,
                elapsed_seconds: started.elapsed().as_secs_f64(),
                workers,
                runs: todo_count,
                failed,
                shard: args.shard.clone(),
            },
        )
    };
    let log_lock = Mutex::new(());
    eprintln!(
        "{} runs in {} ({} finished already, {} to do, {workers} at a time){}",
        mine.len(),
        plan.out.display(),
        mine.len() - todo.len(),
        todo.len(),
        shard.map_or(String::new(), |(i, n)| format!(", shard {i} of {n}"))
    );

    let multi = MultiProgress::new();
    let total = multi.add(ProgressBar::new((mine.len() * 1000) as u64));
    total.set_style(
        ProgressStyle::with_template("all {bar:30} {pos:>7}/{len:7} {elapsed_precise} eta {eta_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    total.set_position(((mine.len() - todo.len()) * 1000) as u64);
    let job_style = ProgressStyle::with_template("{prefix:38} {bar:24} {percent:>3}% {elapsed:>5} {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    let queue = Mutex::new(todo);
    let failures = Mutex::new(Vec::new());
    let checkpoint_every = Duration::from_secs_f64(args.checkpoint_secs);
    std::thread::scope(|scope| {
        for _ in 0..workers {
            scope.spawn(|| {
                loop {
                    let Some(job) = queue.lock().unwrap_or_else(|e| e.into_inner()).pop_front() else {
                        break;
                    };
                    let bar = multi.insert_before(&total, ProgressBar::new(1000));
                    bar.set_style(job_style.clone());
                    bar.set_prefix(job.name());
                    let result = run_job(&job, checkpoint_every, &bar);
                    bar.finish_and_clear();
                    multi.remove(&bar);
                    total.inc(1000);
                    {
                        let _one_writer = log_lock.lock().unwrap_or_else(|e| e.into_inner());
                        let failed = failures.lock().map_or(0, |f| f.len()) + usize::from(result.is_err());
                        if let Err(e) = log(failed) {
                            total.println(format!("warning: {e:#}"));
                        }
                    }
                    if let Err(e) = result {
                        let msg = format!("{}: {e:#}", job.name());
                        total.println(format!("failed: {msg}"));
                        failures.lock().unwrap_or_else(|e| e.into_inner()).push(msg);
                    }
                }
            });
        }
    });
    total.finish_and_clear();
    let failures = failures.into_inner().unwrap_or_else(|e| e.into_inner());
    log(failures.len())?;
    if !failures.is_empty() {
        bail!(
            "{} of {} runs failed (finished runs are kept; rerun to resume): {}",
            failures.len(),
            mine.len(),
            failures.join("; ")
        );
    }
    if shard.is_some() {
        eprintln!("shard done; run once more without --shard to merge and make the report");
        return Ok(());
    }
    let written = crate::report::write(&plan, &docs)?;
    eprintln!("wrote {}", written.display());
    Ok(())
}

/// One invocation of the command on a results folder, as `invocations.jsonl` records it.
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
}

/// Writes `invocation` into `invocations.jsonl`, replacing its earlier line if there is one.
fn log_invocation(out: &Path, invocation: &Invocation) -> anyhow::Result<()> {
    let path = out.join("invocations.jsonl");
    let mut all: Vec<Invocation> = std::fs::read_to_string(&path)
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<Invocation>(l).ok())
        .filter(|i| i.started_unix != invocation.started_unix)
        .collect();
    all.push(invocation.clone());
    let text: String = all
        .iter()
        .map(|i| serde_json::to_string(i).map(|l| l + "\n"))
        .collect::<Result<_, _>>()?;
    write_atomically(&path, text.as_bytes())
}

/// The invocations that made the results in `out` (those that ran something).
pub fn invocations(out: &Path) -> Vec<Invocation> {
    std::fs::read_to_string(out.join("invocations.jsonl"))
        .unwrap_or_default()
        .lines()
        .filter_map(|l| serde_json::from_str::<Invocation>(l).ok())
        .filter(|i| i.runs > 0)
        .collect()
}

/// Reads the expert baseline of a figure.
pub fn read_baseline(plan: &Plan, figure: &str) -> anyhow::Result<ExpertBaseline> {
    read_json(&plan.expert_path(figure))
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

    fn args(figures: &[&str]) -> Args {
        Args {
            figures: figures.iter().map(|s| s.to_string()).collect(),
            seeds: None,
            jobs: None,
            quick: true,
            out: None,
            shard: None,
            original_training: false,
            docs: None,
            checkpoint_secs: 30.0,
        }
    }

    #[test]
    fn unknown_figures_are_named_with_the_known_ones() {
        let e = plan(&args(&["lunar-landr"])).err().unwrap().to_string();
        assert!(e.contains("`lunar-landr`") && e.contains("lunar-lander"), "{e}");
    }

    #[test]
    fn shards_split_the_run_list_without_overlap() {
        let p = plan(&args(&["lunar-lander"])).unwrap();
        let all: Vec<String> = jobs_of(&p).iter().map(Job::name).collect();
        let mut merged: Vec<String> = (0..3)
            .flat_map(|i| {
                jobs_of(&p)
                    .into_iter()
                    .enumerate()
                    .filter(move |(k, _)| k % 3 == i)
                    .map(|(_, j)| j.name())
            })
            .collect();
        merged.sort();
        let mut sorted = all.clone();
        sorted.sort();
        assert_eq!(merged, sorted);
    }
}
