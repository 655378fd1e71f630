//! il-core's contracts checked through its public API: the query count of the loop over random
//! configs, the loop's check of every selection, `run_episode`, and the evaluation timing.

mod common;
mod counting;
mod resume;
mod rollout;
mod selection;
mod timing;
