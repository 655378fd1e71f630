#![doc = include_str!("../README.md")]
//!
//! ## Feature flags
//! Each CPU backend of burn sits behind its own feature; both are on by default and selectable per
//! learner through [`NetConfig::backend`]. A config naming a backend this build leaves out fails
//! its check, naming the feature to enable.
//! - `flex` (default): burn-flex, pure Rust, the default [`Backend`].
//! - `ndarray` (default): burn-ndarray, the default [`Backend`] when `flex` is off.

mod adam;
#[cfg(test)]
mod adam_tests;
#[cfg(test)]
mod bound_tests;
mod chacha;
#[cfg(test)]
mod chacha_tests;
#[cfg(test)]
mod concrete_tests;
mod config;
mod cpu;
mod error;
mod export;
mod fused;
mod fused_loss;
#[cfg(test)]
mod fused_tests;
mod learner;
#[cfg(test)]
mod loss_tests;
mod net;
mod noise;
#[cfg(test)]
mod noise_tests;
mod persist;
mod plain;
#[cfg(test)]
mod plain_tests;
mod predict;

pub use config::{
    Backend, DEFAULT_CONCRETE_EPS, DEFAULT_LOG_VAR_MIN, DropoutConfig, GaussianLoss, HeadConfig, LargeBatches,
    NetConfig, NetParams, TrainConfig, TrunkConfig,
};
pub use error::NetsError;
pub use export::CONFIG_KEY;
pub use learner::{DropRate, NetLearner};
pub use predict::Predictions;
