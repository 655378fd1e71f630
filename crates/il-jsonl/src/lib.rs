//! A child program spoken to one line at a time: one reply line per request, a timeout per reply,
//! its stderr drained and its last lines kept for error messages.
#![doc = include_str!("../README.md")]

use std::collections::VecDeque;
use std::io::{BufRead, BufReader, Write};
use std::process::{Child, ChildStdin, Command, Stdio};
use std::sync::mpsc::{Receiver, RecvTimeoutError, channel};
use std::sync::{Arc, Mutex};
use std::time::Duration;

mod compact;
pub use compact::{compact_f32, compact_u8, decode_compact};

/// How many of the program's last stderr lines an error message quotes.
const STDERR_LINES: usize = 5;
/// How much of a line an error message quotes.
const QUOTE_CHARS: usize = 300;

/// Why a line could not be sent to the program or received from it. The message is one line
/// that names the program, what it was sent and the last lines of its stderr.
#[derive(Debug, thiserror::Error)]
#[error("{message}")]
pub struct ProcessError {
    message: String,
    #[source]
    source: Option<std::io::Error>,
}

impl ProcessError {
    fn new(message: String) -> Self {
        ProcessError { message, source: None }
    }

    /// Whether the program could not be started at all (a missing program, an empty command).
    pub fn is_start_failure(&self) -> bool {
        self.source.is_some()
    }
}

/// `s` for an error message: control characters escaped (so the message stays one line), at most
/// 300 characters.
pub fn quote(s: &str) -> String {
    let s = s.trim_end();
    let mut out = String::new();
    for (i, c) in s.chars().enumerate() {
        if i == QUOTE_CHARS {
            out.push_str("...");
            break;
        }
        if c.is_control() {
            out.extend(c.escape_default());
        } else {
            out.push(c);
        }
    }
    out
}

/// Why the program cannot answer any more.
#[derive(Clone, Debug)]
enum Dead {
    Exited(String),
    TimedOut(Duration),
    /// It wrote a line that answers no request (the quoted line): replies can no longer be
    /// matched to requests.
    OutOfStep(String),
}

/// A running program, spoken to in lines.
///
/// A program that exits, closes its stdout or does not answer within the timeout is stopped;
/// that request and every later one fail with an error saying so. So is a program found to have
/// written more lines than it was asked for: before each request, any line still waiting is such
/// an extra line, and taking it as the next reply would answer every later request with the reply
/// to an earlier one.
pub struct LineProcess {
    role: String,
    command: String,
    child: Child,
    stdin: Option<ChildStdin>,
    replies: Receiver<std::io::Result<String>>,
    stderr: Arc<Mutex<VecDeque<String>>>,
    timeout: Duration,
    dead: Option<Dead>,
}

impl std::fmt::Debug for LineProcess {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("LineProcess")
            .field("role", &self.role)
            .field("command", &self.command)
            .field("timeout", &self.timeout)
            .field("dead", &self.dead)
            .finish_non_exhaustive()
    }
}

impl LineProcess {
    /// Starts `command` through `sh -c`, so a command line with arguments works as typed. `role`
    /// names the program in errors (`expert`, `env`); `timeout` bounds the wait for each reply.
    pub fn spawn(role: &str, command: &str, timeout: Duration) -> Result<Self, ProcessError> {
        if command.trim().is_empty() {
            return Err(ProcessError::new(format!("the external {role} command is empty")));
        }
        let mut cmd = Command::new("sh");
        cmd.arg("-c").arg(command);
        Self::start(role, command.to_string(), cmd, timeout)
    }

    /// Starts a program with its arguments, without a shell.
    pub fn spawn_program(role: &str, program: &str, args: &[&str], timeout: Duration) -> Result<Self, ProcessError> {
        let mut cmd = Command::new(program);
        cmd.args(args);
        let shown = std::iter::once(program)
            .chain(args.iter().copied())
            .collect::<Vec<_>>()
            .join(" ");
        Self::start(role, shown, cmd, timeout)
    }

    fn start(role: &str, command: String, mut cmd: Command, timeout: Duration) -> Result<Self, ProcessError> {
        if timeout.is_zero() {
            return Err(ProcessError::new(format!(
                "external {role} option `timeout` = 0s: it must be positive"
            )));
        }
        let mut child = cmd
            .stdin(Stdio::piped())
            .stdout(Stdio::piped())
            .stderr(Stdio::piped())
            .spawn()
            .map_err(|e| ProcessError {
                message: format!("could not start {role} command `{command}`: {e}"),
                source: Some(e),
            })?;
        let stdin = child.stdin.take();
        let stdout = child.stdout.take().expect("stdout is piped");
        let stderr_pipe = child.stderr.take().expect("stderr is piped");
        let (tx, replies) = channel();
        std::thread::spawn(move || {
            let mut reader = BufReader::new(stdout);
            loop {
                let mut line = String::new();
                match reader.read_line(&mut line) {
                    Ok(0) => break,
                    Ok(_) => {
                        if tx.send(Ok(line)).is_err() {
                            break;
                        }
                    }
                    Err(e) => {
                        let _ = tx.send(Err(e));
                        break;
                    }
                }
            }
        });
        let stderr = Arc::new(Mutex::new(VecDeque::new()));
        let tail = Arc::clone(&stderr);
        std::thread::spawn(move || {
            for line in BufReader::new(stderr_pipe).lines() {
                let Ok(line) = line else { break };
                let mut t = tail.lock().unwrap_or_else(|p| p.into_inner());
                if t.len() == STDERR_LINES {
                    t.pop_front();
                }
                t.push_back(quote(&line));
            }
        });
        Ok(LineProcess {
            role: role.to_string(),
            command,
            child,
            stdin,
            replies,
            stderr,
            timeout,
            dead: None,
        })
    }

    /// The command line the program runs.
    pub fn command(&self) -> &str {
        &self.command
    }

    /// How long each reply may take.
    pub fn timeout(&self) -> Duration {
        self.timeout
    }

    /// Whether the program can still answer.
    pub fn is_alive(&self) -> bool {
        self.dead.is_none()
    }

    /// Writes `request` as one line and returns the program's one-line reply (without its line
    /// end). `request` must not contain a newline.
    pub fn ask(&mut self, request: &str) -> Result<String, ProcessError> {
        self.ask_within(request, self.timeout)
    }

    /// [`ask`](Self::ask) with another limit for this one reply (a request that asks for many
    /// answers at once, say).
    pub fn ask_within(&mut self, request: &str, timeout: Duration) -> Result<String, ProcessError> {
        debug_assert!(!request.contains('\n'), "a request is one line");
        self.refuse_if_dead()?;
        if let Ok(Ok(extra)) = self.replies.try_recv() {
            return Err(self.die(Dead::OutOfStep(extra.trim_end().to_string()), request));
        }
        let wrote = match self.stdin.as_mut() {
            Some(stdin) => writeln!(stdin, "{request}").and_then(|()| stdin.flush()),
            None => Err(std::io::Error::other("stdin closed")),
        };
        if let Err(e) = wrote {
            return Err(self.die(Dead::Exited(format!("stopped reading its stdin ({e})")), request));
        }
        self.next_line(&format!("after it was sent `{}`", quote(request)), request, timeout)
    }

    /// Waits for one line that no request asked for (a greeting the program writes when it
    /// starts). `waiting_for` says what the line should be, for the error if none comes.
    pub fn receive(&mut self, waiting_for: &str) -> Result<String, ProcessError> {
        self.refuse_if_dead()?;
        self.next_line(&format!("while waiting for {waiting_for}"), waiting_for, self.timeout)
    }

    fn refuse_if_dead(&self) -> Result<(), ProcessError> {
        let Some(dead) = &self.dead else { return Ok(()) };
        let why = match dead {
            Dead::Exited(what) => what.clone(),
            Dead::TimedOut(t) => format!("did not answer within {t:?}"),
            Dead::OutOfStep(extra) => format!("wrote `{}`, a line that answers no request,", quote(extra)),
        };
        Err(ProcessError::new(format!(
            "{} `{}` is no longer running (it {why} earlier)",
            self.role, self.command
        )))
    }

    /// The next line, within the timeout; `when` places a failure ("after it was sent ...").
    fn next_line(&mut self, when: &str, sent: &str, timeout: Duration) -> Result<String, ProcessError> {
        match self.replies.recv_timeout(timeout) {
            Ok(Ok(mut line)) => {
                while line.ends_with('\n') || line.ends_with('\r') {
                    line.pop();
                }
                Ok(line)
            }
            Ok(Err(e)) => Err(self.die_when(Dead::Exited(format!("broke its stdout ({e})")), when, sent)),
            Err(RecvTimeoutError::Disconnected) => {
                Err(self.die_when(Dead::Exited("exited without answering".into()), when, sent))
            }
            Err(RecvTimeoutError::Timeout) => Err(self.die_when(Dead::TimedOut(timeout), when, sent)),
        }
    }

    fn stderr_tail(&self) -> String {
        // Give the stderr reader a moment to collect what a dying program wrote last.
        std::thread::sleep(Duration::from_millis(50));
        let t = self.stderr.lock().unwrap_or_else(|p| p.into_inner());
        if t.is_empty() {
            "(nothing on stderr)".to_string()
        } else {
            format!("stderr: {}", t.iter().cloned().collect::<Vec<_>>().join(" | "))
        }
    }

    fn die(&mut self, why: Dead, sent: &str) -> ProcessError {
        let when = format!("after it was sent `{}`", quote(sent));
        self.die_when(why, &when, sent)
    }

    /// Stops the program and records why; returns the error for the current request.
    fn die_when(&mut self, why: Dead, when: &str, sent: &str) -> ProcessError {
        self.stdin = None;
        let _ = self.child.kill();
        let status = self
            .child
            .wait()
            .map(|s| s.to_string())
            .unwrap_or_else(|e| e.to_string());
        let (role, command) = (&self.role, &self.command);
        let message = match &why {
            Dead::Exited(what) => format!("{role} `{command}` {what} ({status}) {when}; {}", self.stderr_tail()),
            Dead::TimedOut(t) => format!(
                "{role} `{command}` did not answer within {t:?} ({when}); it was stopped and can no longer be \
                 used; {}",
                self.stderr_tail()
            ),
            Dead::OutOfStep(extra) => format!(
                "{role} `{command}` wrote `{}`, a line that answers no request (each reply must be exactly one \
                 line), so its replies can no longer be matched to requests; it was stopped before it was sent \
                 `{}`; {}",
                quote(extra),
                quote(sent),
                self.stderr_tail()
            ),
        };
        self.dead = Some(why);
        ProcessError::new(message)
    }
}

impl Drop for LineProcess {
    fn drop(&mut self) {
        // Closing stdin lets a well-behaved program exit by itself; then make sure it did.
        self.stdin = None;
        if self.dead.is_none() {
            for _ in 0..20 {
                if matches!(self.child.try_wait(), Ok(Some(_))) {
                    return;
                }
                std::thread::sleep(Duration::from_millis(5));
            }
        }
        let _ = self.child.kill();
        let _ = self.child.wait();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sh(script: &str) -> LineProcess {
        LineProcess::spawn("env", script, Duration::from_secs(5)).unwrap()
    }

    #[test]
    fn requests_and_replies_stay_in_step_and_line_ends_are_dropped() {
        let mut p = sh(r#"while read l; do printf '%s\r\n' "got $l"; done"#);
        assert_eq!(p.ask("one").unwrap(), "got one");
        assert_eq!(p.ask("two").unwrap(), "got two");
        assert!(p.is_alive());
    }

    #[test]
    fn a_greeting_is_received_before_any_request() {
        let mut p = sh(r#"echo hello; read l; echo "reply $l""#);
        assert_eq!(p.receive("the greeting").unwrap(), "hello");
        assert_eq!(p.ask("x").unwrap(), "reply x");
    }

    #[test]
    fn a_program_that_exits_before_its_greeting_says_what_was_awaited_and_its_stderr() {
        let mut p = sh("echo 'no module named gymnasium' >&2; exit 1");
        let err = p.receive("the hello line with the spaces").unwrap_err().to_string();
        assert!(
            err.starts_with("env `echo 'no module named gymnasium' >&2; exit 1` exited without answering"),
            "{err}"
        );
        assert!(
            err.contains("while waiting for the hello line with the spaces"),
            "{err}"
        );
        assert!(
            err.contains("exit status: 1") && err.contains("no module named gymnasium"),
            "{err}"
        );
        let again = p.ask("x").unwrap_err().to_string();
        assert!(
            again.contains("is no longer running (it exited without answering earlier)"),
            "{again}"
        );
    }

    #[test]
    fn the_role_names_the_program_in_every_error() {
        let err = LineProcess::spawn_program("env", "no-such-env-program", &[], Duration::from_secs(1)).unwrap_err();
        assert!(err.is_start_failure());
        assert!(
            err.to_string()
                .contains("could not start env command `no-such-env-program`"),
            "{err}"
        );
        let err = LineProcess::spawn("expert", " ", Duration::from_secs(1)).unwrap_err();
        assert_eq!(err.to_string(), "the external expert command is empty");
        let err = LineProcess::spawn("env", "cat", Duration::ZERO).unwrap_err();
        assert_eq!(
            err.to_string(),
            "external env option `timeout` = 0s: it must be positive"
        );
    }

    #[test]
    fn a_silent_program_is_stopped_at_the_timeout() {
        let mut p = LineProcess::spawn("env", "read l; sleep 30", Duration::from_millis(200)).unwrap();
        let err = p.ask("ping").unwrap_err().to_string();
        assert!(
            err.contains("did not answer within 200ms (after it was sent `ping`)"),
            "{err}"
        );
        assert!(!p.is_alive());
    }

    #[test]
    fn quoting_keeps_a_message_on_one_short_line() {
        assert_eq!(quote("a\tb\n"), "a\\tb");
        let long = "x".repeat(1000);
        assert_eq!(quote(&long).len(), QUOTE_CHARS + 3);
    }
}
