//! `cargo xtask profile`: where one run's time goes, phase by phase (env steps, learner actions,
//! committee and selection, expert labels, training, evaluation), as a table and as JSON.
//!
//! The run's env, expert, learner and selector are wrapped in timers that share one clock sheet;
//! the loop itself is the one `run` and `reproduce-figures` use. Env steps taken between an
//! evaluation action and the next roll-out action count as evaluation.

use std::cell::RefCell;
use std::path::PathBuf;
use std::rc::Rc;
use std::time::{Duration, Instant};

use anyhow::Context;
use il_core::{
    Action, Committee, Env, EnvError, Expert, ExpertError, LabelledSet, Learner, LearnerError, Observation, Policy,
    Pool, QeDagger, Query, Reset, SeededRng, SelectError, Selection, Selector, Space, Step, UpdateStats,
};
use serde::Serialize;

use crate::experiment::RunConfig;
use crate::runner::learner_seed;

/// Arguments of `cargo xtask profile`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A method file of `data/experiments/` or a whole run config.
    #[arg(long)]
    pub config: PathBuf,
    /// The run's seed.
    #[arg(long, default_value_t = 0)]
    pub seed: u64,
    /// Stop after the first iteration that ends past this many seconds (or at the run's end).
    #[arg(long, default_value_t = 60.0)]
    pub seconds: f64,
}

/// The phases a run's time is split into, in the table's order.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Phase {
    /// `Env::reset` and `Env::step` in training roll-outs.
    EnvSteps,
    /// The learner's roll-out actions (`Policy::act`).
    LearnerActions,
    /// The learner's committee predictions.
    Committee,
    /// The selector, less the committee predictions it asked for.
    Selection,
    /// The expert's labels.
    ExpertLabels,
    /// The learner's updates.
    Training,
    /// Held-out evaluation: the learner's evaluation actions and the env steps they drive.
    Evaluation,
}

const PHASES: [Phase; 7] = [
    Phase::EnvSteps,
    Phase::LearnerActions,
    Phase::Committee,
    Phase::Selection,
    Phase::ExpertLabels,
    Phase::Training,
    Phase::Evaluation,
];

/// Time and calls per phase, filled by the timers.
#[derive(Default)]
struct Sheet {
    time: [Duration; 7],
    calls: [u64; 7],
    /// Whether the last learner action was an evaluation action.
    evaluating: bool,
}

impl Sheet {
    fn index(phase: Phase) -> usize {
        PHASES.iter().position(|&p| p == phase).expect("every phase is listed")
    }

    fn add(&mut self, phase: Phase, d: Duration) {
        let i = Self::index(phase);
        self.time[i] += d;
        self.calls[i] += 1;
    }

    fn time(&self, phase: Phase) -> Duration {
        self.time[Self::index(phase)]
    }
}

type Shared = Rc<RefCell<Sheet>>;

fn timed<T>(sheet: &Shared, phase: Phase, f: impl FnOnce() -> T) -> T {
    let t = Instant::now();
    let out = f();
    sheet.borrow_mut().add(phase, t.elapsed());
    out
}

struct TimedEnv<E> {
    inner: E,
    sheet: Shared,
}

impl<E: Env> Env for TimedEnv<E> {
    fn observation_space(&self) -> &Space {
        self.inner.observation_space()
    }
    fn action_space(&self) -> &Space {
        self.inner.action_space()
    }
    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        let phase = self.phase();
        timed(&self.sheet, phase, || self.inner.reset(seed))
    }
    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        let phase = self.phase();
        timed(&self.sheet, phase, || self.inner.step(action))
    }
}

impl<E> TimedEnv<E> {
    fn phase(&self) -> Phase {
        if self.sheet.borrow().evaluating {
            Phase::Evaluation
        } else {
            Phase::EnvSteps
        }
    }
}

struct TimedExpert<X> {
    inner: X,
    sheet: Shared,
}

impl<X: Expert> Expert for TimedExpert<X> {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        self.sheet.borrow_mut().evaluating = false;
        timed(&self.sheet, Phase::ExpertLabels, || self.inner.label(query))
    }

    fn label_batch(&mut self, queries: &[Query<'_>], actions: &mut Vec<Action>) -> Result<(), ExpertError> {
        self.sheet.borrow_mut().evaluating = false;
        timed(&self.sheet, Phase::ExpertLabels, || {
            self.inner.label_batch(queries, actions)
        })
    }
}

struct TimedLearner<L> {
    inner: L,
    sheet: Shared,
}

impl<L: Learner> Policy for TimedLearner<L> {
    fn act(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        self.sheet.borrow_mut().evaluating = false;
        timed(&self.sheet, Phase::LearnerActions, || self.inner.act(obs))
    }
}

impl<L: Learner> Learner for TimedLearner<L> {
    fn update(&mut self, data: &LabelledSet, rng: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        self.sheet.borrow_mut().evaluating = false;
        timed(&self.sheet, Phase::Training, || self.inner.update(data, rng))
    }
    fn committee(&mut self, states: &[&Observation], rng: &mut SeededRng) -> Result<Committee, LearnerError> {
        timed(&self.sheet, Phase::Committee, || self.inner.committee(states, rng))
    }
    fn act_eval(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        self.sheet.borrow_mut().evaluating = true;
        timed(&self.sheet, Phase::Evaluation, || self.inner.act_eval(obs))
    }
}

struct TimedSelector<S> {
    inner: S,
    sheet: Shared,
}

impl<S: Selector> Selector for TimedSelector<S> {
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
        self.sheet.borrow_mut().evaluating = false;
        let committee_before = self.sheet.borrow().time(Phase::Committee);
        let t = Instant::now();
        let out = self.inner.select(pool, learner, budget, rng);
        let mut sheet = self.sheet.borrow_mut();
        let inside = sheet.time(Phase::Committee) - committee_before;
        sheet.add(Phase::Selection, t.elapsed().saturating_sub(inside));
        out
    }
    fn labels_everything(&self) -> bool {
        self.inner.labels_everything()
    }
}

/// One phase's line of the profile.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct PhaseTime {
    /// The phase.
    pub phase: Phase,
    /// Seconds spent in it.
    pub seconds: f64,
    /// Its share of the wall time.
    pub share: f64,
    /// Calls timed (steps, actions, labels, updates, selections).
    pub calls: u64,
}

/// What `profile` measured.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Profile {
    /// The config profiled.
    pub config: String,
    /// Its seed.
    pub seed: u64,
    /// Iterations run.
    pub iterations: usize,
    /// Expert queries by then.
    pub total_queries: u64,
    /// Wall seconds of the iterations.
    pub wall_seconds: f64,
    /// Each phase.
    pub phases: Vec<PhaseTime>,
    /// What no phase covers: the loop's own work (pools, records, checks).
    pub other_seconds: f64,
}

/// Runs `run` from seed `seed` until past `seconds` or its end, timing every phase.
pub fn measure(run: &crate::experiment::CheckedRun, seed: u64, seconds: f64) -> anyhow::Result<Profile> {
    let sheet: Shared = Rc::default();
    let parts = run.parts()?;
    let mut dagger = QeDagger::new(
        run.params().clone(),
        seed,
        TimedEnv {
            inner: parts.env,
            sheet: sheet.clone(),
        },
        TimedExpert {
            inner: parts.expert,
            sheet: sheet.clone(),
        },
        TimedLearner {
            inner: run.new_learner(learner_seed(seed)),
            sheet: sheet.clone(),
        },
        TimedSelector {
            inner: parts.selector,
            sheet: sheet.clone(),
        },
    );
    let start = Instant::now();
    let (mut iterations, mut total_queries) = (0, 0);
    while !dagger.is_finished() && start.elapsed().as_secs_f64() < seconds {
        let record = dagger.iterate()?;
        iterations = record.iteration;
        total_queries = record.total_queries;
    }
    let wall = start.elapsed().as_secs_f64();
    let sheet = sheet.borrow();
    let phases: Vec<PhaseTime> = PHASES
        .iter()
        .enumerate()
        .map(|(i, &phase)| PhaseTime {
            phase,
            seconds: sheet.time[i].as_secs_f64(),
            share: sheet.time[i].as_secs_f64() / wall.max(f64::MIN_POSITIVE),
            calls: sheet.calls[i],
        })
        .collect();
    let covered: f64 = phases.iter().map(|p| p.seconds).sum();
    Ok(Profile {
        config: run.method().to_string(),
        seed,
        iterations,
        total_queries,
        wall_seconds: wall,
        phases,
        other_seconds: (wall - covered).max(0.0),
    })
}

/// The profile as a Markdown table.
pub fn table(p: &Profile) -> String {
    let mut out = format!(
        "{} iterations, {} queries, {:.2} s\n\n| phase | seconds | share | calls | per call |\n| --- | --- | --- | --- | --- |\n",
        p.iterations, p.total_queries, p.wall_seconds
    );
    for ph in &p.phases {
        let per_call = if ph.calls > 0 {
            format!("{:.1} µs", 1e6 * ph.seconds / ph.calls as f64)
        } else {
            "—".into()
        };
        let name = serde_json::to_value(ph.phase)
            .ok()
            .and_then(|v| v.as_str().map(str::to_string))
            .unwrap_or_default();
        out.push_str(&format!(
            "| {name} | {:.3} | {:.1}% | {} | {per_call} |\n",
            ph.seconds,
            100.0 * ph.share,
            ph.calls
        ));
    }
    out.push_str(&format!(
        "| other (the loop itself) | {:.3} | {:.1}% | | |\n",
        p.other_seconds,
        100.0 * p.other_seconds / p.wall_seconds.max(f64::MIN_POSITIVE)
    ));
    out
}

/// `cargo xtask profile`.
pub fn run(args: Args) -> anyhow::Result<()> {
    if !(args.seconds.is_finite() && args.seconds > 0.0) {
        anyhow::bail!("--seconds {}: must be a positive number of seconds", args.seconds);
    }
    let run = RunConfig::read_checked(&args.config)?;
    let profile =
        measure(&run, args.seed, args.seconds).with_context(|| format!("profiling {}", args.config.display()))?;
    println!("{}", table(&profile));
    println!("{}", serde_json::to_string_pretty(&profile)?);
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::experiment::experiments_dir;

    #[test]
    fn the_phases_cover_the_run_and_count_its_calls() {
        let path = experiments_dir().join("lunar-lander/qbc.json");
        let mut config = RunConfig::read(&path).unwrap();
        config.loop_config.max_queries = Some(12);
        config.loop_config.eval_episodes = 1;
        let run = config.check_as("qbc", &path).unwrap();
        let p = measure(&run, 0, 600.0).unwrap();
        assert_eq!(p.total_queries, 12);
        let calls = |phase: Phase| p.phases.iter().find(|x| x.phase == phase).unwrap().calls;
        // One update and one selection per iteration (each labels one state), one label each.
        assert_eq!(calls(Phase::Training), p.iterations as u64);
        assert_eq!(calls(Phase::Selection), p.iterations as u64);
        assert_eq!(calls(Phase::ExpertLabels), 12);
        assert!(
            calls(Phase::Committee) >= p.iterations as u64,
            "QBC asks a committee every iteration"
        );
        assert!(calls(Phase::LearnerActions) > 0 && calls(Phase::Evaluation) > 0);
        let covered: f64 = p.phases.iter().map(|x| x.seconds).sum();
        assert!(
            covered <= p.wall_seconds + 1e-6 && covered > 0.5 * p.wall_seconds,
            "{p:?}"
        );
        let t = table(&p);
        assert!(t.contains("| committee |") && t.contains("| evaluation |"), "{t}");
    }
}
