//! The error type of il-nets, and its conversion to il-core's `LearnerError` at the trait boundary.

use std::path::PathBuf;

use il_core::{ConfigError, LearnerError};
use thiserror::Error;

/// What can go wrong when building, training, querying, saving or loading a net learner.
#[derive(Debug, Error)]
pub enum NetsError {
    /// A configuration value is invalid; the message names the field and the value.
    #[error(transparent)]
    Config(#[from] ConfigError),
    /// An observation does not fit the net's input.
    #[error("observation {index} has shape {got:?}, the net takes {expected:?}")]
    ObservationShape {
        /// Position of the observation in the batch or labelled set.
        index: usize,
        /// The shape the net was built for.
        expected: Vec<usize>,
        /// The observation's shape.
        got: Vec<usize>,
    },
    /// An observation holds a NaN or infinite value.
    #[error("observation {index} holds {value} at value {position}, not a finite number")]
    ObservationNotFinite {
        /// Position of the observation in the batch or labelled set.
        index: usize,
        /// Flat index of the value inside the observation.
        position: usize,
        /// The value.
        value: f32,
    },
    /// A label does not fit the net's head.
    #[error("label {index} is {got}, but the net's head takes {expected}")]
    Label {
        /// Position of the label in the labelled set.
        index: usize,
        /// What the head takes.
        expected: String,
        /// The label as given.
        got: String,
    },
    /// The labelled set holds no labels.
    #[error("cannot train on an empty labelled set")]
    EmptyData,
    /// Committee predictions were asked for no states.
    #[error("committee predictions need at least one state, got none")]
    NoStates,
    /// Training or prediction produced a NaN or infinite value.
    #[error("{what} is {value}, not a finite number")]
    NotFinite {
        /// Which quantity.
        what: String,
        /// Its value.
        value: f64,
    },
    /// A saved learner could not be read or written.
    #[error("cannot {action} `{}`: {source}", path.display())]
    Io {
        /// `read` or `write`.
        action: &'static str,
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// A saved learner's file is not in the expected format.
    #[error("`{}` is not a saved il-nets learner: {reason}", path.display())]
    BadFile {
        /// The file.
        path: PathBuf,
        /// What is wrong with it.
        reason: String,
    },
    /// The weights could not be written as safetensors.
    #[error("cannot export the learner as safetensors: {0}")]
    Export(String),
}

impl From<NetsError> for LearnerError {
    fn from(err: NetsError) -> Self {
        match err {
            NetsError::NotFinite { .. } => LearnerError::NotFinite(err.to_string()),
            NetsError::Io { .. } | NetsError::BadFile { .. } | NetsError::Export(_) => LearnerError::Other {
                message: err.to_string(),
                source: Some(Box::new(err)),
            },
            other => LearnerError::InvalidInput(other.to_string()),
        }
    }
}
