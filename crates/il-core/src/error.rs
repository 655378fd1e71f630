//! Error types of il-core: one per contract, and the loop's error that layers them.

use thiserror::Error;

/// A boxed error from an implementation outside il-core.
pub type BoxError = Box<dyn std::error::Error + Send + Sync + 'static>;

/// A space was ill-formed, or a value did not belong to it.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum SpaceError {
    /// The space or observation itself is ill-formed.
    #[error("invalid space: {0}")]
    Invalid(String),
    /// A value does not belong to the space.
    #[error("{0}")]
    OutOfSpace(String),
    /// A value is NaN or infinite.
    #[error("value at index {index} is {value}, not a finite number")]
    NotFinite {
        /// Flat index of the value.
        index: usize,
        /// The offending value.
        value: f32,
    },
}

/// An environment failed to reset or step.
#[derive(Debug, Error)]
pub enum EnvError {
    /// The action does not belong to the action space.
    #[error("invalid action: {0}")]
    InvalidAction(#[from] SpaceError),
    /// `step` was called before `reset` or after the episode ended.
    #[error("step called on an environment that is not running (call reset first)")]
    NotRunning,
    /// Anything else, with its message.
    #[error("{0}")]
    Other(String),
}

/// An expert could not label a state.
#[derive(Debug, Error)]
#[error("{message}")]
pub struct ExpertError {
    message: String,
    #[source]
    source: Option<BoxError>,
}

impl ExpertError {
    /// An error with a message that says what went wrong and with what value.
    pub fn new(message: impl Into<String>) -> Self {
        ExpertError {
            message: message.into(),
            source: None,
        }
    }

    /// An error caused by another error.
    pub fn with_source(message: impl Into<String>, source: impl Into<BoxError>) -> Self {
        ExpertError {
            message: message.into(),
            source: Some(source.into()),
        }
    }
}

/// A learner could not act, predict or update.
#[derive(Debug, Error)]
pub enum LearnerError {
    /// The learner does not offer this capability (a committee, say).
    #[error("the learner does not support {0}")]
    Unsupported(String),
    /// The input does not fit the learner (wrong observation size, empty data set).
    #[error("invalid input to the learner: {0}")]
    InvalidInput(String),
    /// The learner produced a non-finite value.
    #[error("the learner produced a non-finite value: {0}")]
    NotFinite(String),
    /// Anything else, with its cause.
    #[error("{message}")]
    Other {
        /// What went wrong.
        message: String,
        /// The cause.
        #[source]
        source: Option<BoxError>,
    },
}

/// A selector could not choose states.
#[derive(Debug, Error)]
pub enum SelectError {
    /// The learner gave predictions of the wrong kind (a Gaussian committee to QBC, say).
    #[error("selector `{selector}` needs {needed}, but the learner gave {got}")]
    WrongCommittee {
        /// The selector's name.
        selector: String,
        /// What it needs.
        needed: &'static str,
        /// What it got.
        got: &'static str,
    },
    /// The learner failed to predict.
    #[error("selector could not get predictions: {0}")]
    Learner(#[from] LearnerError),
    /// Anything else.
    #[error("{0}")]
    Other(String),
}

/// A configuration value is invalid. The message names the field and the value.
#[derive(Debug, Error, Clone, PartialEq)]
#[error("invalid config field `{field}` = {value}: {reason}")]
pub struct ConfigError {
    /// Dotted path of the field, e.g. `budget.start`.
    pub field: String,
    /// The value as given.
    pub value: String,
    /// Why it is invalid.
    pub reason: String,
}

impl ConfigError {
    /// A new error for `field` with `value`.
    pub fn new(field: impl Into<String>, value: impl std::fmt::Display, reason: impl Into<String>) -> Self {
        ConfigError {
            field: field.into(),
            value: value.to_string(),
            reason: reason.into(),
        }
    }
}

/// The DAgger / QE-DAgger loop stopped. Labels gathered before the error stay in the labelled
/// set (see [`QeDagger::labelled`](crate::QeDagger::labelled)).
#[derive(Debug, Error)]
pub enum LoopError {
    /// The loop's configuration is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// The environment failed.
    #[error("environment failed during {context}: {source}")]
    Env {
        /// Where in the loop.
        context: String,
        /// The environment's error.
        source: EnvError,
    },
    /// The environment returned an observation outside its observation space (NaN, wrong shape).
    #[error("environment returned a bad {which} during {context}: {source}")]
    BadObservation {
        /// `observation` or `expert observation`.
        which: &'static str,
        /// Where in the loop.
        context: String,
        /// What is wrong with it.
        source: SpaceError,
    },
    /// The environment returned a NaN or infinite reward.
    #[error("environment returned reward {reward} during {context}")]
    BadReward {
        /// The reward.
        reward: f64,
        /// Where in the loop.
        context: String,
    },
    /// The expert failed to label a state.
    #[error("expert failed during {context}: {source}")]
    Expert {
        /// Where in the loop.
        context: String,
        /// The expert's error.
        source: ExpertError,
    },
    /// The expert answered with an action outside the action space.
    #[error("expert returned an invalid action during {context}: {source}")]
    BadLabel {
        /// Where in the loop.
        context: String,
        /// Why the action is invalid.
        source: SpaceError,
    },
    /// The learner failed.
    #[error("learner failed during {context}: {source}")]
    Learner {
        /// Where in the loop.
        context: String,
        /// The learner's error.
        source: LearnerError,
    },
    /// The learner's greedy action is outside the action space.
    #[error("learner returned an invalid action during {context}: {source}")]
    BadAction {
        /// Where in the loop.
        context: String,
        /// Why the action is invalid.
        source: SpaceError,
    },
    /// The selector failed.
    #[error("selector failed in iteration {iteration}: {source}")]
    Select {
        /// The iteration.
        iteration: usize,
        /// The selector's error.
        source: SelectError,
    },
    /// The selector broke its contract (an index out of range, a duplicate, an expert-driven
    /// state, a NaN utility, more picks than the budget, or fewer than all learner-driven states
    /// where it must pick all of them).
    #[error("selector `{selector}` broke its contract in iteration {iteration}: {reason}")]
    BadSelection {
        /// The selector's name.
        selector: String,
        /// The iteration.
        iteration: usize,
        /// What it did wrong.
        reason: String,
    },
}
