//! Learning curves over seeds: each seed's points held as a step function on a common grid, their
//! mean with a 95% Student-t confidence band, and the queries at which a curve reaches a level.

use il_core::IterationRecord;

use crate::experiment::{Metric, XAxis};

/// One seed's curve: (x, y) points in increasing x.
pub type Series = Vec<(f64, f64)>;

/// The points of `metric` against `x` in one run's records, moving-averaged over `smooth` points.
pub fn series(records: &[IterationRecord], metric: Metric, x: XAxis, smooth: usize) -> Series {
    let raw: Vec<(f64, f64)> = records
        .iter()
        .filter_map(|r| {
            let y = metric.of(r)?;
            let x = match x {
                XAxis::Queries => r.total_queries as f64,
                XAxis::Iteration => r.iteration as f64,
            };
            y.is_finite().then_some((x, y))
        })
        .collect();
    let w = smooth.max(1);
    (0..raw.len())
        .map(|i| {
            let from = (i + 1).saturating_sub(w);
            let window = &raw[from..=i];
            (raw[i].0, window.iter().map(|p| p.1).sum::<f64>() / window.len() as f64)
        })
        .collect()
}

/// The value of a step-function curve at `x`: the last point at or before `x`.
pub fn value_at(s: &Series, x: f64) -> Option<f64> {
    let i = s.partition_point(|p| p.0 <= x);
    (i > 0).then(|| s[i - 1].1)
}

/// The mean of several seeds' curves on a grid, with a 95% band.
#[derive(Clone, Debug, PartialEq)]
pub struct Band {
    /// Grid x values.
    pub x: Vec<f64>,
    /// Mean over seeds.
    pub mean: Vec<f64>,
    /// Lower end of the 95% interval (the mean where there is one seed).
    pub low: Vec<f64>,
    /// Upper end.
    pub high: Vec<f64>,
    /// Seeds averaged.
    pub seeds: usize,
}

/// The 0.975 quantile of Student's t with `df` degrees of freedom (two-sided 95%), exact (statrs'
/// inverse CDF); NaN for 0.
pub fn t975(df: usize) -> f64 {
    use statrs::distribution::{ContinuousCDF, StudentsT};
    match StudentsT::new(0.0, 1.0, df as f64) {
        Ok(t) if df > 0 => t.inverse_cdf(0.975),
        _ => f64::NAN,
    }
}

/// Mean and half-width of the 95% t interval of `values` (half-width 0 for one value).
pub fn mean_ci(values: &[f64]) -> (f64, f64) {
    let n = values.len();
    let mean = values.iter().sum::<f64>() / n as f64;
    if n < 2 {
        return (mean, 0.0);
    }
    let var = values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1) as f64;
    (mean, t975(n - 1) * (var / n as f64).sqrt())
}

/// No bound on a metric's values.
#[cfg(test)]
pub const UNBOUNDED: (f64, f64) = (f64::NEG_INFINITY, f64::INFINITY);

/// Averages the seeds' curves over the x range they all cover (up to `x_max`), on `points` grid
/// points, the band clipped to `range` (a rate's `[0, 1]`: a mean of values in a range lies in it,
/// and so does the truth the band brackets).
pub fn band(seeds: &[Series], points: usize, x_max: Option<f64>, range: (f64, f64)) -> Option<Band> {
    let seeds: Vec<&Series> = seeds.iter().filter(|s| !s.is_empty()).collect();
    if seeds.is_empty() {
        return None;
    }
    let start = seeds.iter().map(|s| s[0].0).fold(f64::NEG_INFINITY, f64::max);
    let mut end = seeds.iter().map(|s| s[s.len() - 1].0).fold(f64::INFINITY, f64::min);
    if let Some(m) = x_max {
        end = end.min(m);
    }
    if end < start {
        return None;
    }
    // The grid holds every seed's own x values too, so no step of any seed is skipped.
    let mut x: Vec<f64> = (0..points.max(2))
        .map(|k| start + (end - start) * k as f64 / (points.max(2) - 1) as f64)
        .chain(
            seeds
                .iter()
                .flat_map(|s| s.iter().map(|p| p.0))
                .filter(|&v| v >= start && v <= end),
        )
        .collect();
    x.sort_by(f64::total_cmp);
    x.dedup();
    let mut b = Band {
        x: Vec::new(),
        mean: Vec::new(),
        low: Vec::new(),
        high: Vec::new(),
        seeds: seeds.len(),
    };
    for &xi in &x {
        let values: Vec<f64> = seeds.iter().filter_map(|s| value_at(s, xi)).collect();
        if values.len() != seeds.len() {
            continue;
        }
        let (m, h) = mean_ci(&values);
        b.x.push(xi);
        b.mean.push(m);
        b.low.push((m - h).clamp(range.0, range.1));
        b.high.push((m + h).clamp(range.0, range.1));
    }
    Some(b)
}

/// A step-function curve averaged over a trailing window: each point's value becomes the mean of
/// the curve over `[x - window, x]` (from the curve's start where the window reaches before it);
/// a window of 0 leaves the curve as it is.
pub fn trailing_mean(s: &[(f64, f64)], window: f64) -> Series {
    if window <= 0.0 {
        return s.to_vec();
    }
    let mut out = Vec::with_capacity(s.len());
    let mut from = 0; // the first point whose segment ends after the window's start
    for (i, &(x, y)) in s.iter().enumerate() {
        let start = (x - window).max(s[0].0);
        if x <= start {
            out.push((x, y));
            continue;
        }
        while from + 1 <= i && s[from + 1].0 <= start {
            from += 1;
        }
        // Segments [s[k].0, s[k + 1].0) hold s[k].1; the last one ends at x.
        let mut area = 0.0;
        for k in from..i {
            let a = s[k].0.max(start);
            let b = s[k + 1].0.min(x);
            if b > a {
                area += s[k].1 * (b - a);
            }
        }
        out.push((x, area / (x - start)));
    }
    out
}

/// The first x at which a curve is at or above `level`.
pub fn first_reaching(s: &[(f64, f64)], level: f64) -> Option<f64> {
    s.iter().find(|p| p.1 >= level - 1e-9).map(|p| p.0)
}

/// A record with the fields the curves read, for tests.
#[cfg(test)]
pub fn record(iteration: usize, total_queries: u64, eval: Option<f64>, train_return: f64) -> IterationRecord {
    IterationRecord {
        iteration,
        total_queries,
        queries: 1,
        labelled: 0,
        beta: 0.0,
        budget: 1,
        train_return,
        train_steps: 0,
        train_success: None,
        eval_mean_return: eval,
        eval_success_rate: None,
        eval_mean_length: None,
        mean_utility: None,
        train_loss: None,
        dropout_rates: Vec::new(),
        wall_seconds: 0.0,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_band_of_identical_seeds_has_no_width_and_follows_the_steps() {
        let s: Series = vec![(1.0, 0.0), (3.0, 1.0), (5.0, 2.0)];
        let b = band(&[s.clone(), s], 5, None, UNBOUNDED).unwrap();
        assert_eq!(b.x.first(), Some(&1.0));
        assert_eq!(b.x.last(), Some(&5.0));
        for i in 0..b.x.len() {
            assert_eq!(b.low[i], b.mean[i]);
            let want = if b.x[i] < 3.0 {
                0.0
            } else if b.x[i] < 5.0 {
                1.0
            } else {
                2.0
            };
            assert_eq!(b.mean[i], want, "at x = {}", b.x[i]);
        }
    }

    #[test]
    fn the_band_covers_only_the_range_every_seed_reaches() {
        let a: Series = vec![(0.0, 1.0), (10.0, 3.0)];
        let b: Series = vec![(2.0, 5.0), (6.0, 7.0)];
        let band = band(&[a, b], 3, None, UNBOUNDED).unwrap();
        assert_eq!(band.x.first(), Some(&2.0));
        assert_eq!(band.x.last(), Some(&6.0));
        assert_eq!(band.mean[0], 3.0);
        assert_eq!(*band.mean.last().unwrap(), 4.0);
    }

    #[test]
    fn the_confidence_interval_uses_exact_student_t_quantiles() {
        let (m, h) = mean_ci(&[1.0, 2.0, 3.0]);
        assert_eq!(m, 2.0);
        // t_{0.975, 2} = 4.302653 (tables give 4.303).
        assert!((h - 4.302_653 * (1.0f64 / 3.0).sqrt()).abs() < 1e-5, "{h}");
        assert_eq!(mean_ci(&[4.0]), (4.0, 0.0));
        // Beyond any table's rows: t_31 = 2.0395, t_60 = 2.0003, and towards the normal's 1.95996.
        for (df, want) in [(4, 2.776_445), (31, 2.039_513), (60, 2.000_298), (100_000, 1.959_988)] {
            assert!((t975(df) - want).abs() < 1e-5, "t975({df}) = {}", t975(df));
        }
        assert!(t975(0).is_nan());
    }

    #[test]
    fn the_trailing_mean_averages_the_step_function_over_its_window() {
        // 0 from x = 0 to 10, then 100: at x = 20 with a window of 20, half of it is 0.
        let s: Series = vec![(0.0, 0.0), (10.0, 100.0), (20.0, 100.0), (30.0, 0.0)];
        let m = trailing_mean(&s, 20.0);
        assert_eq!(m[0], (0.0, 0.0));
        assert_eq!(m[1], (10.0, 0.0), "the window [0, 10] holds 0 throughout");
        assert_eq!(m[2], (20.0, 50.0));
        assert_eq!(
            m[3],
            (30.0, 100.0),
            "[10, 30] holds 100; the drop at 30 has no width yet"
        );
        assert_eq!(trailing_mean(&s, 0.0), s);
        // One lucky point does not cross a level the smoothed curve only nears.
        let noisy: Series = (0..40)
            .map(|i| (i as f64, if i == 5 { 300.0 } else { 150.0 }))
            .collect();
        assert_eq!(first_reaching(&noisy, 200.0), Some(5.0));
        assert_eq!(first_reaching(&trailing_mean(&noisy, 25.0), 200.0), None);
    }

    #[test]
    fn bands_of_a_rate_stay_within_zero_and_one() {
        let a: Series = vec![(1.0, 1.0)];
        let b: Series = vec![(1.0, 0.8)];
        let clipped = band(&[a.clone(), b.clone()], 2, None, (0.0, 1.0)).unwrap();
        let free = band(&[a, b], 2, None, UNBOUNDED).unwrap();
        assert!(
            free.high[0] > 1.0,
            "an unclipped t band over 2 seeds runs past 1: {}",
            free.high[0]
        );
        assert_eq!(clipped.high[0], 1.0);
        assert_eq!(clipped.low[0], free.low[0].max(0.0));
        assert_eq!(clipped.mean, free.mean);
    }

    #[test]
    fn smoothing_averages_the_trailing_window_and_threshold_finds_the_first_crossing() {
        let records: Vec<IterationRecord> = [10.0, 30.0, 50.0]
            .iter()
            .enumerate()
            .map(|(i, &r)| record(i + 1, 100 * (i as u64 + 1), Some(r), 0.0))
            .collect();
        let s = series(&records, Metric::EvalReturn, XAxis::Queries, 2);
        assert_eq!(s, vec![(100.0, 10.0), (200.0, 20.0), (300.0, 40.0)]);
        assert_eq!(first_reaching(&s, 20.0), Some(200.0));
        assert_eq!(first_reaching(&s, 41.0), None);
    }
}
