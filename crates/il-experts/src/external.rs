//! An external expert: any program that answers JSON lines on stdin/stdout.
//!
//! Each query is one line `{"obs": [...], "expert_obs": [...]}` written to the program's stdin;
//! the program answers one line `{"action": 2}` (discrete) or `{"action": [0.1, -0.3]}`
//! (continuous) on its stdout. Its stderr is kept (the last lines) for error messages. This is
//! how a person at a terminal, a planner or a Python policy becomes an [`Expert`].

use std::time::Duration;

use il_core::{Action, Expert, ExpertError, Observation, Query};
use il_jsonl::{LineProcess, ProcessError};

pub(crate) use il_jsonl::quote;

/// Options of an [`ExternalExpert`].
#[derive(Clone, Debug, PartialEq)]
pub struct ExternalExpertOptions {
    /// How long to wait for each reply (per state, for a batch). A program that takes longer is
    /// stopped, since its late reply would answer the wrong query.
    pub timeout: Duration,
    /// Send the states a selector picked from one roll-out in one line, `{"batch": [query,
    /// ...]}`, answered by one line `{"actions": [...]}` (see [`Expert::label_batch`]); without
    /// it, one line per state. Expert-driven roll-out steps are always asked one at a time.
    pub batch: bool,
    /// How a query's values are written.
    pub encoding: Encoding,
    /// Whether queries carry `obs` (what the learner saw) besides `expert_obs` (what the expert
    /// labels from). An expert that reads only `expert_obs` is spared Invaders' pixels.
    pub send_obs: bool,
}

impl Default for ExternalExpertOptions {
    fn default() -> Self {
        ExternalExpertOptions {
            timeout: Duration::from_secs(10),
            batch: false,
            encoding: Encoding::Lists,
            send_obs: true,
        }
    }
}

/// How an observation is written in a query; in a run config's expert, `"encoding": "lists"` or
/// `"compact"`.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Encoding {
    /// A list of numbers, `[0.01, 1.4, ...]`, each the shortest text that reads back as the same
    /// f32.
    #[default]
    Lists,
    /// A compact array (`il_jsonl::decode_compact`): stacked u8 frames as their bytes,
    /// `{"dtype": "u8", "divisor": 255, "b64": "..."}`, any other observation as its f32 bytes,
    /// `{"dtype": "f32", "b64": "..."}`. Exact either way.
    Compact,
}

impl Encoding {
    /// `obs` written this way.
    pub fn write(self, obs: &Observation) -> String {
        match (self, obs.frames()) {
            (Encoding::Lists, _) => serde_json::to_string(&obs.to_vec()).expect("f32 vectors serialise"),
            (Encoding::Compact, Some(frames)) => {
                let bytes: Vec<u8> = frames.iter().flat_map(|f| f.iter().copied()).collect();
                il_jsonl::compact_u8(&bytes, 255)
            }
            (Encoding::Compact, None) => il_jsonl::compact_f32(&obs.to_vec()),
        }
    }
}

/// A running expert program, spoken to in JSON lines.
///
/// A malformed reply is an error for that query only: the program stays in step (one line per
/// query) and the next query goes to it as usual. A program that exits, closes its stdout or
/// does not answer within the timeout is stopped; that query and every later one fail with an
/// error saying so. So is a program found to have written more lines than it was asked for (a
/// reply spread over several lines, or two replies to one query): before each query, any line
/// still waiting is such an extra line, and taking it as the next reply would label every later
/// state with the answer to an earlier one.
#[derive(Debug)]
pub struct ExternalExpert {
    process: LineProcess,
    options: ExternalExpertOptions,
}

fn expert_error(e: ProcessError) -> ExpertError {
    ExpertError::new(e.to_string())
}

/// The action of one reply line, or why the line is not a reply: `{"action": 2}` (an index) or
/// `{"action": [0.1, -0.3]}` (finite values; a number beyond f32's range is refused rather than
/// turned into an infinity).
fn parse_reply(line: &str) -> Result<Action, String> {
    let value: serde_json::Value = serde_json::from_str(line).map_err(|e| format!("not JSON ({e})"))?;
    parse_action(value.get("action").ok_or("no `action` field")?)
}

/// One reply's `action` value: an index, or a list of numbers that fit an f32.
fn parse_action(value: &serde_json::Value) -> Result<Action, String> {
    let action = serde_json::from_value::<Action>(value.clone())
        .map_err(|_| "`action` is neither a non-negative integer nor a list of numbers".to_string())?;
    if let Action::Continuous(v) = &action
        && let Some(i) = v.iter().position(|x| !x.is_finite())
    {
        return Err(format!("`action` value {i} ({}) does not fit an f32", value[i]));
    }
    Ok(action)
}

impl ExternalExpert {
    /// Starts `command` through `sh -c`, so a command line with arguments works as typed.
    pub fn spawn(command: &str, options: ExternalExpertOptions) -> Result<Self, ExpertError> {
        let process = LineProcess::spawn("expert", command, options.timeout).map_err(expert_error)?;
        Ok(ExternalExpert { process, options })
    }

    /// Starts a program with its arguments, without a shell.
    pub fn spawn_program(program: &str, args: &[&str], options: ExternalExpertOptions) -> Result<Self, ExpertError> {
        let process = LineProcess::spawn_program("expert", program, args, options.timeout).map_err(expert_error)?;
        Ok(ExternalExpert { process, options })
    }

    /// The command line the expert runs.
    pub fn command(&self) -> &str {
        self.process.command()
    }

    /// Whether the program can still answer queries.
    pub fn is_alive(&self) -> bool {
        self.process.is_alive()
    }
}

impl ExternalExpert {
    /// One query as the protocol writes it: `{"obs":...,"expert_obs":...}`.
    fn query_line(&self, query: Query<'_>) -> String {
        let encoding = self.options.encoding;
        let obs = self.options.send_obs.then(|| encoding.write(query.obs));
        state_line(obs.as_deref(), &encoding.write(query.expert_obs))
    }

    fn bad_reply(&self, line: &str, sent: &str, why: &str, expected: &str) -> ExpertError {
        ExpertError::new(format!(
            "expert `{}` replied `{}` to `{}`: {why}; expected one line like {expected} (the expert is still running)",
            self.command(),
            quote(line),
            quote(sent)
        ))
    }
}

/// One state's query line from its written values: `{"obs":...,"expert_obs":...}`, or
/// `{"expert_obs":...}` without `obs`. [`ReceivedState::canonical_line`](crate::ReceivedState::canonical_line)
/// writes the same text, so a cache keyed by it matches what an expert was sent with lists.
pub(crate) fn state_line(obs: Option<&str>, expert_obs: &str) -> String {
    match obs {
        Some(obs) => format!(r#"{{"obs":{obs},"expert_obs":{expert_obs}}}"#),
        None => format!(r#"{{"expert_obs":{expert_obs}}}"#),
    }
}

/// The actions of one batch reply, `{"actions": [2, 0, 1]}`, for `n` states, or why the line is
/// not one.
fn parse_batch_reply(line: &str, n: usize) -> Result<Vec<Action>, String> {
    let value: serde_json::Value = serde_json::from_str(line).map_err(|e| format!("not JSON ({e})"))?;
    let actions = value
        .get("actions")
        .and_then(serde_json::Value::as_array)
        .ok_or("no `actions` list")?;
    if actions.len() != n {
        return Err(format!("{} actions for {n} states", actions.len()));
    }
    actions
        .iter()
        .enumerate()
        .map(|(k, a)| parse_action(a).map_err(|why| format!("action {k}: {why}")))
        .collect()
}

impl Expert for ExternalExpert {
    fn label(&mut self, query: Query<'_>) -> Result<Action, ExpertError> {
        let sent = self.query_line(query);
        let line = self.process.ask(&sent).map_err(expert_error)?;
        parse_reply(&line)
            .map_err(|why| self.bad_reply(&line, &sent, &why, r#"{"action": 2} or {"action": [0.1, -0.3]}"#))
    }

    fn label_batch(&mut self, queries: &[Query<'_>], actions: &mut Vec<Action>) -> Result<(), ExpertError> {
        if !self.options.batch || queries.len() < 2 {
            for query in queries {
                actions.push(self.label(*query)?);
            }
            return Ok(());
        }
        let lines: Vec<String> = queries.iter().map(|q| self.query_line(*q)).collect();
        let sent = format!(r#"{{"batch":[{}]}}"#, lines.join(","));
        let timeout = self.options.timeout.saturating_mul(queries.len() as u32);
        let line = self.process.ask_within(&sent, timeout).map_err(expert_error)?;
        let answers = parse_batch_reply(&line, queries.len()).map_err(|why| {
            self.bad_reply(
                &line,
                &sent,
                &why,
                &format!(
                    "{{\"actions\": [2, 0, ...]}} with one action for each of the {} states",
                    queries.len()
                ),
            )
        })?;
        actions.extend(answers);
        Ok(())
    }
}

#[cfg(test)]
#[path = "reply_tests.rs"]
mod reply_tests;

#[cfg(test)]
mod tests {
    use super::*;
    use il_core::Observation;

    fn ask(expert: &mut ExternalExpert, values: Vec<f32>) -> Result<Action, ExpertError> {
        let obs = Observation::vector(values);
        expert.label(Query {
            obs: &obs,
            expert_obs: &obs,
        })
    }

    fn example_script() -> String {
        format!("{}/../../examples/lunar_lander_expert.py", env!("CARGO_MANIFEST_DIR"))
    }

    fn fast() -> ExternalExpertOptions {
        ExternalExpertOptions {
            timeout: Duration::from_secs(5),
            ..Default::default()
        }
    }

    #[test]
    fn the_example_script_agrees_with_the_heuristic() {
        let mut discrete = ExternalExpert::spawn_program("python3", &[&example_script()], fast()).unwrap();
        let mut continuous =
            ExternalExpert::spawn_program("python3", &[&example_script(), "--continuous"], fast()).unwrap();
        let mut env = il_envs::LunarLander::discrete();
        let mut states = vec![il_core::Env::reset(&mut env, 5).unwrap().obs.to_vec()];
        for k in 0..60 {
            let a = Action::Discrete(k % 4);
            let step = il_core::Env::step(&mut env, &a).unwrap();
            states.push(step.obs.to_vec());
            if step.done() {
                break;
            }
        }
        states.push(vec![0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 1.0, 1.0]);
        let heuristic = |mut expert: il_envs::LunarLanderHeuristic, s: &[f32]| {
            let obs = Observation::vector(s.to_vec());
            expert.label(Query {
                obs: &obs,
                expert_obs: &obs,
            })
        };
        // Batched and compact: the same answers.
        let options = ExternalExpertOptions {
            batch: true,
            encoding: Encoding::Compact,
            ..fast()
        };
        let mut batched = ExternalExpert::spawn_program("python3", &[&example_script()], options).unwrap();
        let observations: Vec<Observation> = states.iter().map(|s| Observation::vector(s.clone())).collect();
        let queries: Vec<Query<'_>> = observations.iter().map(|o| Query { obs: o, expert_obs: o }).collect();
        let mut answers = Vec::new();
        batched.label_batch(&queries, &mut answers).unwrap();
        for (s, got) in states.iter().zip(&answers) {
            let want = heuristic(il_envs::LunarLanderHeuristic::Discrete, s).unwrap();
            assert_eq!(*got, want, "batched, compact: state {s:?}");
        }
        for s in states {
            let want = heuristic(il_envs::LunarLanderHeuristic::Discrete, &s).unwrap();
            assert_eq!(ask(&mut discrete, s.clone()).unwrap(), want, "state {s:?}");
            let got = ask(&mut continuous, s.clone()).unwrap();
            let want = heuristic(il_envs::LunarLanderHeuristic::Continuous, &s).unwrap();
            let want = want.as_continuous().unwrap().to_vec();
            let got = got.as_continuous().unwrap().to_vec();
            assert!(
                got.iter().zip(&want).all(|(g, w)| (g - w).abs() < 1e-4),
                "{got:?} vs {want:?}"
            );
        }
    }

    /// An expert in Python that answers each state with its decoded `expert_obs` (lists or
    /// compact arrays) as a continuous action, in batches or one at a time, and writes what it
    /// was sent to stderr.
    const ECHO: &str = r#"
import base64, json, struct, sys
def values(v):
    if isinstance(v, list):
        return v
    raw = base64.b64decode(v["b64"])
    if v["dtype"] == "f32":
        return list(struct.unpack("<%df" % (len(raw) // 4), raw))
    return [b / v.get("divisor", 1) for b in raw]
for line in sys.stdin:
    q = json.loads(line)
    print(sorted(q), file=sys.stderr, flush=True)
    if "batch" in q:
        out = {"actions": [values(s["expert_obs"]) for s in q["batch"]]}
    else:
        out = {"action": values(q["expert_obs"])}
    print(json.dumps(out), flush=True)
"#;

    fn echo(batch: bool, encoding: Encoding, send_obs: bool) -> ExternalExpert {
        let options = ExternalExpertOptions {
            batch,
            encoding,
            send_obs,
            ..fast()
        };
        ExternalExpert::spawn_program("python3", &["-c", ECHO], options).unwrap()
    }

    #[test]
    fn compact_queries_carry_the_exact_values_of_vectors_and_frames() {
        let vector = Observation::vector(vec![0.1, -3.5, 1e-40, f32::MAX]);
        let frames =
            Observation::stacked_frames(vec![vec![0u8, 7, 200, 255].into(), vec![1u8, 2, 3, 4].into()], 2, 2).unwrap();
        for encoding in [Encoding::Lists, Encoding::Compact] {
            let mut expert = echo(false, encoding, true);
            for obs in [&vector, &frames] {
                let got = expert.label(Query { obs, expert_obs: obs }).unwrap();
                let got: Vec<u32> = got.as_continuous().unwrap().iter().map(|v| v.to_bits()).collect();
                let want: Vec<u32> = obs.to_vec().iter().map(|v| v.to_bits()).collect();
                assert_eq!(got, want, "{encoding:?}");
            }
        }
        // Frames go as their bytes: Invaders' stack of 4 x 84 x 84 frames is 37.7 KB this way.
        let mut env = il_envs::task("invaders").unwrap().env();
        let mut obs = il_core::Env::reset(&mut env, 3).unwrap().obs;
        for _ in 0..40 {
            obs = il_core::Env::step(&mut env, &Action::Discrete(1)).unwrap().obs;
        }
        let compact = Encoding::Compact.write(&obs).len();
        let lists = Encoding::Lists.write(&obs).len();
        eprintln!("an Invaders pixel observation: {compact} bytes compact, {lists} as lists");
        assert!(compact < 37_700 && lists > 3 * compact, "{compact} vs {lists} bytes");
    }

    #[test]
    fn a_batch_is_one_line_answered_by_one_line_of_actions() {
        let states: Vec<Observation> = (0..5).map(|k| Observation::vector(vec![k as f32, 0.5])).collect();
        let queries: Vec<Query<'_>> = states.iter().map(|o| Query { obs: o, expert_obs: o }).collect();
        for batch in [true, false] {
            let mut expert = echo(batch, Encoding::Compact, false);
            let mut actions = vec![Action::Discrete(9)];
            expert.label_batch(&queries, &mut actions).unwrap();
            assert_eq!(actions[0], Action::Discrete(9), "label_batch appends");
            let want: Vec<Action> = (0..5).map(|k| Action::Continuous(vec![k as f32, 0.5])).collect();
            assert_eq!(actions[1..], want[..], "batch {batch}");
        }
    }

    #[test]
    fn a_bad_batch_reply_is_an_error_and_the_expert_stays_usable() {
        let script = r#"read a; echo '{"actions": [1, 2]}'; read b; echo '{"actions": [1, "up", 0]}'; read c; echo '{"actions": [2, 1, 0]}'"#;
        let options = ExternalExpertOptions { batch: true, ..fast() };
        let mut expert = ExternalExpert::spawn(script, options).unwrap();
        let states: Vec<Observation> = (0..3).map(|k| Observation::vector(vec![k as f32])).collect();
        let queries: Vec<Query<'_>> = states.iter().map(|o| Query { obs: o, expert_obs: o }).collect();
        let mut actions = Vec::new();
        let err = expert.label_batch(&queries, &mut actions).unwrap_err().to_string();
        assert!(err.contains("2 actions for 3 states"), "{err}");
        assert!(
            err.contains(r#"to `{"batch":[{"obs":[0.0],"expert_obs":[0.0]},"#),
            "{err}"
        );
        let err = expert.label_batch(&queries, &mut actions).unwrap_err().to_string();
        assert!(err.contains("action 1: `action` is neither"), "{err}");
        assert!(actions.is_empty(), "nothing of a bad reply is kept");
        expert.label_batch(&queries, &mut actions).unwrap();
        assert_eq!(actions, [Action::Discrete(2), Action::Discrete(1), Action::Discrete(0)]);
    }

    #[test]
    fn a_crash_is_reported_with_what_was_sent_and_stderr() {
        let script = "read line; echo '{\"action\": 1}'; read line; echo 'boom: segfault' >&2; exit 3";
        let mut expert = ExternalExpert::spawn(script, fast()).unwrap();
        assert_eq!(ask(&mut expert, vec![0.5]).unwrap(), Action::Discrete(1));
        let err = ask(&mut expert, vec![0.25]).unwrap_err().to_string();
        assert!(err.contains("exited without answering"), "{err}");
        assert!(err.contains("\"obs\":[0.25]"), "{err}");
        assert!(err.contains("boom: segfault"), "{err}");
        assert!(err.contains("exit status: 3"), "{err}");
        assert!(!expert.is_alive());
        let again = ask(&mut expert, vec![0.0]).unwrap_err().to_string();
        assert!(again.contains("no longer running"), "{again}");
    }

    #[test]
    fn a_malformed_reply_is_reported_and_the_expert_stays_usable() {
        let script = "read a; echo 'hello'; read b; echo '{\"act\": 1}'; read c; echo '{\"action\": \"up\"}'; \
                      read d; echo '{\"action\": [0.5, -1]}'";
        let mut expert = ExternalExpert::spawn(script, fast()).unwrap();
        let err = ask(&mut expert, vec![1.0]).unwrap_err().to_string();
        assert!(err.contains("replied `hello`") && err.contains("not JSON"), "{err}");
        assert!(err.contains("\"obs\":[1.0]"), "{err}");
        let err = ask(&mut expert, vec![2.0]).unwrap_err().to_string();
        assert!(err.contains("no `action` field"), "{err}");
        let err = ask(&mut expert, vec![3.0]).unwrap_err().to_string();
        assert!(err.contains("neither"), "{err}");
        assert!(expert.is_alive());
        assert_eq!(
            ask(&mut expert, vec![4.0]).unwrap(),
            Action::Continuous(vec![0.5, -1.0])
        );
    }

    #[test]
    fn a_silent_expert_times_out() {
        let opts = ExternalExpertOptions {
            timeout: Duration::from_millis(200),
            ..Default::default()
        };
        let mut expert = ExternalExpert::spawn("read line; sleep 30", opts).unwrap();
        let err = ask(&mut expert, vec![7.0]).unwrap_err().to_string();
        assert!(
            err.contains("did not answer within 200ms") && err.contains("[7.0]"),
            "{err}"
        );
        assert!(!expert.is_alive());
    }

    #[test]
    fn a_missing_program_is_a_clear_error() {
        let err = ExternalExpert::spawn_program("no-such-expert-program", &[], fast()).unwrap_err();
        assert!(
            err.to_string()
                .contains("could not start expert command `no-such-expert-program`"),
            "{err}"
        );
        // Through the shell, a missing program exits 127 at the first query.
        let mut expert = ExternalExpert::spawn("no-such-expert-program --flag", fast()).unwrap();
        let err = ask(&mut expert, vec![0.0]).unwrap_err().to_string();
        assert!(err.contains("no-such-expert-program") && err.contains("127"), "{err}");
    }
    #[test]
    fn a_program_that_exits_before_reading_its_first_query_is_a_clear_error() {
        let mut expert = ExternalExpert::spawn("echo 'no model file' >&2; exit 4", fast()).unwrap();
        // Let it exit first, so the query meets a closed stdin.
        std::thread::sleep(Duration::from_millis(300));
        let err = ask(&mut expert, vec![0.5]).unwrap_err().to_string();
        // Which of the two the program's exit shows as depends on whether the query was written
        // before it exited; both name the exit status, the query and stderr.
        assert!(
            err.contains("stopped reading its stdin") || err.contains("exited without answering"),
            "{err}"
        );
        assert!(err.contains("exit status: 4"), "{err}");
        assert!(err.contains("no model file"), "{err}");
        assert!(err.contains(r#"{"obs":[0.5],"expert_obs":[0.5]}"#), "{err}");
        assert!(!expert.is_alive());
        let again = ask(&mut expert, vec![0.0]).unwrap_err().to_string();
        assert!(
            again.starts_with("expert `echo 'no model file' >&2; exit 4` is no longer running (it "),
            "{again}"
        );
    }

    #[test]
    fn a_program_that_closes_its_stdin_is_stopped_with_a_clear_error() {
        // It answers once, then closes stdin and lingers without reading.
        let script = "read a; echo '{\"action\": 1}'; exec 0<&-; sleep 5";
        let mut expert = ExternalExpert::spawn(script, fast()).unwrap();
        assert_eq!(ask(&mut expert, vec![1.0]).unwrap(), Action::Discrete(1));
        std::thread::sleep(Duration::from_millis(300));
        let err = ask(&mut expert, vec![2.0]).unwrap_err().to_string();
        assert!(err.contains("stopped reading its stdin"), "{err}");
        assert!(err.contains(r#""obs":[2.0]"#), "{err}");
        assert!(!expert.is_alive());
    }

    #[test]
    fn a_reply_written_in_pieces_is_one_line_and_parses() {
        // The first reply comes in two writes with a pause between them, the second ends with
        // CRLF, the third has no newline before the program exits.
        let script = "read a; printf '{\"action\":'; sleep 0.2; printf ' [0.25, -1]}\\n'; \
                      read b; printf '{\"action\": 2}\\r\\n'; \
                      read c; printf '{\"action\": 0}'";
        let mut expert = ExternalExpert::spawn(script, fast()).unwrap();
        assert_eq!(
            ask(&mut expert, vec![1.0]).unwrap(),
            Action::Continuous(vec![0.25, -1.0])
        );
        assert_eq!(ask(&mut expert, vec![2.0]).unwrap(), Action::Discrete(2));
        assert_eq!(ask(&mut expert, vec![3.0]).unwrap(), Action::Discrete(0));
        let err = ask(&mut expert, vec![4.0]).unwrap_err().to_string();
        assert!(
            err.contains("exited without answering") || err.contains("stopped reading its stdin"),
            "{err}"
        );
    }

    #[test]
    fn a_reply_spread_over_several_lines_is_an_error_quoting_its_first_line() {
        // Pretty-printed JSON: the protocol is one line per reply, so the first line is the reply.
        let script = "read a; printf '{\\n  \"action\": 2\\n}\\n'; sleep 5";
        let mut expert = ExternalExpert::spawn(script, fast()).unwrap();
        let err = ask(&mut expert, vec![1.0]).unwrap_err().to_string();
        assert!(err.contains("replied `{` to `"), "{err}");
        assert!(err.contains("not JSON"), "{err}");
        assert!(err.contains("expected one line like"), "{err}");
        // The rest of that reply is still waiting: it must not be taken as the next answer.
        std::thread::sleep(Duration::from_millis(100));
        let err = ask(&mut expert, vec![2.0]).unwrap_err().to_string();
        assert!(err.contains("a line that answers no request"), "{err}");
        assert!(err.contains(r#"wrote `  "action": 2`"#), "{err}");
        let err = ask(&mut expert, vec![3.0]).unwrap_err().to_string();
        assert!(err.contains("is no longer running"), "{err}");
    }

    #[test]
    fn an_expert_that_floods_stderr_still_answers_and_errors_quote_a_bounded_tail() {
        // 2 MB of stderr per query, in lines of 100 and in one line without end; the pipe must
        // be drained (or the program blocks) and the error must not carry megabytes.
        let script = "for i in 1 2; do read a; head -c 2000000 /dev/zero | tr '\\0' x | fold -w 100 >&2; \
                      echo '{\"action\": 1}'; done; head -c 1000000 /dev/zero | tr '\\0' y >&2; exit 3";
        let mut expert = ExternalExpert::spawn(script, fast()).unwrap();
        assert_eq!(ask(&mut expert, vec![1.0]).unwrap(), Action::Discrete(1));
        assert_eq!(ask(&mut expert, vec![2.0]).unwrap(), Action::Discrete(1));
        let err = ask(&mut expert, vec![3.0]).unwrap_err().to_string();
        // The program exits after its second answer: the third request meets either its exit
        // (if the write got into the pipe first) or a closed pipe, as the load of the machine has it.
        assert!(
            (err.contains("exited without answering") || err.contains("stopped reading its stdin"))
                && err.contains("stderr: "),
            "{err}"
        );
        assert!(err.len() < 3_000, "the error quotes {} bytes", err.len());
        assert!(err.contains("yyy..."), "the last stderr line, cut short: {err}");
    }

    #[test]
    fn two_replies_to_one_query_stop_the_expert_before_the_next_query() {
        let script = r#"while read a; do echo '{"action": 1}'; echo '{"action": 0}'; done"#;
        let mut expert = ExternalExpert::spawn(script, fast()).unwrap();
        assert_eq!(ask(&mut expert, vec![1.0]).unwrap(), Action::Discrete(1));
        std::thread::sleep(Duration::from_millis(100));
        let err = ask(&mut expert, vec![2.0]).unwrap_err().to_string();
        assert!(err.contains(r#"wrote `{"action": 0}`"#), "{err}");
        assert!(!expert.is_alive());
    }
}
