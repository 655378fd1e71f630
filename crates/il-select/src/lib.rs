//! Query selectors for QE-DAgger, one cargo feature each.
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
//! ## Composition
//! `Qbc`, `Uncertainty` and `DensityWeighted` are [`Utility`]s; [`TopB`] makes any utility the
//! selector of its B best states, and [`Scored`] scores another selector's picks with one.
//!
//! ## Building from configs
//! [`build`] turns a [`SelectorConfig`] into a selector, [`build_utility`] into a utility, and
//! [`build_with_score`] a selector with a `score_with` utility; each checks the config first,
//! with errors naming the field's path, and names the feature to enable when the selector was
//! compiled out.

mod config;
mod rank;
mod registry;
mod scored;

#[cfg(feature = "all")]
mod all;
#[cfg(feature = "density")]
mod density;
#[cfg(feature = "qbc")]
mod qbc;
#[cfg(feature = "uncertainty")]
mod uncertainty;
#[cfg(feature = "uniform")]
mod uniform;

pub use config::{QbcMeasure, SelectorConfig, Similarity, VarianceRule};
pub use rank::{TopB, Utility, committee_for, select_top, top_b};
pub use registry::{BoxedSelector, BoxedUtility, BuildError, build, build_at, build_utility, build_with_score};
pub use scored::Scored;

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
mod adapter_tests;
#[cfg(test)]
mod formula_tests;
#[cfg(test)]
mod loop_tests;
#[cfg(test)]
mod tests;
