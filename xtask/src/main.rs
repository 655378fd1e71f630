//! `cargo xtask`: the qe-dagger orchestrator (experiments, evaluations, benches), after matklad's
//! cargo-xtask pattern. Each subcommand lives in its own module with an `Args` struct and a `run`;
//! ARCHITECTURE.md maps the other modules.

mod bench_env;
mod bench_memory;
mod check_env;
mod checkpoint;
mod compare;
mod curves;
mod deviations;
mod eval;
mod experiment;
mod expert_eval;
mod experts;
mod export;
mod export_csv;
mod files;
mod human_expert;
mod plan;
mod plot;
mod profile;
mod queries;
mod render;
mod report;
mod reproduce;
mod results;
mod runner;
mod stats;
mod workers;

use std::path::PathBuf;

use clap::{Parser, Subcommand};

/// mimalloc keeps the memory burn frees for the next operation, where glibc's malloc hands the
/// large tensor buffers back to the kernel and faults them in again (the root `Cargo.toml`).
#[global_allocator]
static ALLOCATOR: mimalloc::MiMalloc = mimalloc::MiMalloc;

/// The qe-dagger orchestrator.
#[derive(Debug, Parser)]
#[command(name = "cargo xtask", bin_name = "cargo xtask", version, about)]
struct Cli {
    #[command(subcommand)]
    command: Cmd,
}

/// One variant per subcommand; add a module and a line here for a new one.
#[derive(Debug, Subcommand)]
enum Cmd {
    /// Run an expert (built-in or external) for N episodes and summarise its returns.
    ExpertEval(expert_eval::Args),
    /// Run a trained learner (a run folder's, or a saved one) for N episodes and summarise its
    /// returns, on the same seeds as expert-eval.
    Eval(eval::Args),
    /// Be the expert as a person: answer the expert protocol's queries at the terminal, each
    /// state drawn as a PNG, every answer cached so a rerun asks nothing twice.
    HumanExpert(human_expert::Args),
    /// Check an env (registered or external) as the loop relies on it: spaces, bounds, seeding
    /// bit for bit, episode ends.
    CheckEnv(check_env::Args),
    /// Measure single-thread environment throughput (steps and resets).
    BenchEnv(bench_env::Args),
    /// Measure the memory a labelled set takes per 10,000 labels for each env.
    BenchMemory(bench_memory::Args),
    /// Draw one episode of any env (its expert, an external one, or a learner playing) into an
    /// animated GIF or a PNG contact sheet.
    Render(render::Args),
    /// Run one experiment config for one seed into a folder (rerunning resumes it).
    Run(runner::Args),
    /// Time one run phase by phase (env steps, actions, committee, selection, labels, training,
    /// evaluation) and print the table and JSON.
    Profile(profile::Args),
    /// Write every record of a results folder (or of one run) as one CSV table, with each run's
    /// figure, method and seed on its rows.
    ExportCsv(export_csv::Args),
    /// Run the thesis's experiments and generate docs/REPRODUCTION.md and docs/figures/.
    ReproduceFigures(reproduce::Args),
}

fn main() -> std::process::ExitCode {
    match try_main() {
        Ok(()) => std::process::ExitCode::SUCCESS,
        Err(e) => {
            // One line, whatever the error, and no backtrace even with RUST_BACKTRACE set.
            eprintln!("error: {}", error_line(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

/// An error and its causes as one line. A cause whose message its wrapper already quotes (il-core's
/// errors say "environment failed during ...: <the env's error>" and also expose that error as
/// their source) is not repeated.
pub fn error_line(e: &anyhow::Error) -> String {
    let mut out = String::new();
    for cause in e.chain() {
        let message = cause.to_string();
        if out.contains(&message) {
            continue;
        }
        if !out.is_empty() {
            out.push_str(": ");
        }
        out.push_str(&message);
    }
    out.replace('\n', " ")
}

fn try_main() -> anyhow::Result<()> {
    match Cli::parse().command {
        Cmd::ExpertEval(args) => expert_eval::run(args),
        Cmd::Eval(args) => eval::run(args),
        Cmd::CheckEnv(args) => check_env::run(args),
        Cmd::HumanExpert(args) => human_expert::run(args),
        Cmd::BenchEnv(args) => bench_env::run(args),
        Cmd::BenchMemory(args) => bench_memory::run(args),
        Cmd::Render(args) => render::run(args),
        Cmd::Run(args) => runner::run_cli(args),
        Cmd::Profile(args) => profile::run(args),
        Cmd::ExportCsv(args) => export_csv::run(args),
        Cmd::ReproduceFigures(args) => reproduce::run(args),
    }
}

/// The workspace root, wherever the command is run from.
pub fn project_root() -> PathBuf {
    std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
        .parent()
        .expect("xtask lives one level below the workspace root")
        .to_path_buf()
}

/// The commit the code ran at, `-dirty` when tracked files outside `docs/` (which the report
/// rewrites) and `results/` (which the runs write) have changes.
pub fn commit() -> String {
    commit_at(&project_root())
}

/// [`commit`] of the git work tree at `root`.
fn commit_at(root: &std::path::Path) -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(root)
            .output()
            .ok()
            .filter(|o| o.status.success())
            .map(|o| String::from_utf8_lossy(&o.stdout).trim().to_string())
    };
    let Some(hash) = git(&["rev-parse", "--short", "HEAD"]) else {
        return "unknown".into();
    };
    match git(&[
        "status",
        "--porcelain",
        "--untracked-files=no",
        "--",
        ".",
        ":(exclude)docs",
        ":(exclude)results",
    ]) {
        Some(changes) if changes.is_empty() => hash,
        _ => format!("{hash}-dirty"),
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn the_commit_is_dirty_for_changed_code_and_not_for_changed_results_or_docs() {
        let root = std::env::temp_dir().join(format!("qe-xtask-commit-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&root);
        let git = |args: &[&str]| {
            let out = std::process::Command::new("git")
                .args(args)
                .current_dir(&root)
                .output()
                .expect("git runs");
            assert!(
                out.status.success(),
                "git {args:?}: {}",
                String::from_utf8_lossy(&out.stderr)
            );
            String::from_utf8_lossy(&out.stdout).trim().to_string()
        };
        for dir in ["results/runs", "docs", "crates"] {
            std::fs::create_dir_all(root.join(dir)).unwrap();
        }
        let write = |file: &str, text: &str| std::fs::write(root.join(file), text).unwrap();
        write("results/runs/records.jsonl", "{}\n");
        write("docs/REPORT.md", "report\n");
        write("crates/lib.rs", "// code\n");
        git(&["init", "-q"]);
        git(&["add", "."]);
        git(&["-c", "user.name=t", "-c", "user.email=t@t", "commit", "-qm", "c"]);
        let hash = git(&["rev-parse", "--short", "HEAD"]);
        assert_eq!(super::commit_at(&root), hash);
        // A run's records and a regenerated report are outputs, not code.
        write("results/runs/records.jsonl", "{}\n{}\n");
        write("docs/REPORT.md", "report, regenerated\n");
        std::fs::remove_file(root.join("results/runs/records.jsonl")).unwrap();
        assert_eq!(super::commit_at(&root), hash);
        write("crates/lib.rs", "// code, changed\n");
        assert_eq!(super::commit_at(&root), format!("{hash}-dirty"));
        std::fs::remove_dir_all(&root).unwrap();
    }

    #[test]
    fn an_error_line_says_each_cause_once() {
        let env = il_core::EnvError::Other("env `x` exited (exit status: 1)".into());
        let e = anyhow::Error::new(il_core::LoopError::Env {
            context: "iteration 3, step 7".into(),
            source: env,
        })
        .context("run results/a");
        assert_eq!(
            super::error_line(&e),
            "run results/a: environment failed during iteration 3, step 7: env `x` exited (exit status: 1)"
        );
        let plain = anyhow::anyhow!("outer").context("a\nb");
        assert_eq!(super::error_line(&plain), "a b: outer");
    }
}
