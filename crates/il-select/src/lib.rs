// The README example uses QBC; without that feature the crate docs are the sections below.
#![cfg_attr(feature = "qbc", doc = include_str!("../README.md"))]
//!
//! ## Feature flags
//! Each selector sits behind its own additive feature; all are on by default.
//! - `all`: [`All`], classic DAgger (label everything).
//! - `uniform`: [`Uniform`], B states uniformly without replacement.
//! - `qbc`: [`Qbc`], query-by-committee (Jensen-Shannon, KL to consensus, entropy).
//! - `uncertainty`: [`Uncertainty`], MC-dropout variance of continuous actions.
//! - `density`: [`DensityWeighted`], density weighting of any utility (pulls in faer).
//!
//! [`build`] turns a [`SelectorConfig`] into a selector, and names the feature to enable when
//! the selector was compiled out.

pub mod config;
pub mod rank;
pub mod registry;

#[cfg(feature = "all")]
pub mod all;
#[cfg(feature = "density")]
pub mod density;
#[cfg(feature = "qbc")]
pub mod qbc;
#[cfg(feature = "uncertainty")]
pub mod uncertainty;
#[cfg(feature = "uniform")]
pub mod uniform;

pub use config::{QbcMeasure, SelectorConfig, Similarity, VarianceRule};
pub use rank::{Utility, select_top, top_b};
pub use registry::{BoxedSelector, BuildError, build};

#[cfg(feature = "all")]
pub use all::All;
#[cfg(feature = "density")]
pub use density::{DensityWeighted, mean_similarity};
#[cfg(feature = "qbc")]
pub use qbc::{Qbc, consensus_entropy, jensen_shannon, kl_to_consensus};
#[cfg(feature = "uncertainty")]
pub use uncertainty::{Uncertainty, mean_variances};
#[cfg(feature = "uniform")]
pub use uniform::Uniform;

#[cfg(test)]
mod tests;
