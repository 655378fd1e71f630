//! Query-by-committee over a categorical committee (thesis section 3.1.2, eqs. 3.1-3.2).

use crate::config::QbcMeasure;
use crate::rank::{Utility, committee_for};
use il_core::{Committee, Learner, Pool, SeededRng, SelectError};

/// Shannon entropy in the given log base of a distribution, with `0 log 0 = 0`.
fn entropy(p: impl Iterator<Item = f64>, ln_base: f64) -> f64 {
    -p.filter(|&x| x > 0.0).map(|x| x * x.ln()).sum::<f64>() / ln_base
}

/// The consensus (mean over members) of a `members x classes` row-major block.
fn consensus(probs: &[f32], members: usize, classes: usize) -> Vec<f64> {
    let mut mean = vec![0.0; classes];
    for row in probs.chunks_exact(classes) {
        for (m, &p) in mean.iter_mut().zip(row) {
            *m += f64::from(p);
        }
    }
    mean.iter_mut().for_each(|m| *m /= members as f64);
    mean
}

/// Jensen-Shannon divergence (log base 2) of `members` distributions over `classes` classes,
/// given row-major. 0 when all members agree.
pub fn jensen_shannon(probs: &[f32], members: usize, classes: usize) -> f64 {
    let mean = consensus(probs, members, classes);
    let h_mean = entropy(mean.iter().copied(), std::f64::consts::LN_2);
    let mean_h = probs
        .chunks_exact(classes)
        .map(|row| entropy(row.iter().map(|&p| f64::from(p)), std::f64::consts::LN_2))
        .sum::<f64>()
        / members as f64;
    // Rounding can push an all-agreeing committee a hair below zero.
    (h_mean - mean_h).max(0.0)
}

/// Mean KL divergence (nats) of each member to the consensus.
pub fn kl_to_consensus(probs: &[f32], members: usize, classes: usize) -> f64 {
    let mean = consensus(probs, members, classes);
    let total: f64 = probs
        .chunks_exact(classes)
        .map(|row| {
            row.iter()
                .zip(&mean)
                .filter(|&(&p, _)| p > 0.0)
                .map(|(&p, &m)| f64::from(p) * (f64::from(p) / m).ln())
                .sum::<f64>()
        })
        .sum();
    (total / members as f64).max(0.0)
}

/// Entropy (nats) of the consensus.
pub fn consensus_entropy(probs: &[f32], members: usize, classes: usize) -> f64 {
    entropy(consensus(probs, members, classes).into_iter(), 1.0)
}

/// The disagreement of the learner's committee (MC-dropout passes) at a state; as a selector,
/// `TopB(Qbc)` labels the B states where it disagrees most. Needs a learner whose `committee`
/// gives class probabilities (discrete actions).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Qbc {
    /// The disagreement measure.
    pub measure: QbcMeasure,
}

impl Qbc {
    /// QBC with the given measure.
    pub fn new(measure: QbcMeasure) -> Self {
        Qbc { measure }
    }
}

impl Utility for Qbc {
    fn name(&self) -> &str {
        match self.measure {
            QbcMeasure::JensenShannon => "qbc-js",
            QbcMeasure::KlToConsensus => "qbc-kl",
            QbcMeasure::Entropy => "qbc-entropy",
        }
    }

    fn utilities(
        &mut self,
        pool: &Pool,
        states: &[usize],
        learner: &mut dyn Learner,
        rng: &mut SeededRng,
    ) -> Result<Vec<f64>, SelectError> {
        let committee = committee_for(pool, states, learner, rng)?;
        let Committee::Categorical(c) = &committee else {
            return Err(SelectError::WrongCommittee {
                selector: self.name().to_string(),
                needed: "a categorical committee (discrete actions)",
                got: committee.kind(),
            });
        };
        let f = match self.measure {
            QbcMeasure::JensenShannon => jensen_shannon,
            QbcMeasure::KlToConsensus => kl_to_consensus,
            QbcMeasure::Entropy => consensus_entropy,
        };
        Ok((0..c.states())
            .map(|s| f(c.state(s), c.members(), c.classes()))
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn close(a: f64, b: f64) -> bool {
        (a - b).abs() < 1e-6
    }

    #[test]
    fn identical_members_have_zero_divergence() {
        let p = [0.7, 0.2, 0.1, 0.7, 0.2, 0.1, 0.7, 0.2, 0.1];
        assert!(close(jensen_shannon(&p, 3, 3), 0.0));
        assert!(close(kl_to_consensus(&p, 3, 3), 0.0));
        // The consensus is still uncertain: entropy sees that, divergence does not.
        assert!(consensus_entropy(&p, 3, 3) > 0.5);
    }

    #[test]
    fn two_confident_members_that_disagree_give_one_bit() {
        let p = [1.0, 0.0, 0.0, 1.0];
        assert!(close(jensen_shannon(&p, 2, 2), 1.0));
        assert!(close(kl_to_consensus(&p, 2, 2), std::f64::consts::LN_2));
        assert!(close(consensus_entropy(&p, 2, 2), std::f64::consts::LN_2));
    }

    #[test]
    fn kl_to_consensus_is_js_in_nats() {
        let p = [0.6, 0.3, 0.1, 0.2, 0.5, 0.3, 0.1, 0.1, 0.8];
        assert!(close(
            kl_to_consensus(&p, 3, 3),
            jensen_shannon(&p, 3, 3) * std::f64::consts::LN_2
        ));
    }

    #[test]
    fn js_is_bounded_by_log2_of_the_classes() {
        let p = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0];
        assert!(close(jensen_shannon(&p, 3, 3), 3f64.log2()));
    }
}
