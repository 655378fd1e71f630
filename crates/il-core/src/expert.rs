//! The expert contract: a pure function from a stored state to the action to take there.

use crate::error::ExpertError;
use crate::obs::Observation;
use crate::space::Action;

/// One state to label: the learner's view and the expert's view of it.
#[derive(Clone, Copy, Debug)]
pub struct Query<'a> {
    /// What the learner saw.
    pub obs: &'a Observation,
    /// What the expert labels from.
    pub expert_obs: &'a Observation,
}

/// An expert: labels a state with the action it would take there.
///
/// Experts must be pure functions of the query (no hidden episode state), so that any stored
/// state can be labelled later, in hindsight, which is what QE-DAgger does. `&mut self` is for
/// experts with a channel to maintain (a subprocess, a person at a terminal), not for memory of
/// earlier states. Every state labelled, by [`label`](Expert::label) or within
/// [`label_batch`](Expert::label_batch), is one expert query.
pub trait Expert {
    /// The action the expert takes in this state.
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError>;

    /// Labels several states, in order, pushing each action onto `actions` (which it does not
    /// clear). The loop asks this for the states a selector picked from one roll-out, so an
    /// expert that answers faster in batches (a program across a pipe, a person looking at a
    /// page of pictures) can. On an error, the actions pushed before it are the answers to the
    /// first queries and are kept; the error is about the query after them.
    ///
    /// The default labels one state at a time with [`label`](Expert::label).
    fn label_batch(&mut self, queries: &[Query<'_>], actions: &mut Vec<Action>) -> Result<(), ExpertError> {
        for query in queries {
            actions.push(self.label(*query)?);
        }
        Ok(())
    }
}

impl<X: Expert + ?Sized> Expert for Box<X> {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        (**self).label(query)
    }
    fn label_batch(&mut self, queries: &[Query<'_>], actions: &mut Vec<Action>) -> Result<(), ExpertError> {
        (**self).label_batch(queries, actions)
    }
}

impl<X: Expert + ?Sized> Expert for &mut X {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        (**self).label(query)
    }
    fn label_batch(&mut self, queries: &[Query<'_>], actions: &mut Vec<Action>) -> Result<(), ExpertError> {
        (**self).label_batch(queries, actions)
    }
}
