//! The loop end to end on PointMass: QE-DAgger needs far fewer queries than DAgger, and a run is
//! a function of its seed.

use il_core::{BudgetSchedule, Check, LoopConfig, QeDagger};
use il_select::{All, Uniform};

use crate::common::{OffsetNearestNeighbour, point_mass_run, without_wall_time};

/// Queries made by the first iteration whose evaluation matched the expert (every one of the
/// evaluation episodes solved), if any did.
fn queries_to_expert_level(records: &[il_core::IterationRecord]) -> Option<u64> {
    records
        .iter()
        .find(|r| r.eval_success_rate == Some(1.0))
        .map(|r| r.total_queries)
}

fn config(iterations: usize) -> LoopConfig {
    let mut c = LoopConfig::qe_dagger(iterations, 1);
    c.eval_episodes = 20;
    c
}

#[test]
fn qe_dagger_reaches_the_expert_with_far_fewer_queries_than_dagger() {
    let mut dagger_total = 0;
    let mut qe_total = 0;
    for seed in 0..3 {
        let (dagger, _) = point_mass_run(config(40), seed, All);
        let (qe, _) = point_mass_run(config(400), seed, Uniform);
        let d = queries_to_expert_level(&dagger).expect("DAgger reaches the expert within 40 iterations");
        let q = queries_to_expert_level(&qe).expect("QE-DAgger reaches the expert within 400 iterations");
        eprintln!("seed {seed}: DAgger reached the expert after {d} queries, QE-DAgger (uniform, B = 1) after {q}");
        dagger_total += d;
        qe_total += q;
    }
    assert!(
        qe_total * 2 <= dagger_total,
        "QE-DAgger needed {qe_total} queries over 3 seeds, DAgger {dagger_total}"
    );
}

#[test]
fn classic_dagger_labels_every_state_and_qe_dagger_one_per_iteration() {
    let (dagger, _) = point_mass_run(config(5), 3, All);
    for r in &dagger {
        assert_eq!(
            r.queries as usize, r.train_steps,
            "DAgger labels every visited state: {r:?}"
        );
    }
    let (qe, _) = point_mass_run(config(5), 3, Uniform);
    // Iteration 1 is driven and labelled by the expert; then one query per iteration.
    assert_eq!(qe[0].queries as usize, qe[0].train_steps);
    assert_eq!(qe[0].beta, 1.0);
    for r in &qe[1..] {
        assert_eq!((r.queries, r.beta), (1, 0.0), "{r:?}");
    }
    assert_eq!(qe[4].total_queries, qe[0].total_queries + 4);
    assert_eq!(qe[4].labelled as u64, qe[4].total_queries);
}

#[test]
fn the_same_seed_gives_the_same_records() {
    let (a, _) = point_mass_run(config(30), 11, Uniform);
    let (b, _) = point_mass_run(config(30), 11, Uniform);
    let (c, _) = point_mass_run(config(30), 12, Uniform);
    assert_eq!(without_wall_time(&a), without_wall_time(&b));
    assert_ne!(without_wall_time(&a), without_wall_time(&c));
}

/// The records of a fixed short run, hashed: any change to the loop, the seed streams, the
/// PointMass env or the uniform selector that shifts a single bit of a run shows up here.
#[test]
fn golden_hash_of_a_short_qe_dagger_run() {
    let (records, _) = point_mass_run(config(25), 2018, Uniform);
    let mut hash: u64 = 0xcbf2_9ce4_8422_2325;
    for line in without_wall_time(&records).iter().map(|r| r.to_json_line()) {
        for byte in line.bytes() {
            hash = (hash ^ u64::from(byte)).wrapping_mul(0x0000_0100_0000_01b3);
        }
    }
    const GOLDEN: u64 = 0x397d_4bda_0c28_1f23;
    assert_eq!(
        hash, GOLDEN,
        "the records of the golden PointMass run changed; if the change is intended, set GOLDEN to {hash:#x}"
    );
}

#[test]
fn a_resumed_run_continues_exactly_like_an_uninterrupted_one() {
    let (full, _) = point_mass_run(config(20), 5, Uniform);
    let (first_half, run) = point_mass_run(config(10), 5, Uniform);
    assert_eq!(without_wall_time(&first_half), without_wall_time(&full[..10]));
    // A checkpoint is the loop's counters and labelled set, plus the learner's parameters; this
    // learner's parameters are its labelled set.
    let state = run.state();
    let labelled = run.labelled().clone();
    let mut learner = OffsetNearestNeighbour::default();
    let mut rng = il_core::SeedStreams::new(0).rng(il_core::Stream::User(0), 0, 0);
    il_core::Learner::update(&mut learner, &labelled, &mut rng).unwrap();
    let mut resumed = QeDagger::new(
        config(20).check().unwrap(),
        5,
        il_envs::PointMass::discrete(),
        il_envs::PointMassExpert::Discrete,
        learner,
        Uniform,
    )
    .resume(state, labelled);
    let mut second_half = Vec::new();
    resumed.run(|r| second_half.push(r.clone())).unwrap();
    assert_eq!(without_wall_time(&second_half), without_wall_time(&full[10..]));
}

#[test]
fn a_budget_ramp_raises_the_queries_per_iteration() {
    let mut c = config(6);
    c.budget = BudgetSchedule::LinearRamp {
        start: 1,
        end: 6,
        iterations: 6,
    };
    c.eval_episodes = 0;
    let (records, _) = point_mass_run(c, 1, Uniform);
    let queries: Vec<u64> = records[1..].iter().map(|r| r.queries).collect();
    assert_eq!(queries, vec![2, 3, 4, 5, 6]);
    assert!(records.iter().all(|r| r.eval_mean_return.is_none()));
}

#[test]
fn max_queries_stops_the_run() {
    let mut c = config(1000);
    c.max_queries = Some(60);
    let (records, run) = point_mass_run(c, 4, Uniform);
    assert!(run.is_finished());
    let last = records.last().unwrap();
    assert!(last.total_queries >= 60 && records[records.len() - 2].total_queries < 60);
    // The last iteration is always evaluated.
    assert!(last.eval_success_rate.is_some());
}
