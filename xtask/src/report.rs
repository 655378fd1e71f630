//! The generated reproduction report (`REPRODUCTION.md`) and its SVGs, from the results folder:
//! Markdown for the curves, the comparisons of `compare.rs`, and where the results disagree.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::compare::{
    MethodRuns, Reach, Verdict, against_baseline, differences, final_ranking, level_value, reach, verdict,
};
use crate::curves::{Band, band, mean_ci, series};
use crate::deviations::{self, Deviation};
use crate::experiment::ProtocolName;
use crate::experiment::{CheckedFigure, FinalOrder, Metric, Panel, ThesisValue, Threshold, XAxis};
use crate::files::write_atomically;
use crate::plan::Plan;
use crate::plot::{self, Curve, Line, PanelPlot};
use crate::results::{ExpertBaseline, Results};

fn load_method(results: &Results, figure: &CheckedFigure, run: usize, seeds: usize) -> anyhow::Result<MethodRuns> {
    let r = &figure.runs[run];
    let mut out = MethodRuns {
        method: r.method().to_string(),
        label: r.config().label.clone(),
        records: Vec::new(),
        summaries: Vec::new(),
        spans: Vec::new(),
    };
    for seed in 0..seeds as u64 {
        let dir = results.run_dir(&figure.config.id, r.method(), seed);
        out.records.push(dir.records()?);
        let summary = dir.summary()?;
        let end = dir.finished_unix();
        out.spans.push((end - summary.wall_seconds, end));
        out.summaries.push(summary);
    }
    Ok(out)
}

fn y_label(metric: Metric) -> &'static str {
    match metric {
        Metric::EvalReturn => "Episode reward",
        Metric::EvalSuccess => "Success rate",
        Metric::MeanUtility => "Mean selected utility",
        Metric::TrainReturn => "Episode reward (training rollout)",
    }
}

fn x_label(x: XAxis) -> &'static str {
    match x {
        XAxis::Queries => "Expert queries",
        XAxis::Iteration => "Episode (policy update)",
    }
}

fn fmt_q(q: f64) -> String {
    format!("{:.0}", q)
}

fn per_seed_cell(r: &Reach) -> String {
    let reached: Vec<f64> = r.per_seed.iter().flatten().copied().collect();
    if reached.is_empty() {
        return format!("not reached (0/{})", r.per_seed.len());
    }
    let (m, h) = mean_ci(&reached);
    if reached.len() > 1 {
        format!("{} ± {} ({}/{})", fmt_q(m), fmt_q(h), reached.len(), r.per_seed.len())
    } else {
        format!("{} ({}/{})", fmt_q(m), reached.len(), r.per_seed.len())
    }
}

fn thesis_cell(t: Option<&ThesisValue>) -> String {
    match t {
        None => "not stated".into(),
        Some(ThesisValue::Reached { queries }) => format!("~{}", fmt_q(*queries)),
        Some(ThesisValue::NotReached { not_reached_by }) => format!("not reached by {}", fmt_q(*not_reached_by)),
    }
}

/// How a verdict reads in the table.
fn verdict_cell(v: Verdict) -> String {
    match v {
        Verdict::NotStated => "—".into(),
        Verdict::Agrees { ratio } => format!("agrees ({ratio:.2}× the thesis)"),
        Verdict::Fewer { ratio } => format!("**disagrees**: {ratio:.2}× the thesis's queries (fewer)"),
        Verdict::More { ratio } => format!("**disagrees**: {ratio:.2}× the thesis's queries (more)"),
        Verdict::TooShort { ran_to } => format!("not comparable: our runs stop at {} queries", fmt_q(ran_to)),
        Verdict::NotReached { ran_to } => format!("**disagrees**: not reached within {} queries", fmt_q(ran_to)),
        Verdict::ReachedAgainstThesis { at } => format!("**disagrees**: reached at {} queries", fmt_q(at)),
        Verdict::AgreesNotReached => "agrees (not reached)".into(),
    }
}

fn machine() -> String {
    let cpu = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let cores = std::thread::available_parallelism().map_or(0, |n| n.get());
    let mem = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|t| {
            t.lines()
                .find(|l| l.starts_with("MemTotal"))
                .and_then(|l| l.split_whitespace().nth(1))
                .and_then(|kb| kb.parse::<f64>().ok())
        })
        .map_or_else(
            || "unknown memory".into(),
            |kb| format!("{:.0} GiB", kb / 1024.0 / 1024.0),
        );
    format!("{cpu}, {cores} cores, {mem}, {}", std::env::consts::OS)
}

/// The commit the code ran at, `-dirty` when tracked files outside `docs/` (which this report
/// rewrites) have changes.
fn commit() -> String {
    let git = |args: &[&str]| {
        std::process::Command::new("git")
            .args(args)
            .current_dir(crate::project_root())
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
    ]) {
        Some(changes) if changes.is_empty() => hash,
        _ => format!("{hash}-dirty"),
    }
}

fn hours(seconds: f64) -> String {
    if seconds >= 3600.0 {
        format!("{:.2} h", seconds / 3600.0)
    } else {
        format!("{:.1} min", seconds / 60.0)
    }
}

fn draw_panel(
    figure: &CheckedFigure,
    panel: &Panel,
    methods: &[MethodRuns],
    expert: &ExpertBaseline,
    path: &Path,
) -> anyhow::Result<bool> {
    let bands: Vec<(String, Band)> = methods
        .iter()
        .filter_map(|m| {
            let seeds: Vec<_> = m
                .records
                .iter()
                .map(|r| series(r, panel.metric, panel.x, panel.smooth))
                .collect();
            band(&seeds, 300, panel.x_max, panel.metric.range()).map(|b| (m.label.clone(), b))
        })
        .collect();
    if bands.is_empty() {
        return Ok(false);
    }
    let lines = panel
        .lines
        .iter()
        .filter_map(|l| {
            level_value(&l.level, panel.metric, expert).map(|y| Line {
                label: l.label.clone(),
                y,
            })
        })
        .collect();
    let title = format!("{} {}", figure.config.title, panel.title);
    plot::draw(
        &PanelPlot {
            title: &title,
            x_label: x_label(panel.x),
            y_label: y_label(panel.metric),
            curves: bands.iter().map(|(label, band)| Curve { label, band }).collect(),
            lines,
        },
        path,
    )?;
    Ok(true)
}

/// "How the methods differ": every setting in which a method's run config differs from another's.
fn differences_table(out: &mut String, figure: &CheckedFigure) -> anyhow::Result<()> {
    let configs = figure
        .runs
        .iter()
        // Through the text, so that f32 settings read as written (0.05, not 0.05000000074505806).
        .map(|r| serde_json::to_string(r.config()).and_then(|t| serde_json::from_str(&t)))
        .collect::<Result<Vec<serde_json::Value>, _>>()?;
    let rows = differences(&configs);
    if rows.is_empty() {
        return Ok(());
    }
    out.push_str("How the methods differ (every setting in which their run configs differ):\n\n| setting |");
    for r in &figure.runs {
        let _ = write!(out, " {} |", r.config().label);
    }
    out.push_str("\n| --- |");
    out.push_str(&" --- |".repeat(figure.runs.len()));
    out.push('\n');
    for (path, values) in rows {
        let _ = writeln!(
            out,
            "| `{path}` | {} |",
            values.iter().map(|v| format!("`{v}`")).collect::<Vec<_>>().join(" | ")
        );
    }
    out.push('\n');
    Ok(())
}

fn threshold_table(
    out: &mut String,
    t: &Threshold,
    figure: &CheckedFigure,
    methods: &[MethodRuns],
    expert: &ExpertBaseline,
    json: &mut Vec<serde_json::Value>,
) -> Vec<String> {
    let mut disagreements = Vec::new();
    let Some(level) = level_value(&t.level, t.metric, expert) else {
        return disagreements;
    };
    let _ = writeln!(
        out,
        "\nExpert queries to reach **{}** ({} ≥ {level:.3}):\n",
        t.label,
        t.metric.describe()
    );
    out.push_str("| method | mean curve | per seed: mean ± 95% CI (seeds that reached) | thesis | verdict |\n");
    out.push_str("| --- | --- | --- | --- | --- |\n");
    let reaches: Vec<Reach> = methods.iter().map(|m| reach(m, t.metric, level)).collect();
    for (m, r) in methods.iter().zip(&reaches) {
        let ran_to = m.common_queries();
        let thesis = t.thesis.get(&m.method);
        let v = verdict(r.mean_curve, ran_to, thesis);
        let mut cell = verdict_cell(v);
        let cause = v.disagrees().then(|| {
            t.causes
                .get(&m.method)
                .cloned()
                .unwrap_or_else(|| "none found".to_string())
        });
        if let Some(c) = &cause {
            let _ = write!(cell, "; cause: {c}");
            disagreements.push(format!("{} — {}: {}", m.label, t.label, cell.replace("**", "")));
        }
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            method_label(figure, m),
            r.mean_curve
                .map_or_else(|| format!("not reached by {}", fmt_q(ran_to)), fmt_q),
            per_seed_cell(r),
            thesis_cell(thesis),
            cell
        );
        json.push(serde_json::json!({
            "threshold": t.label,
            "metric": t.metric,
            "level": level,
            "method": m.method,
            "ran_to_queries": ran_to,
            "mean_curve_queries": r.mean_curve,
            "per_seed_queries": r.per_seed,
            "thesis": thesis,
            "verdict": verdict_cell(v).replace("**", ""),
            "disagrees": v.disagrees(),
            "cause": cause,
        }));
    }
    // The thesis's central claim: every QE-DAgger variant needs fewer queries than the baseline.
    if let Some(k) = methods.iter().position(|m| m.method == figure.config.baseline) {
        let count = against_baseline(&reaches, k);
        let others = methods.len() - 1;
        let _ = writeln!(
            out,
            "\nQE-DAgger against {}, to reach {}: {} of {others} variants needed fewer queries, {} needed \
             more or did not reach it, {} undecided (neither reached it within these runs). The thesis: \
             every variant needed fewer.",
            methods[k].label, t.label, count.fewer, count.more, count.open,
        );
        if count.more > 0 {
            disagreements.push(format!(
                "{}: {} of {others} QE-DAgger variants did not need fewer queries than {}",
                t.label, count.more, methods[k].label
            ));
        }
    }
    disagreements
}

/// A method's label, marked when it is a control.
fn method_label(figure: &CheckedFigure, m: &MethodRuns) -> String {
    match figure.config.controls.get(&m.method) {
        Some(of) => format!("{} *(control of `{of}`: its learner, uniform selection)*", m.label),
        None => m.label.clone(),
    }
}

/// The deviations table of a figure.
fn deviations_table(out: &mut String, deviations: &[Deviation]) {
    out.push_str("Deviations from the original (generated from the configs, the protocol and the code's options):\n\n");
    out.push_str("| what | original | ours | methods | why |\n| --- | --- | --- | --- | --- |\n");
    for d in deviations {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            d.what,
            d.original,
            d.ours,
            d.methods,
            if d.why.is_empty() { "—" } else { &d.why }
        );
    }
    out.push('\n');
}

/// The methods' ordering at the end against the thesis's; the disagreement, if any.
fn final_order(out: &mut String, order: &FinalOrder, methods: &[MethodRuns]) -> Option<String> {
    let ranking = final_ranking(order, methods);
    let label = |id: &str| {
        methods
            .iter()
            .find(|m| m.method == id)
            .map_or(id.to_string(), |m| m.label.clone())
    };
    let thesis = order.thesis.iter().map(|id| label(id)).collect::<Vec<_>>().join(" > ");
    let _ = writeln!(
        out,
        "\nAt the end of the runs ({}, mean of each seed's last {} points): {}. The thesis, at the end of its runs: {}. {}\n",
        order.metric.describe(),
        order.last,
        ranking
            .ours
            .iter()
            .map(|(_, l, v)| format!("{l} {v:.1}"))
            .collect::<Vec<_>>()
            .join(" > "),
        thesis,
        if ranking.agrees {
            "The orderings agree."
        } else {
            "**The orderings disagree.**"
        }
    );
    (!ranking.agrees).then(|| {
        format!(
            "the methods end in the order {} (the thesis: {thesis})",
            ranking
                .our_order
                .iter()
                .map(|id| label(id))
                .collect::<Vec<_>>()
                .join(" > "),
        )
    })
}

/// Mean and 95% half-width of `values`, as JSON (null when empty).
fn interval(values: &[f64]) -> serde_json::Value {
    if values.is_empty() {
        return serde_json::Value::Null;
    }
    let (mean, half_width) = mean_ci(values);
    serde_json::json!({"mean": mean, "ci95": half_width, "seeds": values.len()})
}

/// "Where each method ended": the last evaluation of each method.
fn endings_table(out: &mut String, methods: &[MethodRuns]) {
    out.push_str("\nWhere each method ended (last evaluation, mean ± 95% CI over seeds):\n\n");
    out.push_str("| method | queries | reward | success | wall time per run |\n| --- | --- | --- | --- | --- |\n");
    let cell = |v: &[f64], scale: f64| {
        if v.is_empty() {
            "—".to_string()
        } else {
            let (a, h) = mean_ci(v);
            if v.len() > 1 {
                format!("{:.1} ± {:.1}", a * scale, h * scale)
            } else {
                format!("{:.1}", a * scale)
            }
        }
    };
    for m in methods {
        let rewards: Vec<f64> = m.summaries.iter().filter_map(|s| s.final_eval_return).collect();
        let successes: Vec<f64> = m.summaries.iter().filter_map(|s| s.final_eval_success).collect();
        let queries: Vec<f64> = m.summaries.iter().map(|s| s.total_queries as f64).collect();
        let walls: Vec<f64> = m.summaries.iter().map(|s| s.wall_seconds).collect();
        let _ = writeln!(
            out,
            "| {} | {:.0} | {} | {} | {:.0} s |",
            m.label,
            mean_ci(&queries).0,
            cell(&rewards, 1.0),
            if successes.is_empty() {
                "—".into()
            } else {
                cell(&successes, 100.0) + "%"
            },
            mean_ci(&walls).0
        );
    }
}

/// One figure's section, and its line in the summary table.
struct Section {
    body: String,
    summary: String,
    json: serde_json::Value,
    compute: f64,
    spans: Vec<(f64, f64)>,
}

fn figure_section(plan: &Plan, figure: &CheckedFigure, seeds: usize, figures_dir: &Path) -> anyhow::Result<Section> {
    let id = &figure.config.id;
    let expert = plan.results.read_baseline(id)?;
    let methods = (0..figure.runs.len())
        .map(|k| load_method(&plan.results, figure, k, seeds))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let compute: f64 = methods.iter().flat_map(|m| &m.summaries).map(|s| s.wall_seconds).sum();
    let mut body = String::new();
    let _ = writeln!(
        body,
        "\n## Figure {}: {}\n",
        figure.config.thesis_figure, figure.config.title
    );
    let protocol = plan.protocol;
    let _ = writeln!(
        body,
        "Protocol `{protocol}`, seeds per method: {seeds}; runs' compute time {}. Expert ({} episodes): reward {:.1} ± {:.1}{}, mean length {:.1}.\n",
        hours(compute),
        expert.episodes,
        expert.mean_return,
        expert.return_ci,
        expert
            .success_rate
            .map_or(String::new(), |s| format!(", success {:.0}%", 100.0 * s)),
        expert.mean_length
    );
    for note in &figure.config.notes {
        let _ = writeln!(body, "- {note}");
    }
    body.push('\n');
    let deviations = deviations::of_figure(figure, protocol, seeds)?;
    deviations_table(&mut body, &deviations);
    differences_table(&mut body, figure)?;
    for panel in &figure.config.panels {
        let file = format!("{id}-{}.svg", panel.id);
        if draw_panel(figure, panel, &methods, &expert, &figures_dir.join(&file))? {
            let _ = writeln!(body, "![{} {}](figures/{file})\n", figure.config.title, panel.title);
        } else {
            let _ = writeln!(body, "({}: no data to plot.)\n", panel.title);
        }
    }
    let mut disagreements = Vec::new();
    let mut crossings = Vec::new();
    for t in &figure.config.thresholds {
        disagreements.extend(threshold_table(&mut body, t, figure, &methods, &expert, &mut crossings));
    }
    endings_table(&mut body, &methods);
    if let Some(order) = &figure.config.final_order {
        disagreements.extend(final_order(&mut body, order, &methods));
    }
    let name = format!("{} ({})", figure.config.title, figure.config.thesis_figure);
    let compared = !figure.config.thresholds.is_empty() || figure.config.final_order.is_some();
    let setting = format!("`{protocol}`, {seeds} seeds");
    let summary = if !compared {
        format!("| {name} | {setting} | not compared: the thesis gives no number for it |\n")
    } else if disagreements.is_empty() {
        format!("| {name} | {setting} | agrees where comparable |\n")
    } else {
        let _ = writeln!(
            body,
            "\n**Where this run disagrees with the thesis:**\n\n{}",
            disagreements.iter().map(|d| format!("- {d}\n")).collect::<String>()
        );
        format!("| {name} | {setting} | disagrees: {} |\n", disagreements.join("; "))
    };
    let json = serde_json::json!({
        "figure": id,
        "thesis_figure": figure.config.thesis_figure,
        "title": figure.config.title,
        "protocol": protocol,
        "seeds": seeds,
        "expert": {"episodes": expert.episodes, "mean_return": expert.mean_return, "success_rate": expert.success_rate},
        "methods": methods.iter().zip(&figure.runs).map(|(m, run)| serde_json::json!({
            "method": m.method,
            "label": m.label,
            "control_of": figure.config.controls.get(&m.method),
            "max_queries": run.params().max_queries,
            "final_eval_return": interval(&m.summaries.iter().filter_map(|s| s.final_eval_return).collect::<Vec<_>>()),
            "final_eval_success": interval(&m.summaries.iter().filter_map(|s| s.final_eval_success).collect::<Vec<_>>()),
            "final_queries": interval(&m.summaries.iter().map(|s| s.total_queries as f64).collect::<Vec<_>>()),
        })).collect::<Vec<_>>(),
        "crossings": crossings,
        "disagreements": disagreements,
        "deviations": deviations,
    });
    Ok(Section {
        body,
        summary,
        json,
        compute,
        spans: methods.iter().flat_map(|m| m.spans.iter().copied()).collect(),
    })
}

/// Writes the SVGs into `<docs>/figures/` and the report into `<docs>/REPRODUCTION.md`.
pub fn write(plan: &Plan, docs: &Path) -> anyhow::Result<PathBuf> {
    let figures_dir = docs.join("figures");
    std::fs::create_dir_all(&figures_dir).with_context(|| format!("cannot create {}", figures_dir.display()))?;
    let sections = plan
        .figures
        .iter()
        .zip(&plan.seeds)
        .map(|(figure, &seeds)| figure_section(plan, figure, seeds, &figures_dir))
        .collect::<anyhow::Result<Vec<_>>>()?;
    let compute: f64 = sections.iter().map(|s| s.compute).sum();
    let spans = sections.iter().flat_map(|s| &s.spans);
    let first_start = spans.clone().map(|s| s.0).fold(f64::INFINITY, f64::min);
    let last_end = spans.map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);

    let mut out = String::new();
    out.push_str("# Reproduction of the thesis's experiments\n\n");
    out.push_str("<!-- Generated by `cargo xtask reproduce-figures`; do not edit by hand. -->\n\n");
    let protocol = plan.protocol;
    if plan.is_quick() {
        out.push_str(
            "> **QUICK RUN (`--protocol quick`)**: a smoke test with few queries, seeds and evaluation \
             episodes, and updates capped at a few steps. These numbers are not the reproduction.\n\n",
        );
    }
    let invocations = plan.results.invocations();
    let wall: f64 = invocations.iter().map(|i| i.elapsed_seconds).sum();
    let workers = invocations.iter().map(|i| i.workers).max().unwrap_or(1);
    let commit = commit();
    let _ = writeln!(
        out,
        "Generated by `cargo xtask reproduce-figures --protocol {protocol}` at commit `{commit}` on {}. \
         The invocations that ran them took {} of wall time ({} of them, up to {workers} runs at a time; \
         one killed midway counts up to its last finished run); from the first run's start to the last \
         run's end {} passed; the runs' own compute times add up to {}.\n",
        machine(),
        hours(wall),
        invocations.len(),
        hours((last_end - first_start).max(0.0)),
        hours(compute),
    );
    let _ = writeln!(
        out,
        "Protocol `{protocol}`: {}\n",
        match protocol {
            ProtocolName::Thesis =>
                "the original code's protocol: every update trains 10 epochs over the whole labelled set, the greedy learner is evaluated after every update, the thesis's query budgets, 5 seeds.",
            ProtocolName::Budget =>
                "the original's training and evaluation rules with smaller query budgets and fewer seeds; every method of a figure follows the same rules.",
            ProtocolName::Quick => "a smoke test; every method of a figure follows the same rules.",
        }
    );
    out.push_str(
        "Curves: the mean over seeds of the held-out evaluation of the greedy learner after each \
         evaluated update, each seed's value held until its next evaluation; bands are 95% Student-t \
         intervals over seeds (exact quantiles), clipped to the metric's range. \"Mean curve\" is the \
         first query count at which that mean reaches the level; \"per seed\" averages the first \
         crossing of the seeds that reached it. The verdict compares the mean curve with the thesis \
         (agreement within a factor of 2); a disagreement names its known cause, or says none was \
         found. Each figure lists its deviations from the original.\n\n",
    );
    out.push_str("| figure | protocol, seeds | against the thesis |\n| --- | --- | --- |\n");
    for s in &sections {
        out.push_str(&s.summary);
    }
    for s in &sections {
        out.push_str(&s.body);
    }
    let json = serde_json::json!({
        "generated_by": format!("cargo xtask reproduce-figures --protocol {protocol}"),
        "commit": commit,
        "machine": machine(),
        "protocol": protocol,
        "figures": sections.iter().map(|s| s.json.clone()).collect::<Vec<_>>(),
    });
    write_atomically(
        &docs.join("reproduction.json"),
        (serde_json::to_string_pretty(&json)? + "\n").as_bytes(),
    )?;
    let path = docs.join("REPRODUCTION.md");
    write_atomically(&path, out.as_bytes())?;
    Ok(path)
}
