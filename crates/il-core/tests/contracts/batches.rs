//! Labelling in batches: the states a selector picks from one roll-out go to the expert in one
//! `label_batch` call, with the same records as labelling them one at a time, and a batch that
//! fails midway keeps the answers before the failure.

use std::cell::RefCell;
use std::rc::Rc;

use il_core::{Action, BetaSchedule, Expert, ExpertError, IterationRecord, LoopConfig, LoopError, QeDagger, Query};

use crate::common::{Correct, CountingExpert, Kind, Still, Track, params};

/// [`CountingExpert`]'s answers, given in batches whose sizes it logs; with `fail_after`, every
/// batch answers that many states and then fails (with `short`, it returns without an error).
struct Batching {
    inner: CountingExpert,
    sizes: Rc<RefCell<Vec<usize>>>,
    fail_after: Option<usize>,
    short: bool,
}

impl Batching {
    fn new() -> Self {
        Batching {
            inner: CountingExpert::new(),
            sizes: Rc::default(),
            fail_after: None,
            short: false,
        }
    }
}

impl Expert for Batching {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        self.sizes.borrow_mut().push(1);
        self.inner.label(query)
    }

    fn label_batch(&mut self, queries: &[Query<'_>], actions: &mut Vec<Action>) -> Result<(), ExpertError> {
        self.sizes.borrow_mut().push(queries.len());
        for (k, q) in queries.iter().enumerate() {
            if self.fail_after == Some(k) {
                return if self.short {
                    Ok(())
                } else {
                    Err(ExpertError::new("the person closed the page"))
                };
            }
            actions.push(self.inner.label(*q)?);
        }
        Ok(())
    }
}

fn config(beta: BetaSchedule) -> LoopConfig {
    LoopConfig {
        beta,
        eval_episodes: 0,
        ..LoopConfig::qe_dagger(6, 3)
    }
}

fn run<X: Expert>(expert: X, beta: BetaSchedule, kind: Kind) -> (Vec<IterationRecord>, Result<(), LoopError>) {
    let mut run = QeDagger::new(
        params(config(beta)),
        8,
        Track::new(40),
        expert,
        Still::default(),
        Correct::new(kind),
    );
    let mut records = Vec::new();
    let out = run.run(|r| records.push(r.clone()));
    (records, out)
}

fn without_clock(mut records: Vec<IterationRecord>) -> Vec<IterationRecord> {
    for r in &mut records {
        r.wall_seconds = 0.0;
    }
    records
}

#[test]
fn each_selection_is_one_batch_and_the_records_equal_labelling_one_at_a_time() {
    for kind in [Kind::FirstB, Kind::RandomB, Kind::Everything] {
        let expert = Batching::new();
        let sizes = expert.sizes.clone();
        let (batched, out) = run(expert, BetaSchedule::Constant { beta: 0.0 }, kind);
        out.unwrap();
        let (single, out) = run(CountingExpert::new(), BetaSchedule::Constant { beta: 0.0 }, kind);
        out.unwrap();
        assert_eq!(without_clock(batched.clone()), without_clock(single), "{kind:?}");
        // One call per iteration, of the iteration's picks.
        let sizes = sizes.borrow().clone();
        assert_eq!(
            sizes,
            batched.iter().map(|r| r.queries as usize).collect::<Vec<_>>(),
            "{kind:?}"
        );
        if kind == Kind::Everything {
            assert!(sizes.iter().any(|&n| n > 3), "{kind:?}: {sizes:?}");
        } else {
            assert!(
                sizes.iter().all(|&n| n <= 3) && sizes.contains(&3),
                "{kind:?}: {sizes:?}"
            );
        }
    }
}

#[test]
fn expert_driven_steps_are_asked_one_at_a_time_as_they_happen() {
    let expert = Batching::new();
    let sizes = expert.sizes.clone();
    let (records, out) = run(expert, BetaSchedule::ExpertFirst, Kind::FirstB);
    out.unwrap();
    // Iteration 1: the expert drives every step, each labelled as it is taken; then the learner
    // drives and each iteration's picks are one batch.
    let mut want = vec![1; records[0].queries as usize];
    want.extend(records[1..].iter().map(|r| r.queries as usize));
    assert!(
        want.len() > records.len(),
        "iteration 1 has several expert-driven steps"
    );
    assert_eq!(*sizes.borrow(), want);
}

/// A QE-DAgger run (3 picks per iteration) whose expert answers `answered` states of each batch
/// and then fails (`short`: returns without an error); its error and the run.
fn failing_batch(answered: usize, short: bool) -> (LoopError, QeDagger<Track, Batching, Still, Correct>) {
    let mut expert = Batching::new();
    expert.fail_after = Some(answered);
    expert.short = short;
    let mut run = QeDagger::new(
        params(config(BetaSchedule::Constant { beta: 0.0 })),
        8,
        Track::new(1000),
        expert,
        Still::default(),
        Correct::new(Kind::FirstB),
    );
    let err = run.run(|_| {}).unwrap_err();
    (err, run)
}

#[test]
fn a_batch_that_fails_midway_keeps_the_answers_before_it() {
    let (err, run) = failing_batch(2, false);
    assert_eq!(
        err.to_string(),
        "expert failed during iteration 1, labelling pool state 2 (episode 0, step 2): the person closed the page"
    );
    assert_eq!(run.state().total_queries, 2);
    assert_eq!(
        run.labelled().actions().to_vec(),
        [Action::Discrete(0), Action::Discrete(1)]
    );
}

#[test]
fn a_batch_answered_short_without_an_error_is_an_error() {
    let (err, run) = failing_batch(1, true);
    assert_eq!(
        err.to_string(),
        "expert failed during iteration 1, labelling 3 pool states in one batch: the expert gave 1 actions for 3 states"
    );
    assert!(matches!(err, LoopError::Expert { .. }));
    assert_eq!(run.state().total_queries, 0, "a short batch is not taken as labels");
}
