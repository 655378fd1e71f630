//! The policy and learner contracts, and the committee predictions selectors read.

use crate::data::LabelledSet;
use crate::error::LearnerError;
use crate::obs::Observation;
use crate::seeds::SeededRng;
use crate::space::Action;

/// Anything that acts: maps an observation to an action.
pub trait Policy {
    /// The action to take (greedy, for a learner).
    fn act(&mut self, obs: &Observation) -> Result<Action, LearnerError>;
}

/// What one update of a learner reports.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct UpdateStats {
    /// Mean training loss of the last pass over the data, if the learner has one.
    pub loss: Option<f64>,
    /// Gradient steps (or whatever unit the learner trains in) taken in this update.
    pub steps: usize,
    /// The dropout rates the learner learned, one per layer, after this update (concrete
    /// dropout); empty for a learner without learned rates.
    pub dropout_rates: Vec<f64>,
}

/// A learner: a policy that is trained on the labelled set and, optionally, can predict as a
/// committee (MC-dropout passes or ensemble members) for the uncertainty-based selectors.
///
/// Randomness comes in through `rng`, which the loop derives from the run's seed, so that the
/// same seed gives the same weights and predictions.
pub trait Learner: Policy {
    /// Trains on the whole labelled set (warm-started from the current parameters).
    fn update(&mut self, data: &LabelledSet, rng: &mut SeededRng) -> Result<UpdateStats, LearnerError>;

    /// Stochastic predictions of a committee for each of `states`. Learners without a committee
    /// keep the default, which says so.
    fn committee(&mut self, states: &[&Observation], rng: &mut SeededRng) -> Result<Committee, LearnerError> {
        let _ = (states, rng);
        Err(LearnerError::Unsupported("committee predictions".into()))
    }

    /// The action in a held-out evaluation episode. The default is [`Policy::act`]; a learner
    /// whose evaluation rule differs from its roll-out rule (the original code rolls out on the
    /// mean of 32 dropout passes and evaluates the deterministic net) overrides it.
    fn act_eval(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        self.act(obs)
    }

    /// A copy of the evaluation rule for other threads: a policy that acts exactly as
    /// [`Learner::act_eval`] would now, and whose use leaves this learner as it is; or `None` (the
    /// default) where evaluation draws from a stream of its own or the learner cannot be copied.
    /// With one, [`QeDagger`](crate::QeDagger) plays evaluation episodes on the extra
    /// environments of `with_eval_envs` in parallel, and records the same numbers.
    fn eval_policy(&self) -> Option<Box<dyn Policy + Send>> {
        None
    }
}

impl<P: Policy + ?Sized> Policy for Box<P> {
    fn act(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        (**self).act(obs)
    }
}

impl<L: Learner + ?Sized> Learner for Box<L> {
    fn update(&mut self, data: &LabelledSet, rng: &mut SeededRng) -> Result<UpdateStats, LearnerError> {
        (**self).update(data, rng)
    }
    fn committee(&mut self, states: &[&Observation], rng: &mut SeededRng) -> Result<Committee, LearnerError> {
        (**self).committee(states, rng)
    }
    fn act_eval(&mut self, obs: &Observation) -> Result<Action, LearnerError> {
        (**self).act_eval(obs)
    }
    fn eval_policy(&self) -> Option<Box<dyn Policy + Send>> {
        (**self).eval_policy()
    }
}

/// Class probabilities of `members` committee members for each of `states` states.
#[derive(Clone, Debug, PartialEq)]
pub struct CategoricalCommittee {
    states: usize,
    members: usize,
    classes: usize,
    probs: Vec<f32>,
}

impl CategoricalCommittee {
    /// From flat probabilities indexed `[state][member][class]`. Each row must be a probability
    /// distribution (finite, non-negative, summing to 1 within 1e-3).
    pub fn new(states: usize, members: usize, classes: usize, probs: Vec<f32>) -> Result<Self, LearnerError> {
        if members == 0 || classes == 0 || probs.len() != states * members * classes {
            return Err(LearnerError::InvalidInput(format!(
                "categorical committee of {states} states x {members} members x {classes} classes \
                 needs {} probabilities, got {}",
                states * members * classes,
                probs.len()
            )));
        }
        for (row, p) in probs.chunks_exact(classes).enumerate() {
            let sum: f32 = p.iter().sum();
            if p.iter().any(|x| !x.is_finite() || *x < 0.0) || (sum - 1.0).abs() > 1e-3 {
                return Err(LearnerError::NotFinite(format!(
                    "committee row {row} (state {}, member {}) is not a distribution: {p:?}",
                    row / members,
                    row % members
                )));
            }
        }
        Ok(CategoricalCommittee {
            states,
            members,
            classes,
            probs,
        })
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.states
    }
    /// Number of committee members.
    pub fn members(&self) -> usize {
        self.members
    }
    /// Number of classes (discrete actions).
    pub fn classes(&self) -> usize {
        self.classes
    }
    /// The `members x classes` probabilities of state `s`, flat.
    pub fn state(&self, s: usize) -> &[f32] {
        let n = self.members * self.classes;
        &self.probs[s * n..(s + 1) * n]
    }
}

/// Action means (and optionally log-variances) of `members` committee members for each state.
#[derive(Clone, Debug, PartialEq)]
pub struct GaussianCommittee {
    states: usize,
    members: usize,
    dims: usize,
    means: Vec<f32>,
    log_vars: Option<Vec<f32>>,
}

impl GaussianCommittee {
    /// From flat means (and log-variances of a heteroscedastic learner) indexed
    /// `[state][member][dim]`. All values must be finite.
    pub fn new(
        states: usize,
        members: usize,
        dims: usize,
        means: Vec<f32>,
        log_vars: Option<Vec<f32>>,
    ) -> Result<Self, LearnerError> {
        let n = states * members * dims;
        if members == 0 || dims == 0 || means.len() != n || log_vars.as_ref().is_some_and(|l| l.len() != n) {
            return Err(LearnerError::InvalidInput(format!(
                "gaussian committee of {states} states x {members} members x {dims} dims needs {n} \
                 means (and log-variances), got {} (and {:?})",
                means.len(),
                log_vars.as_ref().map(Vec::len)
            )));
        }
        for (name, v) in [("mean", Some(&means)), ("log-variance", log_vars.as_ref())] {
            if let Some(i) = v.and_then(|v| v.iter().position(|x| !x.is_finite())) {
                return Err(LearnerError::NotFinite(format!(
                    "committee {name} of state {}, member {}, dim {} is {}",
                    i / (members * dims),
                    (i / dims) % members,
                    i % dims,
                    v.unwrap()[i]
                )));
            }
        }
        Ok(GaussianCommittee {
            states,
            members,
            dims,
            means,
            log_vars,
        })
    }

    /// Number of states.
    pub fn states(&self) -> usize {
        self.states
    }
    /// Number of committee members.
    pub fn members(&self) -> usize {
        self.members
    }
    /// Number of action dimensions.
    pub fn dims(&self) -> usize {
        self.dims
    }
    /// The `members x dims` means of state `s`, flat.
    pub fn means(&self, s: usize) -> &[f32] {
        let n = self.members * self.dims;
        &self.means[s * n..(s + 1) * n]
    }
    /// The `members x dims` log-variances of state `s`, for a heteroscedastic learner.
    pub fn log_vars(&self, s: usize) -> Option<&[f32]> {
        let n = self.members * self.dims;
        self.log_vars.as_ref().map(|l| &l[s * n..(s + 1) * n])
    }
}

/// Committee predictions for a batch of states.
#[derive(Clone, Debug, PartialEq)]
pub enum Committee {
    /// Discrete actions: class probabilities.
    Categorical(CategoricalCommittee),
    /// Continuous actions: means and optional log-variances.
    Gaussian(GaussianCommittee),
}

impl Committee {
    /// Number of states predicted.
    pub fn states(&self) -> usize {
        match self {
            Committee::Categorical(c) => c.states(),
            Committee::Gaussian(g) => g.states(),
        }
    }

    /// `"categorical"` or `"gaussian"`, for messages.
    pub fn kind(&self) -> &'static str {
        match self {
            Committee::Categorical(_) => "a categorical committee",
            Committee::Gaussian(_) => "a gaussian committee",
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn categorical_rows_must_be_distributions() {
        assert!(CategoricalCommittee::new(1, 2, 2, vec![0.5, 0.5, 1.0, 0.0]).is_ok());
        let err = CategoricalCommittee::new(1, 2, 2, vec![0.5, 0.5, 0.9, 0.0]).unwrap_err();
        assert!(err.to_string().contains("member 1"), "{err}");
        assert!(CategoricalCommittee::new(1, 2, 2, vec![0.5; 3]).is_err());
    }

    #[test]
    fn gaussian_values_must_be_finite() {
        let ok = GaussianCommittee::new(2, 1, 2, vec![0.0; 4], Some(vec![0.0; 4])).unwrap();
        assert_eq!(ok.means(1), &[0.0, 0.0]);
        let err = GaussianCommittee::new(2, 1, 2, vec![0.0, 0.0, 0.0, f32::NAN], None).unwrap_err();
        assert!(err.to_string().contains("state 1, member 0, dim 1"), "{err}");
    }
}
