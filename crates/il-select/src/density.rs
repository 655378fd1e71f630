//! Density weighting (thesis eq. 3.4): multiply any utility by the state's mean similarity to
//! the pool, raised to a weight, so outliers lose to states the learner is likely to meet.

use crate::config::Similarity;
use crate::rank::Utility;
use faer::linalg::matmul::matmul;
use faer::{Accum, Mat, Par};
use il_core::{Learner, Pool, SeededRng, SelectError};

/// Rows of the distance matrix computed at once, to bound memory on large pools.
const BLOCK_ROWS: usize = 512;

/// Mean similarity of each of `points` (rows of equal length) to all of them.
///
/// Squared distances come from one matrix product per block of rows,
/// `|a|^2 + |b|^2 - 2 a.b`, clamped at 0 against rounding.
pub fn mean_similarity(points: &[Vec<f64>], similarity: Similarity) -> Vec<f64> {
    let n = points.len();
    if n == 0 {
        return Vec::new();
    }
    let d = points[0].len();
    let x = Mat::<f64>::from_fn(n, d, |i, j| points[i][j]);
    let norms: Vec<f64> = points.iter().map(|p| p.iter().map(|v| v * v).sum()).collect();
    let mut out = Vec::with_capacity(n);
    for start in (0..n).step_by(BLOCK_ROWS) {
        let rows = BLOCK_ROWS.min(n - start);
        let mut gram = Mat::<f64>::zeros(rows, n);
        matmul(
            gram.as_mut(),
            Accum::Replace,
            x.as_ref().subrows(start, rows),
            x.as_ref().transpose(),
            -2.0,
            Par::Seq,
        );
        for r in 0..rows {
            let i = start + r;
            let dist = (0..n).map(|j| (gram[(r, j)] + norms[i] + norms[j]).max(0.0).sqrt());
            out.push(match similarity {
                Similarity::InverseMeanDistance { epsilon } => 1.0 / (dist.sum::<f64>() / n as f64 + epsilon),
                Similarity::MeanInverseDistance => dist.map(|d| 1.0 / (1.0 + d)).sum::<f64>() / n as f64,
                Similarity::Gaussian { bandwidth } => {
                    dist.map(|d| (-d * d / (2.0 * bandwidth * bandwidth)).exp())
                        .sum::<f64>()
                        / n as f64
                }
            });
        }
    }
    out
}

/// Wraps a utility `phi` into `phi(u) * (mean sim(u, U))^weight` (eq. 3.4).
///
/// Similarity is computed over the same learner-driven states the utility is computed over (the
/// original code mixed all visited states into the density but only learner states into the
/// utility). `features` restricts the distance to a range of the observation (for Fetch, the
/// `observation` part without the goal, which is constant within an episode).
#[derive(Clone, Debug, PartialEq)]
pub struct DensityWeighted<U> {
    /// The utility being weighted.
    pub inner: U,
    /// The exponent gamma (thesis: 1).
    pub weight: f64,
    /// How distance becomes similarity.
    pub similarity: Similarity,
    /// The observation values `start..end` that distances use; all when `None`.
    pub features: Option<(usize, usize)>,
    name: String,
}

impl<U: Utility> DensityWeighted<U> {
    /// Density weighting of `inner` with weight `gamma` and the default similarity.
    pub fn new(inner: U, weight: f64) -> Self {
        let name = format!("{}+density", inner.name());
        DensityWeighted {
            inner,
            weight,
            similarity: Similarity::default(),
            features: None,
            name,
        }
    }

    /// Uses another similarity.
    pub fn with_similarity(mut self, similarity: Similarity) -> Self {
        self.similarity = similarity;
        self
    }

    /// Restricts distances to observation values `start..end`.
    pub fn with_features(mut self, start: usize, end: usize) -> Self {
        self.features = Some((start, end));
        self
    }
}

impl<U: Utility> Utility for DensityWeighted<U> {
    fn name(&self) -> &str {
        &self.name
    }

    fn utilities(
        &mut self,
        pool: &Pool,
        states: &[usize],
        learner: &mut dyn Learner,
        rng: &mut SeededRng,
    ) -> Result<Vec<f64>, SelectError> {
        let phi = self.inner.utilities(pool, states, learner, rng)?;
        let mut points = Vec::with_capacity(states.len());
        for &i in states {
            let v = pool.entries()[i].obs.to_vec();
            let (start, end) = self.features.unwrap_or((0, v.len()));
            let Some(part) = v.get(start..end) else {
                return Err(SelectError::Other(format!(
                    "density features {start}..{end} are outside an observation of {} values",
                    v.len()
                )));
            };
            points.push(part.iter().map(|&x| f64::from(x)).collect());
        }
        let density = mean_similarity(&points, self.similarity);
        Ok(phi.iter().zip(&density).map(|(u, s)| u * s.powf(self.weight)).collect())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use il_core::Check;

    #[test]
    fn distances_from_the_matrix_product_match_direct_ones() {
        let pts = vec![vec![0.0, 0.0], vec![3.0, 4.0], vec![0.0, 1.0]];
        let s = mean_similarity(&pts, Similarity::InverseMeanDistance { epsilon: 0.0 });
        // Mean distances: (0 + 5 + 1) / 3, (5 + 0 + sqrt 18) / 3, (1 + sqrt 18 + 0) / 3.
        let expected = [3.0 / 6.0, 3.0 / (5.0 + 18f64.sqrt()), 3.0 / (1.0 + 18f64.sqrt())];
        for (a, b) in s.iter().zip(expected) {
            assert!((a - b).abs() < 1e-9, "{s:?}");
        }
    }

    #[test]
    fn every_similarity_prefers_the_dense_state() {
        // Three points together and one far away.
        let pts = vec![vec![0.0], vec![0.1], vec![0.2], vec![5.0]];
        for sim in [
            Similarity::default(),
            Similarity::MeanInverseDistance,
            Similarity::Gaussian { bandwidth: 1.0 },
        ] {
            let s = mean_similarity(&pts, sim);
            assert!(s[1] > s[3] && s[0] > s[3], "{sim:?}: {s:?}");
        }
    }

    #[test]
    fn blocks_cover_large_pools() {
        let pts: Vec<Vec<f64>> = (0..1100).map(|i| vec![f64::from(i) * 0.01]).collect();
        let s = mean_similarity(&pts, Similarity::MeanInverseDistance);
        assert_eq!(s.len(), 1100);
        // The middle of a uniform line is the densest point, the ends the sparsest.
        assert!(s[550] > s[0] && s[550] > s[1099]);
        assert!((s[0] - s[1099]).abs() < 1e-9);
    }

    #[test]
    fn bad_similarity_parameters_name_the_field() {
        let at = il_core::FieldPath::root().field("selector").field("similarity");
        let err = Similarity::Gaussian { bandwidth: 0.0 }.check_at(&at).unwrap_err();
        assert_eq!(err.field, "selector.similarity.bandwidth");
    }
}
