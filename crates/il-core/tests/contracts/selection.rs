//! The loop's check of every selection, one deliberately bad selector per way to break the
//! contract, and what the query count is after a selection or a label fails.

use il_core::{
    Action, BetaSchedule, BudgetSchedule, Driver, Learner, LoopConfig, LoopError, Pick, Pool, QeDagger, SeededRng,
    SelectError, Selection, Selector,
};

use crate::common::{Correct, CountingExpert, Kind, Still, Track, expected, params};

/// A selector that is correct (the first B learner states) in iteration 1 and then picks what
/// `bad` says from the pool and the budget.
struct Bad {
    bad: fn(&Pool, usize) -> Vec<Pick>,
    everything: bool,
    calls: usize,
}

impl Bad {
    fn new(bad: fn(&Pool, usize) -> Vec<Pick>) -> Self {
        Bad {
            bad,
            everything: false,
            calls: 0,
        }
    }
}

impl Selector for Bad {
    fn name(&self) -> &str {
        "bad"
    }

    fn select(
        &mut self,
        pool: &Pool,
        _: &mut dyn Learner,
        budget: usize,
        _: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        self.calls += 1;
        let picks = if self.calls == 1 {
            let all = pool.learner_indices();
            let take = if self.everything {
                all.len()
            } else {
                budget.min(all.len())
            };
            all[..take].iter().map(|&index| pick(index)).collect()
        } else {
            (self.bad)(pool, budget)
        };
        Ok(Selection { picks })
    }

    fn labels_everything(&self) -> bool {
        self.everything
    }
}

fn pick(index: usize) -> Pick {
    Pick { index, utility: None }
}

/// Runs two iterations with beta 1/2 on 12-step episodes and budget `b`, and returns the error
/// of iteration 2 with the queries counted by then.
fn second_iteration_error(selector: Bad, b: usize, max_len: u64) -> (LoopError, u64, u64) {
    let config = LoopConfig {
        beta: BetaSchedule::Constant { beta: 0.5 },
        eval_episodes: 0,
        ..LoopConfig::qe_dagger(3, b)
    };
    let seed = 21;
    let mut run = QeDagger::new(
        params(config.clone()),
        seed,
        Track::new(max_len),
        CountingExpert::new(),
        Still::default(),
        selector,
    );
    let first = run.iterate().unwrap();
    let err = run.iterate().unwrap_err();
    // The labels of iteration 1, and the expert-driven steps of iteration 2, labelled as they
    // happened; none of the bad selection.
    let e = expected(&config, seed, 2, max_len);
    assert_eq!(run.state().total_queries, first.total_queries + e.expert_steps);
    assert_eq!(run.labelled().len() as u64, run.state().total_queries);
    assert_eq!(
        run.state().iteration,
        1,
        "the failed iteration is not counted as finished"
    );
    (err, e.learner_states, run.state().total_queries)
}

/// The replayed draws of iteration 2 of [`second_iteration_error`]'s runs (which do not
/// depend on the budget), checked to hold both kinds of state.
fn second_rollout() -> crate::common::Expected {
    let config = LoopConfig {
        beta: BetaSchedule::Constant { beta: 0.5 },
        ..LoopConfig::qe_dagger(3, 1)
    };
    let e = expected(&config, 21, 2, 1000);
    assert!(e.expert_steps > 3 && e.learner_states > 3, "{:?}", e.drivers);
    e
}

fn assert_bad_selection(err: &LoopError, reason: &str) {
    assert!(matches!(err, LoopError::BadSelection { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        format!("selector `bad` broke its contract in iteration 2: {reason}")
    );
}

/// The first learner-driven state of `pool`.
fn first_learner(pool: &Pool) -> usize {
    pool.learner_indices()[0]
}

#[test]
fn an_index_outside_the_pool_is_caught() {
    let (err, _, _) = second_iteration_error(Bad::new(|pool, _| vec![pick(pool.len())]), 2, 1000);
    let len = second_rollout().steps;
    assert_bad_selection(&err, &format!("picked index {len} of a pool of {len}"));
}

#[test]
fn an_expert_driven_state_is_caught() {
    fn expert_state(pool: &Pool, _: usize) -> Vec<Pick> {
        let k = pool.entries().iter().position(|e| e.driver == Driver::Expert).unwrap();
        vec![pick(k)]
    }
    let (err, _, _) = second_iteration_error(Bad::new(expert_state), 2, 1000);
    let k = second_rollout().first(Driver::Expert);
    assert_bad_selection(&err, &format!("picked expert-driven state {k}"));
}

#[test]
fn a_state_picked_twice_is_caught() {
    let (err, _, _) = second_iteration_error(
        Bad::new(|pool, _| vec![pick(first_learner(pool)), pick(first_learner(pool))]),
        2,
        1000,
    );
    let k = second_rollout().first(Driver::Learner);
    assert_bad_selection(&err, &format!("picked state {k} twice"));
}

#[test]
fn more_picks_than_the_budget_are_caught() {
    let over = |pool: &Pool, b: usize| pool.learner_indices()[..b + 1].iter().map(|&i| pick(i)).collect();
    let (err, learner_states, _) = second_iteration_error(Bad::new(over), 2, 1000);
    assert!(learner_states > 3);
    assert_bad_selection(&err, "picked 3 states with a budget of 2");
}

#[test]
fn a_nan_utility_is_caught() {
    let nan = |pool: &Pool, _: usize| {
        vec![Pick {
            index: first_learner(pool),
            utility: Some(f64::NAN),
        }]
    };
    let (err, _, _) = second_iteration_error(Bad::new(nan), 2, 1000);
    let k = second_rollout().first(Driver::Learner);
    assert_bad_selection(&err, &format!("gave state {k} a NaN utility"));
}

#[test]
fn picking_nothing_from_a_pool_within_the_budget_is_caught() {
    // A budget of 1000 holds every learner-driven state, so all of them must be picked.
    let (err, learner_states, _) = second_iteration_error(Bad::new(|_, _| Vec::new()), 1000, 1000);
    assert!(learner_states > 0);
    assert_bad_selection(
        &err,
        &format!(
            "picked 0 of the {learner_states} learner-driven states; with no more of them than the budget of 1000, \
             it must pick all"
        ),
    );
}

#[test]
fn picking_all_but_one_of_a_pool_exactly_the_budget_is_caught() {
    // The budget equals the number of learner-driven states of seed 21's second rollout.
    let b = second_rollout().learner_states as usize;
    let (err, learner_states, _) = second_iteration_error(
        Bad::new(|pool, _| {
            let all = pool.learner_indices();
            all[..all.len() - 1].iter().map(|&i| pick(i)).collect()
        }),
        b,
        1000,
    );
    assert_eq!(learner_states as usize, b);
    assert_bad_selection(
        &err,
        &format!(
            "picked {} of the {b} learner-driven states; with no more of them than the budget of {b}, it must \
             pick all",
            b - 1
        ),
    );
}

#[test]
fn a_label_everything_selector_that_leaves_states_out_is_caught() {
    let mut selector = Bad::new(|pool, _| vec![pick(first_learner(pool))]);
    selector.everything = true;
    let (err, learner_states, _) = second_iteration_error(selector, 1, 1000);
    assert!(learner_states > 1);
    assert_bad_selection(
        &err,
        &format!("labels everything but picked 1 of the {learner_states} learner-driven states"),
    );
}

#[test]
fn correct_selections_at_the_edges_pass() {
    // All of a pool of exactly B learner states; B of more than B; everything, past the budget.
    let config = LoopConfig {
        beta: BetaSchedule::Constant { beta: 0.5 },
        eval_episodes: 0,
        ..LoopConfig::qe_dagger(4, 1)
    };
    for seed in 0..30 {
        let b = expected(&config, seed, 1, 9).learner_states.max(1) as usize;
        for (kind, budget) in [(Kind::FirstB, b), (Kind::LastB, b), (Kind::Everything, 1)] {
            let config = LoopConfig {
                budget: BudgetSchedule::Constant { per_iteration: budget },
                ..config.clone()
            };
            let mut run = QeDagger::new(
                params(config),
                seed,
                Track::new(9),
                CountingExpert::new(),
                Still::default(),
                Correct::new(kind),
            );
            run.run(|_| {}).unwrap();
        }
    }
}

/// A run whose expert's call number `at` answers `bad`; returns the error and the run.
fn failing_expert(
    beta: BetaSchedule,
    at: u64,
    bad: Result<Action, String>,
) -> (LoopError, QeDagger<Track, CountingExpert, Still, Correct>) {
    let config = LoopConfig {
        beta,
        eval_episodes: 0,
        ..LoopConfig::qe_dagger(5, 3)
    };
    let mut run = QeDagger::new(
        params(config),
        8,
        Track::new(1000),
        CountingExpert::failing_at(at, bad),
        Still::default(),
        Correct::new(Kind::FirstB),
    );
    let err = run.run(|_| {}).unwrap_err();
    (err, run)
}

#[test]
fn a_label_outside_the_action_space_is_counted_as_a_query_but_not_kept() {
    // While the expert drives (iteration 1 of expert-first), call 3 labels step 2.
    let (err, run) = failing_expert(BetaSchedule::ExpertFirst, 3, Ok(Action::Discrete(7)));
    assert!(matches!(err, LoopError::BadLabel { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        "expert returned an invalid action during iteration 1, rollout episode 0, step 2: discrete \
         action 7 is not in 0..3"
    );
    assert_eq!(run.state().total_queries, 3);
    assert_eq!(run.labelled().len(), 2);
    assert_eq!(run.expert().calls.get(), 3);
    // While labelling the selection (the learner drives everything), call 2 labels pool state 1.
    // The three picks go to the expert as one batch, so all three are answered (queries), and
    // the two valid answers are kept.
    let (err, run) = failing_expert(BetaSchedule::Constant { beta: 0.0 }, 2, Ok(Action::Discrete(3)));
    assert_eq!(
        err.to_string(),
        "expert returned an invalid action during iteration 1, labelling pool state 1 (episode 0, step 1): \
         discrete action 3 is not in 0..3"
    );
    assert_eq!(run.state().total_queries, 3);
    assert_eq!(run.expert().calls.get(), 3);
    assert_eq!(run.labelled().len(), 2);
    assert_eq!(
        run.labelled().actions().to_vec(),
        [Action::Discrete(0), Action::Discrete(2)],
        "pool states 0 and 2 (steps 0 and 2) labelled step % 3"
    );
}

#[test]
fn a_failed_expert_call_is_not_counted_as_a_query() {
    let (err, run) = failing_expert(BetaSchedule::ExpertFirst, 3, Err("no answer".into()));
    assert!(matches!(err, LoopError::Expert { .. }), "{err:?}");
    assert_eq!(
        err.to_string(),
        "expert failed during iteration 1, rollout episode 0, step 2: no answer"
    );
    assert_eq!(run.state().total_queries, 2);
    assert_eq!(run.labelled().len(), 2);
    let (err, run) = failing_expert(BetaSchedule::Constant { beta: 0.0 }, 2, Err("no answer".into()));
    assert_eq!(
        err.to_string(),
        "expert failed during iteration 1, labelling pool state 1 (episode 0, step 1): no answer"
    );
    assert_eq!(run.state().total_queries, 1);
    assert_eq!(run.labelled().len(), 1);
}

#[test]
fn a_selection_lists_its_indices_and_the_mean_of_its_utilities() {
    let picks = |u: &[(usize, Option<f64>)]| Selection {
        picks: u.iter().map(|&(index, utility)| Pick { index, utility }).collect(),
    };
    let s = picks(&[(4, Some(1.0)), (2, Some(2.0)), (7, None), (3, Some(4.5))]);
    assert_eq!(s.indices(), vec![4, 2, 7, 3]);
    // The mean over the picks that carry one: (1 + 2 + 4.5) / 3.
    assert_eq!(s.mean_utility(), Some(7.5 / 3.0));
    assert_eq!(picks(&[(1, Some(-3.0))]).mean_utility(), Some(-3.0));
    assert_eq!(picks(&[(0, None), (5, None)]).mean_utility(), None);
    assert_eq!(Selection::default().mean_utility(), None);
    assert!(Selection::default().indices().is_empty());
}

#[test]
fn a_boxed_selector_is_the_selector() {
    let config = LoopConfig {
        beta: BetaSchedule::Constant { beta: 0.5 },
        eval_episodes: 0,
        ..LoopConfig::qe_dagger(3, 2)
    };
    for kind in [Kind::FirstB, Kind::Everything] {
        let boxed: Box<dyn Selector> = Box::new(Correct::new(kind));
        assert_eq!(boxed.name(), "correct");
        assert_eq!(boxed.labels_everything(), kind == Kind::Everything);
        let mut run = QeDagger::new(
            params(config.clone()),
            21,
            Track::new(1000),
            CountingExpert::new(),
            Still::default(),
            boxed,
        );
        let r = run.iterate().unwrap();
        let e = expected(&config, 21, 1, 1000);
        let picked = if kind == Kind::Everything { e.learner_states } else { 2 };
        assert_eq!(r.queries, e.expert_steps + picked, "{kind:?}");
    }
    // A boxed bad selector is named in the error.
    let boxed: Box<dyn Selector> = Box::new(Bad::new(|pool, _| vec![pick(pool.len())]));
    let mut run = QeDagger::new(
        params(config),
        21,
        Track::new(1000),
        CountingExpert::new(),
        Still::default(),
        boxed,
    );
    run.iterate().unwrap();
    let err = run.iterate().unwrap_err().to_string();
    assert!(
        err.starts_with("selector `bad` broke its contract in iteration 2: picked index"),
        "{err}"
    );
}
