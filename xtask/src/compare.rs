//! The comparison with the thesis, as data: where each method's curve crosses a level, the
//! verdict against the thesis's number, QE-DAgger against the baseline method, the final
//! ordering, and how the methods' configs differ. `report/` turns these into Markdown and JSON.

use il_core::IterationRecord;

use crate::curves::{band, first_reaching, mean_ci, series, trailing_mean};
use crate::experiment::{FinalOrder, Level, Metric, ThesisValue, XAxis};
use crate::results::{ExpertBaseline, Summary};

/// One method's results: its seeds' records and summaries.
pub struct MethodRuns {
    /// The method id.
    pub method: String,
    /// Its label.
    pub label: String,
    /// Each seed's records.
    pub records: Vec<Vec<IterationRecord>>,
    /// Each seed's summary.
    pub summaries: Vec<Summary>,
    /// Each run's start and end, seconds since the Unix epoch (end: `done.json`'s time).
    pub spans: Vec<(f64, f64)>,
}

impl MethodRuns {
    /// The queries every seed reached (the end of the common x range).
    pub fn common_queries(&self) -> f64 {
        self.records
            .iter()
            .map(|r| r.last().map_or(0.0, |r| r.total_queries as f64))
            .fold(f64::INFINITY, f64::min)
    }
}

/// The value of a reference level for `metric`, given the expert's baseline.
pub fn level_value(level: &Level, metric: Metric, expert: &ExpertBaseline) -> Option<f64> {
    match *level {
        Level::Fixed { value } => Some(value),
        Level::Expert { fraction } => match metric {
            Metric::EvalReturn | Metric::TrainReturn => Some(fraction * expert.mean_return),
            Metric::EvalSuccess => expert.success_rate.map(|s| fraction * s),
            Metric::MeanUtility => None,
        },
    }
}

/// Queries over which a curve is averaged before its crossing of a level is taken: 25 evaluations
/// of QE-DAgger with one query per update (less than one update where an update takes more
/// queries, so those curves stay as they are). A single held-out evaluation is the mean of a few
/// episodes (5 in the thesis protocol), and on a curve evaluated after every query the first
/// lucky evaluation would otherwise count as reaching the level.
pub const CROSSING_WINDOW: f64 = 25.0;

/// Queries to reach a level: on the seed-mean curve, and per seed.
#[derive(Clone, Debug, PartialEq)]
pub struct Reach {
    /// The first crossing of the seed-mean curve averaged over [`CROSSING_WINDOW`] queries (the
    /// verdict's basis).
    pub mean_curve: Option<f64>,
    /// The first crossing of the seed-mean curve as evaluated, without the window.
    pub mean_curve_raw: Option<f64>,
    /// Each seed's first crossing, its curve averaged over the window too.
    pub per_seed: Vec<Option<f64>>,
}

/// Where `runs` first reach `level` on `metric`.
pub fn reach(runs: &MethodRuns, metric: Metric, level: f64) -> Reach {
    let seeds: Vec<_> = runs
        .records
        .iter()
        .map(|r| series(r, metric, XAxis::Queries, 1))
        .collect();
    let mean: Option<Vec<(f64, f64)>> =
        band(&seeds, 400, None, metric.range()).map(|b| b.x.iter().copied().zip(b.mean.iter().copied()).collect());
    Reach {
        mean_curve: mean
            .as_ref()
            .and_then(|m| first_reaching(&trailing_mean(m, CROSSING_WINDOW), level)),
        mean_curve_raw: mean.as_ref().and_then(|m| first_reaching(m, level)),
        per_seed: seeds
            .iter()
            .map(|s| first_reaching(&trailing_mean(s, CROSSING_WINDOW), level))
            .collect(),
    }
}

/// Our result against the thesis's number for one method and level.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Verdict {
    /// The thesis gives no number.
    NotStated,
    /// Reached within a factor of 2 of the thesis's queries.
    Agrees {
        /// Ours over the thesis's.
        ratio: f64,
    },
    /// Reached with fewer than half the thesis's queries.
    Fewer {
        /// Ours over the thesis's.
        ratio: f64,
    },
    /// Reached with more than twice the thesis's queries.
    More {
        /// Ours over the thesis's.
        ratio: f64,
    },
    /// Not reached, but our runs stopped before the thesis's number.
    TooShort {
        /// Where our runs stop.
        ran_to: f64,
    },
    /// Not reached although our runs went past the thesis's number.
    NotReached {
        /// Where our runs stop.
        ran_to: f64,
    },
    /// Reached where the thesis says it was not.
    ReachedAgainstThesis {
        /// Where we reached it.
        at: f64,
    },
    /// Neither reached it.
    AgreesNotReached,
}

impl Verdict {
    /// Whether it is a disagreement with the thesis.
    pub fn disagrees(self) -> bool {
        matches!(
            self,
            Verdict::Fewer { .. }
                | Verdict::More { .. }
                | Verdict::NotReached { .. }
                | Verdict::ReachedAgainstThesis { .. }
        )
    }
}

/// Compares our mean-curve crossing `ours` (runs stopped at `ran_to` queries) with the thesis.
pub fn verdict(ours: Option<f64>, ran_to: f64, thesis: Option<&ThesisValue>) -> Verdict {
    match (thesis, ours) {
        (None, _) => Verdict::NotStated,
        (Some(ThesisValue::Reached { queries }), Some(o)) => {
            let ratio = o / queries;
            if (0.5..=2.0).contains(&ratio) {
                Verdict::Agrees { ratio }
            } else if ratio < 0.5 {
                Verdict::Fewer { ratio }
            } else {
                Verdict::More { ratio }
            }
        }
        (Some(ThesisValue::Reached { queries }), None) if ran_to < *queries => Verdict::TooShort { ran_to },
        (Some(ThesisValue::Reached { .. }), None) => Verdict::NotReached { ran_to },
        (Some(ThesisValue::NotReached { not_reached_by }), Some(o)) if o <= *not_reached_by => {
            Verdict::ReachedAgainstThesis { at: o }
        }
        (Some(ThesisValue::NotReached { .. }), _) => Verdict::AgreesNotReached,
    }
}

/// The thesis's central claim, counted: of the other methods, how many needed fewer queries
/// than the baseline to reach a level.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct AgainstBaseline {
    /// Reached it with fewer queries, or reached it before the baseline's runs ended unreached.
    pub fewer: usize,
    /// Needed more, or ran at least as long as the baseline needed without reaching it.
    pub more: usize,
    /// Undecided: the runs that did not reach it stopped too soon to tell.
    pub open: usize,
}

/// Where one method reached a level, for the count against the baseline: the crossing, and the
/// queries its runs went to.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Crossing {
    /// The first crossing, if any.
    pub at: Option<f64>,
    /// The queries the runs went to (for a crossing that is not there, how far it was looked for).
    pub ran_to: f64,
}

impl Crossing {
    /// The thesis's value as a crossing: reached at its queries, or not within its range.
    pub fn of_thesis(value: &ThesisValue) -> Crossing {
        match *value {
            ThesisValue::Reached { queries } => Crossing {
                at: Some(queries),
                ran_to: queries,
            },
            ThesisValue::NotReached { not_reached_by } => Crossing {
                at: None,
                ran_to: not_reached_by,
            },
        }
    }
}

/// Counts the methods (all but `baseline`, an index into `crossings`) against the baseline. A
/// method that did not reach the level counts as needing more only if its runs went at least as
/// far as the baseline's crossing; one that reached it where the baseline did not counts as
/// needing fewer only if it did so before the baseline's runs ended. Anything else is open.
pub fn against_baseline(crossings: &[Crossing], baseline: usize) -> AgainstBaseline {
    let b = crossings[baseline];
    let mut count = AgainstBaseline {
        fewer: 0,
        more: 0,
        open: 0,
    };
    for (i, m) in crossings.iter().enumerate() {
        if i == baseline {
            continue;
        }
        match (m.at, b.at) {
            (Some(q), Some(d)) if q < d => count.fewer += 1,
            (Some(_), Some(_)) => count.more += 1,
            (Some(q), None) if q <= b.ran_to => count.fewer += 1,
            (None, Some(d)) if m.ran_to >= d => count.more += 1,
            _ => count.open += 1,
        }
    }
    count
}

/// The methods' ordering at the end of the runs.
#[derive(Clone, Debug, PartialEq)]
pub struct FinalRanking {
    /// Every method with a value, best first: (id, label, mean over seeds of each seed's last points).
    pub ours: Vec<(String, String, f64)>,
    /// Our order of the methods the thesis ranks.
    pub our_order: Vec<String>,
    /// Whether it is the thesis's order.
    pub agrees: bool,
}

/// Ranks the methods by the mean of each seed's last `order.last` points of `order.metric`.
pub fn final_ranking(order: &FinalOrder, methods: &[&MethodRuns]) -> FinalRanking {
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
    let our_order: Vec<String> = ours
        .iter()
        .filter(|(id, _, _)| order.thesis.contains(id))
        .map(|(id, _, _)| id.clone())
        .collect();
    let agrees = our_order == order.thesis;
    FinalRanking {
        ours,
        our_order,
        agrees,
    }
}

/// The settings in which the methods' run configs differ: each differing setting's dotted path
/// with every method's value (compact JSON; `—` where a method does not have it), in path order.
/// `configs` holds each method's config as JSON; `label` is left out. Objects are compared field
/// by field, but a tagged object (with `kind` or `name`) whose tag differs between the methods is
/// one setting (`learner.dropout`: `{"kind":"mc",...}` against `{"kind":"concrete",...}`).
pub fn differences(configs: &[serde_json::Value]) -> Vec<(String, Vec<String>)> {
    let values: Vec<Option<&serde_json::Value>> = configs.iter().map(Some).collect();
    let mut rows = Vec::new();
    compare_at("", &values, &mut rows);
    rows.retain(|(path, _)| path != "label");
    rows
}

fn tag(v: &serde_json::Value) -> Option<&serde_json::Value> {
    v.get("kind").or_else(|| v.get("name"))
}

fn compare_at(path: &str, values: &[Option<&serde_json::Value>], rows: &mut Vec<(String, Vec<String>)>) {
    let objects: Vec<&serde_json::Map<String, serde_json::Value>> =
        values.iter().filter_map(|v| v.and_then(|v| v.as_object())).collect();
    let one_tag = values.iter().all(|v| v.map(tag) == values[0].map(tag));
    if objects.len() == values.len() && one_tag {
        let mut keys: Vec<&String> = objects.iter().flat_map(|o| o.keys()).collect();
        keys.sort();
        keys.dedup();
        for key in keys {
            let inner: Vec<Option<&serde_json::Value>> = objects.iter().map(|o| o.get(key)).collect();
            let sub = if path.is_empty() {
                key.clone()
            } else {
                format!("{path}.{key}")
            };
            compare_at(&sub, &inner, rows);
        }
        return;
    }
    let cells: Vec<String> = values
        .iter()
        .map(|v| v.map_or_else(|| "—".to_string(), |v| v.to_string()))
        .collect();
    if cells.iter().any(|c| c != &cells[0]) {
        rows.push((path.to_string(), cells));
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    #[test]
    fn verdicts_compare_within_a_factor_of_two_and_say_when_runs_are_too_short() {
        let reached = ThesisValue::Reached { queries: 200.0 };
        assert_eq!(
            verdict(Some(300.0), 1000.0, Some(&reached)),
            Verdict::Agrees { ratio: 1.5 }
        );
        assert_eq!(
            verdict(Some(900.0), 1000.0, Some(&reached)),
            Verdict::More { ratio: 4.5 }
        );
        assert_eq!(
            verdict(Some(50.0), 1000.0, Some(&reached)),
            Verdict::Fewer { ratio: 0.25 }
        );
        assert_eq!(
            verdict(None, 1000.0, Some(&reached)),
            Verdict::NotReached { ran_to: 1000.0 }
        );
        assert_eq!(
            verdict(None, 100.0, Some(&reached)),
            Verdict::TooShort { ran_to: 100.0 }
        );
        let not = ThesisValue::NotReached {
            not_reached_by: 15000.0,
        };
        assert_eq!(verdict(None, 5000.0, Some(&not)), Verdict::AgreesNotReached);
        assert_eq!(
            verdict(Some(4000.0), 5000.0, Some(&not)),
            Verdict::ReachedAgainstThesis { at: 4000.0 }
        );
        assert_eq!(verdict(Some(1.0), 5.0, None), Verdict::NotStated);
        assert!(!Verdict::TooShort { ran_to: 1.0 }.disagrees());
        assert!(Verdict::More { ratio: 3.0 }.disagrees());
    }

    fn at(q: Option<f64>, ran_to: f64) -> Crossing {
        Crossing { at: q, ran_to }
    }

    #[test]
    fn methods_are_counted_against_the_baseline_whatever_its_position() {
        // Baseline at index 1 reached at 500: one faster, one slower, one that ran past 500
        // without reaching it, one that stopped at 400 unreached (undecided).
        let crossings = [
            at(Some(100.0), 1000.0),
            at(Some(500.0), 3000.0),
            at(Some(900.0), 1000.0),
            at(None, 1000.0),
            at(None, 400.0),
        ];
        assert_eq!(
            against_baseline(&crossings, 1),
            AgainstBaseline {
                fewer: 1,
                more: 2,
                open: 1
            }
        );
        // The baseline never reached it within 50: reached at 10 is fewer, at 80 undecided,
        // never is undecided.
        let crossings = [
            at(None, 50.0),
            at(Some(10.0), 100.0),
            at(Some(80.0), 100.0),
            at(None, 100.0),
        ];
        assert_eq!(
            against_baseline(&crossings, 0),
            AgainstBaseline {
                fewer: 1,
                more: 0,
                open: 2
            }
        );
    }

    #[test]
    fn the_thesiss_values_count_like_runs() {
        // LunarLander's: DAgger ~2800, uniform ~200, QBC not reached by 800, QBC + density ~320.
        let thesis = [
            ThesisValue::Reached { queries: 2800.0 },
            ThesisValue::Reached { queries: 200.0 },
            ThesisValue::NotReached { not_reached_by: 800.0 },
            ThesisValue::Reached { queries: 320.0 },
        ];
        let crossings: Vec<Crossing> = thesis.iter().map(Crossing::of_thesis).collect();
        assert_eq!(
            against_baseline(&crossings, 0),
            AgainstBaseline {
                fewer: 2,
                more: 0,
                open: 1
            }
        );
    }

    fn runs(method: &str, ends: &[f64]) -> MethodRuns {
        let records = ends
            .iter()
            .map(|&y| vec![crate::curves::record(1, 10, None, y)])
            .collect();
        MethodRuns {
            method: method.into(),
            label: method.to_uppercase(),
            records,
            summaries: vec![],
            spans: vec![],
        }
    }

    #[test]
    fn the_final_ranking_orders_by_the_seed_mean_and_compares_only_ranked_methods() {
        let order = FinalOrder {
            metric: Metric::TrainReturn,
            last: 1,
            thesis: vec!["qbc".into(), "dagger".into()],
            cause: None,
        };
        let methods = [
            runs("dagger", &[5.0, 7.0]),
            runs("uniform", &[9.0]),
            runs("qbc", &[8.0]),
        ];
        let r = final_ranking(&order, &methods.iter().collect::<Vec<_>>());
        assert_eq!(
            r.ours.iter().map(|(id, _, v)| (id.as_str(), *v)).collect::<Vec<_>>(),
            vec![("uniform", 9.0), ("qbc", 8.0), ("dagger", 6.0)]
        );
        assert_eq!(r.our_order, vec!["qbc", "dagger"]);
        assert!(r.agrees, "uniform is not ranked by the thesis");
    }

    fn row(path: &str, cells: &[&str]) -> (String, Vec<String>) {
        (path.to_string(), cells.iter().map(|c| c.to_string()).collect())
    }

    #[test]
    fn differences_list_only_the_settings_that_differ() {
        let a = json!({"label": "A", "env": "e", "selector": {"name": "all"}, "loop": {"iterations": 5, "eval_every": 1},
                       "learner": {"dropout": {"kind": "mc", "rate": 0.05}, "training": {"max_steps": null}}});
        let b = json!({"label": "B", "env": "e", "selector": {"name": "qbc", "measure": "entropy"}, "loop": {"iterations": 5, "eval_every": 10},
                       "learner": {"dropout": {"kind": "mc", "rate": 0.1}, "training": {"max_steps": 50}}});
        let c = json!({"label": "C", "env": "e", "selector": {"name": "all"}, "loop": {"iterations": 5, "eval_every": 1},
                       "learner": {"dropout": {"kind": "concrete", "init_rate": 0.1}, "training": {"max_steps": null}}});
        assert_eq!(
            differences(&[a.clone(), b]),
            vec![
                row("learner.dropout.rate", &["0.05", "0.1"]),
                row("learner.training.max_steps", &["null", "50"]),
                row("loop.eval_every", &["1", "10"]),
                row(
                    "selector",
                    &[r#"{"name":"all"}"#, r#"{"measure":"entropy","name":"qbc"}"#]
                ),
            ]
        );
        assert_eq!(
            differences(&[a, c]),
            vec![row(
                "learner.dropout",
                &[r#"{"kind":"mc","rate":0.05}"#, r#"{"init_rate":0.1,"kind":"concrete"}"#]
            )]
        );
    }
}
