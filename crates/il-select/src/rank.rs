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
/// ties go to the later state, as in the original (see [`top_b`]). All of them when there are no
/// more than `budget`.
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
/// later state.
///
/// The original picks with `np.argpartition(utilities, -B)[-B:]`, which with B = 1 returns the
/// last of equal maxima: with every utility equal (a committee whose dropout rates have fallen to
/// zero agrees exactly everywhere) it labels the roll-out's last state, not its first. Measured
/// on numpy 1.26.4 for roll-outs of up to 400 states (docs/specs/protocol.md). For B > 1 numpy's
/// choice among ties depends on its version; this takes the last B.
pub fn top_b(states: &[usize], values: &[f64], budget: usize) -> Selection {
    let mut order: Vec<usize> = (0..states.len()).collect();
    order.sort_by(|&a, &b| values[b].total_cmp(&values[a]).then(b.cmp(&a)));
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
    fn top_b_ranks_by_utility_and_breaks_ties_towards_the_later_state() {
        let s = top_b(&[10, 11, 12, 13], &[0.5, 0.9, 0.5, 0.1], 3);
        assert_eq!(s.indices(), vec![11, 12, 10]);
        assert_eq!(s.picks[0].utility, Some(0.9));
        assert_eq!(top_b(&[4, 5], &[1.0, 2.0], 10).indices(), vec![5, 4]);
    }

    #[test]
    fn a_committee_that_agrees_everywhere_labels_the_last_state_as_the_original() {
        // numpy 1.26.4: np.argpartition(np.zeros(50), -1)[-1:] == [49]. With B = 3 numpy 2.4.6
        // gives [47, 48, 49] and 1.26.4 [14, 17, 49]; ours takes the last three.
        let states: Vec<usize> = (0..50).collect();
        let zeros = vec![0.0; 50];
        assert_eq!(top_b(&states, &zeros, 1).indices(), vec![49]);
        let mut three = top_b(&states, &zeros, 3).indices();
        three.sort_unstable();
        assert_eq!(three, vec![47, 48, 49]);
    }
}
