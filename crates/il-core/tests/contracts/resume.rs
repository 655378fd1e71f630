//! A resumed run continues exactly as an uninterrupted one, counters and wall time included, and
//! an iteration without queries does not update the learner.

use il_core::{
    BetaSchedule, Learner, LoopConfig, LoopState, Pool, QeDagger, SeededRng, SelectError, Selection, Selector,
};

use crate::common::{Correct, CountingExpert, Kind, Still, Track, params};

fn config(iterations: usize) -> LoopConfig {
    LoopConfig {
        beta: BetaSchedule::Linear {
            start: 1.0,
            end: 0.0,
            iterations: 4,
        },
        eval_episodes: 2,
        ..LoopConfig::qe_dagger(iterations, 2)
    }
}

fn run(iterations: usize) -> QeDagger<Track, CountingExpert, Still, Correct> {
    QeDagger::new(
        params(config(iterations)),
        17,
        Track::new(8).with_success(),
        CountingExpert::new(),
        Still::default(),
        Correct::new(Kind::RandomB),
    )
}

#[test]
fn a_resumed_run_gives_the_records_of_an_uninterrupted_one() {
    let mut full = Vec::new();
    run(6).run(|r| full.push(r.clone())).unwrap();
    let mut first = run(3);
    first.run(|_| {}).unwrap();
    let state = first.state();
    assert_eq!((state.iteration, state.total_queries), (3, full[2].total_queries));
    // A labelled set that holds labels of a later, unfinished iteration too: they are dropped.
    let mut labelled = first.labelled().clone();
    labelled.push(
        il_core::Observation::vector(vec![0.0, 0.0]),
        il_core::Action::Discrete(0),
        il_core::Driver::Learner,
        4,
    );
    let mut rest = Vec::new();
    let mut resumed = run(6).resume(state, labelled);
    assert_eq!(resumed.labelled().len() as u64, state.total_queries);
    resumed.run(|r| rest.push(r.clone())).unwrap();
    assert_eq!(rest.len(), 3);
    for (a, b) in full[3..].iter().zip(&rest) {
        let (mut a, mut b) = (a.clone(), b.clone());
        assert!(b.wall_seconds >= state.elapsed_seconds, "{b:?}");
        (a.wall_seconds, b.wall_seconds) = (0.0, 0.0);
        assert_eq!(a, b);
    }
}

#[test]
fn wall_time_adds_to_the_time_before_a_resume() {
    let before = LoopState {
        iteration: 1,
        total_queries: 4,
        elapsed_seconds: 100.0,
    };
    let mut resumed = run(3).resume(before, il_core::LabelledSet::new());
    let r = resumed.iterate().unwrap();
    let after = resumed.state();
    assert!(r.wall_seconds >= 100.0 && r.wall_seconds < 160.0, "{r:?}");
    assert!(
        after.elapsed_seconds >= r.wall_seconds && after.elapsed_seconds < 160.0,
        "{after:?}"
    );
    assert_eq!((after.iteration, r.iteration), (2, 2));
    assert_eq!(after.total_queries, 4 + r.queries);
    // A fresh run's clock runs too.
    let mut fresh = run(3);
    fresh.iterate().unwrap();
    assert!(fresh.state().elapsed_seconds > 0.0);
}

/// Picks nothing: allowed while the pool holds more learner-driven states than the budget.
struct Nothing;

impl Selector for Nothing {
    fn name(&self) -> &str {
        "nothing"
    }
    fn select(&mut self, _: &Pool, _: &mut dyn Learner, _: usize, _: &mut SeededRng) -> Result<Selection, SelectError> {
        Ok(Selection::default())
    }
}

#[test]
fn an_iteration_without_queries_does_not_update_the_learner() {
    let c = LoopConfig {
        beta: BetaSchedule::Constant { beta: 0.0 },
        eval_episodes: 0,
        ..LoopConfig::qe_dagger(3, 1)
    };
    let learner = Still::default();
    let updates = learner.updates.clone();
    // Episodes of 1000 steps or so: always more learner states than the budget of 1.
    let mut run = QeDagger::new(params(c), 4, Track::new(1000), CountingExpert::new(), learner, Nothing);
    let r = run.iterate().unwrap();
    assert!(r.train_steps > 1, "{r:?}");
    assert_eq!(
        (r.queries, r.total_queries, r.train_loss, r.mean_utility),
        (0, 0, None, None)
    );
    assert_eq!(updates.get(), 0);
}
