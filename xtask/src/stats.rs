//! Summary statistics shared by the subcommands (mean, median, shares).

/// The mean of `xs` (0 for an empty slice).
pub fn mean(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        0.0
    } else {
        xs.iter().sum::<f64>() / xs.len() as f64
    }
}

/// The median of `xs` (the mean of the two middle values for an even count; 0 when empty).
pub fn median(xs: &[f64]) -> f64 {
    if xs.is_empty() {
        return 0.0;
    }
    let mut v = xs.to_vec();
    v.sort_by(f64::total_cmp);
    let n = v.len();
    if n % 2 == 1 {
        v[n / 2]
    } else {
        0.5 * (v[n / 2 - 1] + v[n / 2])
    }
}

/// The share of `xs` at or above `threshold`.
pub fn share_at_least(xs: &[f64], threshold: f64) -> f64 {
    if xs.is_empty() {
        0.0
    } else {
        xs.iter().filter(|&&x| x >= threshold).count() as f64 / xs.len() as f64
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn summaries_of_small_samples() {
        assert_eq!(mean(&[1.0, 2.0, 6.0]), 3.0);
        assert_eq!(median(&[5.0, 1.0, 3.0]), 3.0);
        assert_eq!(median(&[4.0, 1.0, 3.0, 2.0]), 2.5);
        assert_eq!(share_at_least(&[199.9, 200.0, 250.0, -100.0], 200.0), 0.5);
        assert_eq!(median(&[]), 0.0);
    }
}
