//! The utilities' formulas against values worked out by hand, on committees and point sets
//! whose shapes differ in every direction (members != classes != dims), to 1e-12 relative.

// Built with one selector feature at a time in CI, where some helpers and imports go unused.
#![allow(dead_code, unused_imports)]

use il_core::{
    Action, CategoricalCommittee, Committee, Driver, GaussianCommittee, LabelledSet, Learner, LearnerError,
    Observation, Policy, Pool, SeedStreams, SeededRng, Selector, Stream, UpdateStats,
};

/// `got` equals `want` to 1e-12 relative (absolute near zero).
fn assert_close(got: f64, want: f64, what: &str) {
    let tol = 1e-12 * want.abs().max(1e-300);
    assert!(
        (got - want).abs() <= tol || got == want,
        "{what}: got {got:e}, want {want:e} (difference {:e})",
        got - want
    );
}

fn assert_all_close(got: &[f64], want: &[f64], what: &str) {
    assert_eq!(got.len(), want.len(), "{what}: {got:?} vs {want:?}");
    for (k, (g, w)) in got.iter().zip(want).enumerate() {
        assert_close(*g, *w, &format!("{what}[{k}]"));
    }
}

/// A learner whose committee for the state `[k, ...]` is `committees[k]`, flat
/// `members x values`.
struct Fixed {
    committees: Vec<Vec<f32>>,
    members: usize,
    values: usize,
    gaussian: bool,
}

impl Policy for Fixed {
    fn act(&mut self, _: &Observation) -> Result<Action, LearnerError> {
        Ok(Action::Discrete(0))
    }
}

impl Learner for Fixed {
    fn update(&mut self, _: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        Ok(UpdateStats::default())
    }

    fn committee(&mut self, states: &[&Observation], _: &mut SeededRng) -> Result<Committee, LearnerError> {
        let flat: Vec<f32> = states
            .iter()
            .flat_map(|s| self.committees[s.to_vec()[0] as usize].clone())
            .collect();
        let (n, m, k) = (states.len(), self.members, self.values);
        Ok(if self.gaussian {
            Committee::Gaussian(GaussianCommittee::new(n, m, k, flat, None)?)
        } else {
            Committee::Categorical(CategoricalCommittee::new(n, m, k, flat)?)
        })
    }
}

/// A pool of the given points, with the drivers given.
fn rng() -> SeededRng {
    SeedStreams::new(3).rng(Stream::Selection, 1, 0)
}

#[cfg(feature = "qbc")]
mod qbc {
    use super::*;
    use crate::{Qbc, QbcMeasure, TopB, Utility, consensus_entropy, jensen_shannon, kl_to_consensus};
    use std::f64::consts::LN_2;

    /// 3 members x 5 classes, every probability a power of 2 (exact in f32):
    /// m1 = [1/2, 1/4, 1/8, 1/8, 0], m2 = [0, 1/2, 1/2, 0, 0], m3 = [1/4, 0, 1/4, 1/4, 1/4].
    /// Consensus c = [3/4, 3/4, 7/8, 3/8, 1/4] / 3 = [1/4, 1/4, 7/24, 1/8, 1/12].
    const THREE_BY_FIVE: [f32; 15] = [
        0.5, 0.25, 0.125, 0.125, 0.0, //
        0.0, 0.5, 0.5, 0.0, 0.0, //
        0.25, 0.0, 0.25, 0.25, 0.25,
    ];

    /// JS in bits = H2(c) - mean H2(m).
    /// H2(m1) = 1/2 * 1 + 1/4 * 2 + 2 * 1/8 * 3 = 1.75, H2(m2) = 1, H2(m3) = 4 * 1/4 * 2 = 2:
    /// mean 4.75 / 3 = 19/12.
    /// H2(c) = 2 * 1/4 * 2 + 7/24 log2(24/7) + 1/8 * 3 + 1/12 log2(12)
    ///       = 1 + 3/8 + 7/24 log2(24/7) + log2(12) / 12 = 2.19221575...; JS = 0.60888241...
    fn js_three_by_five() -> f64 {
        1.0 + 3.0 / 8.0 + 7.0 / 24.0 * (24.0f64 / 7.0).log2() + 12f64.log2() / 12.0 - 19.0 / 12.0
    }

    /// KL (nats) of each member to c, class by class (0 log 0 = 0, p = c gives 0):
    /// m1: 1/2 ln((1/2)/(1/4)) + 1/8 ln((1/8)/(7/24)) = 1/2 ln 2 + 1/8 ln(3/7)
    /// m2: 1/2 ln((1/2)/(1/4)) + 1/2 ln((1/2)/(7/24)) = 1/2 ln 2 + 1/2 ln(12/7)
    /// m3: 1/4 ln((1/4)/(7/24)) + 1/4 ln((1/4)/(1/8)) + 1/4 ln((1/4)/(1/12))
    ///   = 1/4 ln(6/7) + 1/4 ln 2 + 1/4 ln 3
    /// and their mean: 0.42204513... (JS in nats, as it must be for the mean consensus).
    fn kl_three_by_five() -> f64 {
        let ln = f64::ln;
        let m1 = 0.5 * LN_2 + 0.125 * ln(3.0 / 7.0);
        let m2 = 0.5 * LN_2 + 0.5 * ln(12.0 / 7.0);
        let m3 = 0.25 * ln(6.0 / 7.0) + 0.25 * LN_2 + 0.25 * ln(3.0);
        (m1 + m2 + m3) / 3.0
    }

    /// H(c) in nats = 2 * 1/4 ln 4 + 7/24 ln(24/7) + 1/8 ln 8 + 1/12 ln 12 = 1.51952816...
    fn entropy_three_by_five() -> f64 {
        0.5 * 4f64.ln() + 7.0 / 24.0 * (24.0f64 / 7.0).ln() + 8f64.ln() / 8.0 + 12f64.ln() / 12.0
    }

    /// 4 members x 2 classes: [1, 0], [0, 1], [1/2, 1/2], [1, 0]; c = [5/8, 3/8].
    /// JS = H2(c) - (0 + 0 + 1 + 0) / 4 = -(5/8 log2(5/8) + 3/8 log2(3/8)) - 1/4 = 0.70443400...
    /// KL: [1, 0] gives ln(8/5) (twice), [0, 1] ln(8/3), [1/2, 1/2] 1/2 ln(4/5) + 1/2 ln(4/3).
    /// H(c) = -(5/8 ln(5/8) + 3/8 ln(3/8)).
    const FOUR_BY_TWO: [f32; 8] = [1.0, 0.0, 0.0, 1.0, 0.5, 0.5, 1.0, 0.0];

    fn h_five_eighths(log: fn(f64) -> f64) -> f64 {
        -(5.0 / 8.0 * log(5.0 / 8.0) + 3.0 / 8.0 * log(3.0 / 8.0))
    }

    #[test]
    fn jensen_shannon_in_bits_by_hand() {
        assert_close(jensen_shannon(&THREE_BY_FIVE, 3, 5), js_three_by_five(), "JS 3x5");
        assert_close(
            jensen_shannon(&THREE_BY_FIVE, 3, 5),
            0.608_882_418_836_965_7,
            "JS 3x5 value",
        );
        assert_close(
            jensen_shannon(&FOUR_BY_TWO, 4, 2),
            h_five_eighths(f64::log2) - 0.25,
            "JS 4x2",
        );
    }

    #[test]
    fn kl_to_consensus_in_nats_by_hand() {
        assert_close(kl_to_consensus(&THREE_BY_FIVE, 3, 5), kl_three_by_five(), "KL 3x5");
        let ln = f64::ln;
        let by_member = 2.0 * ln(8.0 / 5.0) + ln(8.0 / 3.0) + 0.5 * ln(4.0 / 5.0) + 0.5 * ln(4.0 / 3.0);
        assert_close(kl_to_consensus(&FOUR_BY_TWO, 4, 2), by_member / 4.0, "KL 4x2");
        // The mean consensus makes mean KL the JS divergence in nats: two ways to the same value.
        assert_close(kl_three_by_five(), js_three_by_five() * LN_2, "KL = JS ln 2");
    }

    #[test]
    fn consensus_entropy_in_nats_by_hand() {
        assert_close(
            consensus_entropy(&THREE_BY_FIVE, 3, 5),
            entropy_three_by_five(),
            "H 3x5",
        );
        assert_close(consensus_entropy(&FOUR_BY_TWO, 4, 2), h_five_eighths(f64::ln), "H 4x2");
    }

    #[test]
    fn the_utility_passes_members_and_classes_in_their_order() {
        // State 0: the 3 x 5 committee. State 1: three identical members [1/2, 1/2, 0, 0, 0]
        // (no disagreement, consensus entropy ln 2).
        let agree = [0.5, 0.5, 0.0, 0.0, 0.0].repeat(3);
        let mut learner = Fixed {
            committees: vec![THREE_BY_FIVE.to_vec(), agree],
            members: 3,
            values: 5,
            gaussian: false,
        };
        // Pool order 1, expert, 0: the values follow the states asked for.
        let pool = crate::tests::pool(
            &[vec![1.0], vec![0.0], vec![0.0]],
            &[Driver::Learner, Driver::Expert, Driver::Learner],
        );
        let cases = [
            (QbcMeasure::JensenShannon, js_three_by_five(), 0.0),
            (QbcMeasure::KlToConsensus, kl_three_by_five(), 0.0),
            (QbcMeasure::Entropy, entropy_three_by_five(), LN_2),
        ];
        for (measure, at_0, at_1) in cases {
            let got = Qbc::new(measure)
                .utilities(&pool, &[0, 2], &mut learner, &mut rng())
                .unwrap();
            assert_all_close(&got, &[at_1, at_0], &format!("{measure:?}"));
            let picks = TopB(Qbc::new(measure))
                .select(&pool, &mut learner, 2, &mut rng())
                .unwrap();
            assert_eq!(picks.indices(), vec![2, 0], "{measure:?}");
            assert_close(picks.picks[0].utility.unwrap(), at_0, &format!("{measure:?} pick"));
        }
    }
}

#[cfg(feature = "uncertainty")]
mod uncertainty {
    use super::*;
    use crate::{TopB, Uncertainty, Utility, VarianceRule, mean_variances};

    /// 4 members x 3 dims. State A: dim 0 is 3, -1, 3, -1 (mean 1, population variance
    /// 4 * 2^2 / 4 = 4), dims 1 and 2 agree: variances [4, 0, 0], sum 4, norm 4.
    const STATE_A: [f32; 12] = [3.0, 0.0, 0.0, -1.0, 0.0, 0.0, 3.0, 0.0, 0.0, -1.0, 0.0, 0.0];
    /// State B: dim 0 is 0, 1, 2, 3 (mean 1.5, variance (2.25 + 0.25 + 0.25 + 2.25) / 4 = 1.25),
    /// dim 1 is 5, 6, 7, 8 (variance 1.25), dim 2 is 1.5, -1.5, 1.5, -1.5 (variance 2.25):
    /// sum 4.75 (more than A's), norm sqrt(1.25^2 + 1.25^2 + 2.25^2) = sqrt(8.1875) = 2.861...
    /// (less than A's). Sum and norm rank A and B in opposite orders.
    const STATE_B: [f32; 12] = [0.0, 5.0, 1.5, 1.0, 6.0, -1.5, 2.0, 7.0, 1.5, 3.0, 8.0, -1.5];

    #[test]
    fn population_variance_per_dimension_by_hand() {
        assert_all_close(&mean_variances(&STATE_A, 4, 3), &[4.0, 0.0, 0.0], "A");
        assert_all_close(&mean_variances(&STATE_B, 4, 3), &[1.25, 1.25, 2.25], "B");
        // 3 members x 4 dims, rows [3, 0, 0, 0], [-1, 0, 3, 0], [0, 6, 0, 3]: dim 0 is 3, -1, 0 (mean 2/3, variance
        // ((7/3)^2 + (5/3)^2 + (2/3)^2) / 3 = 78/27), dim 1 is 0, 0, 6 (mean 2, variance
        // (4 + 4 + 16) / 3 = 8), dims 2 and 3 are 0, 3, 0 and 0, 0, 3 (variance 2 each).
        let three_by_four = [3.0, 0.0, 0.0, 0.0, -1.0, 0.0, 3.0, 0.0, 0.0, 6.0, 0.0, 3.0];
        assert_all_close(
            &mean_variances(&three_by_four, 3, 4),
            &[78.0 / 27.0, 8.0, 2.0, 2.0],
            "3x4",
        );
    }

    #[test]
    fn sum_and_norm_by_hand_and_they_rank_differently() {
        let mut learner = Fixed {
            committees: vec![STATE_A.to_vec(), STATE_B.to_vec()],
            members: 4,
            values: 3,
            gaussian: true,
        };
        let pool = crate::tests::pool(&[vec![0.0], vec![1.0]], &[Driver::Learner, Driver::Learner]);
        let sum = Uncertainty::new(VarianceRule::Sum)
            .utilities(&pool, &[0, 1], &mut learner, &mut rng())
            .unwrap();
        assert_all_close(&sum, &[4.0, 4.75], "sum");
        let norm = Uncertainty::new(VarianceRule::Norm)
            .utilities(&pool, &[0, 1], &mut learner, &mut rng())
            .unwrap();
        assert_all_close(&norm, &[4.0, 8.1875f64.sqrt()], "norm");
        let mut by_sum = TopB(Uncertainty::new(VarianceRule::Sum));
        let mut by_norm = TopB(Uncertainty::new(VarianceRule::Norm));
        assert_eq!(
            by_sum.select(&pool, &mut learner, 1, &mut rng()).unwrap().indices(),
            vec![1]
        );
        assert_eq!(
            by_norm.select(&pool, &mut learner, 1, &mut rng()).unwrap().indices(),
            vec![0]
        );
    }
}

#[cfg(feature = "density")]
mod density {
    use super::*;
    use crate::{DensityWeighted, Similarity, TopB, Utility, mean_similarity};

    /// p0 = (0, 0, 0), p1 = (3, 4, 0), p2 = (0, 0, 12), p3 = (1, 2, 2). Distances:
    /// d01 = 5, d02 = 12, d03 = 3, d12 = sqrt(9 + 16 + 144) = 13, d13 = sqrt(4 + 4 + 4) = sqrt 12,
    /// d23 = sqrt(1 + 4 + 100) = sqrt 105; each point's distances, itself (0) included.
    fn distances() -> [[f64; 4]; 4] {
        let (s12, s105) = (12f64.sqrt(), 105f64.sqrt());
        [
            [0.0, 5.0, 12.0, 3.0],
            [5.0, 0.0, 13.0, s12],
            [12.0, 13.0, 0.0, s105],
            [3.0, s12, s105, 0.0],
        ]
    }

    fn points() -> Vec<Vec<f64>> {
        vec![
            vec![0.0, 0.0, 0.0],
            vec![3.0, 4.0, 0.0],
            vec![0.0, 0.0, 12.0],
            vec![1.0, 2.0, 2.0],
        ]
    }

    /// The mean over the 4 points of `f(distance)`, for each point.
    fn mean_of(d: &[[f64; 4]; 4], f: impl Fn(f64) -> f64) -> Vec<f64> {
        d.iter()
            .map(|row| row.iter().map(|&x| f(x)).sum::<f64>() / 4.0)
            .collect()
    }

    #[test]
    fn inverse_mean_distance_by_hand() {
        // Mean distances: 20/4 = 5, (18 + sqrt 12)/4, (25 + sqrt 105)/4, (3 + sqrt 12 + sqrt 105)/4.
        let (s12, s105) = (12f64.sqrt(), 105f64.sqrt());
        for epsilon in [1e-3, 0.25] {
            let want = [
                1.0 / (5.0 + epsilon),
                1.0 / ((18.0 + s12) / 4.0 + epsilon),
                1.0 / ((25.0 + s105) / 4.0 + epsilon),
                1.0 / ((3.0 + s12 + s105) / 4.0 + epsilon),
            ];
            let got = mean_similarity(&points(), Similarity::InverseMeanDistance { epsilon });
            assert_all_close(&got, &want, &format!("epsilon {epsilon}"));
        }
    }

    #[test]
    fn mean_inverse_distance_by_hand() {
        // p0: (1/1 + 1/6 + 1/13 + 1/4) / 4, and so on for each row.
        let got = mean_similarity(&points(), Similarity::MeanInverseDistance);
        assert_close(got[0], (1.0 + 1.0 / 6.0 + 1.0 / 13.0 + 0.25) / 4.0, "p0");
        assert_all_close(&got, &mean_of(&distances(), |d| 1.0 / (1.0 + d)), "all");
    }

    #[test]
    fn gaussian_by_hand() {
        // exp(-d^2 / (2 * 2^2)) = exp(-d^2 / 8); p0: (1 + e^(-25/8) + e^(-18) + e^(-9/8)) / 4.
        let got = mean_similarity(&points(), Similarity::Gaussian { bandwidth: 2.0 });
        let p0 = (1.0 + (-25.0f64 / 8.0).exp() + (-18.0f64).exp() + (-9.0f64 / 8.0).exp()) / 4.0;
        assert_close(got[0], p0, "p0");
        assert_all_close(&got, &mean_of(&distances(), |d| (-d * d / 8.0).exp()), "all");
    }

    /// The utility `1 + first value` of each state.
    struct OnePlusFirst;

    impl Utility for OnePlusFirst {
        fn name(&self) -> &str {
            "one-plus-first"
        }
        fn utilities(
            &mut self,
            pool: &Pool,
            states: &[usize],
            _: &mut dyn Learner,
            _: &mut SeededRng,
        ) -> Result<Vec<f64>, il_core::SelectError> {
            Ok(states
                .iter()
                .map(|&i| 1.0 + f64::from(pool.entries()[i].obs.to_vec()[0]))
                .collect())
        }
    }

    struct NoCommittee;
    impl Policy for NoCommittee {
        fn act(&mut self, _: &Observation) -> Result<Action, LearnerError> {
            Ok(Action::Discrete(0))
        }
    }
    impl Learner for NoCommittee {
        fn update(&mut self, _: &LabelledSet, _: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
            Ok(UpdateStats::default())
        }
    }

    #[test]
    fn the_weighted_utility_is_utility_times_similarity_to_the_weight_over_learner_states() {
        // The four points as learner states, with a far expert-driven state between them that
        // must not enter the density.
        let mut pts: Vec<Vec<f32>> = points().iter().map(|p| p.iter().map(|&x| x as f32).collect()).collect();
        pts.insert(2, vec![100.0, 100.0, 100.0]);
        let drivers = [
            Driver::Learner,
            Driver::Learner,
            Driver::Expert,
            Driver::Learner,
            Driver::Learner,
        ];
        let pool = crate::tests::pool(&pts, &drivers);
        let sim = mean_of(&distances(), |d| 1.0 / (1.0 + d));
        let phi = [1.0, 4.0, 1.0, 2.0]; // 1 + first value of p0..p3
        for weight in [2.0, 0.5] {
            let mut u = DensityWeighted::new(OnePlusFirst, weight).with_similarity(Similarity::MeanInverseDistance);
            let got = u.utilities(&pool, &[0, 1, 3, 4], &mut NoCommittee, &mut rng()).unwrap();
            let want: Vec<f64> = phi.iter().zip(&sim).map(|(p, s)| p * s.powf(weight)).collect();
            assert_all_close(&got, &want, &format!("weight {weight}"));
            // As a selector, each pick carries its own state's value.
            let picks = TopB(u).select(&pool, &mut NoCommittee, 4, &mut rng()).unwrap();
            for pick in &picks.picks {
                let k = [0, 1, 3, 4].iter().position(|&i| i == pick.index).unwrap();
                assert_close(pick.utility.unwrap(), want[k], &format!("pick {}", pick.index));
            }
        }
    }

    #[test]
    fn features_restrict_the_distance_by_hand() {
        // Values 1..3 only: (0, 0), (4, 0), (0, 12), (2, 2). d01 = 4, d02 = 12, d03 = sqrt 8,
        // d12 = sqrt 160, d13 = sqrt 8, d23 = sqrt 104.
        let (s8, s160, s104) = (8f64.sqrt(), 160f64.sqrt(), 104f64.sqrt());
        let d = [
            [0.0, 4.0, 12.0, s8],
            [4.0, 0.0, s160, s8],
            [12.0, s160, 0.0, s104],
            [s8, s8, s104, 0.0],
        ];
        let eps = 0.25;
        let want: Vec<f64> = mean_of(&d, |x| x).iter().map(|m| 1.0 / (m + eps)).collect();
        let pts: Vec<Vec<f32>> = points().iter().map(|p| p.iter().map(|&x| x as f32).collect()).collect();
        let pool = crate::tests::pool(&pts, &[Driver::Learner; 4]);
        let mut u = DensityWeighted::new(OnePlusFirst, 1.0)
            .with_similarity(Similarity::InverseMeanDistance { epsilon: eps })
            .with_features(1, 3);
        let got = u.utilities(&pool, &[0, 1, 2, 3], &mut NoCommittee, &mut rng()).unwrap();
        let phi = [1.0, 4.0, 1.0, 2.0];
        let want: Vec<f64> = phi.iter().zip(&want).map(|(p, s)| p * s).collect();
        assert_all_close(&got, &want, "features 1..3");
        // Features past the observation are an error naming them.
        let mut bad = DensityWeighted::new(OnePlusFirst, 1.0).with_features(2, 4);
        let err = bad.utilities(&pool, &[0], &mut NoCommittee, &mut rng()).unwrap_err();
        assert_eq!(
            err.to_string(),
            "density features 2..4 are outside an observation of 3 values"
        );
        assert_eq!(bad.name(), "one-plus-first+density");
    }
}
