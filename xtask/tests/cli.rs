//! The `cargo xtask` command line as a user meets it: the quick reproduction end to end, reruns
//! that skip finished work, and bad input that fails with one clear line and touches nothing.

use std::path::{Path, PathBuf};
use std::process::{Command, Output};

fn xtask(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_xtask"))
        .args(args)
        .output()
        .expect("the xtask binary runs")
}

fn temp_dir(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("qe-xtask-cli-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).to_string()
}

fn records(dir: &Path) -> String {
    std::fs::read_to_string(dir.join("runs/lunar-lander/uniform/seed-0/records.jsonl")).unwrap()
}

/// The last line of `records.jsonl` with `field` set, as a number.
fn last_value(records: &str, field: &str) -> f64 {
    records
        .lines()
        .filter_map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap()[field].as_f64())
        .last()
        .unwrap_or_else(|| panic!("no record has `{field}`"))
}

/// The report's "Where each method ended" row of each method equals what its runs' records say:
/// the mean over seeds of the last record's query count and of the last evaluated return,
/// recomputed here from `records.jsonl` rather than from the report's own summaries.
fn report_numbers_match_the_records(report: &str, out: &Path) {
    let figure_runs = out.join("runs/lunar-lander");
    let mut methods = 0;
    for method in std::fs::read_dir(&figure_runs).unwrap() {
        let method = method.unwrap().path();
        let name = method.file_name().unwrap().to_str().unwrap().to_string();
        let file = Path::new(env!("CARGO_MANIFEST_DIR")).join(format!("../data/experiments/lunar-lander/{name}.json"));
        let declared: serde_json::Value = serde_json::from_str(&std::fs::read_to_string(file).unwrap()).unwrap();
        let label = declared["label"].as_str().unwrap();
        let (mut queries, mut returns) = (Vec::new(), Vec::new());
        for seed in std::fs::read_dir(&method).unwrap() {
            let records = std::fs::read_to_string(seed.unwrap().path().join("records.jsonl")).unwrap();
            queries.push(last_value(&records, "total_queries"));
            returns.push(last_value(&records, "eval_mean_return"));
        }
        let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
        let row = format!("| {label} | {:.0} | {:.1}", mean(&queries), mean(&returns));
        assert!(
            report.lines().any(|l| l.starts_with(&row)),
            "no row `{row}...` in the report's endings table:\n{report}"
        );
        methods += 1;
    }
    assert!(methods >= 2, "the quick LunarLander figure runs several methods");
    for panel in ["reward", "reward-zoom"] {
        let svg = std::fs::read_to_string(out.join(format!("figures/lunar-lander-{panel}.svg"))).unwrap();
        // One mean curve per method, each drawn as a polyline with several points.
        let curves = svg
            .split("<polyline")
            .skip(1)
            .filter(|p| {
                p.split("points=\"")
                    .nth(1)
                    .is_some_and(|pts| pts.split(' ').count() >= 3)
            })
            .count();
        assert!(
            curves >= methods,
            "{panel}: {curves} curves drawn for {methods} methods"
        );
    }
}

/// `reproduce-figures --quick --figure lunar-lander --out OUT` with `more`.
fn quick_lunar_lander(out: &Path, more: &[&str]) -> Output {
    let args = [
        "reproduce-figures",
        "--quick",
        "--figure",
        "lunar-lander",
        "--out",
        out.to_str().unwrap(),
    ];
    xtask(&[&args[..], more].concat())
}

#[test]
fn the_quick_reproduction_writes_a_marked_report_with_plots_and_a_rerun_changes_nothing() {
    let out = temp_dir("quick");
    let quick = |more: &[&str]| quick_lunar_lander(&out, more);
    let run = quick(&["--jobs", "2"]);
    assert!(run.status.success(), "{}", stderr(&run));
    // Off a terminal (stderr is a pipe here) every finished run is one plain line.
    let finished = stderr(&run).lines().filter(|l| l.starts_with("finished ")).count();
    assert_eq!(
        finished,
        9,
        "the expert baseline, 4 methods and 4 references: {}",
        stderr(&run)
    );
    assert!(
        stderr(&run).contains("lunar-lander/uniform/seed-0 in "),
        "{}",
        stderr(&run)
    );
    let report = std::fs::read_to_string(out.join("REPRODUCTION.md")).unwrap();
    assert!(report.contains("QUICK RUN"), "the quick report is marked as such");
    assert!(report.contains("Figure 3.8: LunarLander"), "{report}");
    assert!(report.contains("| QE-DAgger, uniform |"), "{report}");
    // A reference that stands for a line of the thesis trained another way is compared with
    // that line's thesis number, and its verdict is no disagreement of the figure.
    let row = report
        .lines()
        .find(|l| l.starts_with("| QE-DAgger, uniform, 2 epochs per update *(reference:"))
        .unwrap_or_else(|| panic!("{report}"));
    assert!(
        row.contains("compared with the thesis's `uniform`") && row.contains("| ~200 |"),
        "{row}"
    );
    assert!(!row.contains("**") && !row.contains("cause:"), "{row}");
    for panel in ["reward", "reward-zoom"] {
        let svg = std::fs::read_to_string(out.join(format!("figures/lunar-lander-{panel}.svg"))).unwrap();
        assert!(svg.starts_with("<svg") && svg.contains("QE-DAgger, uniform"), "{panel}");
    }
    report_numbers_match_the_records(&report, &out);
    let before = records(&out);
    assert!(before.lines().count() > 10);

    let again = quick(&[]);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(
        stderr(&again).contains("9 finished already, 0 to do"),
        "{}",
        stderr(&again)
    );
    assert_eq!(records(&out), before, "finished runs are not touched");
    let report_of_runs = std::fs::read_to_string(out.join("REPRODUCTION.md")).unwrap();
    let only = quick(&["--report-only"]);
    assert!(only.status.success(), "{}", stderr(&only));
    assert!(
        std::fs::read_to_string(out.join("REPRODUCTION.md")).unwrap() == report_of_runs,
        "--report-only on finished runs writes the report the runs wrote"
    );

    // The same reproduction labelled by an external expert: the Python port of the heuristic
    // answers exactly as the built-in one, so the records are the same, and the report says
    // which expert labelled.
    if Command::new("python3").arg("--version").output().is_ok() {
        let external = temp_dir("quick-external");
        let script = format!(
            "python3 {}/../examples/lunar_lander_expert.py",
            env!("CARGO_MANIFEST_DIR")
        );
        let o = xtask(&[
            "reproduce-figures",
            "--quick",
            "--figure",
            "lunar-lander",
            "--jobs",
            "2",
            "--expert-cmd",
            &script,
            "--out",
            external.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        let without_times = |r: String| -> Vec<String> {
            r.lines()
                .map(|l| l.split(",\"wall_seconds\"").next().unwrap().to_string())
                .collect()
        };
        assert_eq!(without_times(records(&external)), without_times(before.clone()));
        let report = std::fs::read_to_string(external.join("REPRODUCTION.md")).unwrap();
        assert!(report.contains("(an external program, `--expert-cmd`)"), "{report}");
        std::fs::remove_dir_all(&external).unwrap();
    } else {
        eprintln!("skipped the external-expert reproduction: python3 is not on PATH");
    }
    let o = xtask(&["reproduce-figures", "--quick", "--expert-cmd", "x"]);
    assert!(stderr(&o).contains("--expert-cmd needs --out"), "{}", stderr(&o));
    std::fs::remove_dir_all(&out).unwrap();
}

#[test]
fn report_only_runs_nothing_and_leaves_out_the_methods_whose_seeds_have_not_all_finished() {
    let out = temp_dir("report-only");
    let quick = |more: &[&str]| quick_lunar_lander(&out, more);
    let none = quick(&["--report-only"]);
    assert!(!none.status.success());
    assert!(
        stderr(&none).contains("no figure has its expert baseline yet (lunar-lander)"),
        "{}",
        stderr(&none)
    );
    // Shard 1 of 3 of the 9 jobs: the expert baseline, QBC and uniform with 2 epochs.
    let shard = quick(&["--shard", "1/3", "--jobs", "2"]);
    assert!(shard.status.success(), "{}", stderr(&shard));
    let listing = |dir: &Path| -> Vec<String> {
        let mut all: Vec<String> = walk(dir).into_iter().map(|p| p.display().to_string()).collect();
        all.sort();
        all
    };
    let before = listing(&out);
    let only = quick(&["--report-only"]);
    assert!(only.status.success(), "{}", stderr(&only));
    assert!(stderr(&only).contains("3 of 9 runs"), "{}", stderr(&only));
    let written = ["REPRODUCTION.md", "reproduction.json", "figures"];
    let outside = |l: &Vec<String>| -> Vec<String> {
        l.iter()
            .filter(|p| {
                !written
                    .iter()
                    .any(|w| p.starts_with(&out.join(w).display().to_string()))
            })
            .cloned()
            .collect()
    };
    assert_eq!(
        outside(&listing(&out)),
        outside(&before),
        "nothing but the report is written"
    );
    let report = std::fs::read_to_string(out.join("REPRODUCTION.md")).unwrap();
    assert!(
        report.contains("| in progress (2 of 8 runs finished); so far: "),
        "{report}"
    );
    assert!(report.contains("| DAgger (`dagger`) | 0 of 1 | none |"), "{report}");
    assert!(
        report.contains("> **IN PROGRESS**: some runs of LunarLander have not finished"),
        "{report}"
    );
    assert!(report.contains("| QE-DAgger, QBC (JS) |"), "{report}");
    assert!(
        !report.lines().any(|l| l.starts_with("| DAgger |")),
        "an unfinished method has no row: {report}"
    );
    assert!(
        !report.contains("QE-DAgger against"),
        "no count against a baseline that has not finished: {report}"
    );
    let json: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(out.join("reproduction.json")).unwrap()).unwrap();
    let figure = &json["figures"][0];
    assert_eq!(figure["complete"], false);
    assert_eq!(figure["in_progress"].as_array().unwrap().len(), 6);
    assert_eq!(figure["methods"].as_array().unwrap().len(), 2);
    let conflict = quick(&["--report-only", "--shard", "1/3"]);
    assert!(!conflict.status.success());
    std::fs::remove_dir_all(&out).unwrap();
}

fn walk(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    for entry in std::fs::read_dir(dir).unwrap() {
        let path = entry.unwrap().path();
        if path.is_dir() {
            out.extend(walk(&path));
        }
        out.push(path);
    }
    out
}

#[test]
fn bad_input_fails_with_one_line_naming_the_problem() {
    let unknown = xtask(&["reproduce-figures", "--figure", "lunar-landr", "--quick"]);
    assert!(!unknown.status.success());
    let e = stderr(&unknown);
    assert!(
        e.contains("unknown figure `lunar-landr`") && e.contains("fetch-reach"),
        "{e}"
    );
    assert_eq!(e.trim().lines().count(), 1, "{e}");

    let blocked = temp_dir("blocked");
    std::fs::write(&blocked, b"a file, not a folder").unwrap();
    let o = xtask(&[
        "reproduce-figures",
        "--quick",
        "--figure",
        "lunar-lander",
        "--out",
        blocked.to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("cannot create the output folder"), "{}", stderr(&o));
    assert_eq!(std::fs::read(&blocked).unwrap(), b"a file, not a folder");
    std::fs::remove_file(&blocked).unwrap();

    let shard = xtask(&["reproduce-figures", "--quick", "--shard", "3/2"]);
    assert!(!shard.status.success());
    assert!(stderr(&shard).contains("--shard 3/2"), "{}", stderr(&shard));

    // A method file with a bad override, beside its figure's file.
    let dir = temp_dir("badcfg");
    std::fs::create_dir_all(&dir).unwrap();
    let figure = Path::new(env!("CARGO_MANIFEST_DIR")).join("../data/experiments/lunar-lander/figure.json");
    std::fs::copy(figure, dir.join("figure.json")).unwrap();
    let cfg = dir.join("bad.json");
    std::fs::write(
        &cfg,
        r#"{"label": "bad", "selector": {"name": "uniform"},
            "overrides": {"loop": {"budget": {"kind": "constant", "per_iteration": 0}}}}"#,
    )
    .unwrap();
    let o = xtask(&[
        "run",
        "--config",
        cfg.to_str().unwrap(),
        "--out",
        dir.join("run").to_str().unwrap(),
    ]);
    assert!(!o.status.success());
    let e = stderr(&o);
    assert!(
        e.contains("bad.json") && e.contains("`loop.budget.per_iteration` = 0"),
        "{e}"
    );
    assert!(!dir.join("run").exists(), "nothing is written for a bad config");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn a_run_whose_query_budget_would_not_fit_in_memory_warns_and_one_that_fits_does_not() {
    let dir = temp_dir("memory");
    std::fs::create_dir_all(&dir).unwrap();
    let config = |max_queries: u64| {
        let path = dir.join(format!("point-mass-{max_queries}.json"));
        let c = serde_json::json!({
            "label": "memory", "env": "point-mass", "selector": {"name": "uniform"},
            "loop": {"iterations": 2, "max_queries": max_queries, "eval_episodes": 1,
                     "budget": {"kind": "constant", "per_iteration": 2}},
            "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [8]}, "head": {"kind": "categorical", "classes": 4}}
        });
        std::fs::write(&path, c.to_string()).unwrap();
        path
    };
    let run = |max_queries: u64| {
        let out = dir.join(format!("out-{max_queries}"));
        let o = xtask(&[
            "run",
            "--seed",
            "0",
            "--config",
            config(max_queries).to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        stderr(&o)
    };
    // 10^12 labels of about 170 bytes would fill any machine; 1000 fit on every one.
    let e = run(1_000_000_000_000);
    assert!(
        e.contains("warning:") && e.contains("may label up to 1000000000000 states"),
        "{e}"
    );
    assert!(!run(1000).contains("warning:"));
    std::fs::remove_dir_all(&dir).unwrap();
}

fn json_line(o: &Output) -> serde_json::Value {
    assert!(o.status.success(), "{}", stderr(o));
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("{e}: {}", String::from_utf8_lossy(&o.stdout)))
}

#[test]
fn the_commands_that_look_and_measure_print_numbers_that_agree_with_each_other() {
    // expert-eval: one label per step, and the summary is the per-episode values' summary.
    let eval = || {
        let args = [
            "expert-eval",
            "--env",
            "lunar-lander",
            "--episodes",
            "5",
            "--seed",
            "0",
            "--json",
        ];
        json_line(&xtask(&args))
    };
    let e = eval();
    let numbers = |k: &str| -> Vec<f64> { e[k].as_array().unwrap().iter().map(|v| v.as_f64().unwrap()).collect() };
    let (returns, lengths) = (numbers("returns"), numbers("lengths"));
    assert_eq!(returns.len(), 5);
    assert_eq!(e["queries"].as_f64().unwrap(), lengths.iter().sum::<f64>());
    assert!((e["mean_return"].as_f64().unwrap() - returns.iter().sum::<f64>() / 5.0).abs() < 1e-9);
    let won = e["successes"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|s| s.as_bool().unwrap())
        .count();
    assert_eq!(e["success_rate"].as_f64().unwrap(), won as f64 / 5.0);
    let again = eval();
    assert_eq!(again["returns"], e["returns"], "the same seeds give the same episodes");

    // bench-env and bench-memory count what they were asked to.
    let b = json_line(&xtask(&[
        "bench-env",
        "--env",
        "point-mass",
        "--steps",
        "2000",
        "--json",
    ]));
    assert_eq!(b["steps"], 2000);
    assert!(b["steps_per_second"].as_f64().unwrap() > 0.0);
    let m = json_line(&xtask(&[
        "bench-memory",
        "--env",
        "point-mass",
        "--labels",
        "500",
        "--json",
    ]));
    assert_eq!(m["labels"], 500);
    assert!(
        m["counted_bytes"].as_f64().unwrap() > 500.0 * 4.0 * 4.0,
        "500 states of 4 f32 values at least"
    );

    // render writes the image format its extension names.
    let dir = temp_dir("render");
    std::fs::create_dir_all(&dir).unwrap();
    let images = [
        ("invaders", "play.gif", &b"GIF89a"[..]),
        ("invaders", "sheet.png", &b"\x89PNG"[..]),
        ("lunar-lander", "lander.gif", &b"GIF89a"[..]),
        ("fetch-push", "push.png", &b"\x89PNG"[..]),
    ];
    for (env, name, magic) in images {
        let path = dir.join(name);
        let o = xtask(&[
            "render",
            "--env",
            env,
            "--seed",
            "3",
            "--frames",
            "40",
            "--out",
            path.to_str().unwrap(),
        ]);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(std::fs::read(&path).unwrap().starts_with(magic), "{name}");
    }
    std::fs::remove_dir_all(&dir).unwrap();

    // Bad numbers are one-line errors.
    let o = xtask(&["bench-env", "--env", "point-mass", "--steps", "0"]);
    assert!(!o.status.success());
    assert_eq!(stderr(&o).trim().lines().count(), 1, "{}", stderr(&o));
}

#[test]
fn eval_acts_with_a_runs_final_learner_on_the_seeds_it_is_given() {
    let dir = temp_dir("eval");
    std::fs::create_dir_all(&dir).unwrap();
    let config = dir.join("point-mass.json");
    let c = serde_json::json!({
        "label": "eval test",
        "env": "point-mass",
        "selector": {"name": "uniform"},
        "loop": {"iterations": 30, "budget": {"kind": "constant", "per_iteration": 4}, "eval_episodes": 2, "eval_every": 10},
        "learner": {"obs_shape": [4], "trunk": {"kind": "mlp", "hidden": [32, 32]}, "head": {"kind": "categorical", "classes": 4},
                    "training": {"max_steps": 40}}
    });
    std::fs::write(&config, c.to_string()).unwrap();
    let run = dir.join("run");
    let (config, run_s) = (config.to_str().unwrap(), run.to_str().unwrap());
    let o = xtask(&["eval", "--run", run_s, "--episodes", "3"]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("config.json"),
        "a folder without a run: {}",
        stderr(&o)
    );
    let o = xtask(&["run", "--config", config, "--seed", "2", "--out", run_s]);
    assert!(o.status.success(), "{}", stderr(&o));

    let by_run = json_line(&xtask(&[
        "eval",
        "--run",
        run_s,
        "--episodes",
        "20",
        "--seed",
        "100",
        "--json",
    ]));
    assert_eq!(by_run["episodes"], 20);
    assert_eq!(by_run["returns"].as_array().unwrap().len(), 20);
    let learner = run.join("learner.bin");
    let by_file = json_line(&xtask(&[
        "eval",
        "--learner",
        learner.to_str().unwrap(),
        "--env",
        "point-mass",
        "--episodes",
        "20",
        "--seed",
        "100",
        "--json",
    ]));
    assert_eq!(
        by_file["returns"], by_run["returns"],
        "the same learner on the same seeds"
    );
    // 120 labels of the exact expert: the learner reaches most goals (a random walk rarely does).
    let expert = json_line(&xtask(&[
        "expert-eval",
        "--env",
        "point-mass",
        "--episodes",
        "20",
        "--seed",
        "100",
        "--json",
    ]));
    assert_eq!(expert["success_rate"], 1.0);
    assert!(by_run["success_rate"].as_f64().unwrap() >= 0.5, "{by_run}");

    // And it can be watched.
    let sheet = dir.join("learner.png");
    let o = xtask(&[
        "render",
        "--run",
        run_s,
        "--seed",
        "100",
        "--out",
        sheet.to_str().unwrap(),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(
        String::from_utf8_lossy(&o.stdout).contains("played by learner"),
        "{}",
        String::from_utf8_lossy(&o.stdout)
    );
    assert!(std::fs::read(&sheet).unwrap().starts_with(b"\x89PNG"));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn expert_eval_takes_another_tasks_built_in_expert_when_its_actions_fit() {
    let same = json_line(&xtask(&[
        "expert-eval",
        "--env",
        "point-mass",
        "--expert-of",
        "point-mass",
        "--episodes",
        "4",
        "--json",
    ]));
    let own = json_line(&xtask(&[
        "expert-eval",
        "--env",
        "point-mass",
        "--episodes",
        "4",
        "--json",
    ]));
    assert_eq!(same["returns"], own["returns"], "the same expert on the same seeds");
    let o = xtask(&[
        "expert-eval",
        "--env",
        "point-mass",
        "--expert-of",
        "point-mass-continuous",
    ]);
    assert!(!o.status.success());
    assert!(
        stderr(&o).contains("--expert-of point-mass-continuous: its built-in expert acts in Box"),
        "{}",
        stderr(&o)
    );
}
