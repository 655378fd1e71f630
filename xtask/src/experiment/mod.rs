//! The experiment files of `data/experiments/`, typed and checked: run configs (a method file
//! merged with its figure's defaults, or a whole run config) and figure files.
//!
//! Settings such as `--quick` change the unchecked configs; one [`Check`](il_core::Check) then
//! turns each run config into a [`CheckedRun`], which owns everything checked and is the only
//! thing the runner accepts.

#[cfg(test)]
mod faithful_tests;
mod figure;
#[cfg(test)]
mod figure_tests;
#[cfg(test)]
mod fuzz_tests;
mod protocol;
mod run;
mod task;

pub use figure::{CheckedFigure, Figure, FinalOrder, Level, Metric, Panel, ThesisValue, Threshold, XAxis, figure_ids};
pub use protocol::{ProtocolConfig, ProtocolName, Protocols};
pub use run::{CheckedRun, RunConfig, made_by_an_earlier_learner};
pub use task::{ENV_TIMEOUT_S, FIRST_REVISION, Program, Source, built_in_expert_for};

/// The folder of the experiment files.
pub fn experiments_dir() -> std::path::PathBuf {
    il_experiments::experiments_dir()
}
