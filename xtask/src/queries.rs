//! A run's `queries.jsonl`: one line per expert query, in the order they were asked: its number,
//! the iteration, who drove that step, what the expert answered and the state it was shown.

use il_core::LabelledSet;

/// States with more values than this (stacked frames) are not written out: 90,000 Invaders
/// queries would take gigabytes; their states are in `labels.npz` at the end of the run.
const MAX_WRITTEN_VALUES: usize = 4096;

/// `v` as JSON (f32 values with their shortest digits).
fn json<T: serde::Serialize + ?Sized>(v: &T) -> String {
    serde_json::to_string(v).expect("labels are numbers and names")
}

/// The lines of labels `from..` of `labelled` (query numbers count from 1), each ending in a
/// newline: `{"query":3,"iteration":1,"driver":"learner","action":2,"obs":[...]}`; a state too
/// large to write gives `"obs_values": N` instead of `"obs"`.
pub fn lines(labelled: &LabelledSet, from: usize) -> String {
    let mut out = String::new();
    let (obs, actions, drivers, iterations) = (
        labelled.observations(),
        labelled.actions(),
        labelled.drivers(),
        labelled.iterations(),
    );
    for k in from..labelled.len() {
        let state = match obs[k].as_slice() {
            // f32 values with their shortest digits, as the expert protocol sends them.
            Some(values) if values.len() <= MAX_WRITTEN_VALUES => format!(r#""obs":{}"#, json(values)),
            _ => format!(r#""obs_values":{}"#, obs[k].len()),
        };
        out.push_str(&format!(
            r#"{{"query":{},"iteration":{},"driver":{},"action":{},{state}}}"#,
            k + 1,
            iterations[k],
            json(&drivers[k]),
            json(&actions[k]),
        ));
        out.push('\n');
    }
    out
}

#[cfg(test)]
mod tests {
    use il_core::{Action, Driver, LabelledSet, Observation};

    #[test]
    fn each_label_is_one_line_with_its_number_iteration_driver_answer_and_state() {
        let mut l = LabelledSet::new();
        l.push(
            Observation::vector(vec![0.5, -1.25]),
            Action::Discrete(2),
            Driver::Expert,
            1,
        );
        l.push(
            Observation::vector(vec![0.1]),
            Action::Continuous(vec![0.25, -1.0]),
            Driver::Learner,
            2,
        );
        let frames = Observation::stacked_frames(vec![vec![0u8; 84 * 84].into(); 4], 84, 84).unwrap();
        l.push(frames, Action::Discrete(0), Driver::Learner, 3);
        let text = super::lines(&l, 1);
        let rows: Vec<&str> = text.lines().collect();
        assert_eq!(
            rows,
            [
                r#"{"query":2,"iteration":2,"driver":"learner","action":[0.25,-1.0],"obs":[0.1]}"#,
                r#"{"query":3,"iteration":3,"driver":"learner","action":0,"obs_values":28224}"#,
            ]
        );
        assert_eq!(super::lines(&l, 0).lines().count(), 3);
    }
}
