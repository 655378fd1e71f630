#![doc = include_str!("../README.md")]
//!
//! Every item is at the crate root (`il_core::Pool`, `il_core::Check`); the modules that group
//! them by contract are private, so each item has one path.

mod check;
mod config;
mod dagger;
mod data;
mod env;
mod env_check;
mod error;
mod expert;
mod frame;
mod learner;
mod obs;
mod record;
mod rollout;
mod schedule;
mod seeds;
mod select;
mod space;

pub use check::{Check, FieldPath};
pub use config::{LoopConfig, LoopParams};
pub use dagger::{EvalSummary, LoopState, QeDagger};
pub use data::{Driver, LabelledSet, Pool, PoolEntry};
pub use env::{Env, Reset, Step};
pub use env_check::{EnvCheckError, EnvCheckOptions, EnvCheckReport, check_env};
pub use error::{BoxError, ConfigError, EnvError, ExpertError, LearnerError, LoopError, SelectError, SpaceError};
pub use expert::{Expert, Query};
pub use frame::Frame;
pub use learner::{CategoricalCommittee, Committee, GaussianCommittee, Learner, Policy, UpdateStats};
pub use obs::Observation;
pub use record::IterationRecord;
pub use rollout::{Episode, EpisodeLimits, StepView, run_episode};
pub use schedule::{BetaSchedule, BudgetSchedule};
pub use seeds::{SeedStreams, SeededRng, Stream};
pub use select::{Pick, Selection, Selector};
pub use space::{Action, Space};

/// The rand crate il-core is built on, so implementors use the same `Rng` traits.
pub use rand;
