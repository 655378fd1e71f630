//! il-core's contracts checked through its public API: the query count of the loop over random
//! configs, the loop's check of every selection, labelling in batches, `run_episode`, and the evaluation timing.

mod batches;
mod common;
mod counting;
mod resume;
mod rollout;
mod selection;
mod timing;
