#![doc = include_str!("../README.md")]
//!
//! ## Modules
//! Everything is re-exported at the crate root; the modules group it by contract.

pub mod config;
pub mod dagger;
pub mod data;
pub mod env;
pub mod error;
pub mod expert;
pub mod learner;
pub mod obs;
pub mod record;
pub mod rollout;
pub mod schedule;
pub mod seeds;
pub mod select;
pub mod space;

pub use config::{LoopConfig, LoopParams};
pub use dagger::{EvalSummary, LoopState, QeDagger};
pub use data::{Driver, LabelledSet, Pool, PoolEntry};
pub use env::{Env, Reset, Step};
pub use error::{BoxError, ConfigError, EnvError, ExpertError, LearnerError, LoopError, SelectError, SpaceError};
pub use expert::{Expert, Query};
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
