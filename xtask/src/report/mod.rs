//! The generated reproduction report (`REPRODUCTION.md` and `reproduction.json`) and its SVGs,
//! from the results folder: the header, one section per figure (its tables in `tables.rs`) and the
//! summary of where the results disagree.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;

use crate::compare::{MethodRuns, level_value};
use crate::curves::{Band, band, series};
use crate::deviations;
use crate::experiment::ProtocolName;
use crate::experiment::{CheckedFigure, Metric, Panel, XAxis};
use crate::files::write_atomically;

mod tables;
use crate::plan::Plan;
use crate::plot::{self, Curve, Line, PanelPlot};
use crate::results::{ExpertBaseline, Results};
use tables::{deviations_table, differences_table, endings_table, final_order, interval, threshold_table};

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
        if let Some(end) = summary.finished_unix {
            out.spans.push((end - summary.wall_seconds, end));
        }
        out.summaries.push(summary);
    }
    Ok(out)
}

/// A method of which some seeds have not finished (for the config the plan runs): it is left out
/// of the figure's plots and tables until they have.
struct Pending {
    method: String,
    label: String,
    finished: usize,
    /// The finished seeds' own run times, added.
    finished_seconds: f64,
    seeds: usize,
    /// Unfinished seeds that have records of this config, with the queries labelled so far.
    under_way: Vec<(u64, u64)>,
    max_queries: Option<u64>,
}

impl Pending {
    fn under_way_cell(&self) -> String {
        if self.under_way.is_empty() {
            return "none".into();
        }
        let of = self.max_queries.map_or(String::new(), |m| format!(" of {m}"));
        self.under_way
            .iter()
            .map(|(seed, q)| format!("seed {seed} at {q}{of} queries"))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// The methods whose seeds have all finished, loaded, and the others.
fn load_finished(
    results: &Results,
    figure: &CheckedFigure,
    seeds: usize,
) -> anyhow::Result<(Vec<MethodRuns>, Vec<Pending>)> {
    let mut methods = Vec::new();
    let mut pending = Vec::new();
    for (k, run) in figure.runs.iter().enumerate() {
        let mut finished = 0;
        let mut finished_seconds = 0.0;
        let mut under_way = Vec::new();
        for seed in 0..seeds as u64 {
            let dir = results.run_dir(&figure.config.id, run.method(), seed);
            if !dir.holds_config(run.config()) {
                continue;
            }
            if dir.is_done() {
                finished += 1;
                finished_seconds += dir.summary()?.wall_seconds;
            } else if let Some(last) = dir.records()?.last() {
                under_way.push((seed, last.total_queries));
            }
        }
        if finished == seeds {
            methods.push(load_method(results, figure, k, seeds)?);
            continue;
        }
        pending.push(Pending {
            method: run.method().to_string(),
            label: run.config().label.clone(),
            finished,
            finished_seconds,
            seeds,
            under_way,
            max_queries: run.params().max_queries,
        });
    }
    Ok((methods, pending))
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

pub(super) fn fmt_q(q: f64) -> String {
    format!("{:.0}", q)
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
        // A reference's roll-outs are driven by the expert: their returns are the expert's.
        .filter(|m| !(panel.metric == Metric::TrainReturn && figure.config.is_reference(&m.method)))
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

/// One figure's section, and its line in the summary table.
struct Section {
    body: String,
    summary: String,
    json: serde_json::Value,
    compute: f64,
    /// The figure's title, where some of its runs have not finished.
    in_progress: Option<String>,
    /// Start and end (Unix seconds) of the runs that recorded their end.
    spans: Vec<(f64, f64)>,
    runs: usize,
}

fn figure_section(plan: &Plan, figure: &CheckedFigure, seeds: usize, figures_dir: &Path) -> anyhow::Result<Section> {
    let id = &figure.config.id;
    let expert = plan.results.read_baseline(id)?;
    let (methods, pending) = load_finished(&plan.results, figure, seeds)?;
    let complete = pending.is_empty();
    let runs_total = figure.runs.len() * seeds;
    let runs_finished = methods.len() * seeds + pending.iter().map(|p| p.finished).sum::<usize>();
    // Every finished run's time, of the methods still in progress too; from +0, where an empty
    // `sum` of floats is -0 and would print as "-0.0 min".
    let compute = methods
        .iter()
        .flat_map(|m| &m.summaries)
        .map(|s| s.wall_seconds)
        .chain(pending.iter().map(|p| p.finished_seconds))
        .fold(0.0, |a, b| a + b);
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
    if !complete {
        let _ = writeln!(
            body,
            "**In progress:** {runs_finished} of {runs_total} runs of this figure have finished. The methods \
             below are left out of its plots and tables until all their seeds have, and so is the count of \
             QE-DAgger variants against the baseline.\n\n| method | seeds finished | under way |\n| --- | --- | --- |"
        );
        for p in &pending {
            let _ = writeln!(
                body,
                "| {} (`{}`) | {} of {} | {} |",
                p.label,
                p.method,
                p.finished,
                p.seeds,
                p.under_way_cell()
            );
        }
        body.push('\n');
    }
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
        disagreements.extend(threshold_table(
            &mut body,
            t,
            figure,
            &methods,
            complete,
            &expert,
            &mut crossings,
        ));
    }
    endings_table(&mut body, &methods);
    if let Some(order) = figure.config.final_order.as_ref().filter(|_| complete) {
        // References (the expert drives their roll-outs) are not ranked with the thesis's methods.
        let ranked: Vec<&MethodRuns> = methods
            .iter()
            .filter(|m| !figure.config.is_reference(&m.method))
            .collect();
        disagreements.extend(final_order(&mut body, order, &ranked));
    }
    let name = format!("{} ({})", figure.config.title, figure.config.thesis_figure);
    let compared = !figure.config.thresholds.is_empty() || figure.config.final_order.is_some();
    let setting = format!("`{protocol}`, {seeds} seed{}", if seeds == 1 { "" } else { "s" });
    let so_far = if complete {
        String::new()
    } else {
        format!("in progress ({runs_finished} of {runs_total} runs finished); so far: ")
    };
    let summary = if !compared {
        format!("| {name} | {setting} | {so_far}not compared: the thesis gives no number for it |\n")
    } else if methods.is_empty() {
        format!("| {name} | {setting} | {so_far}no method has all its seeds |\n")
    } else if disagreements.is_empty() {
        format!("| {name} | {setting} | {so_far}agrees where comparable |\n")
    } else {
        let _ = writeln!(
            body,
            "\n**Where this run disagrees with the thesis:**\n\n{}",
            disagreements.iter().map(|d| format!("- {d}\n")).collect::<String>()
        );
        format!(
            "| {name} | {setting} | {so_far}disagrees: {} |\n",
            disagreements.join("; ")
        )
    };
    let json = serde_json::json!({
        "figure": id,
        "thesis_figure": figure.config.thesis_figure,
        "title": figure.config.title,
        "protocol": protocol,
        "seeds": seeds,
        "complete": complete,
        "in_progress": pending.iter().map(|p| serde_json::json!({
            "method": p.method,
            "seeds_finished": p.finished,
            "under_way": p.under_way.iter().map(|(seed, q)| serde_json::json!({"seed": seed, "queries": q})).collect::<Vec<_>>(),
        })).collect::<Vec<_>>(),
        "expert": {"episodes": expert.episodes, "mean_return": expert.mean_return, "success_rate": expert.success_rate},
        "methods": methods.iter().map(|m| serde_json::json!({
            "method": m.method,
            "label": m.label,
            "control_of": figure.config.controls.get(&m.method),
            "reference": figure.config.references.get(&m.method),
            "max_queries": figure.runs.iter().find(|r| r.method() == m.method).and_then(|r| r.params().max_queries),
            "final_eval_return": interval(&m.summaries.iter().filter_map(|s| s.final_eval_return).collect::<Vec<_>>(), Metric::EvalReturn.range()),
            "final_eval_success": interval(&m.summaries.iter().filter_map(|s| s.final_eval_success).collect::<Vec<_>>(), Metric::EvalSuccess.range()),
            "final_queries": interval(&m.summaries.iter().map(|s| s.total_queries as f64).collect::<Vec<_>>(), (0.0, f64::INFINITY)),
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
        in_progress: (!complete).then(|| figure.config.title.clone()),
        spans: methods.iter().flat_map(|m| m.spans.iter().copied()).collect(),
        runs: methods.iter().map(|m| m.summaries.len()).sum(),
    })
}

/// "; from the first run's start to the last run's end T passed", over the runs that recorded
/// their end (`done.json` of older builds did not).
fn elapsed_span(spans: &[(f64, f64)], runs: usize) -> String {
    if spans.is_empty() {
        return String::new();
    }
    let first_start = spans.iter().map(|s| s.0).fold(f64::INFINITY, f64::min);
    let last_end = spans.iter().map(|s| s.1).fold(f64::NEG_INFINITY, f64::max);
    let of = if spans.len() == runs {
        String::new()
    } else {
        format!(" (the {} of {runs} runs that recorded their end)", spans.len())
    };
    format!(
        "; from the first run's start to the last run's end{of} {} passed",
        hours((last_end - first_start).max(0.0))
    )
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
    let spans: Vec<(f64, f64)> = sections.iter().flat_map(|s| s.spans.iter().copied()).collect();
    let runs: usize = sections.iter().map(|s| s.runs).sum();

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
    let unfinished: Vec<&str> = sections.iter().filter_map(|s| s.in_progress.as_deref()).collect();
    if !unfinished.is_empty() {
        let _ = writeln!(
            out,
            "> **IN PROGRESS**: some runs of {} have not finished (`--report-only`); their methods are \
             left out of the figure's plots and tables until every seed has, and its section lists them.\n",
            unfinished.join(", ")
        );
    }
    // Only the invocations that ran this report's figures (another figure's shards may share the
    // results folder); those of older builds did not record theirs.
    let ids: Vec<&str> = plan.figures.iter().map(|f| f.config.id.as_str()).collect();
    let invocations: Vec<_> = plan
        .results
        .invocations()
        .into_iter()
        .filter(|i| i.ran_any_of(&ids) != Some(false))
        .collect();
    let unattributed = invocations.iter().filter(|i| i.figures.is_empty()).count();
    let wall: f64 = invocations.iter().map(|i| i.elapsed_seconds).sum();
    let workers = invocations.iter().map(|i| i.workers).max().unwrap_or(1);
    let commit = crate::commit();
    let _ = writeln!(
        out,
        "Generated by `cargo xtask reproduce-figures --protocol {protocol}` at commit `{commit}` on {}. \
         The invocations that ran them took {} of wall time ({} of them, up to {workers} runs at a time; \
         one killed midway counts up to its last finished run{}){}; the runs' own compute times add up to {}.\n",
        machine(),
        hours(wall),
        invocations.len(),
        match unattributed {
            0 => String::new(),
            n => format!("; {n} of them, of older builds, did not record their figures and count whatever they ran"),
        },
        elapsed_span(&spans, runs),
        hours(compute),
    );
    let mut commits: std::collections::BTreeMap<&str, usize> = std::collections::BTreeMap::new();
    for i in &invocations {
        *commits.entry(i.commit.as_deref().unwrap_or("unknown")).or_default() += 1;
    }
    let _ = writeln!(
        out,
        "The invocations (shards included) ran at commit{} {}.\n",
        if commits.len() == 1 { "" } else { "s" },
        commits
            .iter()
            .map(|(c, n)| format!("`{c}` ({n} invocation{})", if *n == 1 { "" } else { "s" }))
            .collect::<Vec<_>>()
            .join(", ")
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
         first query count at which that mean, averaged over a trailing window of 25 queries, reaches \
         the level (25 evaluations of QE-DAgger with B = 1, so that one lucky 5-episode evaluation \
         does not count; less than one update of the methods that label more per update, whose curves \
         it leaves as they are); \"as evaluated\" is the same without the window; \"per seed\" averages \
         the first crossing of each seed's windowed curve over the seeds that reached it. The verdict compares the mean curve with the thesis \
         (agreement within a factor of 2); a disagreement names its known cause, or says none was \
         found. Each figure lists its deviations from the original.\n\n",
    );
    let included: Vec<&str> = plan.figures.iter().map(|f| f.config.id.as_str()).collect();
    let left_out: Vec<String> = crate::experiment::figure_ids()?
        .into_iter()
        .map(|(id, _)| id)
        .filter(|id| !included.contains(&id.as_str()))
        .collect();
    if !left_out.is_empty() {
        let _ = writeln!(
            out,
            "Not in this report (not run, or run with `--figure` left out): {}.\n",
            left_out
                .iter()
                .map(|id| format!("`{id}`"))
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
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
