//! The generated reproduction report (`REPRODUCTION.md`) and its SVGs, from the run folders:
//! curves, queries to reach the thesis's thresholds, and where the results disagree with it.

use std::fmt::Write as _;
use std::path::{Path, PathBuf};

use anyhow::Context;
use il_core::IterationRecord;

use crate::checkpoint::write_atomically;
use crate::curves::{Band, band, first_reaching, mean_ci, series};
use crate::experiment::{Figure, FinalOrder, Level, Metric, Panel, ThesisValue, Threshold, XAxis};
use crate::plot::{self, Curve, Line, PanelPlot};
use crate::reproduce::{ExpertBaseline, Plan, read_baseline};
use crate::runner::{Summary, read_records};

/// One method's results: its seeds' records and summaries.
struct MethodRuns {
    method: String,
    label: String,
    records: Vec<Vec<IterationRecord>>,
    summaries: Vec<Summary>,
    /// Each run's start and end, seconds since the Unix epoch (end: `done.json`'s time).
    spans: Vec<(f64, f64)>,
}

impl MethodRuns {
    /// The queries every seed reached (the end of the common x range).
    fn common_queries(&self) -> f64 {
        self.records
            .iter()
            .map(|r| r.last().map_or(0.0, |r| r.total_queries as f64))
            .fold(f64::INFINITY, f64::min)
    }
}

fn load_method(plan: &Plan, figure: &Figure, run: usize, seeds: usize) -> anyhow::Result<MethodRuns> {
    let r = &figure.runs[run];
    let mut out = MethodRuns {
        method: r.method.clone(),
        label: r.config.label.clone(),
        records: Vec::new(),
        summaries: Vec::new(),
        spans: Vec::new(),
    };
    for seed in 0..seeds as u64 {
        let dir = plan.run_dir(&figure.config.id, &r.method, seed);
        out.records.push(read_records(&dir.join("records.jsonl"))?);
        let summary: Summary = crate::experiment::read_json(&dir.join("done.json"))
            .with_context(|| format!("run {} has not finished", dir.display()))?;
        let end = std::fs::metadata(dir.join("done.json"))
            .and_then(|m| m.modified())
            .ok()
            .and_then(|t| t.duration_since(std::time::UNIX_EPOCH).ok())
            .map_or(0.0, |d| d.as_secs_f64());
        out.spans.push((end - summary.wall_seconds, end));
        out.summaries.push(summary);
    }
    Ok(out)
}

fn level_value(level: &Level, metric: Metric, expert: &ExpertBaseline) -> Option<f64> {
    match *level {
        Level::Fixed { value } => Some(value),
        Level::Expert { fraction } => match metric {
            Metric::EvalReturn => Some(fraction * expert.mean_return),
            Metric::EvalSuccess => expert.success_rate.map(|s| fraction * s),
            Metric::MeanUtility => None,
            Metric::TrainReturn => Some(fraction * expert.mean_return),
        },
    }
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

/// Queries to reach a level: on the seed-mean curve, and per seed.
struct Reach {
    mean_curve: Option<f64>,
    per_seed: Vec<Option<f64>>,
}

fn reach(runs: &MethodRuns, metric: Metric, level: f64) -> Reach {
    let seeds: Vec<_> = runs
        .records
        .iter()
        .map(|r| series(r, metric, XAxis::Queries, 1))
        .collect();
    let mean_curve = band(&seeds, 400, None).and_then(|b| {
        let pts: Vec<(f64, f64)> = b.x.iter().copied().zip(b.mean.iter().copied()).collect();
        first_reaching(&pts, level)
    });
    Reach {
        mean_curve,
        per_seed: seeds.iter().map(|s| first_reaching(s, level)).collect(),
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

/// Whether our mean-curve result agrees with the thesis's number (within a factor of 2).
fn verdict(ours: Option<f64>, ran_to: f64, thesis: Option<&ThesisValue>) -> String {
    match (thesis, ours) {
        (None, _) => "—".into(),
        (Some(ThesisValue::Reached { queries }), Some(o)) => {
            let ratio = o / queries;
            if (0.5..=2.0).contains(&ratio) {
                format!("agrees ({ratio:.2}× the thesis)")
            } else if ratio < 0.5 {
                format!("**disagrees**: {ratio:.2}× the thesis's queries (fewer)")
            } else {
                format!("**disagrees**: {ratio:.2}× the thesis's queries (more)")
            }
        }
        (Some(ThesisValue::Reached { queries }), None) if ran_to < *queries => {
            format!("not comparable: our runs stop at {} queries", fmt_q(ran_to))
        }
        (Some(ThesisValue::Reached { .. }), None) => {
            format!("**disagrees**: not reached within {} queries", fmt_q(ran_to))
        }
        (Some(ThesisValue::NotReached { not_reached_by }), Some(o)) if o <= *not_reached_by => {
            format!("**disagrees**: reached at {} queries", fmt_q(o))
        }
        (Some(ThesisValue::NotReached { .. }), _) => "agrees (not reached)".into(),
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
    figure: &Figure,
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
            band(&seeds, 300, panel.x_max).map(|b| (m.label.clone(), b))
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

fn threshold_table(out: &mut String, t: &Threshold, methods: &[MethodRuns], expert: &ExpertBaseline) -> Vec<String> {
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
        if v.contains("disagrees") {
            disagreements.push(format!("{} — {}: {}", m.label, t.label, v.replace("**", "")));
        }
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} |",
            m.label,
            r.mean_curve
                .map_or_else(|| format!("not reached by {}", fmt_q(ran_to)), fmt_q),
            per_seed_cell(r),
            thesis_cell(thesis),
            v
        );
    }
    // The thesis's central claim: every QE-DAgger variant needs fewer queries than DAgger.
    if let Some(k) = methods.iter().position(|m| m.method == "dagger") {
        let d = reaches[k].mean_curve;
        let others: Vec<Option<f64>> = (0..methods.len())
            .filter(|&i| i != k)
            .map(|i| reaches[i].mean_curve)
            .collect();
        let (mut fewer, mut more, mut open) = (0, 0, 0);
        for q in &others {
            match (q, d) {
                (Some(q), Some(d)) if *q < d => fewer += 1,
                (Some(_), None) => fewer += 1,
                (None, None) => open += 1,
                _ => more += 1,
            }
        }
        let _ = writeln!(
            out,
            "\nQE-DAgger against DAgger, to reach {}: {fewer} of {} variants needed fewer queries, {more} needed \
             more or did not reach it, {open} undecided (neither reached it within these runs). The thesis: \
             every variant needed fewer.",
            t.label,
            others.len()
        );
        if more > 0 {
            disagreements.push(format!(
                "{}: {more} of {} QE-DAgger variants did not need fewer queries than DAgger",
                t.label,
                others.len()
            ));
        }
    }
    disagreements
}

/// The methods' ordering at the end against the thesis's; the disagreement, if any.
fn final_order(out: &mut String, order: &FinalOrder, methods: &[MethodRuns]) -> Option<String> {
    let mut ours: Vec<(String, String, f64)> = methods
        .iter()
        .filter_map(|m| {
            let ends: Vec<f64> = m
                .records
                .iter()
                .filter_map(|r| {
                    let s = series(r, order.metric, XAxis::Queries, 1);
                    let tail = &s[s.len().saturating_sub(order.last)..];
                    (!tail.is_empty()).then(|| tail.iter().map(|p| p.1).sum::<f64>() / tail.len() as f64)
                })
                .collect();
            (!ends.is_empty()).then(|| (m.method.clone(), m.label.clone(), mean_ci(&ends).0))
        })
        .collect();
    ours.sort_by(|a, b| b.2.total_cmp(&a.2));
    let label = |id: &str| {
        methods
            .iter()
            .find(|m| m.method == id)
            .map_or(id.to_string(), |m| m.label.clone())
    };
    let our_order: Vec<String> = ours
        .iter()
        .filter(|(id, _, _)| order.thesis.contains(id))
        .map(|(id, _, _)| id.clone())
        .collect();
    let agrees = our_order == order.thesis;
    let _ = writeln!(
        out,
        "\nAt the end of the runs ({}, mean of each seed's last {} points): {}. The thesis, at the end of its runs: {}. {}\n",
        order.metric.describe(),
        order.last,
        ours.iter()
            .map(|(_, l, v)| format!("{l} {v:.1}"))
            .collect::<Vec<_>>()
            .join(" > "),
        order.thesis.iter().map(|id| label(id)).collect::<Vec<_>>().join(" > "),
        if agrees {
            "The orderings agree."
        } else {
            "**The orderings disagree.**"
        }
    );
    (!agrees).then(|| {
        format!(
            "the methods end in the order {} (the thesis: {})",
            our_order.iter().map(|id| label(id)).collect::<Vec<_>>().join(" > "),
            order.thesis.iter().map(|id| label(id)).collect::<Vec<_>>().join(" > ")
        )
    })
}

/// Writes the SVGs into `<docs>/figures/` and the report into `<docs>/REPRODUCTION.md`.
pub fn write(plan: &Plan, docs: &Path) -> anyhow::Result<PathBuf> {
    let figures_dir = docs.join("figures");
    std::fs::create_dir_all(&figures_dir).with_context(|| format!("cannot create {}", figures_dir.display()))?;
    let mut body = String::new();
    let mut summary = String::new();
    let mut compute = 0.0;
    let (mut first_start, mut last_end) = (f64::INFINITY, f64::NEG_INFINITY);
    for (figure, &seeds) in plan.figures.iter().zip(&plan.seeds) {
        let id = &figure.config.id;
        let expert = read_baseline(plan, id)?;
        let methods = (0..figure.runs.len())
            .map(|k| load_method(plan, figure, k, seeds))
            .collect::<anyhow::Result<Vec<_>>>()?;
        let figure_compute: f64 = methods.iter().flat_map(|m| &m.summaries).map(|s| s.wall_seconds).sum();
        compute += figure_compute;
        for &(start, end) in methods.iter().flat_map(|m| &m.spans) {
            first_start = first_start.min(start);
            last_end = last_end.max(end);
        }

        let _ = writeln!(
            body,
            "\n## Figure {}: {}\n",
            figure.config.thesis_figure, figure.config.title
        );
        let _ = writeln!(
            body,
            "Seeds per method: {}; runs' compute time {}. Expert ({} episodes): reward {:.1} ± {:.1}{}, mean length {:.1}.\n",
            seeds,
            hours(figure_compute),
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
        for panel in &figure.config.panels {
            let file = format!("{id}-{}.svg", panel.id);
            if draw_panel(figure, panel, &methods, &expert, &figures_dir.join(&file))? {
                let _ = writeln!(body, "![{} {}](figures/{file})\n", figure.config.title, panel.title);
            } else {
                let _ = writeln!(body, "({}: no data to plot.)\n", panel.title);
            }
        }
        let mut disagreements = Vec::new();
        for t in &figure.config.thresholds {
            disagreements.extend(threshold_table(&mut body, t, &methods, &expert));
        }
        body.push_str("\nWhere each method ended (last evaluation, mean ± 95% CI over seeds):\n\n");
        body.push_str("| method | queries | reward | success | wall time per run |\n| --- | --- | --- | --- | --- |\n");
        for m in &methods {
            let rewards: Vec<f64> = m.summaries.iter().filter_map(|s| s.final_eval_return).collect();
            let successes: Vec<f64> = m.summaries.iter().filter_map(|s| s.final_eval_success).collect();
            let queries: Vec<f64> = m.summaries.iter().map(|s| s.total_queries as f64).collect();
            let walls: Vec<f64> = m.summaries.iter().map(|s| s.wall_seconds).collect();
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
            let _ = writeln!(
                body,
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
        if let Some(order) = &figure.config.final_order {
            disagreements.extend(final_order(&mut body, order, &methods));
        }
        let compared = !figure.config.thresholds.is_empty() || figure.config.final_order.is_some();
        if !compared {
            let _ = writeln!(
                summary,
                "| {} ({}) | not compared: the thesis gives no number for it |",
                figure.config.title, figure.config.thesis_figure
            );
        } else if disagreements.is_empty() {
            let _ = writeln!(
                summary,
                "| {} ({}) | agrees where comparable |",
                figure.config.title, figure.config.thesis_figure
            );
        } else {
            let _ = writeln!(
                body,
                "\n**Where this run disagrees with the thesis:**\n\n{}",
                disagreements.iter().map(|d| format!("- {d}\n")).collect::<String>()
            );
            let _ = writeln!(
                summary,
                "| {} ({}) | disagrees: {} |",
                figure.config.title,
                figure.config.thesis_figure,
                disagreements.join("; ")
            );
        }
    }

    let mut out = String::new();
    out.push_str("# Reproduction of the thesis's experiments\n\n");
    out.push_str("<!-- Generated by `cargo xtask reproduce-figures`; do not edit by hand. -->\n\n");
    if plan.quick {
        out.push_str(
            "> **QUICK RUN (`--quick`)**: a smoke test with few queries, seeds and evaluation episodes. \
             These numbers are not the reproduction.\n\n",
        );
    }
    let invocations = crate::reproduce::invocations(&plan.out);
    let wall: f64 = invocations.iter().map(|i| i.elapsed_seconds).sum();
    let workers = invocations.iter().map(|i| i.workers).max().unwrap_or(1);
    let _ = writeln!(
        out,
        "Generated by `cargo xtask reproduce-figures{}{}` at commit `{}` on {}. \
         The invocations that ran them took {} of wall time ({} of them, up to {workers} runs at a time; \
         one killed midway counts up to its last finished run); from the first run's start to the last \
         run's end {} passed; the runs' own compute times add up to {}.\n",
        if plan.quick { " --quick" } else { "" },
        if plan.original_training {
            " --original-training"
        } else {
            ""
        },
        commit(),
        machine(),
        hours(wall),
        invocations.len(),
        hours((last_end - first_start).max(0.0)),
        hours(compute),
    );
    out.push_str(if plan.original_training {
        "Training: the original code's protocol, every update trains 10 epochs over the whole labelled set.\n\n"
    } else {
        "Training: see each figure's notes; `--original-training` reruns every figure with the original \
         code's 10 full epochs per update.\n\n"
    });
    out.push_str(
        "Curves: the mean over seeds of the held-out evaluation of the greedy learner after each \
         evaluated update, each seed's value held until its next evaluation; bands are 95% Student-t \
         intervals over seeds. \"Mean curve\" is the first query count at which that mean reaches the \
         level; \"per seed\" averages the first crossing of the seeds that reached it. The verdict \
         compares the mean curve with the thesis (agreement within a factor of 2).\n\n",
    );
    out.push_str("| figure | against the thesis |\n| --- | --- |\n");
    out.push_str(&summary);
    out.push_str(&body);
    let path = docs.join("REPRODUCTION.md");
    write_atomically(&path, out.as_bytes())?;
    Ok(path)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn verdicts_compare_within_a_factor_of_two_and_say_when_runs_are_too_short() {
        let reached = ThesisValue::Reached { queries: 200.0 };
        assert!(verdict(Some(300.0), 1000.0, Some(&reached)).starts_with("agrees"));
        assert!(verdict(Some(900.0), 1000.0, Some(&reached)).contains("disagrees"));
        assert!(verdict(Some(50.0), 1000.0, Some(&reached)).contains("fewer"));
        assert!(verdict(None, 1000.0, Some(&reached)).contains("not reached within 1000"));
        assert!(verdict(None, 100.0, Some(&reached)).contains("not comparable"));
        let not = ThesisValue::NotReached {
            not_reached_by: 15000.0,
        };
        assert!(verdict(None, 5000.0, Some(&not)).starts_with("agrees"));
        assert!(verdict(Some(4000.0), 5000.0, Some(&not)).contains("disagrees"));
        assert_eq!(verdict(Some(1.0), 5.0, None), "—");
    }
}
