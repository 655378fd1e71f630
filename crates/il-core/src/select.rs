//! The selector contract: choose which pool states the expert labels.

use crate::data::Pool;
use crate::error::SelectError;
use crate::learner::Learner;
use crate::seeds::SeededRng;

/// One chosen state and the utility the selector gave it.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Pick {
    /// Index into the pool.
    pub index: usize,
    /// The selector's utility of that state (`None` for selectors without one, such as
    /// uniform sampling or classic DAgger).
    pub utility: Option<f64>,
}

/// A selector's answer.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Selection {
    /// The chosen states, best first where the selector ranks them.
    pub picks: Vec<Pick>,
}

impl Selection {
    /// The chosen pool indices.
    pub fn indices(&self) -> Vec<usize> {
        self.picks.iter().map(|p| p.index).collect()
    }

    /// Mean utility of the chosen states, if they have utilities.
    pub fn mean_utility(&self) -> Option<f64> {
        let u: Vec<f64> = self.picks.iter().filter_map(|p| p.utility).collect();
        (!u.is_empty()).then(|| u.iter().sum::<f64>() / u.len() as f64)
    }
}

/// A query selector S(U_i, pi_i) of Algorithm 2.
///
/// Contract, checked by the loop: every pick indexes a learner-driven entry of the pool, no
/// index appears twice, and there are at most `budget` picks unless the selector labels
/// everything ([`labels_everything`](Selector::labels_everything), classic DAgger, which picks
/// every learner-driven state). When the pool holds no more than `budget` learner-driven states,
/// a selector picks all of them.
pub trait Selector {
    /// The name used in configs and records.
    fn name(&self) -> &str;

    /// Chooses up to `budget` learner-driven states of `pool` to label.
    fn select(
        &mut self,
        pool: &Pool,
        learner: &mut dyn Learner,
        budget: usize,
        rng: &mut SeededRng,
    ) -> Result<Selection, SelectError>;

    /// Whether this selector ignores the budget and labels every learner-driven state
    /// (classic DAgger).
    fn labels_everything(&self) -> bool {
        false
    }
}

impl<S: Selector + ?Sized> Selector for Box<S> {
    fn name(&self) -> &str {
        (**self).name()
    }
    fn select(
        &mut self,
        pool: &Pool,
        learner: &mut dyn Learner,
        budget: usize,
        rng: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        (**self).select(pool, learner, budget, rng)
    }
    fn labels_everything(&self) -> bool {
        (**self).labels_everything()
    }
}
