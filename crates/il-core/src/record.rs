//! The record of one iteration, written as one JSON line.

use serde::{Deserialize, Serialize};

/// What one iteration of the loop measured.
///
/// Everything but `wall_seconds` is a function of the seed and the config: two runs with the same
/// ones give identical records apart from it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct IterationRecord {
    /// The iteration, from 1.
    pub iteration: usize,
    /// Expert queries so far, this iteration's included (the thesis's x axis).
    pub total_queries: u64,
    /// Expert queries made in this iteration: expert-driven steps plus selected states.
    pub queries: u64,
    /// Size of the labelled set after this iteration.
    pub labelled: usize,
    /// beta_i of this iteration.
    pub beta: f64,
    /// B_i of this iteration.
    pub budget: usize,
    /// Return of the training rollout (mean over the iteration's episodes).
    pub train_return: f64,
    /// Steps of the training rollouts.
    pub train_steps: usize,
    /// Share of the training episodes that ended in success, for envs with a success flag.
    pub train_success: Option<f64>,
    /// Mean return of the held-out evaluation of the greedy learner, if it ran this iteration.
    pub eval_mean_return: Option<f64>,
    /// Success rate of the evaluation, for envs with a success flag.
    pub eval_success_rate: Option<f64>,
    /// Mean length of the evaluation episodes.
    pub eval_mean_length: Option<f64>,
    /// Mean utility of the selected states, for selectors with utilities.
    pub mean_utility: Option<f64>,
    /// The learner's training loss of this update, if it reports one.
    pub train_loss: Option<f64>,
    /// Seconds since the run started (including time before a resume).
    pub wall_seconds: f64,
}

impl IterationRecord {
    /// The record as one line of JSON, without the newline.
    pub fn to_json_line(&self) -> String {
        // A record holds only numbers and options of numbers; non-finite floats are written as
        // null by serde_json, so this cannot fail.
        serde_json::to_string(self).unwrap_or_else(|e| unreachable!("record serialisation: {e}"))
    }
}
