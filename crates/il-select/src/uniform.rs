//! QE-DAgger's baseline selector: B learner-driven states uniformly at random, without replacement.

use il_core::rand::seq::index;
use il_core::{Learner, Pick, Pool, SeededRng, SelectError, Selection, Selector};

/// Draws `min(B, n)` of the `n` learner-driven states uniformly without replacement (the thesis's
/// section 3.1.1; the original code sampled with replacement, which can label a state twice).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Uniform;

impl Selector for Uniform {
    fn name(&self) -> &str {
        "uniform"
    }

    fn select(
        &mut self,
        pool: &Pool,
        _: &mut dyn Learner,
        budget: usize,
        rng: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        let states = pool.learner_indices();
        let amount = budget.min(states.len());
        let mut chosen = index::sample(rng, states.len(), amount).into_vec();
        // Pool order, so the labelled set does not depend on the sampler's internal order.
        chosen.sort_unstable();
        Ok(Selection {
            picks: chosen
                .into_iter()
                .map(|k| Pick {
                    index: states[k],
                    utility: None,
                })
                .collect(),
        })
    }
}
