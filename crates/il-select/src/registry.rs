//! Builds a selector from its config, or says which cargo feature it needs.

use il_core::{ConfigError, Selector};
use thiserror::Error;

use crate::config::SelectorConfig;
#[cfg(feature = "density")]
use crate::rank::Utility;

/// A selector built from a config.
pub type BoxedSelector = Box<dyn Selector + Send>;

/// Why a selector could not be built.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum BuildError {
    /// The selector exists but this build of il-select left it out.
    #[error("selector `{name}` is not compiled in: enable the il-select cargo feature `{feature}`")]
    NotCompiled {
        /// The selector's config name.
        name: &'static str,
        /// The feature to enable.
        feature: &'static str,
    },
    /// The config is invalid.
    #[error(transparent)]
    Config(#[from] ConfigError),
}

/// Builds the selector `config` describes, after checking it.
pub fn build(config: &SelectorConfig) -> Result<BoxedSelector, BuildError> {
    config.check("selector")?;
    build_checked(config)
}

fn not_compiled(config: &SelectorConfig) -> BuildError {
    BuildError::NotCompiled {
        name: config.name(),
        feature: config.feature(),
    }
}

fn build_checked(config: &SelectorConfig) -> Result<BoxedSelector, BuildError> {
    match config {
        #[cfg(feature = "all")]
        SelectorConfig::All => Ok(Box::new(crate::All)),
        #[cfg(feature = "uniform")]
        SelectorConfig::Uniform => Ok(Box::new(crate::Uniform)),
        #[cfg(feature = "qbc")]
        SelectorConfig::Qbc { measure } => Ok(Box::new(crate::Qbc::new(*measure))),
        #[cfg(feature = "uncertainty")]
        SelectorConfig::Uncertainty { rule } => Ok(Box::new(crate::Uncertainty::new(*rule))),
        #[cfg(feature = "density")]
        SelectorConfig::Density { .. } => Ok(Box::new(build_density(config)?)),
        #[allow(unreachable_patterns)]
        other => Err(not_compiled(other)),
    }
}

#[cfg(feature = "density")]
fn build_density(config: &SelectorConfig) -> Result<crate::DensityWeighted<Box<dyn Utility + Send>>, BuildError> {
    let SelectorConfig::Density {
        inner,
        weight,
        similarity,
        features,
    } = config
    else {
        unreachable!("build_density is only called on density configs");
    };
    let mut d = crate::DensityWeighted::new(build_utility(inner)?, *weight).with_similarity(*similarity);
    if let Some((start, end)) = *features {
        d = d.with_features(start, end);
    }
    Ok(d)
}

#[cfg(feature = "density")]
fn build_utility(config: &SelectorConfig) -> Result<Box<dyn Utility + Send>, BuildError> {
    match config {
        #[cfg(feature = "qbc")]
        SelectorConfig::Qbc { measure } => Ok(Box::new(crate::Qbc::new(*measure))),
        #[cfg(feature = "uncertainty")]
        SelectorConfig::Uncertainty { rule } => Ok(Box::new(crate::Uncertainty::new(*rule))),
        SelectorConfig::Density { .. } => Ok(Box::new(build_density(config)?)),
        // `check` rejects selectors without a utility as density inners before this.
        other => Err(not_compiled(other)),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn parse(json: &str) -> SelectorConfig {
        serde_json::from_str(json).unwrap()
    }

    #[test]
    fn configs_build_the_named_selectors() {
        let names: Vec<String> = [
            r#"{"name": "all"}"#,
            r#"{"name": "uniform"}"#,
            r#"{"name": "qbc"}"#,
            r#"{"name": "qbc", "measure": "kl_to_consensus"}"#,
            r#"{"name": "uncertainty", "rule": "norm"}"#,
            r#"{"name": "density", "inner": {"name": "qbc"}}"#,
            r#"{"name": "density", "inner": {"name": "uncertainty"}, "features": [0, 25], "similarity": {"kind": "gaussian", "bandwidth": 0.5}}"#,
        ]
        .iter()
        .filter_map(|j| build(&parse(j)).ok().map(|s| s.name().to_string()))
        .collect();
        let mut expected = Vec::new();
        if cfg!(feature = "all") {
            expected.push("all");
        }
        if cfg!(feature = "uniform") {
            expected.push("uniform");
        }
        if cfg!(feature = "qbc") {
            expected.extend(["qbc-js", "qbc-kl"]);
        }
        if cfg!(feature = "uncertainty") {
            expected.push("uncertainty-norm");
        }
        if cfg!(all(feature = "density", feature = "qbc")) {
            expected.push("qbc-js+density");
        }
        if cfg!(all(feature = "density", feature = "uncertainty")) {
            expected.push("uncertainty+density");
        }
        assert_eq!(names, expected);
    }

    #[test]
    fn a_compiled_out_selector_names_its_feature() {
        // With default features everything builds; CI also runs these tests with one feature at
        // a time, where the others must fail with the feature to enable.
        let cases = [
            (r#"{"name": "all"}"#, cfg!(feature = "all"), "all"),
            (r#"{"name": "uniform"}"#, cfg!(feature = "uniform"), "uniform"),
            (r#"{"name": "qbc"}"#, cfg!(feature = "qbc"), "qbc"),
            (
                r#"{"name": "uncertainty"}"#,
                cfg!(feature = "uncertainty"),
                "uncertainty",
            ),
            (
                r#"{"name": "density", "inner": {"name": "qbc"}}"#,
                cfg!(all(feature = "density", feature = "qbc")),
                if cfg!(feature = "density") { "qbc" } else { "density" },
            ),
        ];
        for (json, compiled, feature) in cases {
            match build(&parse(json)) {
                Ok(_) => assert!(compiled, "{json} built without feature `{feature}`"),
                Err(e) => {
                    assert!(!compiled, "{json} failed with feature `{feature}` on: {e}");
                    assert_eq!(
                        e.to_string(),
                        format!(
                            "selector `{feature}` is not compiled in: enable the il-select cargo feature `{feature}`"
                        )
                    );
                }
            }
        }
    }

    #[test]
    fn bad_configs_name_the_field_and_value() {
        let err = build(&parse(r#"{"name": "density", "inner": {"name": "uniform"}}"#))
            .err()
            .unwrap()
            .to_string();
        assert!(err.contains("selector.inner.name") && err.contains("uniform"), "{err}");
        let err = build(&parse(
            r#"{"name": "density", "inner": {"name": "qbc"}, "weight": -1.0}"#,
        ))
        .err()
        .unwrap()
        .to_string();
        assert!(err.contains("selector.weight") && err.contains("-1"), "{err}");
        assert!(serde_json::from_str::<SelectorConfig>(r#"{"name": "qbc", "mesure": "entropy"}"#).is_err());
        assert!(serde_json::from_str::<SelectorConfig>(r#"{"name": "random"}"#).is_err());
    }
}
