//! The expert's side of the expert protocol, for experts written in Rust: reading a query line
//! (one state or a batch, values as lists or compact arrays) and writing its answer line.

use il_core::Action;
use serde_json::{Map, Value};

/// One state of a query line, its values read.
#[derive(Clone, Debug, PartialEq)]
pub struct ReceivedState {
    /// What the learner saw (absent when the run sends only `expert_obs`).
    pub obs: Option<Vec<f32>>,
    /// What the expert labels from.
    pub expert_obs: Vec<f32>,
}

impl ReceivedState {
    /// The state as a one-state query line with its values as lists,
    /// `{"obs":[...],"expert_obs":[...]}`: the same text for the same values however they were
    /// sent, so a cache of answers can be keyed by it.
    pub fn canonical_line(&self) -> String {
        let list = |v: &[f32]| serde_json::to_string(v).expect("f32 vectors serialise");
        crate::external::state_line(self.obs.as_deref().map(list).as_deref(), &list(&self.expert_obs))
    }
}

/// A query line read: its states, and whether it was a batch (`{"batch": [...]}`, answered by
/// `{"actions": [...]}`) or one state (answered by `{"action": ...}`).
#[derive(Clone, Debug, PartialEq)]
pub struct ReceivedQuery {
    /// The states, in order.
    pub states: Vec<ReceivedState>,
    /// Whether the line was a batch.
    pub batch: bool,
}

impl ReceivedQuery {
    /// Reads one query line, or says why it is not one.
    pub fn parse(line: &str) -> Result<Self, String> {
        let value: Value = serde_json::from_str(line).map_err(|e| format!("not JSON ({e})"))?;
        let Value::Object(object) = value else {
            return Err("not a JSON object".into());
        };
        if let Some(batch) = object.get("batch") {
            if object.len() > 1 {
                return Err("a batch line has only `batch`".into());
            }
            let states = batch.as_array().ok_or("`batch` is not a list of queries")?;
            let states = states
                .iter()
                .enumerate()
                .map(|(k, s)| match s {
                    Value::Object(o) => state(o).map_err(|why| format!("`batch` state {k}: {why}")),
                    _ => Err(format!("`batch` state {k} is not an object")),
                })
                .collect::<Result<_, _>>()?;
            return Ok(ReceivedQuery { states, batch: true });
        }
        Ok(ReceivedQuery {
            states: vec![state(&object)?],
            batch: false,
        })
    }

    /// The answer line for `actions`, one per state.
    ///
    /// # Panics
    /// If `actions` does not have one action per state: a bug in the caller.
    pub fn answer_line(&self, actions: &[Action]) -> String {
        assert_eq!(actions.len(), self.states.len(), "one action per state");
        if self.batch {
            serde_json::json!({ "actions": actions }).to_string()
        } else {
            serde_json::json!({ "action": actions[0] }).to_string()
        }
    }
}

fn state(object: &Map<String, Value>) -> Result<ReceivedState, String> {
    if let Some(extra) = object.keys().find(|k| !["obs", "expert_obs"].contains(&k.as_str())) {
        return Err(format!("unknown field `{extra}`"));
    }
    let expert_obs =
        values(object.get("expert_obs").ok_or("no `expert_obs`")?).map_err(|w| format!("`expert_obs`: {w}"))?;
    let obs = match object.get("obs") {
        None => None,
        Some(v) => Some(values(v).map_err(|w| format!("`obs`: {w}"))?),
    };
    Ok(ReceivedState { obs, expert_obs })
}

fn values(v: &Value) -> Result<Vec<f32>, String> {
    let values = match v {
        Value::Array(list) => list
            .iter()
            .enumerate()
            .map(|(i, x)| {
                x.as_f64()
                    .map(|x| x as f32)
                    .ok_or_else(|| format!("value {i} ({x}) is not a number"))
            })
            .collect::<Result<Vec<f32>, String>>()?,
        Value::Object(o) => il_jsonl::decode_compact(o)?,
        _ => return Err("neither a list of numbers nor a compact array".into()),
    };
    if let Some(i) = values.iter().position(|x| !x.is_finite()) {
        return Err(format!("value {i} ({}) is not a finite f32", values[i]));
    }
    Ok(values)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Encoding;
    use il_core::Observation;

    #[test]
    fn a_state_reads_the_same_as_lists_or_compact_and_its_canonical_line_is_the_list_form() {
        let obs = Observation::vector(vec![0.1, -3.5, 2.0]);
        let line = |e: Encoding| format!(r#"{{"obs":{},"expert_obs":{}}}"#, e.write(&obs), e.write(&obs));
        let lists = ReceivedQuery::parse(&line(Encoding::Lists)).unwrap();
        let compact = ReceivedQuery::parse(&line(Encoding::Compact)).unwrap();
        assert_eq!(lists, compact);
        assert!(!lists.batch);
        assert_eq!(lists.states[0].canonical_line(), line(Encoding::Lists));
        assert_eq!(lists.answer_line(&[Action::Discrete(2)]), r#"{"action":2}"#);
    }

    #[test]
    fn a_batch_reads_its_states_in_order_and_is_answered_with_a_list() {
        let q = ReceivedQuery::parse(
            r#"{"batch":[{"expert_obs":[1]},{"obs":[0],"expert_obs":{"dtype":"u8","b64":"Ag=="}}]}"#,
        )
        .unwrap();
        assert!(q.batch);
        assert_eq!(
            q.states[0],
            ReceivedState {
                obs: None,
                expert_obs: vec![1.0]
            }
        );
        assert_eq!(q.states[1].expert_obs, vec![2.0]);
        assert_eq!(q.states[0].canonical_line(), r#"{"expert_obs":[1.0]}"#);
        let answer = q.answer_line(&[Action::Discrete(0), Action::Continuous(vec![0.5])]);
        assert_eq!(answer, r#"{"actions":[0,[0.5]]}"#);
    }

    #[test]
    fn a_malformed_query_says_where() {
        for (line, want) in [
            ("{", "not JSON"),
            ("[1]", "not a JSON object"),
            (r#"{"obs":[1]}"#, "no `expert_obs`"),
            (
                r#"{"expert_obs":[1, "a"]}"#,
                "`expert_obs`: value 1 (\"a\") is not a number",
            ),
            (r#"{"expert_obs":[1e39]}"#, "value 0 (inf) is not a finite f32"),
            (r#"{"expert_obs":[1],"seed":3}"#, "unknown field `seed`"),
            (
                r#"{"batch":[{"expert_obs":[1]},3]}"#,
                "`batch` state 1 is not an object",
            ),
            (
                r#"{"batch":[{"expert_obs":{"dtype":"u16","b64":""}}]}"#,
                "`batch` state 0: `expert_obs`: `dtype`",
            ),
            (r#"{"batch":[],"obs":[1]}"#, "a batch line has only `batch`"),
        ] {
            let err = ReceivedQuery::parse(line).unwrap_err();
            assert!(err.contains(want), "{line}: {err}");
        }
    }
}
