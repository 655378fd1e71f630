#![doc = include_str!("../README.md")]
//!
//! ## Feature flags
//! - `flex` (default): burn-flex is the default [`Backend`].
//! - `ndarray`: burn-ndarray is the default [`Backend`] (when `flex` is off). Both backends are
//!   compiled either way and selectable per learner through [`NetConfig::backend`].

mod config;
mod denormals;
mod error;
mod learner;
mod net;
mod persist;

pub use config::{Backend, DropoutConfig, GaussianLoss, HeadConfig, NetConfig, NetParams, TrainConfig, TrunkConfig};
pub use error::NetsError;
pub use learner::{DropRate, NetLearner, Predictions};
