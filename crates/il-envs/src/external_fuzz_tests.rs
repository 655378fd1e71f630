//! Property tests of the external env's line readers: any hello, reset or step line (random
//! text, JSON near a valid line, numbers at and beyond f32's range, wrong counts, wrong types)
//! gives a value that is what the line says, with every check the loop relies on already true,
//! or a reason; never a panic, and the error stays one line.
//!
//! CI runs `QE_FUZZ_CASES` (default 300) cases per property;
//! `QE_FUZZ_CASES=1000000 cargo test --workspace -- fuzz_` is the long run.

use proptest::prelude::*;
use proptest::test_runner::{Config, TestRng, TestRunner};
use serde_json::{Value, json};

use super::{Shapes, quote, read_hello, read_reset, read_step};
use il_core::Space;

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

/// A JSON number, including ones beyond f32's range, or something that is not a number.
fn scalar() -> impl Strategy<Value = Value> {
    prop_oneof![
        any::<f64>().prop_filter_map("JSON numbers are finite", |f| f.is_finite().then(|| json!(f))),
        prop::sample::select(vec![0.0, -0.0, 1.0, 3.4e38, 3.5e38, -3.5e38, 1e-46, 1e300]).prop_map(|f| json!(f)),
        any::<i64>().prop_map(Value::from),
        (0u64..5).prop_map(Value::from),
        Just(Value::Null),
        any::<bool>().prop_map(Value::from),
        ".{0,6}".prop_map(Value::from),
    ]
}

/// A list of 0 to 4 scalars (the shapes under test have 2 and 3 values).
fn values() -> impl Strategy<Value = Value> {
    prop_oneof![prop::collection::vec(scalar(), 0..5).prop_map(Value::from), scalar(),]
}

/// Text near a valid line of `object`, or any text at all.
fn near(object: BoxedStrategy<Value>) -> impl Strategy<Value = String> {
    prop_oneof![
        4 => object.clone().prop_map(|v| v.to_string()),
        1 => ".{0,80}",
        1 => prop::collection::vec(any::<char>(), 0..40).prop_map(|c| c.into_iter().collect()),
        1 => (object, 0usize..60).prop_map(|(v, cut)| v.to_string().chars().take(cut).collect()),
    ]
}

/// A finite f32, written as JSON.
fn finite() -> impl Strategy<Value = Value> {
    any::<f32>().prop_filter_map("finite", |f| f.is_finite().then(|| json!(f64::from(f))))
}

/// `valid` as it is, or with one of `fields` replaced by anything, removed, or an extra field.
fn mutated(valid: BoxedStrategy<Value>, fields: &'static [&'static str]) -> BoxedStrategy<Value> {
    (valid, 0u8..5, prop::sample::select(fields), values())
        .prop_map(|(mut v, kind, field, x)| {
            let o = v.as_object_mut().expect("objects");
            match kind {
                0 | 1 => {}
                2 => {
                    o.insert(field.to_string(), x);
                }
                3 => {
                    o.remove(field);
                }
                _ => {
                    o.insert("extra".to_string(), x);
                }
            }
            v
        })
        .boxed()
}

fn step_object() -> BoxedStrategy<Value> {
    let valid = (
        prop::collection::vec(finite(), 2),
        prop::collection::vec(finite(), 3),
        finite(),
        any::<bool>(),
        any::<bool>(),
        prop::option::of(any::<bool>()),
    )
        .prop_map(|(obs, expert_obs, reward, terminated, truncated, success)| {
            json!({"obs": obs, "expert_obs": expert_obs, "reward": reward, "terminated": terminated,
                   "truncated": truncated, "success": success})
        })
        .boxed();
    mutated(
        valid,
        &["obs", "expert_obs", "reward", "terminated", "truncated", "success"],
    )
}

fn reset_object() -> BoxedStrategy<Value> {
    let valid = (prop::collection::vec(finite(), 2), prop::collection::vec(finite(), 3))
        .prop_map(|(obs, expert_obs)| json!({"obs": obs, "expert_obs": expert_obs}))
        .boxed();
    mutated(valid, &["obs", "expert_obs"])
}

/// A valid box of 1 to 3 values (bounds finite or null, low <= high).
fn valid_box() -> BoxedStrategy<Value> {
    let pair = (finite(), finite(), any::<bool>(), any::<bool>()).prop_map(|(a, b, open_low, open_high)| {
        let (lo, hi) = if a.as_f64() <= b.as_f64() { (a, b) } else { (b, a) };
        (
            if open_low { Value::Null } else { lo },
            if open_high { Value::Null } else { hi },
        )
    });
    prop::collection::vec(pair, 1..4)
        .prop_map(|bounds| {
            let (low, high): (Vec<Value>, Vec<Value>) = bounds.into_iter().unzip();
            json!({"shape": [low.len()], "low": low, "high": high})
        })
        .boxed()
}

/// Mostly `valid`, sometimes mutated: for the spaces nested in a hello.
fn mostly(valid: BoxedStrategy<Value>, fields: &'static [&'static str]) -> BoxedStrategy<Value> {
    prop_oneof![4 => valid.clone(), 1 => mutated(valid, fields)].boxed()
}

fn hello_object() -> BoxedStrategy<Value> {
    let space_fields: &'static [&'static str] = &["n", "shape", "low", "high"];
    let discrete = (1u64..6).prop_map(|n| json!({ "n": n })).boxed();
    let action = prop_oneof![discrete, valid_box()].boxed();
    let valid = (
        mostly(valid_box(), space_fields),
        mostly(action, space_fields),
        prop::option::of(prop::collection::vec(1u64..4, 1..3)),
    )
        .prop_map(|(observation_space, action_space, expert)| {
            let mut v = json!({"protocol": 1, "observation_space": observation_space, "action_space": action_space});
            if let Some(e) = expert {
                v["expert_obs_shape"] = json!(e);
            }
            v
        })
        .boxed();
    mutated(
        valid,
        &["protocol", "observation_space", "action_space", "expert_obs_shape"],
    )
}

/// Asserts that at least a tenth of the cases were accepted, so the checks on accepted lines ran.
fn accepted_enough(accepted: usize) {
    let cases = runner().config().cases as usize;
    assert!(
        accepted * 10 >= cases,
        "only {accepted} of {cases} generated lines were valid"
    );
}

const OBS: [usize; 1] = [2];
const EXPERT: [usize; 1] = [3];
const SHAPES: Shapes<'static> = Shapes {
    obs: &OBS,
    expert_obs: &EXPERT,
};

fn one_line(line: &str, why: &str) -> Result<(), TestCaseError> {
    let message = format!("replied `{}`: {why}", quote(line));
    prop_assert!(!message.contains(['\n', '\r']), "not one line: {:?}", message);
    prop_assert!(!why.is_empty());
    Ok(())
}

#[test]
fn fuzz_env_step_replies_never_panic_and_every_step_is_what_the_line_says() {
    let accepted = std::cell::Cell::new(0);
    runner()
        .run(&near(step_object()), |line| {
            match read_step(&line, SHAPES) {
                Ok(step) => {
                    accepted.set(accepted.get() + 1);
                    let v: Value = serde_json::from_str(&line).unwrap();
                    let obs = step.obs.to_vec();
                    prop_assert_eq!(obs.len(), 2);
                    prop_assert_eq!(step.expert_obs.len(), 3);
                    prop_assert!(obs.iter().chain(&step.expert_obs.to_vec()).all(|x| x.is_finite()));
                    for (got, want) in obs.iter().zip(v["obs"].as_array().unwrap()) {
                        prop_assert_eq!(*got, want.as_f64().unwrap() as f32, "{}", line);
                    }
                    prop_assert!(step.reward.is_finite());
                    prop_assert_eq!(Some(step.reward), v["reward"].as_f64());
                    prop_assert_eq!(Some(step.terminated), v["terminated"].as_bool());
                    prop_assert_eq!(Some(step.truncated), v["truncated"].as_bool());
                    prop_assert_eq!(step.success, v.get("success").and_then(Value::as_bool));
                }
                Err(why) => one_line(&line, &why)?,
            }
            Ok(())
        })
        .unwrap();
    accepted_enough(accepted.get());
}

#[test]
fn fuzz_env_reset_replies_never_panic_and_keep_their_shapes() {
    let accepted = std::cell::Cell::new(0);
    runner()
        .run(&near(reset_object()), |line| {
            match read_reset(&line, SHAPES) {
                Ok(r) => {
                    accepted.set(accepted.get() + 1);
                    prop_assert_eq!(r.obs.shape(), &OBS[..]);
                    prop_assert_eq!(r.expert_obs.shape(), &EXPERT[..]);
                    prop_assert!(r.obs.check_finite().is_ok() && r.expert_obs.check_finite().is_ok());
                }
                Err(why) => one_line(&line, &why)?,
            }
            Ok(())
        })
        .unwrap();
    accepted_enough(accepted.get());
}

#[test]
fn fuzz_env_hellos_never_panic_and_every_space_is_valid() {
    let accepted = std::cell::Cell::new(0);
    runner()
        .run(&near(hello_object()), |line| {
            match read_hello(&line) {
                Ok(super::Hello {
                    observation_space: observation,
                    action_space: action,
                    expert_obs_shape: expert,
                    ..
                }) => {
                    accepted.set(accepted.get() + 1);
                    let Space::Box { shape, low, high } = &observation else {
                        return Err(TestCaseError::fail(format!("a discrete observation space from {line}")));
                    };
                    prop_assert!(!shape.is_empty() && shape.iter().all(|&d| d > 0));
                    prop_assert_eq!(low.len(), shape.iter().product::<usize>());
                    prop_assert!(low.iter().zip(high).all(|(l, h)| l <= h));
                    if let Some(n) = action.discrete_n() {
                        prop_assert!(n > 0);
                    }
                    if let Some(e) = expert {
                        prop_assert!(!e.is_empty() && e.iter().all(|&d| d > 0));
                    }
                }
                Err(why) => one_line(&line, &why)?,
            }
            Ok(())
        })
        .unwrap();
    accepted_enough(accepted.get());
}
