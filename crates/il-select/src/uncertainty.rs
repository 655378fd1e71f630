//! Uncertainty sampling for continuous actions: the predictive variance of MC-dropout means
//! (thesis section 3.1.3).

use crate::config::VarianceRule;
use crate::rank::{Utility, committee_for};
use il_core::{Committee, Learner, Pool, SeededRng, SelectError};

/// Per-dimension variance (population, over members) of a `members x dims` block of means.
pub fn mean_variances(means: &[f32], members: usize, dims: usize) -> Vec<f64> {
    let mut mean = vec![0.0; dims];
    for row in means.chunks_exact(dims) {
        for (m, &x) in mean.iter_mut().zip(row) {
            *m += f64::from(x) / members as f64;
        }
    }
    let mut var = vec![0.0; dims];
    for row in means.chunks_exact(dims) {
        for ((v, &x), m) in var.iter_mut().zip(row).zip(&mean) {
            *v += (f64::from(x) - m).powi(2) / members as f64;
        }
    }
    var
}

/// The variance of the learner's MC-dropout action means at a state; as a selector,
/// `TopB(Uncertainty)` labels the B states where they vary most. Needs a learner whose
/// `committee` gives action means (continuous actions).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Uncertainty {
    /// How per-dimension variances are combined.
    pub rule: VarianceRule,
}

impl Uncertainty {
    /// Uncertainty sampling with the given rule.
    pub fn new(rule: VarianceRule) -> Self {
        Uncertainty { rule }
    }
}

impl Utility for Uncertainty {
    fn name(&self) -> &str {
        match self.rule {
            VarianceRule::Sum => "uncertainty",
            VarianceRule::Norm => "uncertainty-norm",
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
        let Committee::Gaussian(g) = &committee else {
            return Err(SelectError::WrongCommittee {
                selector: self.name().to_string(),
                needed: "a gaussian committee (continuous actions)",
                got: committee.kind(),
            });
        };
        Ok((0..g.states())
            .map(|s| {
                let var = mean_variances(g.means(s), g.members(), g.dims());
                match self.rule {
                    VarianceRule::Sum => var.iter().sum(),
                    VarianceRule::Norm => var.iter().map(|v| v * v).sum::<f64>().sqrt(),
                }
            })
            .collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn variance_of_means_per_dimension() {
        // Two members, two dims: dim 0 disagrees by 2 (variance 1), dim 1 agrees.
        let v = mean_variances(&[1.0, 0.5, -1.0, 0.5], 2, 2);
        assert!((v[0] - 1.0).abs() < 1e-12 && v[1].abs() < 1e-12, "{v:?}");
    }
}
