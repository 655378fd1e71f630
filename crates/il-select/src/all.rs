//! Classic DAgger's selector: label every learner-driven state of the rollout.

use il_core::{Learner, Pick, Pool, SeededRng, SelectError, Selection, Selector};

/// Labels every learner-driven state, whatever the budget (classic DAgger).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct All;

impl Selector for All {
    fn name(&self) -> &str {
        "all"
    }

    fn select(
        &mut self,
        pool: &Pool,
        _: &mut dyn Learner,
        _: usize,
        _: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        let picks = pool
            .learner_indices()
            .into_iter()
            .map(|index| Pick { index, utility: None })
            .collect();
        Ok(Selection { picks })
    }

    fn labels_everything(&self) -> bool {
        true
    }
}
