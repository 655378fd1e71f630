//! The tables of a figure's section: queries to each threshold with verdicts and causes, the
//! deviations from the original, how the methods differ, the final ordering and where each
//! method ended.

use std::fmt::Write as _;

use crate::compare::{
    Crossing, MethodRuns, Reach, Verdict, against_baseline, differences, final_ranking, level_value, reach, verdict,
};
use crate::curves::mean_ci;
use crate::deviations::Deviation;
use crate::experiment::{CheckedFigure, FinalOrder, ThesisValue, Threshold};
use crate::results::ExpertBaseline;

use super::fmt_q;

pub(super) fn per_seed_cell(r: &Reach) -> String {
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

pub(super) fn thesis_cell(t: Option<&ThesisValue>) -> String {
    match t {
        None => "not stated".into(),
        Some(ThesisValue::Reached { queries }) => format!("~{}", fmt_q(*queries)),
        Some(ThesisValue::NotReached { not_reached_by }) => format!("not reached by {}", fmt_q(*not_reached_by)),
    }
}

/// How a verdict reads in the table.
pub(super) fn verdict_cell(v: Verdict) -> String {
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

/// "How the methods differ": every setting in which a method's run config differs from another's.
pub(super) fn differences_table(out: &mut String, figure: &CheckedFigure) -> anyhow::Result<()> {
    let configs = figure
        .runs
        .iter()
        .map(|r| r.config().as_written())
        .collect::<anyhow::Result<Vec<_>>>()?;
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

pub(super) fn threshold_table(
    out: &mut String,
    t: &Threshold,
    figure: &CheckedFigure,
    methods: &[MethodRuns],
    complete: bool,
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
    out.push_str(
        "| method | mean curve | mean curve, as evaluated | per seed: mean ± 95% CI (seeds that reached) | thesis | verdict |\n",
    );
    out.push_str("| --- | --- | --- | --- | --- | --- |\n");
    let reaches: Vec<Reach> = methods.iter().map(|m| reach(m, t.metric, level)).collect();
    for (m, r) in methods.iter().zip(&reaches) {
        let ran_to = m.common_queries();
        let thesis = t.thesis.get(figure.config.thesis_line(&m.method));
        let v = verdict(r.mean_curve, ran_to, thesis);
        let mut cell = verdict_cell(v);
        // A reference is no line of the thesis: its verdict informs, it is no disagreement.
        let reference = figure.config.is_reference(&m.method);
        if reference {
            cell = cell.replace("**", "");
        }
        let cause = (v.disagrees() && !reference).then(|| {
            t.causes
                .get(&m.method)
                .cloned()
                .unwrap_or_else(|| "none found".to_string())
        });
        if let Some(c) = &cause {
            let _ = write!(cell, "; cause: {c}");
            disagreements.push(format!("{} — {}: {}", m.label, t.label, cell.replace("**", "")));
        }
        let not_reached = || format!("not reached by {}", fmt_q(ran_to));
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {} | {} |",
            method_label(figure, m),
            r.mean_curve.map_or_else(not_reached, fmt_q),
            r.mean_curve_raw.map_or_else(not_reached, fmt_q),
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
            "mean_curve_queries_as_evaluated": r.mean_curve_raw,
            "crossing_window_queries": crate::compare::CROSSING_WINDOW,
            "per_seed_queries": r.per_seed,
            "thesis": thesis,
            "verdict": verdict_cell(v).replace("**", ""),
            "disagrees": v.disagrees() && !reference,
            "thesis_line": figure.config.thesis_line(&m.method),
            "cause": cause,
        }));
    }
    // The thesis's central claim: every QE-DAgger variant needs fewer queries than the baseline.
    // Controls and references are not the thesis's QE-DAgger variants: they are left out.
    let counted: Vec<usize> = (0..methods.len())
        .filter(|&i| {
            let id = &methods[i].method;
            !figure.config.controls.contains_key(id) && !figure.config.is_reference(id)
        })
        .collect();
    let compared: Vec<Crossing> = counted
        .iter()
        .map(|&i| Crossing {
            at: reaches[i].mean_curve,
            ran_to: methods[i].common_queries(),
        })
        .collect();
    // Counted only once every method has all its seeds (`complete`): a partial count says nothing.
    if let Some(k) = counted
        .iter()
        .position(|&i| methods[i].method == figure.config.baseline)
        .filter(|_| complete)
    {
        let count = against_baseline(&compared, k);
        let others = compared.len() - 1;
        // The thesis's own numbers, counted the same way (where it gives one for every method).
        let thesis: Option<Vec<Crossing>> = counted
            .iter()
            .map(|&i| t.thesis.get(&methods[i].method).map(Crossing::of_thesis))
            .collect();
        let theirs = thesis.map(|c| against_baseline(&c, k));
        let k = counted[k];
        let thesis_says = theirs.map_or_else(
            || "it gives no number for every method; its claim is that every variant needs fewer".to_string(),
            |c| format!("{} needed fewer, {} more, {} undecided", c.fewer, c.more, c.open),
        );
        let _ = writeln!(
            out,
            "\nQE-DAgger against {}, to reach {}: {} of {others} variants needed fewer queries, {} needed \
             more (or ran as long as it needed without reaching it), {} undecided (not reached by runs that \
             stopped before the other's crossing). The thesis, by its own numbers: {thesis_says}.",
            methods[k].label, t.label, count.fewer, count.more, count.open,
        );
        let thesis_more = theirs.map_or(0, |c| c.more);
        if count.more > thesis_more {
            disagreements.push(format!(
                "{}: {} of {others} QE-DAgger variants did not need fewer queries than {} (the thesis: {thesis_more})",
                t.label, count.more, methods[k].label
            ));
        }
    }
    disagreements
}

/// A method's label, marked when it is a control.
pub(super) fn method_label(figure: &CheckedFigure, m: &MethodRuns) -> String {
    if let Some(of) = figure.config.controls.get(&m.method) {
        format!("{} *(control of `{of}`: its learner, uniform selection)*", m.label)
    } else if let Some(what) = figure.config.references.get(&m.method) {
        match figure.config.thesis_line_of.get(&m.method) {
            Some(line) => format!("{} *(reference: {what}; compared with the thesis's `{line}`)*", m.label),
            None => format!("{} *(reference: {what})*", m.label),
        }
    } else {
        m.label.clone()
    }
}

/// The deviations table of a figure.
pub(super) fn deviations_table(out: &mut String, deviations: &[Deviation]) {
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
pub(super) fn final_order(out: &mut String, order: &FinalOrder, methods: &[&MethodRuns]) -> Option<String> {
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
            "The orderings agree.".to_string()
        } else {
            format!(
                "**The orderings disagree**; cause: {}.",
                order.cause.as_deref().unwrap_or("none found")
            )
        }
    );
    (!ranking.agrees).then(|| {
        format!(
            "the methods end in the order {} (the thesis: {thesis}); cause: {}",
            ranking
                .our_order
                .iter()
                .map(|id| label(id))
                .collect::<Vec<_>>()
                .join(" > "),
            order.cause.as_deref().unwrap_or("none found")
        )
    })
}

/// Mean and 95% half-width of `values`, and the interval clipped to `range`, as JSON (null when
/// empty).
pub(super) fn interval(values: &[f64], range: (f64, f64)) -> serde_json::Value {
    if values.is_empty() {
        return serde_json::Value::Null;
    }
    let (mean, half_width) = mean_ci(values);
    let clip = |v: f64| v.clamp(range.0, range.1);
    serde_json::json!({
        "mean": mean,
        "ci95": half_width,
        "low": clip(mean - half_width),
        "high": clip(mean + half_width),
        "seeds": values.len(),
    })
}

/// A success rate's mean over seeds with its 95% t interval clipped to 0-100%.
fn success_cell(rates: &[f64]) -> String {
    if rates.is_empty() {
        return "—".into();
    }
    let (m, h) = mean_ci(rates);
    if rates.len() < 2 {
        return format!("{:.1}%", 100.0 * m);
    }
    let (low, high) = ((m - h).max(0.0), (m + h).min(1.0));
    format!("{:.1}% [{:.1}, {:.1}]", 100.0 * m, 100.0 * low, 100.0 * high)
}

/// "Where each method ended": the last evaluation of each method.
pub(super) fn endings_table(out: &mut String, methods: &[MethodRuns]) {
    out.push_str(
        "\nWhere each method ended (last evaluation, mean ± 95% CI over seeds; success: mean and its \
         interval clipped to 0-100%):\n\n",
    );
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
            success_cell(&successes),
            mean_ci(&walls).0
        );
    }
}
