//! Property tests of the config readers: the thesis's own run and figure configs, broken in up to
//! four random places (a value replaced, a key dropped or added), never panic, and every
//! rejection is one line that names the field.
//!
//! CI runs `QE_FUZZ_CASES` (default 300) cases per property;
//! `QE_FUZZ_CASES=1000000 cargo test --workspace -- fuzz_` is the long run.

use std::panic::{AssertUnwindSafe, catch_unwind};

use il_core::Check;
use proptest::prelude::*;
use proptest::test_runner::{Config, TestRng, TestRunner};
use serde_json::{Value, json};

use super::figure::FigureConfig;
use super::run::RunConfig;
use crate::files::from_value;

fn cases() -> u32 {
    std::env::var("QE_FUZZ_CASES")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(300)
}

/// The merged run config of every method of every figure.
fn run_configs() -> Vec<Value> {
    let mut all = Vec::new();
    for (figure, _) in super::figure_ids().unwrap() {
        let figure_file = il_experiments::read(&super::experiments_dir().join(&figure).join("figure.json")).unwrap();
        for method in figure_file["methods"].as_array().unwrap() {
            let method = method.as_str().unwrap().trim_end_matches(".json");
            all.push(il_experiments::method_config(&figure, method).unwrap());
        }
    }
    all
}

/// Every figure file, without the method files it lists.
fn figure_configs() -> Vec<Value> {
    super::figure_ids()
        .unwrap()
        .iter()
        .map(|(f, _)| il_experiments::read(&super::experiments_dir().join(f).join("figure.json")).unwrap())
        .collect()
}

/// Values a user (or a bad merge) might put anywhere: edge numbers, the configs' own names,
/// wrong types.
fn leaf() -> impl Strategy<Value = Value> {
    prop_oneof![
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        any::<i64>().prop_map(Value::from),
        (-3i64..70).prop_map(Value::from),
        any::<f64>().prop_filter_map("JSON numbers are finite", |f| f.is_finite().then(|| json!(f))),
        prop::sample::select(vec![0.0, -0.0, 1e-300, 1e300, -1.0, 0.5, 1.5, 1e10, 3.4e39]).prop_map(|f| json!(f)),
        prop::sample::select(vec![
            "",
            "mlp",
            "nature_cnn",
            "categorical",
            "gaussian",
            "uniform",
            "qbc",
            "uncertainty",
            "density",
            "all",
            "none",
            "mc",
            "concrete",
            "constant",
            "linear_ramp",
            "expert_first",
            "lunar-lander",
            "fetch-push",
            "invaders",
            "flex",
            "ndarray",
            "mse",
            "heteroscedastic",
            "reward",
            "é∞\u{0}",
        ])
        .prop_map(Value::from),
        Just(json!([])),
        Just(json!({})),
        Just(json!([1, 2, 3])),
        Just(json!([0])),
        Just(json!([-1.0, 1e300])),
        Just(json!({"kind": "mlp"})),
        Just(json!({"name": "qbc"})),
    ]
}

/// One change at the node `at` (an index into the tree's nodes, wrapped).
#[derive(Clone, Debug)]
enum Change {
    Replace(usize, Value),
    Remove(usize),
    Add(usize, String, Value),
}

fn change() -> impl Strategy<Value = Change> {
    let key = prop::sample::select(vec!["x", "kind", "name", "label", "hidden", "rate", "loop", "learner"]);
    prop_oneof![
        3 => (any::<usize>(), leaf()).prop_map(|(at, v)| Change::Replace(at, v)),
        1 => any::<usize>().prop_map(Change::Remove),
        1 => (any::<usize>(), key, leaf()).prop_map(|(at, k, v)| Change::Add(at, k.to_string(), v)),
    ]
}

/// The paths of every node of `value` (the root first), as JSON pointers.
fn pointers(value: &Value, here: String, out: &mut Vec<String>) {
    match value {
        Value::Object(m) => {
            for (k, v) in m {
                pointers(v, format!("{here}/{}", k.replace('~', "~0").replace('/', "~1")), out);
            }
        }
        Value::Array(a) => {
            for (i, v) in a.iter().enumerate() {
                pointers(v, format!("{here}/{i}"), out);
            }
        }
        _ => {}
    }
    out.push(here);
}

fn apply(mut value: Value, change: &Change) -> Value {
    let mut all = Vec::new();
    pointers(&value, String::new(), &mut all);
    let pick = |at: &usize| all[at % all.len()].clone();
    match change {
        Change::Replace(at, v) => {
            let p = pick(at);
            *value.pointer_mut(&p).unwrap() = v.clone();
        }
        Change::Remove(at) => {
            let p = pick(at);
            if let Some((parent, key)) = p.rsplit_once('/') {
                let key = key.replace("~1", "/").replace("~0", "~");
                match value.pointer_mut(parent).unwrap() {
                    Value::Object(m) => {
                        m.remove(&key);
                    }
                    Value::Array(a) => {
                        a.remove(key.parse::<usize>().unwrap());
                    }
                    _ => unreachable!("a parent is an object or an array"),
                }
            }
        }
        Change::Add(at, k, v) => {
            if let Some(Value::Object(m)) = value.pointer_mut(&pick(at)) {
                m.insert(k.clone(), v.clone());
            }
        }
    }
    value
}

/// Whether a rejection names what is wrong: a path into the config before a colon (its first
/// step one of `keys`, the config's top-level fields; `(the config)` when the whole file has
/// the wrong type, `[i]` when it is a list), or a field in backquotes (`field `name``, as the checks and serde's missing
/// or unknown field errors write it).
fn names_a_field(message: &str, keys: &[String]) -> bool {
    let path_first = message.split_once(": ").is_some_and(|(head, _)| {
        let first = head.split(['.', '[']).next().unwrap_or_default();
        head == "(the config)" || head.starts_with('[') || keys.iter().any(|k| k == first)
    });
    let quoted = message
        .split_once("field `")
        .is_some_and(|(_, rest)| rest.split_once('`').is_some_and(|(name, _)| !name.is_empty()));
    path_first || quoted
}

/// Parses and checks `value` as `T`, turning a panic into an error that fails the property.
fn verdict<T: serde::de::DeserializeOwned + Check>(value: Value) -> Result<Result<(), String>, String> {
    catch_unwind(AssertUnwindSafe(|| match from_value::<T>(value) {
        Err(e) => Err(format!("{e:#}")),
        Ok(config) => config.check().map(|_| ()).map_err(|e| e.to_string()),
    }))
    .map_err(|p| {
        p.downcast_ref::<String>()
            .cloned()
            .or_else(|| p.downcast_ref::<&str>().map(|s| s.to_string()))
            .unwrap_or_default()
    })
}

fn no_panic_and_one_line_errors<T: serde::de::DeserializeOwned + Check>(configs: Vec<Value>) {
    let config = Config {
        cases: cases(),
        failure_persistence: None,
        ..Config::default()
    };
    // A fixed seed: the same cases on every run, so a failure in CI reproduces.
    let rng = TestRng::deterministic_rng(config.rng_algorithm);
    let mut runner = TestRunner::new_with_rng(config, rng);
    let strategy = (0..configs.len(), prop::collection::vec(change(), 1..=4));
    let (accepted, rejected) = (std::cell::Cell::new(0u64), std::cell::Cell::new(0u64));
    runner
        .run(&strategy, |(which, changes)| {
            let keys: Vec<String> = configs[which].as_object().unwrap().keys().cloned().collect();
            let value = changes.iter().fold(configs[which].clone(), apply);
            let text = value.to_string();
            match verdict::<T>(value) {
                Err(panic) => prop_assert!(false, "panicked ({panic}) on {text}"),
                Ok(Ok(())) => accepted.set(accepted.get() + 1),
                Ok(Err(message)) => {
                    rejected.set(rejected.get() + 1);
                    prop_assert!(!message.contains('\n'), "a multi-line error: {message}");
                    prop_assert!(
                        names_a_field(&message, &keys),
                        "names no field: {message} (config {text})"
                    );
                }
            }
            Ok(())
        })
        .unwrap();
    eprintln!(
        "{} generated configs: {} accepted, {} rejected with a one-line error naming a field",
        accepted.get() + rejected.get(),
        accepted.get(),
        rejected.get()
    );
}

#[test]
fn fuzz_run_configs_never_panic_and_every_rejection_names_its_field() {
    no_panic_and_one_line_errors::<RunConfig>(run_configs());
}

#[test]
fn fuzz_figure_configs_never_panic_and_every_rejection_names_its_field() {
    no_panic_and_one_line_errors::<FigureConfig>(figure_configs());
}

#[test]
fn the_configs_as_written_pass_and_the_path_is_in_type_errors() {
    for config in run_configs() {
        assert_eq!(verdict::<RunConfig>(config), Ok(Ok(())));
    }
    let mut config = run_configs().remove(0);
    config["learner"]["training"]["batch_size"] = json!("big");
    let message = verdict::<RunConfig>(config).unwrap().unwrap_err();
    assert!(
        message.starts_with("learner.training.batch_size: invalid type: string \"big\""),
        "{message}"
    );
}
