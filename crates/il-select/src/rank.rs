//! Shared by the utility-based selectors: the `Utility` trait, top-B ranking and [`TopB`], the one
//! adapter that makes a selector of any utility.

use il_core::{Committee, Learner, Observation, Pick, Pool, SeededRng, SelectError, Selection, Selector};

/// A utility over pool states: how much labelling each one is expected to help.
///
/// Implemented by the uncertainty measures ([`Qbc`](crate::Qbc),
/// [`Uncertainty`](crate::Uncertainty)) and by the [`DensityWeighted`](crate::DensityWeighted)
/// wrapper, so density weighting composes with any of them. [`TopB`] turns a utility into the
/// selector that labels the B states of highest utility.
pub trait Utility {
    /// The name in records, e.g. `qbc-js`; [`TopB`] gives it as its selector name.
    fn name(&self) -> &str;

    /// The utility of each of `states` (indices of learner-driven pool entries), in that order.
    fn utilities(
        &mut self,
        pool: &Pool,
        states: &[usize],
        learner: &mut dyn Learner,
        rng: &mut SeededRng,
    ) -> Result<Vec<f64>, SelectError>;
}

impl<U: Utility + ?Sized> Utility for Box<U> {
    fn name(&self) -> &str {
        (**self).name()
    }

    fn utilities(
        &mut self,
        pool: &Pool,
        states: &[usize],
        learner: &mut dyn Learner,
        rng: &mut SeededRng,
    ) -> Result<Vec<f64>, SelectError> {
        (**self).utilities(pool, states, learner, rng)
    }
}

/// The learner's committee predictions for pool states `states`, checked to cover all of them.
pub fn committee_for(
    pool: &Pool,
    states: &[usize],
    learner: &mut dyn Learner,
    rng: &mut SeededRng,
) -> Result<Committee, SelectError> {
    let obs: Vec<&Observation> = states.iter().map(|&i| &pool.entries()[i].obs).collect();
    let committee = learner.committee(&obs, rng)?;
    if committee.states() != states.len() {
        return Err(SelectError::Other(format!(
            "the learner's committee predicted {} states, {} were asked for",
            committee.states(),
            states.len()
        )));
    }
    Ok(committee)
}

/// The selector of a utility: it labels the `budget` learner-driven states of highest utility
/// (see [`select_top`]), under the utility's name.
///
/// `TopB(Qbc::default())` is query-by-committee, `TopB(DensityWeighted::new(u, 1.0))` its
/// density-weighted form.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct TopB<U>(pub U);

impl<U: Utility> TopB<U> {
    /// The selector that ranks by `utility`.
    pub fn new(utility: U) -> Self {
        TopB(utility)
    }

    /// The utility.
    pub fn utility(&self) -> &U {
        &self.0
    }

    /// Gives back the utility.
    pub fn into_inner(self) -> U {
        self.0
    }
}

impl<U: Utility> Selector for TopB<U> {
    fn name(&self) -> &str {
        self.0.name()
    }

    fn select(
        &mut self,
        pool: &Pool,
        learner: &mut dyn Learner,
        budget: usize,
        rng: &mut SeededRng,
    ) -> Result<Selection, SelectError> {
        select_top(&mut self.0, pool, learner, budget, rng)
    }
}

/// The `budget` states of highest utility among the learner-driven states of `pool`, best first;
/// ties go to the earlier state. All of them when there are no more than `budget`.
pub fn select_top<U: Utility + ?Sized>(
    utility: &mut U,
    pool: &Pool,
    learner: &mut dyn Learner,
    budget: usize,
    rng: &mut SeededRng,
) -> Result<Selection, SelectError> {
    let states = pool.learner_indices();
    if states.is_empty() {
        return Ok(Selection::default());
    }
    let values = utility.utilities(pool, &states, learner, rng)?;
    if values.len() != states.len() {
        return Err(SelectError::Other(format!(
            "utility `{}` gave {} values for {} states",
            utility.name(),
            values.len(),
            states.len()
        )));
    }
    if let Some(k) = values.iter().position(|u| u.is_nan()) {
        return Err(SelectError::Other(format!(
            "utility `{}` is NaN at pool state {}",
            utility.name(),
            states[k]
        )));
    }
    Ok(top_b(&states, &values, budget))
}

/// The `budget` best of `states` by `values` (same length, no NaN), best first, ties to the
/// earlier state.
pub fn top_b(states: &[usize], values: &[f64], budget: usize) -> Selection {
    let mut order: Vec<usize> = (0..states.len()).collect();
    // A stable sort keeps pool order among equal utilities, so ties are deterministic.
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]));
    Selection {
        picks: order
            .into_iter()
            .take(budget)
            .map(|k| Pick {
                index: states[k],
                utility: Some(values[k]),
            })
            .collect(),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn top_b_ranks_by_utility_and_breaks_ties_by_pool_order() {
        let s = top_b(&[10, 11, 12, 13], &[0.5, 0.9, 0.5, 0.1], 3);
        assert_eq!(s.indices(), vec![11, 10, 12]);
        assert_eq!(s.picks[0].utility, Some(0.9));
        assert_eq!(top_b(&[4, 5], &[1.0, 2.0], 10).indices(), vec![5, 4]);
    }
}
