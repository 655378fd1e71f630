//! The query count, the x axis of every result: over many random configs, the loop's
//! `queries` and `total_queries` equal the expert's own count and `expert-driven steps +
//! min(B, learner-driven states)` (all learner-driven states for a label-everything selector).

use il_core::rand::SeedableRng;
use il_core::{QeDagger, SeededRng};

use crate::common::{CountingExpert, Kind, Still, Track, expected, params, random_case};

/// Runs one random case with one selector kind and checks every record against the replayed
/// draws and the expert's count.
fn check_case(case: u64, kind: Kind) {
    let mut rng = SeededRng::seed_from_u64(case);
    let (config, max_len) = random_case(&mut rng);
    let seed = case * 7 + 3;
    let expert = CountingExpert::new();
    let calls = expert.calls.clone();
    let learner = Still::default();
    let updates = learner.updates.clone();
    let mut run = QeDagger::new(
        params(config.clone()),
        seed,
        Track::new(max_len),
        expert,
        learner,
        crate::common::Correct::new(kind),
    );
    let mut total = 0;
    let mut iterations = 0;
    let mut updates_expected = 0;
    let why = format!("case {case}, {kind:?}: {config:?}, episodes up to {max_len} steps");
    run.run(|r| {
        iterations += 1;
        let e = expected(&config, seed, r.iteration, max_len);
        let picked = if kind == Kind::Everything {
            e.learner_states
        } else {
            e.learner_states.min(config.budget.budget(r.iteration) as u64)
        };
        total += e.expert_steps + picked;
        updates_expected += usize::from(e.expert_steps + picked > 0);
        assert_eq!(r.iteration, iterations, "{why}");
        assert_eq!(
            r.queries,
            e.expert_steps + picked,
            "queries of iteration {}: {why}",
            r.iteration
        );
        assert_eq!(
            r.total_queries, total,
            "total queries after iteration {}: {why}",
            r.iteration
        );
        assert_eq!(
            calls.get(),
            total,
            "expert calls after iteration {}: {why}",
            r.iteration
        );
        assert_eq!(
            r.labelled as u64, total,
            "labels after iteration {}: {why}",
            r.iteration
        );
        assert_eq!(r.train_steps, e.steps, "steps of iteration {}: {why}", r.iteration);
        assert_eq!(r.beta, config.beta.beta(r.iteration), "{why}");
        assert_eq!(r.budget, config.budget.budget(r.iteration), "{why}");
        assert_eq!(
            updates.get(),
            updates_expected,
            "updates after iteration {}: {why}",
            r.iteration
        );
        assert_eq!(r.train_loss, (e.expert_steps + picked > 0).then_some(0.5), "{why}");
    })
    .unwrap();
    // The run stops at its iteration limit or once it reached its query limit, not earlier.
    let limit_reached = config.max_queries.is_some_and(|m| total >= m);
    assert!(iterations == config.iterations || limit_reached, "{why}");
    if let Some(m) = config.max_queries
        && iterations > 1
    {
        let before_last = total - expected_queries(&config, seed, iterations, max_len, kind);
        assert!(before_last < m, "the run went on after reaching {m} queries: {why}");
    }
    assert_eq!(run.state().total_queries, total, "{why}");
    assert_eq!(run.state().iteration, iterations, "{why}");
    assert_eq!(run.labelled().len() as u64, total, "{why}");
}

fn expected_queries(config: &il_core::LoopConfig, seed: u64, i: usize, max_len: u64, kind: Kind) -> u64 {
    let e = expected(config, seed, i, max_len);
    if kind == Kind::Everything {
        e.expert_steps + e.learner_states
    } else {
        e.expert_steps + e.learner_states.min(config.budget.budget(i) as u64)
    }
}

#[test]
fn queries_are_expert_steps_plus_min_budget_learner_states_over_random_configs() {
    for case in 0..400 {
        for kind in [Kind::FirstB, Kind::LastB, Kind::RandomB] {
            check_case(case, kind);
        }
    }
}

#[test]
fn a_label_everything_selector_is_charged_every_learner_state_over_random_configs() {
    for case in 0..400 {
        check_case(case, Kind::Everything);
    }
}

#[test]
fn the_random_cases_cover_the_branches_they_are_meant_to() {
    // The generator must give cases where the budget binds and where it does not, with and
    // without expert-driven steps, or the properties above would check less than they claim.
    let (mut binds, mut slack, mut mixed, mut learner_only, mut expert_only) = (0, 0, 0, 0, 0);
    for case in 0..400 {
        let mut rng = SeededRng::seed_from_u64(case);
        let (config, max_len) = random_case(&mut rng);
        let seed = case * 7 + 3;
        for i in 1..=config.iterations {
            let e = expected(&config, seed, i, max_len);
            let b = config.budget.budget(i) as u64;
            if e.learner_states > b {
                binds += 1;
            } else if e.learner_states > 0 {
                slack += 1;
            }
            match (e.expert_steps > 0, e.learner_states > 0) {
                (true, true) => mixed += 1,
                (false, true) => learner_only += 1,
                (true, false) => expert_only += 1,
                (false, false) => unreachable!("an episode has at least one step"),
            }
        }
    }
    for (what, n) in [
        ("budget binds", binds),
        ("budget does not bind", slack),
        ("mixed", mixed),
        ("learner only", learner_only),
        ("expert only", expert_only),
    ] {
        assert!(n >= 50, "only {n} iterations where {what}");
    }
}
