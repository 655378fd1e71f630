//! `cargo xtask export-csv`: every record of a results folder (or of one run folder) as one CSV
//! table with the run's figure, method and seed on each row, for pandas, R or a spreadsheet.

use std::path::{Path, PathBuf};

use anyhow::{Context, bail};

use crate::files::write_atomically;
use crate::results::RunDir;

/// The record fields, in the CSV's column order (after `figure`, `method`, `seed`).
/// `dropout_rates` is written as its JSON array, quoted (empty for a learner without learned rates).
const FIELDS: [&str; 16] = [
    "iteration",
    "total_queries",
    "queries",
    "labelled",
    "beta",
    "budget",
    "train_return",
    "train_steps",
    "train_success",
    "eval_mean_return",
    "eval_success_rate",
    "eval_mean_length",
    "mean_utility",
    "train_loss",
    "dropout_rates",
    "wall_seconds",
];

/// Arguments of `export-csv`.
#[derive(Debug, clap::Args)]
pub struct Args {
    /// A results folder (`results/thesis`, say: every run under its `runs/`) or one run folder.
    #[arg(long)]
    pub results: PathBuf,
    /// The CSV file to write; `-` (the default) writes to stdout.
    #[arg(long, default_value = "-")]
    pub out: PathBuf,
}

/// One run folder with its figure, method and seed (empty where the folder is not in a results
/// layout).
struct RunRef {
    figure: String,
    method: String,
    seed: String,
    dir: PathBuf,
}

fn sorted_dirs(dir: &Path) -> anyhow::Result<Vec<PathBuf>> {
    let mut out: Vec<PathBuf> = std::fs::read_dir(dir)
        .with_context(|| format!("cannot read {}", dir.display()))?
        .filter_map(|e| e.ok().map(|e| e.path()))
        .filter(|p| p.is_dir())
        .collect();
    out.sort();
    Ok(out)
}

fn name(p: &Path) -> String {
    p.file_name()
        .map(|n| n.to_string_lossy().to_string())
        .unwrap_or_default()
}

/// The run folders under `root`: `root` itself if it holds records, else `runs/<figure>/<method>/seed-<s>`.
fn run_folders(root: &Path) -> anyhow::Result<Vec<RunRef>> {
    if RunDir::new(root.to_path_buf()).records_path().exists() {
        return Ok(vec![RunRef {
            figure: String::new(),
            method: String::new(),
            seed: String::new(),
            dir: root.to_path_buf(),
        }]);
    }
    let runs = root.join("runs");
    if !runs.is_dir() {
        bail!(
            "{} is neither a run folder (no records.jsonl) nor a results folder (no runs/)",
            root.display()
        );
    }
    let mut out = Vec::new();
    for figure in sorted_dirs(&runs)? {
        for method in sorted_dirs(&figure)? {
            for seed in sorted_dirs(&method)? {
                let Some(s) = name(&seed).strip_prefix("seed-").map(str::to_string) else {
                    continue;
                };
                out.push(RunRef {
                    figure: name(&figure),
                    method: name(&method),
                    seed: s,
                    dir: seed,
                });
            }
        }
    }
    Ok(out)
}

/// A CSV field: quoted when it holds a comma, a quote or a line break.
fn field(s: &str) -> String {
    if s.contains([',', '"', '\n', '\r']) {
        format!("\"{}\"", s.replace('"', "\"\""))
    } else {
        s.to_string()
    }
}

/// The table: a header, then one row per record of every run, in folder order.
fn table(root: &Path) -> anyhow::Result<String> {
    let mut out = format!("figure,method,seed,{}\n", FIELDS.join(","));
    for run in run_folders(root)? {
        let dir = RunDir::new(run.dir.clone());
        if !dir.records_path().exists() {
            continue; // a run that has not written a record yet
        }
        for r in dir.records()? {
            let value = serde_json::to_value(&r)?;
            let cells: Vec<String> = FIELDS
                .iter()
                .map(|f| match &value[*f] {
                    serde_json::Value::Null => String::new(),
                    v => field(&v.to_string()),
                })
                .collect();
            out.push_str(&format!(
                "{},{},{},{}\n",
                field(&run.figure),
                field(&run.method),
                field(&run.seed),
                cells.join(",")
            ));
        }
    }
    Ok(out)
}

/// Runs `export-csv`.
pub fn run(args: Args) -> anyhow::Result<()> {
    let text = table(&args.results)?;
    if args.out == Path::new("-") {
        print!("{text}");
    } else {
        write_atomically(&args.out, text.as_bytes())?;
        eprintln!("wrote {} ({} rows)", args.out.display(), text.lines().count() - 1);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use il_core::IterationRecord;

    use super::*;

    #[test]
    fn the_columns_are_every_record_field() {
        let r = IterationRecord {
            iteration: 1,
            total_queries: 2,
            queries: 2,
            labelled: 2,
            beta: 0.0,
            budget: 2,
            train_return: 1.5,
            train_steps: 9,
            train_success: None,
            eval_mean_return: Some(3.0),
            eval_success_rate: None,
            eval_mean_length: Some(4.0),
            mean_utility: None,
            train_loss: Some(0.5),
            dropout_rates: vec![0.1, 0.05],
            wall_seconds: 0.25,
        };
        let value = serde_json::to_value(&r).unwrap();
        let mut keys: Vec<&str> = value.as_object().unwrap().keys().map(String::as_str).collect();
        let mut fields = FIELDS.to_vec();
        keys.sort_unstable();
        fields.sort_unstable();
        assert_eq!(keys, fields);
    }

    #[test]
    fn a_results_folder_is_one_table_with_the_run_on_every_row() {
        let root = std::env::temp_dir().join(format!("qe-xtask-csv-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let line = r#"{"iteration":1,"total_queries":3,"queries":3,"labelled":3,"beta":0.0,"budget":1,"train_return":-5.5,"train_steps":70,"train_success":null,"eval_mean_return":12.25,"eval_success_rate":null,"eval_mean_length":80.0,"mean_utility":null,"train_loss":0.75,"wall_seconds":0.5}"#;
        // The concrete learner's line also carries its learned rates.
        let concrete = line.replace(r#""wall_seconds""#, r#""dropout_rates":[0.1,0.05],"wall_seconds""#);
        for (method, seed, line) in [("uniform", 0, &concrete), ("qbc, density", 1, &line.to_string())] {
            let dir = root
                .join("runs")
                .join("lunar-lander")
                .join(method)
                .join(format!("seed-{seed}"));
            std::fs::create_dir_all(&dir).unwrap();
            std::fs::write(dir.join("records.jsonl"), format!("{line}\n{line}\n")).unwrap();
        }
        let t = table(&root).unwrap();
        let rows: Vec<&str> = t.lines().collect();
        assert_eq!(rows.len(), 5, "{t}");
        assert!(rows[0].starts_with("figure,method,seed,iteration,total_queries,"));
        assert!(
            rows[1].starts_with("lunar-lander,\"qbc, density\",1,1,3,3,3,0.0,1,-5.5,70,,12.25,,80.0,,0.75,,0.5"),
            "{}",
            rows[1]
        );
        assert!(rows[3].starts_with("lunar-lander,uniform,0,"));
        assert!(rows[3].ends_with(r#",0.75,"[0.1,0.05]",0.5"#), "{}", rows[3]);
        let one = table(&root.join("runs/lunar-lander/uniform/seed-0")).unwrap();
        assert_eq!(one.lines().count(), 3);
        assert!(one.lines().nth(1).unwrap().starts_with(",,,1,3"));
        assert!(
            table(&root.join("runs"))
                .unwrap_err()
                .to_string()
                .contains("neither a run folder")
        );
        std::fs::remove_dir_all(&root).unwrap();
    }
}
