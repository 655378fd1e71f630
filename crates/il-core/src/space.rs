//! Observation and action spaces, and the actions that live in them.

use rand::RngExt;
use serde::{Deserialize, Serialize};

use crate::error::SpaceError;
use crate::obs::Observation;
use crate::seeds::SeededRng;

/// An action: an index into a discrete space, or a vector in a box space.
///
/// It serialises untagged, so `2` is a discrete action and `[0.1, -0.3]` a continuous one, which
/// is the form external experts speak.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(untagged)]
pub enum Action {
    /// An index in `0..n` of a [`Space::Discrete`] space.
    Discrete(usize),
    /// A vector of a [`Space::Box`] space.
    Continuous(Vec<f32>),
}

impl Action {
    /// The discrete index, if this is a discrete action.
    pub fn as_discrete(&self) -> Option<usize> {
        match self {
            Action::Discrete(a) => Some(*a),
            Action::Continuous(_) => None,
        }
    }

    /// The vector, if this is a continuous action.
    pub fn as_continuous(&self) -> Option<&[f32]> {
        match self {
            Action::Discrete(_) => None,
            Action::Continuous(v) => Some(v),
        }
    }
}

impl std::fmt::Display for Action {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Action::Discrete(a) => write!(f, "{a}"),
            Action::Continuous(v) => write!(f, "{v:?}"),
        }
    }
}

/// A space of observations or actions, after Gymnasium's `Discrete` and `Box`.
#[derive(Clone, Debug, PartialEq)]
pub enum Space {
    /// The integers `0..n`.
    Discrete {
        /// Number of elements.
        n: usize,
    },
    /// A box of f32 values with per-element bounds (infinite bounds allowed), stored flat.
    Box {
        /// Shape of one element; the product of the shape is the number of values.
        shape: Vec<usize>,
        /// Lower bound of each value.
        low: Vec<f32>,
        /// Upper bound of each value.
        high: Vec<f32>,
    },
}

impl Space {
    /// The discrete space `0..n`.
    pub fn discrete(n: usize) -> Result<Self, SpaceError> {
        if n == 0 {
            return Err(SpaceError::Invalid(
                "a discrete space needs at least one element".into(),
            ));
        }
        Ok(Space::Discrete { n })
    }

    /// A flat box with the given bounds.
    pub fn bounded(low: Vec<f32>, high: Vec<f32>) -> Result<Self, SpaceError> {
        let shape = vec![low.len()];
        Self::boxed(shape, low, high)
    }

    /// A box of any shape with the given flat bounds.
    pub fn boxed(shape: Vec<usize>, low: Vec<f32>, high: Vec<f32>) -> Result<Self, SpaceError> {
        let size: usize = shape.iter().product();
        if size == 0 || low.len() != size || high.len() != size {
            return Err(SpaceError::Invalid(format!(
                "box of shape {shape:?} needs {size} > 0 bounds, got {} low and {} high",
                low.len(),
                high.len()
            )));
        }
        if let Some(i) = (0..size).find(|&i| low[i].is_nan() || high[i].is_nan() || low[i] > high[i]) {
            return Err(SpaceError::Invalid(format!(
                "box bound {i} is empty or NaN: low {} high {}",
                low[i], high[i]
            )));
        }
        Ok(Space::Box { shape, low, high })
    }

    /// A box of the given shape with infinite bounds.
    pub fn unbounded(shape: Vec<usize>) -> Result<Self, SpaceError> {
        let size = shape.iter().product();
        Self::boxed(shape, vec![f32::NEG_INFINITY; size], vec![f32::INFINITY; size])
    }

    /// Number of values of one element: 1 for a discrete space.
    pub fn flat_dim(&self) -> usize {
        match self {
            Space::Discrete { .. } => 1,
            Space::Box { low, .. } => low.len(),
        }
    }

    /// Number of discrete actions, if this is a discrete space.
    pub fn discrete_n(&self) -> Option<usize> {
        match self {
            Space::Discrete { n } => Some(*n),
            Space::Box { .. } => None,
        }
    }

    /// A random action of this space, after Gymnasium's `space.sample()`: uniform over a discrete
    /// space; uniform within a box's bounds, cut to [-1, 1] along an axis that reaches beyond it
    /// (an unbounded one, say).
    pub fn sample(&self, rng: &mut SeededRng) -> Action {
        match self {
            Space::Discrete { n } => Action::Discrete(rng.random_range(0..*n)),
            Space::Box { low, high, .. } => Action::Continuous(
                low.iter()
                    .zip(high)
                    .map(|(&l, &h)| {
                        let (l, h) = (l.max(-1.0).min(h), h.min(1.0).max(l));
                        l + (h - l) * rng.random::<f32>()
                    })
                    .collect(),
            ),
        }
    }

    /// Checks that `action` belongs to this space: the right kind, length, finite and in bounds.
    pub fn check_action(&self, action: &Action) -> Result<(), SpaceError> {
        match (self, action) {
            (Space::Discrete { n }, Action::Discrete(a)) if a < n => Ok(()),
            (Space::Discrete { n }, Action::Discrete(a)) => {
                Err(SpaceError::OutOfSpace(format!("discrete action {a} is not in 0..{n}")))
            }
            (Space::Box { low, high, .. }, Action::Continuous(v)) => {
                if v.len() != low.len() {
                    return Err(SpaceError::OutOfSpace(format!(
                        "continuous action {v:?} has {} values, the space has {}",
                        v.len(),
                        low.len()
                    )));
                }
                match (0..v.len()).find(|&i| !(v[i] >= low[i] && v[i] <= high[i])) {
                    None => Ok(()),
                    Some(i) => Err(SpaceError::OutOfSpace(format!(
                        "continuous action {v:?}: value {i} = {} is outside [{}, {}]",
                        v[i], low[i], high[i]
                    ))),
                }
            }
            (Space::Discrete { n }, Action::Continuous(v)) => Err(SpaceError::OutOfSpace(format!(
                "continuous action {v:?} given to a discrete space of {n} actions"
            ))),
            (Space::Box { low, .. }, Action::Discrete(a)) => Err(SpaceError::OutOfSpace(format!(
                "discrete action {a} given to a continuous space of {} values",
                low.len()
            ))),
        }
    }

    /// Checks that `obs` fits this (box) space: the shape matches and every value is finite.
    ///
    /// Observations are not clipped to their bounds (LunarLander's are unbounded in the
    /// original), so only the shape and finiteness are checked.
    pub fn check_observation(&self, obs: &Observation) -> Result<(), SpaceError> {
        match self {
            Space::Discrete { .. } => Err(SpaceError::Invalid(
                "observation spaces must be boxes; a discrete state is a box of one value".into(),
            )),
            Space::Box { shape, .. } => {
                if obs.shape() != shape.as_slice() {
                    return Err(SpaceError::OutOfSpace(format!(
                        "observation of shape {:?} where the space has shape {shape:?}",
                        obs.shape()
                    )));
                }
                obs.check_finite()
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn discrete_actions_are_checked_against_n() {
        let s = Space::discrete(4).unwrap();
        assert!(s.check_action(&Action::Discrete(3)).is_ok());
        let err = s.check_action(&Action::Discrete(4)).unwrap_err().to_string();
        assert!(err.contains("4") && err.contains("0..4"), "{err}");
        assert!(s.check_action(&Action::Continuous(vec![0.0])).is_err());
    }

    #[test]
    fn continuous_actions_must_be_finite_and_in_bounds() {
        let s = Space::bounded(vec![-1.0; 2], vec![1.0; 2]).unwrap();
        assert!(s.check_action(&Action::Continuous(vec![0.5, -1.0])).is_ok());
        assert!(s.check_action(&Action::Continuous(vec![f32::NAN, 0.0])).is_err());
        assert!(s.check_action(&Action::Continuous(vec![1.5, 0.0])).is_err());
        assert!(s.check_action(&Action::Continuous(vec![0.0])).is_err());
    }

    #[test]
    fn actions_serialise_like_external_experts_speak() {
        assert_eq!(serde_json::to_string(&Action::Discrete(2)).unwrap(), "2");
        let a: Action = serde_json::from_str("[0.1, -0.3]").unwrap();
        assert_eq!(a, Action::Continuous(vec![0.1, -0.3]));
        let a: Action = serde_json::from_str("3").unwrap();
        assert_eq!(a, Action::Discrete(3));
    }

    #[test]
    fn samples_belong_to_their_space() {
        use rand::SeedableRng;
        let mut rng = SeededRng::seed_from_u64(1);
        let spaces = [
            Space::discrete(3).unwrap(),
            Space::bounded(vec![-2.0, 0.25, 3.0], vec![2.0, 0.25, 5.0]).unwrap(),
            Space::unbounded(vec![2]).unwrap(),
        ];
        for s in &spaces {
            for _ in 0..200 {
                let a = s.sample(&mut rng);
                assert!(s.check_action(&a).is_ok(), "{a:?} of {s:?}");
            }
        }
        let a = spaces[2].sample(&mut rng);
        assert!(a.as_continuous().unwrap().iter().all(|x| x.abs() <= 1.0), "{a:?}");
    }

    #[test]
    fn bad_spaces_are_rejected() {
        assert!(Space::discrete(0).is_err());
        assert!(Space::bounded(vec![1.0], vec![0.0]).is_err());
        assert!(Space::boxed(vec![2, 2], vec![0.0; 3], vec![1.0; 3]).is_err());
    }
}
