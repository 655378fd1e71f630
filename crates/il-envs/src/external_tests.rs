//! The external env against scripted programs: what a well-behaved one gives, and the one-line
//! error of every way one can go wrong.

use std::time::Duration;

use il_core::{Action, Env, Space};

use super::ExternalEnv;

const HELLO: &str = r#"{"protocol": 1, "observation_space": {"shape": [2], "low": [-1, null], "high": [1, null]}, "action_space": {"n": 3}}"#;

/// A program that writes `hello`, then answers each request with the next of `replies` and
/// exits after the last.
fn scripted(hello: &str, replies: &[&str]) -> String {
    let mut script = format!("echo '{hello}'");
    for r in replies {
        script.push_str(&format!("; read l; echo '{r}'"));
    }
    script
}

fn spawn(hello: &str, replies: &[&str]) -> Result<ExternalEnv, String> {
    ExternalEnv::spawn(&scripted(hello, replies), Duration::from_secs(5)).map_err(|e| e.to_string())
}

#[test]
fn a_program_speaking_the_protocol_is_an_env() {
    let hello = r#"{"protocol": 1, "observation_space": {"shape": [2], "low": [-1, null], "high": [1, null]},
                   "action_space": {"shape": [1], "low": [-2], "high": [2]}, "expert_obs_shape": [3]}"#
        .replace('\n', " ");
    let mut env = spawn(
        &hello,
        &[
            r#"{"obs": [0.5, 1e30], "expert_obs": [1, 2, 3]}"#,
            r#"{"obs": [0.25, -3], "expert_obs": [4, 5, 6], "reward": -1.5, "terminated": false, "truncated": false, "success": null}"#,
            r#"{"obs": [0, 0], "expert_obs": [7, 8, 9], "reward": 2, "terminated": false, "truncated": true, "success": true}"#,
        ],
    )
    .unwrap();
    assert_eq!(
        env.observation_space(),
        &Space::boxed(vec![2], vec![-1.0, f32::NEG_INFINITY], vec![1.0, f32::INFINITY]).unwrap()
    );
    assert_eq!(env.action_space(), &Space::bounded(vec![-2.0], vec![2.0]).unwrap());
    assert_eq!(env.expert_obs_shape(), [3]);
    let reset = env.reset(7).unwrap();
    assert_eq!(reset.obs.to_vec(), [0.5, 1e30]);
    assert_eq!(reset.expert_obs.to_vec(), [1.0, 2.0, 3.0]);
    let step = env.step(&Action::Continuous(vec![0.5])).unwrap();
    assert_eq!(
        (step.reward, step.terminated, step.truncated, step.success),
        (-1.5, false, false, None)
    );
    assert_eq!(step.obs.to_vec(), [0.25, -3.0]);
    let step = env.step(&Action::Continuous(vec![-2.0])).unwrap();
    assert_eq!((step.reward, step.truncated, step.success), (2.0, true, Some(true)));
    assert_eq!(step.expert_obs.to_vec(), [7.0, 8.0, 9.0]);
    assert!(matches!(
        env.step(&Action::Continuous(vec![0.0])),
        Err(il_core::EnvError::NotRunning)
    ));
}

#[test]
fn observations_may_come_as_compact_arrays_with_the_same_values() {
    // [0.1, -3.5] as little-endian f32, and the bytes 7, 200, 255 read as byte / 255.
    let b64 = il_jsonl::compact_f32(&[0.1, -3.5]);
    let hello = HELLO.replace(r#"}}"#, r#"}, "expert_obs_shape": [3]}"#);
    let reset = format!(r#"{{"obs": {b64}, "expert_obs": {{"dtype": "u8", "divisor": 255, "b64": "B8j/"}}}}"#);
    let step = r#"{"obs": {"dtype": "u8", "b64": "AP8="}, "expert_obs": [1, 2, 3], "reward": 0, "terminated": true, "truncated": false}"#;
    let mut env = spawn(&hello, &[&reset, step]).unwrap();
    let reset = env.reset(0).unwrap();
    assert_eq!(reset.obs.to_vec(), [0.1, -3.5]);
    assert_eq!(
        reset.expert_obs.to_vec(),
        [7.0 / 255.0, 200.0 / 255.0, 1.0],
        "bytes read as byte / divisor"
    );
    assert_eq!(env.step(&Action::Discrete(0)).unwrap().obs.to_vec(), [0.0, 255.0]);
}

#[test]
fn a_program_that_renders_gives_its_frames_and_one_that_does_not_gives_none() {
    let hello = HELLO.replace(r#"}}"#, r#"}, "render": true}"#);
    // A 2 x 1 frame: a red pixel and a white one, as a compact array, then as a list; then a
    // frame of the wrong size.
    let red_white = il_jsonl::compact_u8(&[255, 0, 0, 255, 255, 255], 1);
    let mut env = spawn(
        &hello,
        &[
            r#"{"obs": [0, 0]}"#,
            &format!(r#"{{"width": 2, "height": 1, "rgb": {red_white}}}"#),
            r#"{"obs": [0, 0], "reward": 0, "terminated": false, "truncated": false}"#,
            r#"{"width": 1, "height": 1, "rgb": [0, 128, 255]}"#,
            r#"{"width": 2, "height": 2, "rgb": [0, 128, 255]}"#,
        ],
    )
    .unwrap();
    assert!(env.render().is_none(), "nothing to draw before a reset");
    env.reset(5).unwrap();
    let frame = env.render().unwrap();
    assert_eq!((frame.width(), frame.height()), (2, 1));
    assert_eq!((frame.pixel(0, 0), frame.pixel(1, 0)), ([255, 0, 0], [255, 255, 255]));
    env.step(&Action::Discrete(0)).unwrap();
    assert_eq!(env.render().unwrap().pixel(0, 0), [0, 128, 255]);
    assert!(env.render().is_none(), "a frame of the wrong size is refused");
    assert_eq!(
        super::read_frame(r#"{"width": 2, "height": 2, "rgb": [0, 128, 255]}"#).unwrap_err(),
        "`rgb` has 3 values; a 2 x 2 frame has 12"
    );
    assert_eq!(
        super::read_frame(r#"{"width": 1, "height": 1, "rgb": [0, 128, 256]}"#).unwrap_err(),
        "`rgb` value 2 (256) is not a byte"
    );
    // Without `"render": true` in its hello, a program is never asked for frames.
    let mut env = spawn(HELLO, &[r#"{"obs": [0, 0]}"#]).unwrap();
    env.reset(0).unwrap();
    assert!(env.render().is_none());
}

#[test]
fn the_expert_sees_the_learners_observation_unless_told_otherwise() {
    let mut env = spawn(HELLO, &[r#"{"obs": [0.5, 2]}"#]).unwrap();
    let reset = env.reset(0).unwrap();
    assert_eq!(reset.expert_obs.to_vec(), reset.obs.to_vec());
}

#[test]
fn a_bad_hello_is_refused_with_what_was_wrong() {
    let cases = [
        ("hello", "not JSON"),
        (
            r#"{"observation_space": {"shape": [1], "low": [0], "high": [1]}, "action_space": {"n": 2}}"#,
            "no `protocol` field",
        ),
        (
            r#"{"protocol": 2, "observation_space": {"shape": [1], "low": [0], "high": [1]}, "action_space": {"n": 2}}"#,
            "`protocol` is 2; this build speaks protocol 1",
        ),
        (
            r#"{"protocol": 1, "action_space": {"n": 2}}"#,
            "no `observation_space` field",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"n": 3}, "action_space": {"n": 2}}"#,
            "must be a box",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"shape": [2], "low": [0], "high": [1, 1]}, "action_space": {"n": 2}}"#,
            "`observation_space`: `low` has 1 values, the shape [2] 2",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"shape": [1], "low": [2], "high": [1]}, "action_space": {"n": 2}}"#,
            "value 0: low 2 > high 1",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"shape": [0], "low": [], "high": []}, "action_space": {"n": 2}}"#,
            "positive sizes",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"shape": [1], "low": [0], "high": [1]}, "action_space": {"n": 0}}"#,
            "`action_space`: `n` = 0",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"shape": [1], "low": [0], "high": ["a"]}, "action_space": {"n": 2}}"#,
            "`high` value 0 (\"a\") is neither a number nor null",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"shape": [1], "low": [0], "high": [1]}, "action_space": {"n": 2}, "renders": true}"#,
            "unknown field `renders`",
        ),
        (
            r#"{"protocol": 1, "observation_space": {"shape": [1], "low": [0], "high": [1]}, "action_space": {"n": 2}, "render": 1}"#,
            "`render` = 1: must be true or false",
        ),
    ];
    for (hello, want) in cases {
        let err = spawn(hello, &[]).unwrap_err();
        assert!(
            err.contains("which is not a hello line") && err.contains(want),
            "{hello}: {err}"
        );
        assert!(!err.contains('\n'), "one line: {err}");
    }
    let err = ExternalEnv::spawn("echo 'No module named gymnasium' >&2; exit 1", Duration::from_secs(5)).unwrap_err();
    let err = err.to_string();
    assert!(
        err.contains("exited without answering") && err.contains("while waiting for its hello line"),
        "{err}"
    );
    assert!(err.contains("No module named gymnasium"), "{err}");
}

#[test]
fn a_bad_reply_names_the_step_and_what_came_back() {
    let ok_step = r#"{"obs": [0, 0], "reward": 0, "terminated": false, "truncated": false}"#;
    let cases = [
        (
            r#"{"obs": [0, NaN], "reward": 0, "terminated": false, "truncated": false}"#,
            "NaN or Infinity",
        ),
        (
            r#"{"obs": [0, null], "reward": 0, "terminated": false, "truncated": false}"#,
            "`obs` value 1 is null",
        ),
        (
            r#"{"obs": [0, 1e39], "reward": 0, "terminated": false, "truncated": false}"#,
            "`obs` value 1 (1e+39) is not a finite f32",
        ),
        (
            r#"{"obs": [0], "reward": 0, "terminated": false, "truncated": false}"#,
            "`obs` has 1 values, the space [2] 2",
        ),
        (
            r#"{"obs": [0, 0], "terminated": false, "truncated": false}"#,
            "no `reward` field",
        ),
        (
            r#"{"obs": [0, 0], "reward": "1", "terminated": false, "truncated": false}"#,
            "`reward` = \"1\": must be a finite number",
        ),
        (
            r#"{"obs": [0, 0], "reward": 0, "terminated": 0, "truncated": false}"#,
            "`terminated` = 0: must be true or false",
        ),
        (
            r#"{"obs": [0, 0], "reward": 0, "terminated": false, "truncated": false, "success": 1}"#,
            "`success` = 1",
        ),
        (
            r#"{"obs": [0, 0], "reward": 0, "terminated": false, "truncated": false, "info": {}}"#,
            "unknown field `info`",
        ),
        (r#"[1, 2]"#, "not a JSON object"),
        (
            // 1.0 and NaN as little-endian f32.
            r#"{"obs": {"dtype": "f32", "b64": "AACAPwAAwH8="}, "reward": 0, "terminated": false, "truncated": false}"#,
            "`obs` value 1 (NaN) is not finite",
        ),
        (
            r#"{"obs": {"dtype": "u8", "b64": "AQID"}, "reward": 0, "terminated": false, "truncated": false}"#,
            "`obs` has 3 values, the space [2] 2",
        ),
        (
            r#"{"obs": {"dtype": "i8", "b64": "AQI="}, "reward": 0, "terminated": false, "truncated": false}"#,
            "`obs`: `dtype` = \"i8\"",
        ),
        (
            r#"{"obs": "AQI=", "reward": 0, "terminated": false, "truncated": false}"#,
            "`obs` is neither a list of numbers nor a compact array",
        ),
    ];
    for (reply, want) in cases {
        let mut env = spawn(HELLO, &[r#"{"obs": [0, 0]}"#, ok_step, reply]).unwrap();
        env.reset(11).unwrap();
        env.step(&Action::Discrete(1)).unwrap();
        let err = env.step(&Action::Discrete(2)).unwrap_err().to_string();
        assert!(err.starts_with("step 1 after reset(seed 11): env `"), "{reply}: {err}");
        assert!(
            err.contains(want) && err.contains(r#"to `{"op":"step","action":2}`"#),
            "{reply}: {err}"
        );
        assert!(!err.contains('\n'), "one line: {err}");
    }
    let mut env = spawn(HELLO, &[r#"{"obs": [0, 0], "reward": 1}"#]).unwrap();
    let err = env.reset(4).unwrap_err().to_string();
    assert!(
        err.starts_with("reset(seed 4): ") && err.contains("unknown field `reward`"),
        "{err}"
    );
}

#[test]
fn a_program_that_dies_or_hangs_mid_episode_is_named_with_the_step_and_its_stderr() {
    let script = format!(
        "{}; read l; echo 'Traceback: IndexError' >&2; exit 3",
        scripted(HELLO, &[r#"{"obs": [0, 0]}"#])
    );
    let mut env = ExternalEnv::spawn(&script, Duration::from_secs(5)).unwrap();
    env.reset(2).unwrap();
    let err = env.step(&Action::Discrete(0)).unwrap_err().to_string();
    assert!(err.starts_with("step 0 after reset(seed 2): env `"), "{err}");
    assert!(
        err.contains("exited without answering (exit status: 3)") && err.contains("Traceback: IndexError"),
        "{err}"
    );
    let again = env.reset(3).unwrap_err().to_string();
    assert!(again.contains("is no longer running"), "{again}");

    let script = format!("{}; read l; sleep 30", scripted(HELLO, &[r#"{"obs": [0, 0]}"#]));
    let mut env = ExternalEnv::spawn(&script, Duration::from_millis(300)).unwrap();
    env.reset(2).unwrap();
    let err = env.step(&Action::Discrete(0)).unwrap_err().to_string();
    assert!(
        err.starts_with("step 0 after reset(seed 2): ") && err.contains("did not answer within 300ms"),
        "{err}"
    );
}

#[test]
fn an_env_that_floods_stderr_still_answers_and_its_errors_stay_short() {
    // 2 MB of stderr before the hello and per step, then an exit: the pipe is drained (or the
    // program would block) and the error quotes a bounded tail.
    let flood = "head -c 2000000 /dev/zero | tr '\\0' x | fold -w 100 >&2";
    let step = r#"{"obs": [0, 0], "reward": 1, "terminated": false, "truncated": false}"#;
    let hello = HELLO;
    let script = format!(
        "{flood}; echo '{hello}'; read l; echo '{{\"obs\": [0, 0]}}'; read l; {flood}; echo '{step}'; read l; {flood}; exit 5"
    );
    let mut env = ExternalEnv::spawn(&script, Duration::from_secs(10)).unwrap();
    env.reset(1).unwrap();
    assert_eq!(env.step(&Action::Discrete(0)).unwrap().reward, 1.0);
    let err = env.step(&Action::Discrete(0)).unwrap_err().to_string();
    assert!(
        err.starts_with("step 1 after reset(seed 1): ") && err.contains("exit status: 5"),
        "{err}"
    );
    assert!(err.len() < 3_000, "the error quotes {} bytes", err.len());
}

#[test]
fn an_action_outside_the_space_is_refused_before_it_is_sent() {
    // The program would answer anything; the action never reaches it.
    let mut env = spawn(HELLO, &[r#"{"obs": [0, 0]}"#]).unwrap();
    env.reset(0).unwrap();
    let err = env.step(&Action::Discrete(3)).unwrap_err();
    assert!(matches!(err, il_core::EnvError::InvalidAction(_)), "{err}");
    assert!(matches!(
        env.step(&Action::Continuous(vec![0.0])),
        Err(il_core::EnvError::InvalidAction(_))
    ));
    assert!(matches!(ExternalEnv::spawn("cat", Duration::ZERO), Err(e) if e.to_string().contains("`timeout` = 0s")));
}
