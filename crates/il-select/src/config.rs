//! Selector configs as written in experiment files, checked once; always compiled, whatever the
//! features, so a config naming a compiled-out selector parses and then says which feature to
//! enable.

use il_core::{Check, ConfigError, FieldPath};
use serde::{Deserialize, Serialize};

/// How a committee's disagreement at one state is measured.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum QbcMeasure {
    /// Jensen-Shannon divergence with equal weights, log base 2 (eq. 3.1):
    /// `H(mean p) - mean H(p)`, in [0, log2(classes)]. The thesis's choice.
    #[default]
    JensenShannon,
    /// Mean KL divergence of each member to the consensus `mean p`, in nats (the original code's
    /// `QBC_KL`). Mathematically it equals the Jensen-Shannon divergence times ln 2, so it ranks
    /// states the same way; it is kept for parity with the original.
    KlToConsensus,
    /// Entropy of the consensus `mean p`, in nats: uncertainty of the averaged policy, which also
    /// counts states where every member agrees on a flat distribution.
    Entropy,
}

/// How the per-dimension variances of the committee's means become one number.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum VarianceRule {
    /// Sum over action dimensions of the variance of the members' means (the original code with
    /// plain MC dropout).
    #[default]
    Sum,
    /// Euclidean norm of the per-dimension variance vector (the original code with concrete
    /// dropout and a heteroscedastic learner).
    Norm,
}

/// A similarity that decreases with Euclidean distance, averaged over the pool.
///
/// For state `u` with distances `d(u, u')` to the `n` pool states (itself included):
/// - `inverse_mean_distance` (default, the original code): `1 / (mean d + epsilon)`;
/// - `mean_inverse_distance`: `mean 1 / (1 + d)`;
/// - `gaussian`: `mean exp(-d^2 / (2 bandwidth^2))`.
///
/// The thesis says it "uses Euclidean distance as sim"; a similarity must grow as distance
/// shrinks, so each of these is a decreasing function of it.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Similarity {
    /// `1 / (mean distance + epsilon)`.
    InverseMeanDistance {
        /// Keeps the inverse finite for a pool of identical states (original: 1e-3).
        #[serde(default = "default_epsilon")]
        epsilon: f64,
    },
    /// `mean 1 / (1 + distance)`, in (0, 1].
    MeanInverseDistance,
    /// `mean exp(-distance^2 / (2 bandwidth^2))`, in (0, 1].
    Gaussian {
        /// Kernel width, in observation units.
        bandwidth: f64,
    },
}

fn default_epsilon() -> f64 {
    1e-3
}

impl Default for Similarity {
    fn default() -> Self {
        Similarity::InverseMeanDistance {
            epsilon: default_epsilon(),
        }
    }
}

impl Check for Similarity {
    type Checked = ();

    /// Checks the parameters; `at` is the similarity's path in the config.
    fn check_at(&self, at: &FieldPath) -> Result<(), ConfigError> {
        match *self {
            Similarity::InverseMeanDistance { epsilon } if !(epsilon > 0.0 && epsilon.is_finite()) => {
                Err(at.field("epsilon").error(epsilon, "must be a positive number"))
            }
            Similarity::Gaussian { bandwidth } if !(bandwidth > 0.0 && bandwidth.is_finite()) => {
                Err(at.field("bandwidth").error(bandwidth, "must be a positive number"))
            }
            _ => Ok(()),
        }
    }
}

/// A selector as named in a config: `{"name": "qbc", "measure": "jensen_shannon"}`.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "name", rename_all = "snake_case", deny_unknown_fields)]
pub enum SelectorConfig {
    /// Classic DAgger: label every learner-driven state (feature `all`).
    All,
    /// B states uniformly without replacement (feature `uniform`).
    Uniform,
    /// Query-by-committee (feature `qbc`).
    Qbc {
        /// The disagreement measure (default: Jensen-Shannon).
        #[serde(default)]
        measure: QbcMeasure,
    },
    /// Predictive variance of continuous actions (feature `uncertainty`).
    Uncertainty {
        /// How per-dimension variances are combined (default: sum).
        #[serde(default)]
        rule: VarianceRule,
    },
    /// Density weighting of a utility selector (feature `density`).
    Density {
        /// The weighted selector: `qbc`, `uncertainty` or another `density`.
        inner: Box<SelectorConfig>,
        /// The exponent gamma (default 1, as in the thesis).
        #[serde(default = "one")]
        weight: f64,
        /// The similarity (default: the original's `1 / (mean distance + 1e-3)`).
        #[serde(default)]
        similarity: Similarity,
        /// Observation values `[start, end)` that distances use (default: all).
        #[serde(default)]
        features: Option<(usize, usize)>,
    },
}

fn one() -> f64 {
    1.0
}

impl SelectorConfig {
    /// The config name (`all`, `uniform`, `qbc`, `uncertainty`, `density`).
    pub fn name(&self) -> &'static str {
        match self {
            SelectorConfig::All => "all",
            SelectorConfig::Uniform => "uniform",
            SelectorConfig::Qbc { .. } => "qbc",
            SelectorConfig::Uncertainty { .. } => "uncertainty",
            SelectorConfig::Density { .. } => "density",
        }
    }

    /// The cargo feature of il-select that compiles this selector in.
    pub fn feature(&self) -> &'static str {
        self.name()
    }

    /// Whether the selector ranks states by a utility (and so can be density-weighted).
    pub fn has_utility(&self) -> bool {
        matches!(
            self,
            SelectorConfig::Qbc { .. } | SelectorConfig::Uncertainty { .. } | SelectorConfig::Density { .. }
        )
    }

    /// An error unless this selector ranks states by a utility; it names the `name` field below
    /// `at`, with `reason` saying what needs the utility.
    pub(crate) fn require_utility(&self, at: &FieldPath, reason: &str) -> Result<(), ConfigError> {
        if self.has_utility() {
            Ok(())
        } else {
            Err(at.field("name").error(self.name(), reason))
        }
    }
}

impl Check for SelectorConfig {
    type Checked = ();

    /// Checks every value; `at` is the selector's path in the enclosing config (`selector`).
    fn check_at(&self, at: &FieldPath) -> Result<(), ConfigError> {
        if let SelectorConfig::Density {
            inner,
            weight,
            similarity,
            features,
        } = self
        {
            let inner_at = at.field("inner");
            inner.require_utility(
                &inner_at,
                "density weighting needs a selector with a utility: qbc, uncertainty or density",
            )?;
            inner.check_at(&inner_at)?;
            if !(weight.is_finite() && *weight >= 0.0) {
                return Err(at.field("weight").error(weight, "must be a finite number >= 0"));
            }
            similarity.check_at(&at.field("similarity"))?;
            if let Some((start, end)) = features
                && start >= end
            {
                return Err(at
                    .field("features")
                    .error(format!("[{start}, {end}]"), "must be a non-empty range [start, end)"));
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn error_at(json: &str, at: &FieldPath) -> String {
        let config: SelectorConfig = serde_json::from_str(json).unwrap();
        config.check_at(at).unwrap_err().to_string()
    }

    #[test]
    fn errors_name_the_field_below_the_selector_path_and_the_value() {
        let selector = FieldPath::root().field("selector");
        assert_eq!(
            error_at(r#"{"name": "density", "inner": {"name": "uniform"}}"#, &selector),
            "invalid config field `selector.inner.name` = uniform: \
             density weighting needs a selector with a utility: qbc, uncertainty or density"
        );
        assert_eq!(
            error_at(
                r#"{"name": "density", "inner": {"name": "qbc"}, "weight": -1.0}"#,
                &selector
            ),
            "invalid config field `selector.weight` = -1: must be a finite number >= 0"
        );
        assert_eq!(
            error_at(
                r#"{"name": "density", "inner": {"name": "qbc"}, "features": [3, 3]}"#,
                &selector
            ),
            "invalid config field `selector.features` = [3, 3]: must be a non-empty range [start, end)"
        );
        assert_eq!(
            error_at(
                r#"{"name": "density", "inner": {"name": "density", "inner": {"name": "qbc"},
                    "similarity": {"kind": "gaussian", "bandwidth": 0.0}}}"#,
                &selector
            ),
            "invalid config field `selector.inner.similarity.bandwidth` = 0: must be a positive number"
        );
        assert_eq!(
            error_at(
                r#"{"name": "density", "inner": {"name": "density", "inner": {"name": "all"}}}"#,
                &FieldPath::root().field("score_with")
            ),
            "invalid config field `score_with.inner.inner.name` = all: \
             density weighting needs a selector with a utility: qbc, uncertainty or density"
        );
        for ok in [
            r#"{"name": "all"}"#,
            r#"{"name": "uniform"}"#,
            r#"{"name": "qbc", "measure": "entropy"}"#,
            r#"{"name": "density", "inner": {"name": "uncertainty"}, "weight": 0.0, "features": [0, 2]}"#,
        ] {
            let config: SelectorConfig = serde_json::from_str(ok).unwrap();
            assert_eq!(config.check(), Ok(()), "{ok}");
        }
    }

    #[test]
    fn similarity_parameters_must_be_positive_and_finite() {
        let at = FieldPath::root().field("similarity");
        let err = Similarity::InverseMeanDistance { epsilon: 0.0 }
            .check_at(&at)
            .unwrap_err();
        assert_eq!(
            err.to_string(),
            "invalid config field `similarity.epsilon` = 0: must be a positive number"
        );
        let err = Similarity::Gaussian { bandwidth: f64::NAN }.check_at(&at).unwrap_err();
        assert_eq!(
            (err.field.as_str(), err.value.as_str()),
            ("similarity.bandwidth", "NaN")
        );
        assert!(Similarity::default().check().is_ok());
        assert!(Similarity::MeanInverseDistance.check().is_ok());
        assert!(Similarity::Gaussian { bandwidth: 0.3 }.check().is_ok());
    }
}
