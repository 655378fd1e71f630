//! A pool of worker threads that takes jobs from one queue, with an indicatif bar per running
//! job and one for the whole list on a terminal, and plain lines where stderr is not one.

use std::collections::VecDeque;
use std::io::IsTerminal;
use std::sync::Mutex;
use std::time::Instant;

use indicatif::{MultiProgress, ProgressBar, ProgressStyle};

/// Something a worker can run.
pub trait Work: Sync {
    /// Its name on its progress bar and in failure messages.
    fn name(&self) -> String;
    /// Runs it; `bar` counts to 1000. `Ok(Some(why))`: it was left alone (another process runs it).
    fn run(&self, bar: &ProgressBar) -> anyhow::Result<Option<String>>;
}

/// What a pool of workers did not finish.
#[derive(Debug, Default)]
pub struct Unfinished {
    /// Jobs that failed, each as `name: error`.
    pub failed: Vec<String>,
    /// Jobs left to another process, each as `name: why`.
    pub left: Vec<String>,
}

/// Where the pool's messages go. On a terminal, above the bars; elsewhere (Slurm, nohup, CI),
/// where indicatif draws nothing and would swallow them, as plain lines on stderr, with one line
/// per finished job.
pub struct Lines {
    total: ProgressBar,
    plain: bool,
}

impl Lines {
    /// Prints `line` at once.
    pub fn say(&self, line: &str) {
        if self.plain {
            eprintln!("{line}");
        } else {
            self.total.println(line);
        }
    }
}

/// Runs `todo` on `workers` threads. `listed` is the size of the whole list (finished jobs
/// included) for the overall bar; `after_each` is called, one at a time, after each job with the
/// number of failures so far.
pub fn run_all<W: Work + Send>(
    todo: Vec<W>,
    listed: usize,
    workers: usize,
    after_each: &(dyn Fn(usize, &Lines) + Sync),
) -> Unfinished {
    let plain = !std::io::stderr().is_terminal();
    let done_already = listed - todo.len();
    let multi = MultiProgress::new();
    let total = multi.add(ProgressBar::new((listed * 1000) as u64));
    total.set_style(
        ProgressStyle::with_template("all {bar:30} {pos:>7}/{len:7} {elapsed_precise} eta {eta_precise} {msg}")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    total.set_position((done_already * 1000) as u64);
    let job_style = ProgressStyle::with_template("{prefix:38} {bar:24} {percent:>3}% {elapsed:>5} {msg}")
        .unwrap_or_else(|_| ProgressStyle::default_bar());
    let lines = Lines {
        total: total.clone(),
        plain,
    };
    let finished = std::sync::atomic::AtomicUsize::new(done_already);
    let queue = Mutex::new(VecDeque::from(todo));
    let unfinished = Mutex::new(Unfinished::default());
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
                    let started = Instant::now();
                    let result = job.run(&bar);
                    let (seconds, last) = (started.elapsed().as_secs_f64(), bar.message());
                    bar.finish_and_clear();
                    multi.remove(&bar);
                    total.inc(1000);
                    // Held through `after_each`, so that it runs one call at a time.
                    let mut left = unfinished.lock().unwrap_or_else(|e| e.into_inner());
                    let n = 1 + finished.fetch_add(1, std::sync::atomic::Ordering::Relaxed);
                    match result {
                        Ok(None) if plain => {
                            let last = if last.is_empty() {
                                String::new()
                            } else {
                                format!(", {last}")
                            };
                            lines.say(&format!("finished {n}/{listed}: {} in {seconds:.1}s{last}", job.name()));
                        }
                        Ok(None) => {}
                        Ok(Some(why)) => {
                            let msg = format!("{}: {why}", job.name());
                            lines.say(&format!("skipped: {msg}"));
                            left.left.push(msg);
                        }
                        Err(e) => {
                            let msg = format!("{}: {}", job.name(), crate::error_line(&e));
                            lines.say(&format!("failed: {msg}"));
                            left.failed.push(msg);
                        }
                    }
                    after_each(left.failed.len(), &lines);
                }
            });
        }
    });
    total.finish_and_clear();
    unfinished.into_inner().unwrap_or_else(|e| e.into_inner())
}
