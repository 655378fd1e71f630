//! Where a run's env and expert come from: a registered task (`"lunar-lander"`) or an external
//! program (`{"cmd": "python3 python/gym_env.py CartPole-v1"}`), checked into a [`RunTask`] that
//! builds them.

use std::collections::BTreeMap;
use std::time::Duration;

use il_core::{ConfigError, Env, FieldPath, Space};
use il_envs::{BoxedEnv, BoxedExpert, ExternalEnv, Task};
use il_experts::{Encoding, ExternalExpert, ExternalExpertOptions};
use serde::{Deserialize, Deserializer, Serialize};
use serde_json::Value;

/// How long an external env may take over one reply (its hello included) unless `timeout_s` says.
pub const ENV_TIMEOUT_S: f64 = 30.0;

/// The revision every registered task had before runs recorded revisions: what a run folder or
/// an expert baseline written without them was made with.
pub const FIRST_REVISION: u32 = 1;

/// An env or an expert: a registered task's name, or a program speaking JSON lines.
#[derive(Clone, Debug, PartialEq, Serialize)]
#[serde(untagged)]
pub enum Source {
    /// A registered task (`cargo xtask expert-eval --help` lists them): its env, or its built-in
    /// expert.
    Task(String),
    /// A program: an env speaking the env protocol (il-envs' `ExternalEnv`), or an expert
    /// speaking the expert protocol (il-experts' `ExternalExpert`).
    Program(Program),
}

/// A program run through `sh -c`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Program {
    /// The command line, run from the directory `cargo xtask` runs in (the workspace root).
    pub cmd: String,
    /// Seconds each reply may take (env default 30, its hello included; expert default 10, per
    /// state for a batch).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub timeout_s: Option<f64>,
    /// Experts only: the states picked from one roll-out go in one line, `{"batch": [...]}`,
    /// answered by `{"actions": [...]}` (default false: one line per state).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub batch: Option<bool>,
    /// Experts only: `"lists"` (default) writes observations as lists of numbers, `"compact"`
    /// as base64 arrays (`docs/EXTERNAL.md`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub encoding: Option<Encoding>,
    /// Experts only: whether queries carry `obs` besides `expert_obs` (default true).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub send_obs: Option<bool>,
}

impl<'de> Deserialize<'de> for Source {
    fn deserialize<D: Deserializer<'de>>(d: D) -> Result<Self, D::Error> {
        use serde::de::Error;
        match Value::deserialize(d)? {
            Value::String(name) => Ok(Source::Task(name)),
            object @ Value::Object(_) => serde_json::from_value(object)
                .map(Source::Program)
                .map_err(D::Error::custom),
            other => Err(D::Error::custom(format!(
                "{other} is neither a task name nor a program {{\"cmd\": \"...\"}}"
            ))),
        }
    }
}

impl std::fmt::Display for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Source::Task(name) => write!(f, "{name}"),
            Source::Program(p) => write!(f, "`{}`", p.cmd),
        }
    }
}

impl Program {
    fn timeout(&self, default_s: f64, at: &FieldPath) -> Result<Duration, ConfigError> {
        let s = self.timeout_s.unwrap_or(default_s);
        if !(s.is_finite() && s > 0.0 && s <= 86_400.0) {
            return Err(at
                .field("timeout_s")
                .error(s, "must be a number of seconds in (0, 86400]"));
        }
        if self.cmd.trim().is_empty() {
            return Err(at.field("cmd").error(format!("{:?}", self.cmd), "must not be empty"));
        }
        Ok(Duration::from_secs_f64(s))
    }

    /// The options of an expert program.
    fn expert_options(&self, at: &FieldPath) -> Result<ExternalExpertOptions, ConfigError> {
        Ok(ExternalExpertOptions {
            timeout: self.timeout(ExternalExpertOptions::default().timeout.as_secs_f64(), at)?,
            batch: self.batch.unwrap_or(false),
            encoding: self.encoding.unwrap_or_default(),
            send_obs: self.send_obs.unwrap_or(true),
        })
    }

    /// Refuses the expert-only fields in an env program.
    fn env_timeout(&self, at: &FieldPath) -> Result<Duration, ConfigError> {
        let expert_only = [
            ("batch", self.batch.is_some()),
            ("encoding", self.encoding.is_some()),
            ("send_obs", self.send_obs.is_some()),
        ];
        if let Some((field, _)) = expert_only.iter().find(|(_, given)| *given) {
            return Err(at.field(field).error(
                "(given)",
                "is an expert program's option; an env program chooses how it writes its replies",
            ));
        }
        self.timeout(ENV_TIMEOUT_S, at)
    }
}

/// Where a run's env comes from.
#[derive(Clone, Debug)]
enum EnvMaker {
    Task(&'static Task),
    Program { cmd: String, timeout: Duration },
}

/// Where a run's expert comes from.
#[derive(Clone, Debug)]
enum ExpertMaker {
    Task(&'static Task),
    Program {
        cmd: String,
        options: ExternalExpertOptions,
    },
}

/// A checked env and expert: builds fresh ones for each run.
#[derive(Clone, Debug)]
pub struct RunTask {
    env: EnvMaker,
    expert: ExpertMaker,
}

fn task_at(name: &str, at: &FieldPath) -> Result<&'static Task, ConfigError> {
    il_envs::task(name).map_err(|e| at.error(format!("{name:?}"), e.to_string()))
}

/// The registered task `name`, whose built-in expert is to label an env acting in `actions`, or
/// why it cannot (an unknown name, other actions).
pub fn built_in_expert_for(name: &str, actions: &Space) -> Result<&'static Task, String> {
    let task = il_envs::task(name).map_err(|e| e.to_string())?;
    let its = task.env().action_space().clone();
    if &its != actions {
        return Err(format!(
            "its built-in expert acts in {its:?}; the env's actions are {actions:?}"
        ));
    }
    Ok(task)
}

impl RunTask {
    /// Checks `env` (at `at.env`) and `expert` (at `at.expert`): task names must be registered,
    /// an external env must start and say hello, and an expert must act in the env's action
    /// space. Returns the task and one env built on the way, for the other checks to look at.
    pub fn check(env: &Source, expert: Option<&Source>, at: &FieldPath) -> Result<(RunTask, BoxedEnv), ConfigError> {
        let env_at = at.field("env");
        let (env_maker, built) = match env {
            Source::Task(name) => {
                let task = task_at(name, &env_at)?;
                (EnvMaker::Task(task), task.env())
            }
            Source::Program(p) => {
                let timeout = p.env_timeout(&env_at)?;
                let built = ExternalEnv::spawn(&p.cmd, timeout)
                    .map_err(|e| env_at.field("cmd").error(format!("{:?}", p.cmd), e.to_string()))?;
                let maker = EnvMaker::Program {
                    cmd: p.cmd.clone(),
                    timeout,
                };
                (maker, Box::new(built) as BoxedEnv)
            }
        };
        let expert_at = at.field("expert");
        let expert_maker = match (expert, &env_maker) {
            (None, EnvMaker::Task(task)) => ExpertMaker::Task(task),
            (None, EnvMaker::Program { .. }) => {
                return Err(expert_at.error(
                    "(none)",
                    "an external env has no built-in expert: give {\"cmd\": \"...\"} (a program speaking the \
                     expert protocol) or the name of a task whose built-in expert fits the env",
                ));
            }
            (Some(Source::Task(name)), _) => ExpertMaker::Task(
                built_in_expert_for(name, built.action_space())
                    .map_err(|why| expert_at.error(format!("{name:?}"), why))?,
            ),
            (Some(Source::Program(p)), _) => ExpertMaker::Program {
                options: p.expert_options(&expert_at)?,
                cmd: p.cmd.clone(),
            },
        };
        let task = RunTask {
            env: env_maker,
            expert: expert_maker,
        };
        Ok((task, built))
    }

    /// The revision of each registered task this run's env and expert come from (empty for
    /// external programs, whose changes this build cannot see).
    pub fn revisions(&self) -> BTreeMap<String, u32> {
        let env = match &self.env {
            EnvMaker::Task(task) => Some(*task),
            EnvMaker::Program { .. } => None,
        };
        let expert = match &self.expert {
            ExpertMaker::Task(task) => Some(*task),
            ExpertMaker::Program { .. } => None,
        };
        [env, expert]
            .into_iter()
            .flatten()
            .map(|task| (task.name().to_string(), task.revision()))
            .collect()
    }

    /// A fresh env (an external one is a new process).
    pub fn env(&self) -> anyhow::Result<BoxedEnv> {
        Ok(match &self.env {
            EnvMaker::Task(task) => task.env(),
            EnvMaker::Program { cmd, timeout } => Box::new(ExternalEnv::spawn(cmd, *timeout)?),
        })
    }

    /// A fresh expert (an external one is a new process).
    pub fn expert(&self) -> anyhow::Result<BoxedExpert> {
        Ok(match &self.expert {
            ExpertMaker::Task(task) => task.expert(),
            ExpertMaker::Program { cmd, options } => Box::new(ExternalExpert::spawn(cmd, options.clone())?),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn source(json: &str) -> Result<Source, String> {
        crate::files::from_value::<Source>(serde_json::from_str(json).unwrap()).map_err(|e| format!("{e:#}"))
    }

    fn check(env: &str, expert: Option<&str>) -> Result<RunTask, String> {
        let env = source(env).unwrap();
        let expert = expert.map(|e| source(e).unwrap());
        RunTask::check(&env, expert.as_ref(), &FieldPath::root())
            .map(|(t, _)| t)
            .map_err(|e| e.to_string())
    }

    #[test]
    fn a_source_is_a_task_name_or_a_program_and_writes_back_as_read() {
        assert_eq!(
            source(r#""lunar-lander""#).unwrap(),
            Source::Task("lunar-lander".into())
        );
        let p = source(r#"{"cmd": "python3 env.py", "timeout_s": 5}"#).unwrap();
        assert_eq!(
            p,
            Source::Program(Program {
                cmd: "python3 env.py".into(),
                timeout_s: Some(5.0),
                batch: None,
                encoding: None,
                send_obs: None,
            })
        );
        assert_eq!(
            serde_json::to_string(&p).unwrap(),
            r#"{"cmd":"python3 env.py","timeout_s":5.0}"#
        );
        assert_eq!(serde_json::to_string(&Source::Task("x".into())).unwrap(), r#""x""#);
        let e = source(r#"{"command": "x"}"#).unwrap_err();
        assert!(e.contains("unknown field `command`"), "{e}");
        let e = source("3").unwrap_err();
        assert!(e.contains("3 is neither a task name nor a program"), "{e}");
    }

    #[test]
    fn a_built_in_task_brings_its_expert_and_another_tasks_expert_must_fit_its_actions() {
        let t = check(r#""point-mass""#, None).unwrap();
        assert!(matches!(t.expert, ExpertMaker::Task(task) if task.name() == "point-mass"));
        let e = check(r#""point-mass""#, Some(r#""point-mass-continuous""#)).unwrap_err();
        assert!(
            e.contains("`expert` = \"point-mass-continuous\": its built-in expert acts in Box"),
            "{e}"
        );
        let e = check(r#""point-mass""#, Some(r#""nope""#)).unwrap_err();
        assert!(e.contains("`expert` = \"nope\""), "{e}");
        let e = check(r#""point-mass""#, Some(r#"{"cmd": "x", "timeout_s": 0}"#)).unwrap_err();
        assert!(e.contains("`expert.timeout_s` = 0"), "{e}");
        let e = check(r#""point-mass""#, Some(r#"{"cmd": " "}"#)).unwrap_err();
        assert!(e.contains("`expert.cmd` = \" \": must not be empty"), "{e}");
        let t = check(
            r#""point-mass""#,
            Some(r#"{"cmd": "x", "batch": true, "encoding": "compact", "send_obs": false, "timeout_s": 2}"#),
        )
        .unwrap();
        let ExpertMaker::Program { options, .. } = t.expert else {
            panic!("{:?}", t.expert)
        };
        assert_eq!(
            options,
            ExternalExpertOptions {
                timeout: Duration::from_secs(2),
                batch: true,
                encoding: Encoding::Compact,
                send_obs: false
            }
        );
        let e = source(r#"{"cmd": "x", "encoding": "base64"}"#).unwrap_err();
        assert!(
            e.contains("unknown variant `base64`, expected `lists` or `compact`"),
            "{e}"
        );
    }

    #[test]
    fn an_external_env_says_hello_at_the_check_and_needs_an_expert() {
        let hello = r#"echo '{"protocol": 1, "observation_space": {"shape": [4], "low": [0, 0, 0, 0], "high": [1, 1, 1, 1]}, "action_space": {"n": 4}}'; cat > /dev/null"#;
        let env = serde_json::json!({ "cmd": hello }).to_string();
        let e = check(&env, None).unwrap_err();
        assert!(
            e.contains("`expert` = (none): an external env has no built-in expert"),
            "{e}"
        );
        let t = check(&env, Some(r#""point-mass""#)).unwrap();
        assert!(matches!(t.env, EnvMaker::Program { .. }));
        let hello_with = |field: &str| {
            let mut program = serde_json::json!({ "cmd": hello });
            program[field] = serde_json::json!(true);
            program.to_string()
        };
        let e = check(&hello_with("batch"), Some(r#""point-mass""#)).unwrap_err();
        assert!(
            e.contains("`env.batch` = (given): is an expert program's option"),
            "{e}"
        );
        let e = check(&env, Some(r#""point-mass-continuous""#)).unwrap_err();
        assert!(e.contains("the env's actions are Discrete { n: 4 }"), "{e}");
        let e = check(r#"{"cmd": "echo '{}'"}"#, Some(r#""point-mass""#)).unwrap_err();
        assert!(
            e.contains("`env.cmd` = \"echo '{}'\": env `echo '{}'` began with `{}`"),
            "{e}"
        );
    }
}
