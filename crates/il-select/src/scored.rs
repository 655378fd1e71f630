//! [`Scored`]: any selector whose picks are scored by a utility, to log the utility of states a
//! selector without one chose (the thesis's Fig. 3.9b: the QBC utility of uniform picks).

use il_core::{Learner, Pool, SeededRng, SelectError, Selection, Selector};

use crate::registry::{BoxedSelector, BoxedUtility};

/// Wraps a selector; when none of its picks carries a utility, the utility scores them.
///
/// It picks exactly what the inner selector picks, under the inner selector's name. The utility
/// is computed after the inner selection, from the same random stream, and only for the picked
/// states; picks that already carry utilities (a QBC selector's) are left as they are.
pub struct Scored {
    inner: BoxedSelector,
    utility: BoxedUtility,
}

impl Scored {
    /// `inner`'s picks, scored by `utility` when they carry none.
    pub fn new(inner: BoxedSelector, utility: BoxedUtility) -> Self {
        Scored { inner, utility }
    }
}

impl Selector for Scored {
    fn name(&self) -> &str {
        self.inner.name()
    }

    fn select(
        &mut self,
        pool: &Pool,
        learner: &mut dyn Learner,
        budget: usize,
        rng: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        let mut selection = self.inner.select(pool, learner, budget, rng)?;
        let picked = selection.indices();
        if !picked.is_empty() && selection.picks.iter().all(|p| p.utility.is_none()) {
            let utilities = self.utility.utilities(pool, &picked, learner, rng)?;
            if utilities.len() != picked.len() {
                return Err(SelectError::Other(format!(
                    "utility `{}` gave {} values for {} picked states",
                    self.utility.name(),
                    utilities.len(),
                    picked.len()
                )));
            }
            for (pick, u) in selection.picks.iter_mut().zip(utilities) {
                pick.utility = Some(u);
            }
        }
        Ok(selection)
    }

    fn labels_everything(&self) -> bool {
        self.inner.labels_everything()
    }
}
