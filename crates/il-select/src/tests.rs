//! Selector behaviour on hand-made pools and committees whose right answer is known.

// Built with one selector feature at a time in CI, where some helpers go unused.
#![allow(dead_code)]

use il_core::{
    Action, CategoricalCommittee, Committee, Driver, GaussianCommittee, LabelledSet, Learner, LearnerError,
    Observation, Policy, Pool, PoolEntry, SeedStreams, SeededRng, Selection, Selector, Stream, UpdateStats,
};

/// A learner whose committee is a fixed function of the observation: each member's class
/// probabilities (categorical) or action means (gaussian).
struct Scripted {
    members: fn(&[f32]) -> Vec<Vec<f32>>,
    gaussian: bool,
}

impl Policy for Scripted {
    fn act(&mut self, _: &Observation) -> Result<Action, LearnerError> {
        Ok(Action::Discrete(0))
    }
}

impl Learner for Scripted {
    fn update(&mut self, _: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        Ok(UpdateStats::default())
    }

    fn committee(&mut self, states: &[&Observation], _: &mut SeededRng) -> Result<Committee, LearnerError> {
        let rows: Vec<Vec<Vec<f32>>> = states.iter().map(|s| (self.members)(&s.to_vec())).collect();
        let (m, k) = (rows[0].len(), rows[0][0].len());
        let flat: Vec<f32> = rows.into_iter().flatten().flatten().collect();
        Ok(if self.gaussian {
            Committee::Gaussian(GaussianCommittee::new(states.len(), m, k, flat, None)?)
        } else {
            Committee::Categorical(CategoricalCommittee::new(states.len(), m, k, flat)?)
        })
    }
}

/// A pool of one episode: state `i` is `points[i]` (for learner and expert alike), driven by
/// `drivers[i]`. The test modules of the crate share it.
pub(crate) fn pool<P: AsRef<[f32]>>(points: &[P], drivers: &[Driver]) -> Pool {
    let mut pool = Pool::new();
    for (step, (p, d)) in points.iter().zip(drivers).enumerate() {
        let obs = Observation::vector(p.as_ref().to_vec());
        pool.push(PoolEntry {
            expert_obs: obs.clone(),
            obs,
            driver: *d,
            episode: 0,
            step,
        });
    }
    pool
}

fn learner_pool(points: &[&[f32]]) -> Pool {
    pool(points, &vec![Driver::Learner; points.len()])
}

fn select(selector: &mut dyn Selector, pool: &Pool, learner: &mut dyn Learner, budget: usize) -> Selection {
    let mut rng = SeedStreams::new(1).rng(Stream::Selection, 1, 0);
    selector.select(pool, learner, budget, &mut rng).unwrap()
}

/// Members agree (both certain of action 0) at x <= 0 and disagree more and more as x grows
/// to 1, where the second is certain of action 1.
fn disagree_with_x(s: &[f32]) -> Vec<Vec<f32>> {
    let d = s[0].clamp(0.0, 1.0);
    vec![vec![1.0, 0.0], vec![1.0 - d, d]]
}

/// Two-dimensional means whose spread grows with |x|.
fn spread_with_x(s: &[f32]) -> Vec<Vec<f32>> {
    let a = s[0].abs();
    vec![vec![a, 0.0], vec![-a, 0.5 * a], vec![0.0, -0.5 * a]]
}

#[cfg(feature = "qbc")]
mod qbc {
    use super::*;
    use crate::{Qbc, QbcMeasure, TopB};

    #[test]
    fn the_disagreeing_state_wins() {
        let pool = learner_pool(&[&[-1.0], &[0.2], &[0.9], &[0.5]]);
        let mut learner = Scripted {
            members: disagree_with_x,
            gaussian: false,
        };
        let s = select(&mut TopB(Qbc::default()), &pool, &mut learner, 1);
        assert_eq!(s.indices(), vec![2]);
        let ranking = select(&mut TopB(Qbc::default()), &pool, &mut learner, 4);
        assert_eq!(ranking.indices(), vec![2, 3, 1, 0]);
        // Where all members agree, JS is exactly zero.
        assert_eq!(ranking.picks[3].utility, Some(0.0));
    }

    #[test]
    fn every_measure_ranks_confident_disagreement_first() {
        let pool = learner_pool(&[&[-1.0], &[0.9]]);
        for measure in [
            QbcMeasure::JensenShannon,
            QbcMeasure::KlToConsensus,
            QbcMeasure::Entropy,
        ] {
            let mut learner = Scripted {
                members: disagree_with_x,
                gaussian: false,
            };
            let s = select(&mut TopB(Qbc::new(measure)), &pool, &mut learner, 1);
            assert_eq!(s.indices(), vec![1], "{measure:?}");
        }
    }

    #[test]
    fn a_gaussian_committee_is_a_clear_error() {
        let pool = learner_pool(&[&[0.5]]);
        let mut learner = Scripted {
            members: spread_with_x,
            gaussian: true,
        };
        let mut rng = SeedStreams::new(1).rng(Stream::Selection, 1, 0);
        let err = TopB(Qbc::default())
            .select(&pool, &mut learner, 1, &mut rng)
            .unwrap_err()
            .to_string();
        assert!(err.contains("categorical") && err.contains("gaussian"), "{err}");
    }

    #[test]
    fn expert_driven_states_are_never_candidates() {
        let pool = pool(
            &[&[0.9], &[0.1], &[0.8]],
            &[Driver::Expert, Driver::Learner, Driver::Expert],
        );
        let mut learner = Scripted {
            members: disagree_with_x,
            gaussian: false,
        };
        assert_eq!(
            select(&mut TopB(Qbc::default()), &pool, &mut learner, 3).indices(),
            vec![1]
        );
    }
}

#[cfg(feature = "uncertainty")]
mod uncertainty {
    use super::*;
    use crate::{TopB, Uncertainty, VarianceRule};

    #[test]
    fn the_most_uncertain_state_wins_under_both_rules() {
        let pool = learner_pool(&[&[0.1], &[-0.8], &[0.4]]);
        for rule in [VarianceRule::Sum, VarianceRule::Norm] {
            let mut learner = Scripted {
                members: spread_with_x,
                gaussian: true,
            };
            assert_eq!(
                select(&mut TopB(Uncertainty::new(rule)), &pool, &mut learner, 2).indices(),
                vec![1, 2],
                "{rule:?}"
            );
        }
    }
}

#[cfg(all(feature = "density", feature = "uncertainty"))]
mod density {
    use super::*;
    use crate::{DensityWeighted, Similarity, TopB, Uncertainty};

    /// Thesis figure 3.2: the outlier A is the most uncertain state, but B, almost as uncertain
    /// and inside the cluster the learner keeps visiting, is the one worth labelling.
    #[test]
    fn density_weighting_prefers_the_dense_state_over_the_outlier() {
        let points: [&[f32]; 6] = [
            &[0.5, 0.0],
            &[0.52, 0.05],
            &[0.48, -0.05],
            &[0.6, 0.02],
            &[0.9, 6.0],
            &[0.45, 0.01],
        ];
        let pool = learner_pool(&points);
        // Uncertainty grows with x: A (index 4, x = 0.9) beats B (index 3, x = 0.6).
        let mut learner = Scripted {
            members: spread_with_x,
            gaussian: true,
        };
        assert_eq!(
            select(&mut TopB(Uncertainty::default()), &pool, &mut learner, 1).indices(),
            vec![4]
        );
        for sim in [
            Similarity::default(),
            Similarity::MeanInverseDistance,
            Similarity::Gaussian { bandwidth: 0.5 },
        ] {
            let mut weighted = TopB(DensityWeighted::new(Uncertainty::default(), 1.0).with_similarity(sim));
            assert_eq!(
                select(&mut weighted, &pool, &mut learner, 1).indices(),
                vec![3],
                "{sim:?}"
            );
        }
        // Weight 0 turns density weighting off.
        let mut off = TopB(DensityWeighted::new(Uncertainty::default(), 0.0));
        assert_eq!(select(&mut off, &pool, &mut learner, 1).indices(), vec![4]);
    }

    #[test]
    fn features_restrict_the_distance() {
        // On value 1 alone, index 0 is the outlier; on value 0 alone, index 2 is.
        let pool = learner_pool(&[&[0.5, 9.0], &[0.5, 0.0], &[5.0, 0.1]]);
        let mut learner = Scripted {
            members: |_| vec![vec![1.0], vec![-1.0]],
            gaussian: true,
        };
        let mut on_first = TopB(DensityWeighted::new(Uncertainty::default(), 1.0).with_features(0, 1));
        let mut on_second = TopB(DensityWeighted::new(Uncertainty::default(), 1.0).with_features(1, 2));
        assert_eq!(
            *select(&mut on_first, &pool, &mut learner, 3).indices().last().unwrap(),
            2
        );
        assert_eq!(
            *select(&mut on_second, &pool, &mut learner, 3).indices().last().unwrap(),
            0
        );
    }
}

#[cfg(feature = "uniform")]
mod uniform {
    use super::*;
    use crate::Uniform;

    #[test]
    fn b_distinct_learner_states_without_replacement() {
        let points: Vec<[f32; 1]> = (0..50).map(|i| [i as f32]).collect();
        let refs: Vec<&[f32]> = points.iter().map(|p| p.as_slice()).collect();
        let drivers: Vec<Driver> = (0..50)
            .map(|i| if i % 5 == 0 { Driver::Expert } else { Driver::Learner })
            .collect();
        let pool = pool(&refs, &drivers);
        let mut learner = Scripted {
            members: disagree_with_x,
            gaussian: false,
        };
        let mut seen = std::collections::HashSet::new();
        for seed in 0..20 {
            let mut rng = SeedStreams::new(seed).rng(Stream::Selection, 1, 0);
            let s = Uniform.select(&pool, &mut learner, 10, &mut rng).unwrap();
            let idx = s.indices();
            assert_eq!(idx.len(), 10);
            assert_eq!(
                idx.iter().collect::<std::collections::HashSet<_>>().len(),
                10,
                "duplicates in {idx:?}"
            );
            assert!(
                idx.iter().all(|&i| i % 5 != 0),
                "picked an expert-driven state: {idx:?}"
            );
            seen.extend(idx);
        }
        // Over 20 draws, most of the 40 learner states come up: the draw really is random.
        assert!(seen.len() > 30, "only {} distinct states over 20 draws", seen.len());
    }

    #[test]
    fn a_budget_larger_than_the_pool_labels_the_whole_pool() {
        let pool = learner_pool(&[&[0.0], &[1.0], &[2.0]]);
        let mut learner = Scripted {
            members: disagree_with_x,
            gaussian: false,
        };
        assert_eq!(select(&mut Uniform, &pool, &mut learner, 10).indices(), vec![0, 1, 2]);
    }

    #[test]
    fn the_same_seed_draws_the_same_states() {
        let points: Vec<[f32; 1]> = (0..30).map(|i| [i as f32]).collect();
        let refs: Vec<&[f32]> = points.iter().map(|p| p.as_slice()).collect();
        let pool = learner_pool(&refs);
        let mut learner = Scripted {
            members: disagree_with_x,
            gaussian: false,
        };
        assert_eq!(
            select(&mut Uniform, &pool, &mut learner, 5),
            select(&mut Uniform, &pool, &mut learner, 5)
        );
    }
}

/// Whether this build has the il-select feature `name`.
fn enabled(name: &str) -> bool {
    match name {
        "all" => cfg!(feature = "all"),
        "uniform" => cfg!(feature = "uniform"),
        "qbc" => cfg!(feature = "qbc"),
        "uncertainty" => cfg!(feature = "uncertainty"),
        "density" => cfg!(feature = "density"),
        other => panic!("no feature {other}"),
    }
}

#[test]
fn budget_larger_than_the_pool_labels_everything_for_every_selector() {
    let pool = pool(
        &[&[0.1], &[0.7], &[-0.3]],
        &[Driver::Learner, Driver::Expert, Driver::Learner],
    );
    // Each config, the features it needs (the outer selector's first), and whether it reads a
    // gaussian committee. Every config is either built and checked, or refused naming the first
    // feature it misses: no build of any feature set skips one.
    let configs: [(&str, &[&str], bool); 6] = [
        (r#"{"name": "all"}"#, &["all"], false),
        (r#"{"name": "uniform"}"#, &["uniform"], false),
        (r#"{"name": "qbc"}"#, &["qbc"], false),
        (r#"{"name": "uncertainty"}"#, &["uncertainty"], true),
        (
            r#"{"name": "density", "inner": {"name": "qbc"}}"#,
            &["density", "qbc"],
            false,
        ),
        (
            r#"{"name": "density", "inner": {"name": "uncertainty"}}"#,
            &["density", "uncertainty"],
            true,
        ),
    ];
    let mut built = 0;
    for (json, needs, gaussian) in configs {
        let missing = needs.iter().copied().find(|f| !enabled(f));
        match (crate::build(&serde_json::from_str(json).unwrap()), missing) {
            (Ok(mut selector), None) => {
                let mut learner = Scripted {
                    members: if gaussian { spread_with_x } else { disagree_with_x },
                    gaussian,
                };
                let mut idx = select(&mut selector, &pool, &mut learner, 5).indices();
                idx.sort_unstable();
                assert_eq!(idx, vec![0, 2], "{json}");
                built += 1;
            }
            (Err(err), Some(feature)) => {
                assert_eq!(err, crate::BuildError::NotCompiled { name: feature, feature }, "{json}")
            }
            (Ok(_), Some(feature)) => panic!("{json} was built without the feature `{feature}`"),
            (Err(err), None) => panic!("{json} was not built: {err}"),
        }
    }
    let buildable = configs.iter().filter(|c| c.1.iter().all(|f| enabled(f))).count();
    assert_eq!(built, buildable);
}

#[cfg(feature = "all")]
#[test]
fn classic_dagger_labels_every_learner_state_whatever_the_budget() {
    let pool = pool(
        &[&[0.1], &[0.7], &[-0.3], &[0.2]],
        &[Driver::Learner, Driver::Expert, Driver::Learner, Driver::Learner],
    );
    let mut learner = Scripted {
        members: disagree_with_x,
        gaussian: false,
    };
    assert_eq!(select(&mut crate::All, &pool, &mut learner, 1).indices(), vec![0, 2, 3]);
}

/// A committee like [`disagree_with_x`] whose second member leans a random extra amount (drawn
/// from the selection stream) at every state, so utilities depend on the rng's position.
struct Jittered;

impl Policy for Jittered {
    fn act(&mut self, _: &Observation) -> Result<Action, LearnerError> {
        Ok(Action::Discrete(0))
    }
}

impl Learner for Jittered {
    fn update(&mut self, _: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        Ok(UpdateStats::default())
    }

    fn committee(&mut self, states: &[&Observation], rng: &mut SeededRng) -> Result<Committee, LearnerError> {
        use il_core::rand::RngExt;
        let mut flat = Vec::new();
        for s in states {
            let d = (s.to_vec()[0] + 0.2 * rng.random::<f32>()).clamp(0.0, 1.0);
            flat.extend([1.0, 0.0, 1.0 - d, d]);
        }
        Ok(Committee::Categorical(CategoricalCommittee::new(
            states.len(),
            2,
            2,
            flat,
        )?))
    }
}

#[cfg(all(feature = "uniform", feature = "qbc"))]
mod scored {
    use super::*;
    use crate::{BoxedSelector, Qbc, QbcMeasure, Scored, SelectorConfig, TopB, Uniform, Utility, build_with_score};
    use il_core::FieldPath;
    use il_core::rand::RngExt;

    fn line_pool() -> Pool {
        let points: Vec<[f32; 2]> = (0..12).map(|i| [i as f32 / 12.0, (i % 3) as f32]).collect();
        let refs: Vec<&[f32]> = points.iter().map(|p| p.as_slice()).collect();
        let drivers: Vec<Driver> = (0..12)
            .map(|i| if i % 4 == 0 { Driver::Expert } else { Driver::Learner })
            .collect();
        pool(&refs, &drivers)
    }

    /// What xtask's runner did before `Scored` moved here: select, then score the picks from the
    /// same stream. Returns the selection and the stream's next draw.
    fn reference(inner: &mut dyn Selector, utility: &mut dyn Utility, seed: u64) -> (Selection, u64) {
        let pool = line_pool();
        let mut rng = SeedStreams::new(seed).rng(Stream::Selection, 3, 0);
        let mut selection = inner.select(&pool, &mut Jittered, 3, &mut rng).unwrap();
        let picked = selection.indices();
        if !picked.is_empty() && selection.picks.iter().all(|p| p.utility.is_none()) {
            let utilities = utility.utilities(&pool, &picked, &mut Jittered, &mut rng).unwrap();
            for (pick, u) in selection.picks.iter_mut().zip(utilities) {
                pick.utility = Some(u);
            }
        }
        (selection, rng.random())
    }

    fn run(selector: &mut BoxedSelector, seed: u64) -> (Selection, u64) {
        let pool = line_pool();
        let mut rng = SeedStreams::new(seed).rng(Stream::Selection, 3, 0);
        let selection = selector.select(&pool, &mut Jittered, 3, &mut rng).unwrap();
        (selection, rng.random())
    }

    #[test]
    fn uniform_picks_are_scored_as_the_runner_scored_them() {
        let score = SelectorConfig::Qbc {
            measure: QbcMeasure::JensenShannon,
        };
        let mut built = build_with_score(&SelectorConfig::Uniform, Some(&score), &FieldPath::root()).unwrap();
        assert_eq!(built.name(), "uniform");
        for seed in 0..5 {
            let (got, next) = run(&mut built, seed);
            let (want, want_next) = reference(&mut Uniform, &mut Qbc::default(), seed);
            assert_eq!(got, want, "seed {seed}");
            // The same draws: the stream is at the same place afterwards.
            assert_eq!(next, want_next, "seed {seed}");
            assert!(got.picks.iter().all(|p| p.utility.is_some()));
            // Uniform's picks, unchanged by scoring.
            let mut rng = SeedStreams::new(seed).rng(Stream::Selection, 3, 0);
            let plain = Uniform.select(&line_pool(), &mut Jittered, 3, &mut rng).unwrap();
            assert_eq!(got.indices(), plain.indices());
        }
    }

    #[test]
    fn picks_that_carry_utilities_are_left_alone() {
        let mut scored: BoxedSelector = Box::new(Scored::new(
            Box::new(TopB(Qbc::default())),
            Box::new(Qbc::new(QbcMeasure::Entropy)),
        ));
        assert_eq!(scored.name(), "qbc-js");
        let mut plain: BoxedSelector = Box::new(TopB(Qbc::default()));
        assert_eq!(run(&mut scored, 7), run(&mut plain, 7));
    }

    #[cfg(feature = "density")]
    #[test]
    fn a_density_score_with_builds_and_scores() {
        use crate::DensityWeighted;
        let score: SelectorConfig =
            serde_json::from_str(r#"{"name": "density", "inner": {"name": "qbc"}, "weight": 2.0, "features": [0, 1]}"#)
                .unwrap();
        let mut built = build_with_score(&SelectorConfig::Uniform, Some(&score), &FieldPath::root()).unwrap();
        assert_eq!(built.name(), "uniform");
        let mut density = DensityWeighted::new(Qbc::default(), 2.0).with_features(0, 1);
        assert_eq!(density.name(), "qbc-js+density");
        for seed in 0..5 {
            let (got, next) = run(&mut built, seed);
            assert_eq!(
                (got.clone(), next),
                reference(&mut Uniform, &mut density, seed),
                "seed {seed}"
            );
            assert_eq!(got.picks.len(), 3);
            assert!(got.picks.iter().all(|p| p.utility.is_some_and(|u| u.is_finite())));
        }
        // Density weighting changed the values: they are not the plain QBC utilities.
        let (plain_qbc, _) = reference(&mut Uniform, &mut Qbc::default(), 0);
        assert_ne!(run(&mut built, 0).0, plain_qbc);
    }
}

#[cfg(feature = "qbc")]
#[test]
fn built_utility_selectors_rank_as_their_utilities_did_before_the_adapter() {
    // Before `TopB`, each utility's own `Selector::select` was `select_top(self, ..)`; the built,
    // boxed selectors give the same picks and utilities, draw for draw.
    use crate::{Qbc, QbcMeasure, Utility, select_top};
    let pool = learner_pool(&[&[0.3], &[-0.2], &[0.8], &[0.55], &[0.1]]);
    let draw = |selector: &mut dyn FnMut(&mut SeededRng) -> Selection| {
        let mut rng = SeedStreams::new(4).rng(Stream::Selection, 2, 0);
        let selection = selector(&mut rng);
        (selection, il_core::rand::RngExt::random::<u64>(&mut rng))
    };
    #[cfg_attr(not(feature = "density"), allow(unused_mut))]
    let mut cases: Vec<(&str, Box<dyn Utility>, usize)> = vec![(
        r#"{"name": "qbc", "measure": "kl_to_consensus"}"#,
        Box::new(Qbc::new(QbcMeasure::KlToConsensus)),
        2,
    )];
    #[cfg(feature = "density")]
    cases.push((
        r#"{"name": "density", "inner": {"name": "qbc"}, "weight": 0.5}"#,
        Box::new(crate::DensityWeighted::new(Qbc::default(), 0.5)),
        3,
    ));
    for (json, mut utility, budget) in cases {
        let mut built = crate::build(&serde_json::from_str(json).unwrap()).unwrap();
        assert_eq!(built.name(), utility.name());
        let got = draw(&mut |rng| built.select(&pool, &mut Jittered, budget, rng).unwrap());
        let want = draw(&mut |rng| select_top(&mut utility, &pool, &mut Jittered, budget, rng).unwrap());
        assert_eq!(got, want, "{json}");
        assert_eq!(got.0.picks.len(), budget);
    }
}
