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
    /// The dropout rates the learner learned in this update, one per layer (concrete dropout);
    /// empty, and absent from the line, otherwise.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub dropout_rates: Vec<f64>,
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

#[cfg(test)]
mod tests {
    use super::*;

    const OLD_LINE: &str = r#"{"iteration":2,"total_queries":22,"queries":1,"labelled":22,"beta":0.0,"budget":1,"train_return":-50.0,"train_steps":50,"train_success":0.0,"eval_mean_return":-50.0,"eval_success_rate":0.0,"eval_mean_length":50.0,"mean_utility":0.03,"train_loss":-127.0,"wall_seconds":0.44}"#;

    #[test]
    fn a_line_without_learned_rates_reads_and_writes_back_unchanged() {
        let r: IterationRecord = serde_json::from_str(OLD_LINE).unwrap();
        assert!(r.dropout_rates.is_empty());
        assert_eq!(r.to_json_line(), OLD_LINE);
    }

    #[test]
    fn learned_rates_are_written_and_read_back_exactly() {
        let mut r: IterationRecord = serde_json::from_str(OLD_LINE).unwrap();
        r.dropout_rates = vec![0.1, 1.5e-12, 0.0];
        let line = r.to_json_line();
        assert!(line.contains(r#""dropout_rates":[0.1,1.5e-12,0.0]"#), "{line}");
        let back: IterationRecord = serde_json::from_str(&line).unwrap();
        assert_eq!(back, r);
    }
}
