//! An external environment: any program that speaks the env protocol in JSON lines (a hello with
//! its spaces, then `reset` and `step` requests), such as `python/gym_env.py` serving a Gymnasium env.
//!
//! The program writes one hello line when it starts:
//!
//! ```json
//! {"protocol": 1, "observation_space": {"shape": [4], "low": [-4.8, null, -0.42, null], "high": [4.8, null, 0.42, null]},
//!  "action_space": {"n": 2}, "expert_obs_shape": [4]}
//! ```
//!
//! (`null` bounds are infinite; a continuous action space is a box like the observation space;
//! `expert_obs_shape` is optional and defaults to the observation's shape). Then it answers one
//! line per request: `{"op": "reset", "seed": 3}` with `{"obs": [...]}`, and `{"op": "step",
//! "action": 1}` (or `"action": [0.5, -0.2]`) with `{"obs": [...], "reward": 1.0, "terminated":
//! false, "truncated": false}`, plus optional `"success"` (a boolean or null) and
//! `"expert_obs"` (what the expert labels from; default: `obs`). A hello with `"render": true`
//! also answers `{"op": "render"}` with a frame (see [`Env::render`] on this type). Either observation may come as a
//! compact array instead of a list (`{"dtype": "u8", "b64": "..."}`, see [`il_jsonl::decode_compact`]).

use std::cell::RefCell;
use std::time::Duration;

use il_core::{Action, Env, EnvError, Frame, Observation, Reset, Space, Step};
use il_jsonl::{LineProcess, quote};
use serde_json::{Map, Value};

/// The protocol version this build speaks (the hello's `protocol`).
pub const ENV_PROTOCOL: u64 = 1;

/// A running environment program (see the module documentation for the protocol).
///
/// Every reply is checked before anything of it is used: a program that dies, hangs past the
/// timeout, writes a malformed line, a value of the wrong count, a NaN (or anything beyond
/// f32's range) is an [`EnvError`] of one line naming the request (`reset(seed 3)`, `step 17
/// after reset(seed 3)`), what came back and the program's last stderr lines. Actions outside
/// the action space are refused before they are sent.
#[derive(Debug)]
pub struct ExternalEnv {
    /// In a cell so that `render(&self)` can ask for a frame.
    process: RefCell<LineProcess>,
    observation_space: Space,
    action_space: Space,
    obs_shape: Vec<usize>,
    expert_obs_shape: Vec<usize>,
    /// Whether the hello said the program draws frames (`"render": true`).
    renders: bool,
    /// The seed of the episode last reset and the steps taken in it (what `render` draws).
    shown: Option<(u64, usize)>,
    /// The seed of the running episode and the steps taken in it; `None` before a reset or after
    /// the episode ended (or the program failed).
    episode: Option<(u64, usize)>,
}

fn env_error(message: String) -> EnvError {
    EnvError::Other(message)
}

impl ExternalEnv {
    /// Starts `command` through `sh -c` and reads its hello line. `timeout` bounds the wait for
    /// every line, the hello included.
    pub fn spawn(command: &str, timeout: Duration) -> Result<Self, EnvError> {
        let process = LineProcess::spawn("env", command, timeout).map_err(|e| env_error(e.to_string()))?;
        Self::start(process)
    }

    /// Starts a program with its arguments, without a shell, and reads its hello line.
    pub fn spawn_program(program: &str, args: &[&str], timeout: Duration) -> Result<Self, EnvError> {
        let process =
            LineProcess::spawn_program("env", program, args, timeout).map_err(|e| env_error(e.to_string()))?;
        Self::start(process)
    }

    fn start(mut process: LineProcess) -> Result<Self, EnvError> {
        let line = process
            .receive("its hello line (the protocol and the spaces)")
            .map_err(|e| env_error(e.to_string()))?;
        let bad = |why: String| {
            env_error(format!(
                "env `{}` began with `{}`, which is not a hello line: {why}; expected one line like \
                 {{\"protocol\": 1, \"observation_space\": {{\"shape\": [4], \"low\": [...], \"high\": [...]}}, \
                 \"action_space\": {{\"n\": 2}}}}",
                process.command(),
                quote(&line)
            ))
        };
        let Hello {
            observation_space,
            action_space,
            expert_obs_shape,
            renders,
        } = read_hello(&line).map_err(bad)?;
        let Space::Box { shape, .. } = &observation_space else {
            unreachable!("parse_hello reads the observation space as a box")
        };
        let obs_shape = shape.clone();
        Ok(ExternalEnv {
            expert_obs_shape: expert_obs_shape.unwrap_or_else(|| obs_shape.clone()),
            obs_shape,
            process: RefCell::new(process),
            observation_space,
            action_space,
            renders,
            shown: None,
            episode: None,
        })
    }

    /// The command line the program runs.
    pub fn command(&self) -> String {
        self.process.borrow().command().to_string()
    }

    /// The shape of the expert's observations.
    pub fn expert_obs_shape(&self) -> &[usize] {
        &self.expert_obs_shape
    }

    /// Sends `request` and returns the reply line, or the error naming `what`.
    fn ask(&mut self, request: &str, what: &str) -> Result<String, EnvError> {
        self.process.get_mut().ask(request).map_err(|e| {
            self.episode = None;
            env_error(format!("{what}: {e}"))
        })
    }

    fn bad_reply(&mut self, what: &str, request: &str, line: &str, why: &str) -> EnvError {
        self.episode = None;
        env_error(format!(
            "{what}: env `{}` replied `{}` to `{}`: {why}",
            self.process.get_mut().command(),
            quote(line),
            quote(request)
        ))
    }

    fn shapes(&self) -> Shapes<'_> {
        Shapes {
            obs: &self.obs_shape,
            expert_obs: &self.expert_obs_shape,
        }
    }
}

/// The shapes every reply's observations must have.
#[derive(Clone, Copy)]
struct Shapes<'a> {
    obs: &'a [usize],
    expert_obs: &'a [usize],
}

/// A reset reply: its observation and the expert's, or why the line is not one.
fn read_reset(line: &str, shapes: Shapes<'_>) -> Result<Reset, String> {
    let reply = parse_object(line)?;
    if let Some(extra) = reply.keys().find(|k| !["obs", "expert_obs"].contains(&k.as_str())) {
        return Err(format!(
            "unknown field `{extra}` (a reset reply has `obs` and `expert_obs`)"
        ));
    }
    let (obs, expert_obs) = observations(&reply, shapes)?;
    Ok(Reset::new(obs).with_expert_obs(expert_obs))
}

/// A step reply, or why the line is not one.
fn read_step(line: &str, shapes: Shapes<'_>) -> Result<Step, String> {
    let reply = parse_object(line)?;
    let (reward, terminated, truncated, success) = parse_step(&reply)?;
    let (obs, expert_obs) = observations(&reply, shapes)?;
    let mut step = Step::new(obs, reward, terminated, truncated).with_expert_obs(expert_obs);
    step.success = success;
    Ok(step)
}

/// The `obs` and `expert_obs` of a reply.
fn observations(reply: &Map<String, Value>, shapes: Shapes<'_>) -> Result<(Observation, Observation), String> {
    let obs = observation(reply, "obs", shapes.obs)?.ok_or("no `obs` field")?;
    let expert_obs = match observation(reply, "expert_obs", shapes.expert_obs)? {
        Some(e) => e,
        None if shapes.expert_obs == shapes.obs => obs.clone(),
        None => {
            return Err(format!(
                "no `expert_obs` field, which the hello's `expert_obs_shape` {:?} asks for",
                shapes.expert_obs
            ));
        }
    };
    Ok((obs, expert_obs))
}

impl Env for ExternalEnv {
    fn observation_space(&self) -> &Space {
        &self.observation_space
    }

    fn action_space(&self) -> &Space {
        &self.action_space
    }

    fn reset(&mut self, seed: u64) -> Result<Reset, EnvError> {
        let what = format!("reset(seed {seed})");
        let request = format!(r#"{{"op":"reset","seed":{seed}}}"#);
        let line = self.ask(&request, &what)?;
        let reset = read_reset(&line, self.shapes()).map_err(|why| self.bad_reply(&what, &request, &line, &why))?;
        self.episode = Some((seed, 0));
        self.shown = Some((seed, 0));
        Ok(reset)
    }

    fn step(&mut self, action: &Action) -> Result<Step, EnvError> {
        let Some((seed, steps)) = self.episode else {
            return Err(EnvError::NotRunning);
        };
        self.action_space.check_action(action)?;
        // The step's index in its episode, from 0, as the loop counts steps in its errors.
        let what = format!("step {steps} after reset(seed {seed})");
        let request = format!(
            r#"{{"op":"step","action":{}}}"#,
            serde_json::to_string(action).expect("actions serialise")
        );
        let line = self.ask(&request, &what)?;
        let step = read_step(&line, self.shapes()).map_err(|why| self.bad_reply(&what, &request, &line, &why))?;
        self.episode = (!step.done()).then_some((seed, steps + 1));
        self.shown = Some((seed, steps + 1));
        Ok(step)
    }

    /// The program's frame, for a program whose hello has `"render": true`: `{"op":"render"}`
    /// answered by `{"width": W, "height": H, "rgb": <W x H x 3 bytes, rows from the top>}` (a
    /// compact u8 array or a list). A failure is written to stderr as one line and gives `None`,
    /// since `render` has no error to return.
    fn render(&self) -> Option<Frame> {
        let (seed, steps) = self.shown?;
        if !self.renders {
            return None;
        }
        let what = format!("render after step {steps} of reset(seed {seed})");
        let request = r#"{"op":"render"}"#;
        let mut process = self.process.borrow_mut();
        let frame = match process.ask(request) {
            Ok(line) => read_frame(&line).map_err(|why| {
                format!(
                    "{what}: env `{}` replied `{}` to `{request}`: {why}",
                    process.command(),
                    quote(&line)
                )
            }),
            Err(e) => Err(format!("{what}: {e}")),
        };
        frame.map_err(|e| eprintln!("{e}")).ok()
    }
}

/// A render reply's frame, or why the line is not one.
fn read_frame(line: &str) -> Result<Frame, String> {
    let reply = parse_object(line)?;
    if let Some(extra) = reply.keys().find(|k| !["width", "height", "rgb"].contains(&k.as_str())) {
        return Err(format!(
            "unknown field `{extra}` (a render reply has `width`, `height` and `rgb`)"
        ));
    }
    let side = |key: &str| {
        reply
            .get(key)
            .and_then(Value::as_u64)
            .filter(|&n| (1..=8192).contains(&n))
            .map(|n| n as usize)
            .ok_or_else(|| format!("`{key}` must be a number of pixels in 1..=8192"))
    };
    let (width, height) = (side("width")?, side("height")?);
    let values = match reply.get("rgb") {
        Some(Value::Object(compact)) => il_jsonl::decode_compact(compact).map_err(|why| format!("`rgb`: {why}"))?,
        Some(Value::Array(list)) => list.iter().map(|x| x.as_f64().unwrap_or(-1.0) as f32).collect(),
        _ => return Err("no `rgb` (a compact u8 array or a list of bytes)".into()),
    };
    if values.len() != width * height * 3 {
        return Err(format!(
            "`rgb` has {} values; a {width} x {height} frame has {}",
            values.len(),
            width * height * 3
        ));
    }
    let rgb = values
        .iter()
        .enumerate()
        .map(|(i, &v)| {
            (v.fract() == 0.0 && (0.0..=255.0).contains(&v))
                .then_some(v as u8)
                .ok_or_else(|| format!("`rgb` value {i} ({v}) is not a byte"))
        })
        .collect::<Result<Vec<u8>, String>>()?;
    Ok(Frame::new(width, height, rgb))
}

fn parse_object(line: &str) -> Result<Map<String, Value>, String> {
    match serde_json::from_str::<Value>(line) {
        Ok(Value::Object(o)) => Ok(o),
        Ok(_) => Err("not a JSON object".into()),
        Err(e) if line.contains("NaN") || line.contains("Infinity") => Err(format!(
            "not JSON ({e}): it holds NaN or Infinity, which JSON cannot carry (and an env must not send)"
        )),
        Err(e) => Err(format!("not JSON ({e})")),
    }
}

/// What a hello line says.
struct Hello {
    /// A box.
    observation_space: Space,
    action_space: Space,
    /// If given.
    expert_obs_shape: Option<Vec<usize>>,
    /// Whether the program answers `{"op":"render"}`.
    renders: bool,
}

/// The spaces and options of a hello line, or why it is not one.
fn read_hello(line: &str) -> Result<Hello, String> {
    parse_hello(&parse_object(line)?)
}

/// The spaces and options of a hello.
fn parse_hello(hello: &Map<String, Value>) -> Result<Hello, String> {
    match hello.get("protocol") {
        Some(Value::Number(n)) if n.as_u64() == Some(ENV_PROTOCOL) => {}
        Some(other) => {
            return Err(format!(
                "`protocol` is {other}; this build speaks protocol {ENV_PROTOCOL}"
            ));
        }
        None => return Err("no `protocol` field".into()),
    }
    let observation = hello.get("observation_space").ok_or("no `observation_space` field")?;
    let observation = parse_space(observation).map_err(|why| format!("`observation_space`: {why}"))?;
    if observation.discrete_n().is_some() {
        return Err("`observation_space` must be a box (shape, low, high), not discrete".into());
    }
    let action = hello.get("action_space").ok_or("no `action_space` field")?;
    let action = parse_space(action).map_err(|why| format!("`action_space`: {why}"))?;
    let expert_obs_shape = match hello.get("expert_obs_shape") {
        None | Some(Value::Null) => None,
        Some(v) => Some(parse_shape(v).map_err(|why| format!("`expert_obs_shape`: {why}"))?),
    };
    let renders = match hello.get("render") {
        None => false,
        Some(Value::Bool(b)) => *b,
        Some(other) => return Err(format!("`render` = {other}: must be true or false")),
    };
    if let Some(extra) = hello.keys().find(|k| {
        ![
            "protocol",
            "observation_space",
            "action_space",
            "expert_obs_shape",
            "render",
        ]
        .contains(&k.as_str())
    }) {
        return Err(format!("unknown field `{extra}`"));
    }
    Ok(Hello {
        observation_space: observation,
        action_space: action,
        expert_obs_shape,
        renders,
    })
}

fn parse_shape(v: &Value) -> Result<Vec<usize>, String> {
    let dims = v.as_array().ok_or_else(|| format!("{v} is not a list of sizes"))?;
    let shape = dims
        .iter()
        .map(|d| d.as_u64().filter(|&d| d > 0).map(|d| d as usize))
        .collect::<Option<Vec<usize>>>()
        .ok_or_else(|| format!("{v} is not a list of positive sizes"))?;
    if shape.is_empty() {
        return Err("[] has no dimension".into());
    }
    shape
        .iter()
        .try_fold(1usize, |n, &d| n.checked_mul(d))
        .filter(|&n| n <= 1 << 28)
        .ok_or_else(|| format!("{v} has more than 2^28 values"))?;
    Ok(shape)
}

/// `{"n": 4}` or `{"shape": [...], "low": [...], "high": [...]}` with `null` for infinite bounds.
fn parse_space(v: &Value) -> Result<Space, String> {
    let o = v.as_object().ok_or_else(|| format!("{v} is not an object"))?;
    if let Some(n) = o.get("n") {
        if o.len() > 1 {
            return Err("a discrete space has only `n`".into());
        }
        let n = n
            .as_u64()
            .filter(|&n| n > 0)
            .ok_or_else(|| format!("`n` = {n}: must be a positive integer"))?;
        return Space::discrete(n as usize).map_err(|e| e.to_string());
    }
    if let Some(extra) = o.keys().find(|k| !["shape", "low", "high"].contains(&k.as_str())) {
        return Err(format!(
            "unknown field `{extra}` (a space is {{\"n\"}} or {{\"shape\", \"low\", \"high\"}})"
        ));
    }
    let shape = parse_shape(o.get("shape").ok_or("neither `n` nor `shape`")?).map_err(|e| format!("`shape`: {e}"))?;
    let len: usize = shape.iter().product();
    let bounds = |key: &str, infinity: f32| -> Result<Vec<f32>, String> {
        let values = o
            .get(key)
            .and_then(Value::as_array)
            .ok_or_else(|| format!("no `{key}` list"))?;
        if values.len() != len {
            return Err(format!(
                "`{key}` has {} values, the shape {shape:?} {len}",
                values.len()
            ));
        }
        values
            .iter()
            .enumerate()
            .map(|(i, x)| match x {
                Value::Null => Ok(infinity),
                _ => finite_f32(x).ok_or_else(|| format!("`{key}` value {i} ({x}) is neither a number nor null")),
            })
            .collect()
    };
    let (low, high) = (bounds("low", f32::NEG_INFINITY)?, bounds("high", f32::INFINITY)?);
    if let Some(i) = (0..len).find(|&i| low[i] > high[i]) {
        return Err(format!("value {i}: low {} > high {}", low[i], high[i]));
    }
    Space::boxed(shape, low, high).map_err(|e| e.to_string())
}

/// `x` as a finite f32, or `None` (not a number, or beyond f32's range).
fn finite_f32(x: &Value) -> Option<f32> {
    let v = x.as_f64()? as f32;
    v.is_finite().then_some(v)
}

/// The observation under `key` with `shape`'s count of finite values, or `None` if absent.
fn observation(reply: &Map<String, Value>, key: &str, shape: &[usize]) -> Result<Option<Observation>, String> {
    let Some(v) = reply.get(key) else { return Ok(None) };
    let len: usize = shape.iter().product();
    let count = |n: usize| {
        if n == len {
            Ok(())
        } else {
            Err(format!("`{key}` has {n} values, the space {shape:?} {len}"))
        }
    };
    let values = match v {
        Value::Array(values) => {
            count(values.len())?;
            values
                .iter()
                .enumerate()
                .map(|(i, x)| match x {
                    Value::Null => Err(format!(
                        "`{key}` value {i} is null (a NaN or an infinity where the env sent it?)"
                    )),
                    _ => finite_f32(x).ok_or_else(|| format!("`{key}` value {i} ({x}) is not a finite f32")),
                })
                .collect::<Result<Vec<f32>, String>>()?
        }
        Value::Object(compact) => {
            let values = il_jsonl::decode_compact(compact).map_err(|why| format!("`{key}`: {why}"))?;
            count(values.len())?;
            if let Some(i) = values.iter().position(|x| !x.is_finite()) {
                return Err(format!("`{key}` value {i} ({}) is not finite", values[i]));
            }
            values
        }
        _ => {
            return Err(format!(
                "`{key}` is neither a list of numbers nor a compact array {{\"dtype\", \"b64\"}}"
            ));
        }
    };
    Observation::new(values, shape.to_vec())
        .map(Some)
        .map_err(|e| e.to_string())
}

/// `reward`, `terminated`, `truncated` and the optional `success` of a step reply.
fn parse_step(reply: &Map<String, Value>) -> Result<(f64, bool, bool, Option<bool>), String> {
    let reward = match reply.get("reward") {
        Some(Value::Number(n)) => n.as_f64().filter(|r| r.is_finite()),
        Some(_) => None,
        None => return Err("no `reward` field".into()),
    }
    .ok_or_else(|| format!("`reward` = {}: must be a finite number", reply["reward"]))?;
    let flag = |key: &str| match reply.get(key) {
        Some(Value::Bool(b)) => Ok(*b),
        Some(other) => Err(format!("`{key}` = {other}: must be true or false")),
        None => Err(format!("no `{key}` field")),
    };
    let (terminated, truncated) = (flag("terminated")?, flag("truncated")?);
    let success = match reply.get("success") {
        None | Some(Value::Null) => None,
        Some(Value::Bool(b)) => Some(*b),
        Some(other) => return Err(format!("`success` = {other}: must be true, false or null")),
    };
    if let Some(extra) = reply
        .keys()
        .find(|k| !["obs", "expert_obs", "reward", "terminated", "truncated", "success"].contains(&k.as_str()))
    {
        return Err(format!("unknown field `{extra}`"));
    }
    Ok((reward, terminated, truncated, success))
}

#[cfg(test)]
#[path = "external_tests.rs"]
mod tests;

#[cfg(test)]
#[path = "external_fuzz_tests.rs"]
mod fuzz_tests;
