//! `cargo xtask human-expert`: a person as the expert. It speaks the expert protocol on stdin
//! and stdout, so a run names it as `"expert": {"cmd": "cargo xtask human-expert --env
//! lunar-lander --cache answers.jsonl", "timeout_s": 86400}`; it draws each queried state as a
//! PNG, asks the person on the terminal with the action choices, and keeps every answer in its
//! cache, so that a labelling run interrupted and rerun asks nothing twice.

use std::collections::HashMap;
use std::io::{BufRead, BufReader, Write};
use std::path::{Path, PathBuf};

use anyhow::{Context, bail};
use il_core::{Action, Observation, Space};
use serde_json::Value;

use crate::files::append;

/// Arguments of `human-expert`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// The registered env the run uses: what its observations look like and its actions mean.
    #[arg(long)]
    pub env: String,
    /// The answers so far, one JSON line each (`{"query": <the query line>, "action": ...}`);
    /// created if absent, appended to after every answer.
    #[arg(long)]
    pub cache: PathBuf,
    /// Where the pictures of the queried states go (default: `pictures/` beside the cache).
    #[arg(long)]
    pub pictures: Option<PathBuf>,
    /// Where the person types the answers.
    #[arg(long, default_value = "/dev/tty")]
    pub answers: PathBuf,
    /// Where the questions are shown.
    #[arg(long, default_value = "/dev/tty")]
    pub prompts: PathBuf,
}

/// The answers of earlier sessions, by query line.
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
        out.insert(query.to_string(), serde_json::from_value(action.clone())?);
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

/// Runs `human-expert`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let task = il_envs::task(&args.env)?;
    let env = task.env();
    let (space, obs_space) = (env.action_space().clone(), env.observation_space().clone());
    let Space::Box { shape, .. } = &obs_space else {
        bail!("environment {} has a discrete observation space", args.env)
    };
    let names = il_envs::action_names(&args.env);
    let pictures = args
        .pictures
        .clone()
        .unwrap_or_else(|| args.cache.parent().unwrap_or(Path::new(".")).join("pictures"));
    std::fs::create_dir_all(&pictures).with_context(|| format!("cannot create {}", pictures.display()))?;
    let mut cache = read_cache(&args.cache)?;
    let mut cache_file = std::fs::OpenOptions::new()
        .create(true)
        .append(true)
        .open(&args.cache)
        .with_context(|| format!("cannot open {}", args.cache.display()))?;
    let mut answers: Option<Box<dyn BufRead>> = None;
    let mut prompts: Option<std::fs::File> = None;
    let stdout = std::io::stdout();
    for line in std::io::stdin().lock().lines() {
        let line = line.context("cannot read a query")?;
        let query = line.trim().to_string();
        let action = match cache.get(&query) {
            Some(a) => a.clone(),
            None => {
                let v: Value = serde_json::from_str(&query).with_context(|| format!("not a query: {query}"))?;
                // What the learner saw: Invaders' pixels, where the expert's view is the game state.
                let values: Vec<f32> = serde_json::from_value(v["obs"].clone())
                    .with_context(|| format!("a query without `obs`: {query}"))?;
                let n = cache.len() + 1;
                let shown = match Observation::new(values.clone(), shape.clone())
                    .ok()
                    .and_then(|o| il_envs::draw_observation(&args.env, &o))
                {
                    Some(frame) => {
                        let path = pictures.join(format!("query-{n}.png"));
                        let file =
                            std::fs::File::create(&path).with_context(|| format!("cannot write {}", path.display()))?;
                        crate::render::write_png(std::io::BufWriter::new(file), &[frame])?;
                        format!("the state is drawn in {}", path.display())
                    }
                    None => format!("the state: {values:?}"),
                };
                let prompts = match &mut prompts {
                    Some(p) => p,
                    None => prompts.insert(
                        std::fs::OpenOptions::new()
                            .append(true)
                            .open(&args.prompts)
                            .with_context(|| format!("cannot open {} for the questions", args.prompts.display()))?,
                    ),
                };
                let answers = match &mut answers {
                    Some(a) => a,
                    None => answers.insert(Box::new(BufReader::new(
                        std::fs::File::open(&args.answers)
                            .with_context(|| format!("cannot open {} for the answers", args.answers.display()))?,
                    ))),
                };
                let action = loop {
                    write!(
                        prompts,
                        "query {n}: {shown}\nyour action ({}): ",
                        choices(&space, names)
                    )?;
                    prompts.flush()?;
                    let mut text = String::new();
                    if answers.read_line(&mut text)? == 0 {
                        bail!(
                            "no more answers in {} (query {n} is unanswered)",
                            args.answers.display()
                        );
                    }
                    match parse_answer(&text, &space, names) {
                        Ok(a) => break a,
                        Err(why) => writeln!(prompts, "{why}; again")?,
                    }
                };
                let entry = serde_json::json!({"query": query, "action": action});
                append(&mut cache_file, &args.cache, format!("{entry}\n").as_bytes())?;
                cache_file.sync_data()?;
                cache.insert(query, action.clone());
                action
            }
        };
        let mut out = stdout.lock();
        writeln!(out, "{}", serde_json::json!({ "action": action }))?;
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
