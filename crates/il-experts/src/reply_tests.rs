//! Property tests of the external expert's reply parser: any line at all (random text, JSON
//! near a reply, numbers at and beyond f32's range) gives an action that is what the line says,
//! or a reason, and the error message built from it stays one line; never a panic.
//!
//! CI runs `QE_FUZZ_CASES` (default 300) cases per property;
//! `QE_FUZZ_CASES=1000000 cargo test --workspace -- fuzz_` is the long run.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRng, TestRunner};
use serde_json::{Value, json};

use super::{parse_reply, quote};
use il_core::Action;

fn runner() -> TestRunner {
    let cases = std::env::var("QE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300);
    let config = Config {
        cases,
        failure_persistence: None,
        ..Config::default()
    };
    let rng = TestRng::deterministic_rng(config.rng_algorithm);
    TestRunner::new_with_rng(config, rng)
}

/// What might stand after `"action":`.
fn action_value() -> impl Strategy<Value = Value> {
    let number = prop_oneof![
        any::<f64>().prop_filter_map("JSON numbers are finite", |f| f.is_finite().then(|| json!(f))),
        prop::sample::select(vec![0.0, -0.0, 3.4e38, 3.5e38, -3.5e38, 1e-46, 1e300]).prop_map(|f| json!(f)),
        any::<i64>().prop_map(Value::from),
        any::<u64>().prop_map(Value::from),
    ];
    prop_oneof![
        number.clone(),
        prop::collection::vec(number, 0..6).prop_map(Value::from),
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        ".{0,12}".prop_map(Value::from),
        Just(json!({"action": 1})),
        Just(json!([[1.0]])),
    ]
}

/// A reply line: near-valid JSON with extra fields, or any text at all.
fn line() -> impl Strategy<Value = String> {
    prop_oneof![
        (action_value(), any::<bool>()).prop_map(|(a, extra)| {
            let mut reply = json!({ "action": a });
            if extra {
                reply["note"] = json!("thinking");
            }
            reply.to_string()
        }),
        action_value().prop_map(|v| v.to_string()),
        ".{0,80}",
        prop::collection::vec(any::<char>(), 0..40).prop_map(|c| c.into_iter().collect()),
        (action_value(), 0usize..30).prop_map(|(a, cut)| {
            let text = json!({ "action": a }).to_string();
            text.chars().take(cut).collect()
        }),
    ]
}

#[test]
fn fuzz_expert_replies_never_panic_and_every_action_is_what_the_line_says() {
    runner()
        .run(&line(), |line| {
            match parse_reply(&line) {
                Ok(Action::Discrete(a)) => {
                    let v: Value = serde_json::from_str(&line).unwrap();
                    prop_assert_eq!(v["action"].as_u64(), Some(a as u64), "{}", line);
                }
                Ok(Action::Continuous(values)) => {
                    prop_assert!(values.iter().all(|x| x.is_finite()), "{}", line);
                    let v: Value = serde_json::from_str(&line).unwrap();
                    let given: Vec<f64> = v["action"]
                        .as_array()
                        .unwrap()
                        .iter()
                        .map(|x| x.as_f64().unwrap())
                        .collect();
                    prop_assert_eq!(values.len(), given.len());
                    for (got, want) in values.iter().zip(&given) {
                        // The nearest f32 of what was written.
                        prop_assert_eq!(*got, *want as f32, "{}", line);
                    }
                }
                Err(why) => {
                    let message = format!("replied `{}`: {why}", quote(&line));
                    prop_assert!(!message.contains(['\n', '\r']), "not one line: {:?}", message);
                    prop_assert!(!why.is_empty());
                }
            }
            Ok(())
        })
        .unwrap();
}

#[test]
fn out_of_range_values_are_refused_and_valid_replies_read() {
    assert_eq!(parse_reply(r#"{"action": 2}"#), Ok(Action::Discrete(2)));
    assert_eq!(
        parse_reply(r#"{"action": [0.5, -1], "why": "left"}"#),
        Ok(Action::Continuous(vec![0.5, -1.0]))
    );
    let why = parse_reply(r#"{"action": [0.5, 1e39]}"#).unwrap_err();
    assert!(why.contains("value 1 (1e+39) does not fit an f32"), "{why}");
    assert!(parse_reply(r#"{"action": -1}"#).is_err());
    assert!(parse_reply(r#"{"act": 1}"#).unwrap_err().contains("no `action` field"));
    assert_eq!(quote("a\rb\u{7}"), "a\\rb\\u{7}");
}
