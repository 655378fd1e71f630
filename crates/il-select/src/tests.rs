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

fn pool(points: &[&[f32]], drivers: &[Driver]) -> Pool {
    let mut pool = Pool::new();
    for (step, (p, d)) in points.iter().zip(drivers).enumerate() {
        let obs = Observation::vector(p.to_vec());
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
    use crate::{Qbc, QbcMeasure};

    #[test]
    fn the_disagreeing_state_wins() {
        let pool = learner_pool(&[&[-1.0], &[0.2], &[0.9], &[0.5]]);
        let mut learner = Scripted {
            members: disagree_with_x,
            gaussian: false,
        };
        let s = select(&mut Qbc::default(), &pool, &mut learner, 1);
        assert_eq!(s.indices(), vec![2]);
        let ranking = select(&mut Qbc::default(), &pool, &mut learner, 4);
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
            let s = select(&mut Qbc::new(measure), &pool, &mut learner, 1);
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
        let err = Qbc::default()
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
        assert_eq!(select(&mut Qbc::default(), &pool, &mut learner, 3).indices(), vec![1]);
    }
}

#[cfg(feature = "uncertainty")]
mod uncertainty {
    use super::*;
    use crate::{Uncertainty, VarianceRule};

    #[test]
    fn the_most_uncertain_state_wins_under_both_rules() {
        let pool = learner_pool(&[&[0.1], &[-0.8], &[0.4]]);
        for rule in [VarianceRule::Sum, VarianceRule::Norm] {
            let mut learner = Scripted {
                members: spread_with_x,
                gaussian: true,
            };
            assert_eq!(
                select(&mut Uncertainty::new(rule), &pool, &mut learner, 2).indices(),
                vec![1, 2],
                "{rule:?}"
            );
        }
    }
}

#[cfg(all(feature = "density", feature = "uncertainty"))]
mod density {
    use super::*;
    use crate::{DensityWeighted, Similarity, Uncertainty};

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
            select(&mut Uncertainty::default(), &pool, &mut learner, 1).indices(),
            vec![4]
        );
        for sim in [
            Similarity::default(),
            Similarity::MeanInverseDistance,
            Similarity::Gaussian { bandwidth: 0.5 },
        ] {
            let mut weighted = DensityWeighted::new(Uncertainty::default(), 1.0).with_similarity(sim);
            assert_eq!(
                select(&mut weighted, &pool, &mut learner, 1).indices(),
                vec![3],
                "{sim:?}"
            );
        }
        // Weight 0 turns density weighting off.
        let mut off = DensityWeighted::new(Uncertainty::default(), 0.0);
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
        let mut on_first = DensityWeighted::new(Uncertainty::default(), 1.0).with_features(0, 1);
        let mut on_second = DensityWeighted::new(Uncertainty::default(), 1.0).with_features(1, 2);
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

#[test]
fn budget_larger_than_the_pool_labels_everything_for_every_selector() {
    let pool = pool(
        &[&[0.1], &[0.7], &[-0.3]],
        &[Driver::Learner, Driver::Expert, Driver::Learner],
    );
    let configs = [
        r#"{"name": "all"}"#,
        r#"{"name": "uniform"}"#,
        r#"{"name": "qbc"}"#,
        r#"{"name": "density", "inner": {"name": "qbc"}}"#,
    ];
    for json in configs {
        let Ok(mut selector) = crate::build(&serde_json::from_str(json).unwrap()) else {
            continue;
        };
        let mut learner = Scripted {
            members: disagree_with_x,
            gaussian: false,
        };
        let mut idx = select(&mut selector, &pool, &mut learner, 5).indices();
        idx.sort_unstable();
        assert_eq!(idx, vec![0, 2], "{json}");
    }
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
