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
/// earlier states. Every call of [`label`](Expert::label) is one expert query.
pub trait Expert {
    /// The action the expert takes in this state.
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError>;
}

impl<X: Expert + ?Sized> Expert for Box<X> {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        (**self).label(query)
    }
}

impl<X: Expert + ?Sized> Expert for &mut X {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        (**self).label(query)
    }
}
