//! `cargo xtask human-expert`: a person as the expert. It speaks the expert protocol on stdin
//! and stdout, so a run names it as `"expert": {"cmd": "cargo xtask human-expert --env
//! lunar-lander --cache answers.jsonl", "timeout_s": 86400}`; it draws each queried state as a
//! PNG, asks the person on the terminal or on a local web page (`--web`) with the action
//! choices, a batch of states at once where the run sends batches, and keeps every answer in its
//! cache, so that a labelling run interrupted and rerun asks nothing twice.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use il_core::{Action, Observation, Space};
use il_experts::ReceivedQuery;
use serde_json::Value;

use crate::files::append;

mod web;

/// Arguments of `human-expert`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The registered env the run uses: what its observations look like and its actions mean.
    #[arg(long)]
    pub env: String,
    /// The answers so far, one JSON line each (`{"query": <the state's query line>, "action":
    /// ...}`); created if absent, appended to after every answer.
    #[arg(long)]
    pub cache: PathBuf,
    /// Where the pictures of the queried states go (default: `pictures/` beside the cache).
    #[arg(long)]
    pub pictures: Option<PathBuf>,
    /// Where the person types the answers.
    #[arg(long, default_value = "/dev/tty")]
    pub answers: PathBuf,
    /// Where the questions are shown (and, with `--web`, the page's address).
    #[arg(long, default_value = "/dev/tty")]
    pub prompts: PathBuf,
    /// Ask on a web page served at this address (`127.0.0.1:8765`; port 0 takes a free one)
    /// instead of the terminal: the states to label with their pictures and a button per
    /// action. The address is written to the prompts and to stderr.
    #[arg(long)]
    pub web: Option<String>,
}

/// The answers of earlier sessions, by the state's canonical query line.
fn read_cache(path: &Path) -> anyhow::Result<HashMap<String, Action>> {
    let mut out = HashMap::new();
    let Ok(text) = std::fs::read_to_string(path) else {
        return Ok(out);
    };
    for (i, line) in text.lines().enumerate() {
        // A line cut short by a kill is the last one; it is asked again.
        let Ok(v) = serde_json::from_str::<Value>(line) else {
            continue;
        };
        let (Some(query), Some(action)) = (v["query"].as_str(), v.get("action")) else {
            bail!("{} line {}: not an answer line: {line}", path.display(), i + 1);
        };
        // Keyed by the values, however the query was written when it was answered.
        let key = match ReceivedQuery::parse(query) {
            Ok(q) if q.states.len() == 1 => q.states[0].canonical_line(),
            _ => query.to_string(),
        };
        out.insert(key, serde_json::from_value(action.clone())?);
    }
    Ok(out)
}

/// The person's answer `text` as an action of `space`: an index or an action's name for a
/// discrete space, numbers separated by spaces or commas for a box.
fn parse_answer(text: &str, space: &Space, names: Option<&[&str]>) -> Result<Action, String> {
    let text = text.trim();
    let action = match space {
        Space::Discrete { .. } => match text.parse::<usize>() {
            Ok(i) => Action::Discrete(i),
            Err(_) => match names.and_then(|n| n.iter().position(|a| a.eq_ignore_ascii_case(text))) {
                Some(i) => Action::Discrete(i),
                None => return Err(format!("`{text}` is neither an action's number nor its name")),
            },
        },
        Space::Box { .. } => Action::Continuous(
            text.split([' ', ','])
                .filter(|s| !s.is_empty())
                .map(|s| s.parse::<f32>().map_err(|_| format!("`{s}` is not a number")))
                .collect::<Result<_, _>>()?,
        ),
    };
    space.check_action(&action).map_err(|e| e.to_string())?;
    Ok(action)
}

/// The choices, as the person reads them.
fn choices(space: &Space, names: Option<&[&str]>) -> String {
    match (space, names) {
        (Space::Discrete { .. }, Some(names)) => names
            .iter()
            .enumerate()
            .map(|(i, n)| format!("{i} {n}"))
            .collect::<Vec<_>>()
            .join(", "),
        (Space::Discrete { n }, None) => format!("a number in 0..{n}"),
        (Space::Box { low, high, .. }, _) => format!("{} numbers, within {:?} to {:?}", low.len(), low, high),
    }
}

/// What the person is asked about: the env's actions, and how a state is drawn.
struct Task {
    env: String,
    space: Space,
    names: Option<&'static [&'static str]>,
    obs_shape: Vec<usize>,
    pictures: PathBuf,
}

/// One state put to the person.
pub(crate) struct Asked {
    /// Its number, counting every state asked in this cache (`query-N.png`).
    n: usize,
    /// Its picture, if the env draws its observations.
    picture: Option<PathBuf>,
    /// Its values, shown where there is no picture.
    values: Vec<f32>,
}

impl Asked {
    /// Where the state is shown, for the terminal.
    fn shown(&self) -> String {
        match &self.picture {
            Some(path) => format!("the state is drawn in {}", path.display()),
            None => format!("the state: {:?}", self.values),
        }
    }
}

impl Task {
    /// Draws the state the learner saw (Invaders' pixels, where the expert's view is the game
    /// state), or the expert's view when the run sends only that.
    fn ask(&self, n: usize, values: Vec<f32>) -> anyhow::Result<Asked> {
        let frame = Observation::new(values.clone(), self.obs_shape.clone())
            .ok()
            .and_then(|o| il_envs::draw_observation(&self.env, &o));
        let picture = match frame {
            Some(frame) => {
                let path = self.pictures.join(format!("query-{n}.png"));
                let file = std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?;
                crate::render::write_png(std::io::BufWriter::new(file), &[frame])?;
                Some(path)
            }
            None => None,
        };
        Ok(Asked { n, picture, values })
    }
}

/// The person, wherever they answer.
trait Person {
    /// Asks every state of `asked` and calls `answered(k, action)` for each answer (of state
    /// `asked[k]`) as it comes, checked against the action space, until all are answered.
    fn answer(
        &mut self,
        task: &Task,
        asked: &[Asked],
        answered: &mut dyn FnMut(usize, Action) -> anyhow::Result<()>,
    ) -> anyhow::Result<()>;
}

/// A person at a terminal (or the files given for it).
struct Terminal {
    answers_path: PathBuf,
    prompts_path: PathBuf,
    answers: Option<Box<dyn BufRead>>,
    prompts: Option<std::fs::File>,
}

impl Terminal {
    fn new(answers_path: PathBuf, prompts_path: PathBuf) -> Self {
        Terminal {
            answers_path,
            prompts_path,
            answers: None,
            prompts: None,
        }
    }

    /// The files, opened when first needed, so a run whose every answer is cached needs none.
    fn open(&mut self) -> anyhow::Result<(&mut std::fs::File, &mut Box<dyn BufRead>)> {
        if self.prompts.is_none() {
            let f = std::fs::OpenOptions::new()
                .append(true)
                .open(&self.prompts_path)
                .with_context(|| format!("cannot open {} for the questions", self.prompts_path.display()))?;
            self.prompts = Some(f);
        }
        if self.answers.is_none() {
            let f = std::fs::File::open(&self.answers_path)
                .with_context(|| format!("cannot open {} for the answers", self.answers_path.display()))?;
            self.answers = Some(Box::new(BufReader::new(f)));
        }
        match (&mut self.prompts, &mut self.answers) {
            (Some(p), Some(a)) => Ok((p, a)),
            _ => unreachable!("both opened above"),
        }
    }
}

impl Person for Terminal {
    fn answer(
        &mut self,
        task: &Task,
        asked: &[Asked],
        answered: &mut dyn FnMut(usize, Action) -> anyhow::Result<()>,
    ) -> anyhow::Result<()> {
        let answers_path = self.answers_path.display().to_string();
        let (prompts, answers) = self.open()?;
        if let [first, .., last] = asked {
            writeln!(
                prompts,
                "{} states to label, queries {} to {}:",
                asked.len(),
                first.n,
                last.n
            )?;
        }
        for (k, a) in asked.iter().enumerate() {
            let action = loop {
                write!(
                    prompts,
                    "query {}: {}\nyour action ({}): ",
                    a.n,
                    a.shown(),
                    choices(&task.space, task.names)
                )?;
                prompts.flush()?;
                let mut text = String::new();
                if answers.read_line(&mut text)? == 0 {
                    bail!("no more answers in {answers_path} (query {} is unanswered)", a.n);
                }
                match parse_answer(&text, &task.space, task.names) {
                    Ok(action) => break action,
                    Err(why) => writeln!(prompts, "{why}; again")?,
                }
            };
            answered(k, action)?;
        }
        Ok(())
    }
}

/// Runs `human-expert`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let env = il_envs::task(&args.env)?.env();
    let Space::Box { shape, .. } = env.observation_space() else {
        bail!("environment {} has a discrete observation space", args.env)
    };
    let pictures = args
        .pictures
        .clone()
        .unwrap_or_else(|| args.cache.parent().unwrap_or(Path::new(".")).join("pictures"));
    std::fs::create_dir_all(&pictures).with_context(|| format!("cannot create {}", pictures.display()))?;
    let task = Task {
        space: env.action_space().clone(),
        names: il_envs::action_names(&args.env),
        obs_shape: shape.clone(),
        env: args.env.clone(),
        pictures,
    };
    let mut person: Box<dyn Person> = match &args.web {
        Some(address) => Box::new(web::Page::serve(address, &args.prompts, &task)?),
        None => Box::new(Terminal::new(args.answers.clone(), args.prompts.clone())),
    };
    let mut cache = read_cache(&args.cache)?;
    let mut cache_file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&args.cache)
        .with_context(|| format!("cannot open {}", args.cache.display()))?;
    let stdout = std::io::stdout();
    for line in std::io::stdin().lock().lines() {
        let line = line.context("cannot read a query")?;
        let query = ReceivedQuery::parse(line.trim()).map_err(|why| anyhow::anyhow!("not a query ({why}): {line}"))?;
        let keys: Vec<String> = query.states.iter().map(|s| s.canonical_line()).collect();
        // The states not answered before, each once (a batch may hold a state twice).
        let mut new_keys: Vec<&String> = Vec::new();
        let mut asked = Vec::new();
        for (key, state) in keys.iter().zip(&query.states) {
            if cache.contains_key(key) || new_keys.contains(&key) {
                continue;
            }
            let values = state.obs.clone().unwrap_or_else(|| state.expert_obs.clone());
            asked.push(task.ask(cache.len() + asked.len() + 1, values)?);
            new_keys.push(key);
        }
        if !asked.is_empty() {
            person.answer(&task, &asked, &mut |k, action| {
                let entry = serde_json::json!({"query": new_keys[k], "action": action});
                append(&mut cache_file, &args.cache, format!("{entry}\n").as_bytes())?;
                cache_file.sync_data()?;
                cache.insert(new_keys[k].clone(), action);
                Ok(())
            })?;
        }
        let actions: Vec<Action> = keys.iter().map(|k| cache[k].clone()).collect();
        let mut out = stdout.lock();
        writeln!(out, "{}", query.answer_line(&actions))?;
        out.flush()?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn answers_are_numbers_or_names_and_must_fit_the_space() {
        let d = Space::discrete(4).unwrap();
        let names: &[&str] = &["nothing", "left engine", "main engine", "right engine"];
        assert_eq!(parse_answer(" 2\n", &d, Some(names)), Ok(Action::Discrete(2)));
        assert_eq!(parse_answer("Main Engine", &d, Some(names)), Ok(Action::Discrete(2)));
        assert!(parse_answer("4", &d, Some(names)).unwrap_err().contains("not in 0..4"));
        assert!(parse_answer("up", &d, None).unwrap_err().contains("neither"));
        let b = Space::bounded(vec![-1.0; 2], vec![1.0; 2]).unwrap();
        assert_eq!(
            parse_answer("0.5, -1", &b, None),
            Ok(Action::Continuous(vec![0.5, -1.0]))
        );
        assert!(parse_answer("0.5 2", &b, None).unwrap_err().contains("outside"));
        assert!(parse_answer("0.5", &b, None).unwrap_err().contains("has 1 values"));
        assert!(choices(&d, Some(names)).starts_with("0 nothing, 1 left engine"));
    }
}
