//! Builds a selector (and a utility, and a scored selector) from its config, after checking it,
//! or says which cargo feature it needs.

use il_core::{Check, ConfigError, FieldPath, Selector};
use thiserror::Error;

use crate::config::SelectorConfig;
use crate::rank::Utility;

/// A selector built from a config.
pub type BoxedSelector = Box<dyn Selector + Send>;

/// A utility built from a config (the ranking of `qbc`, `uncertainty` or `density`).
pub type BoxedUtility = Box<dyn Utility + Send>;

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

/// Builds the selector `config` describes, after checking it; errors name fields below
/// `selector` (`selector.inner.name`).
pub fn build(config: &SelectorConfig) -> Result<BoxedSelector, BuildError> {
    build_at(config, &FieldPath::root().field("selector"))
}

/// Builds the selector `config` describes, after checking it; `at` is its path in the enclosing
/// config, which errors name.
pub fn build_at(config: &SelectorConfig, at: &FieldPath) -> Result<BoxedSelector, BuildError> {
    config.check_at(at)?;
    build_checked(config)
}

/// Builds the utility `config` ranks by (`qbc`, `uncertainty` or `density`, nested), after
/// checking it; `at` is its path in the enclosing config. A selector without a utility (`all`,
/// `uniform`) is a [`BuildError::Config`] naming `at`'s `name` field.
pub fn build_utility(config: &SelectorConfig, at: &FieldPath) -> Result<BoxedUtility, BuildError> {
    config.require_utility(at, "must be a selector with a utility: qbc, uncertainty or density")?;
    config.check_at(at)?;
    utility_checked(config)
}

/// Builds the selector at `at.field("selector")` and, if `score_with` is given, the utility at
/// `at.field("score_with")` that scores its picks when they carry no utility ([`Scored`]).
/// Both are checked by this building code; errors name the fields below those paths.
///
/// [`Scored`]: crate::Scored
pub fn build_with_score(
    selector: &SelectorConfig,
    score_with: Option<&SelectorConfig>,
    at: &FieldPath,
) -> Result<BoxedSelector, BuildError> {
    let inner = build_at(selector, &at.field("selector"))?;
    match score_with {
        None => Ok(inner),
        Some(score) => {
            let utility = build_utility(score, &at.field("score_with"))?;
            Ok(Box::new(crate::Scored::new(inner, utility)))
        }
    }
}

fn not_compiled(config: &SelectorConfig) -> BuildError {
    BuildError::NotCompiled {
        name: config.name(),
        feature: config.feature(),
    }
}

/// The selector of a checked config: a utility selector is its utility ranked by [`TopB`].
///
/// [`TopB`]: crate::TopB
fn build_checked(config: &SelectorConfig) -> Result<BoxedSelector, BuildError> {
    match config {
        #[cfg(feature = "all")]
        SelectorConfig::All => Ok(Box::new(crate::All)),
        #[cfg(feature = "uniform")]
        SelectorConfig::Uniform => Ok(Box::new(crate::Uniform)),
        SelectorConfig::Qbc { .. } | SelectorConfig::Uncertainty { .. } | SelectorConfig::Density { .. } => {
            Ok(Box::new(crate::TopB(utility_checked(config)?)))
        }
        #[allow(unreachable_patterns)]
        other => Err(not_compiled(other)),
    }
}

/// The utility of a checked config with a utility; a density's inner is built by this same code.
fn utility_checked(config: &SelectorConfig) -> Result<BoxedUtility, BuildError> {
    match config {
        #[cfg(feature = "qbc")]
        SelectorConfig::Qbc { measure } => Ok(Box::new(crate::Qbc::new(*measure))),
        #[cfg(feature = "uncertainty")]
        SelectorConfig::Uncertainty { rule } => Ok(Box::new(crate::Uncertainty::new(*rule))),
        #[cfg(feature = "density")]
        SelectorConfig::Density {
            inner,
            weight,
            similarity,
            features,
        } => {
            let mut d = crate::DensityWeighted::new(utility_checked(inner)?, *weight).with_similarity(*similarity);
            if let Some((start, end)) = *features {
                d = d.with_features(start, end);
            }
            Ok(Box::new(d))
        }
        // Checked configs without a utility never get here; compiled-out ones do.
        #[allow(unreachable_patterns)]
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
            r#"{"name": "qbc", "measure": "entropy"}"#,
            r#"{"name": "uncertainty"}"#,
            r#"{"name": "uncertainty", "rule": "norm"}"#,
            r#"{"name": "density", "inner": {"name": "qbc"}}"#,
            r#"{"name": "density", "inner": {"name": "qbc", "measure": "kl_to_consensus"}}"#,
            r#"{"name": "density", "inner": {"name": "density", "inner": {"name": "qbc"}}}"#,
            r#"{"name": "density", "inner": {"name": "uncertainty"}, "features": [0, 25], "similarity": {"kind": "gaussian", "bandwidth": 0.5}}"#,
            r#"{"name": "density", "inner": {"name": "uncertainty", "rule": "norm"}}"#,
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
            expected.extend(["qbc-js", "qbc-kl", "qbc-entropy"]);
        }
        if cfg!(feature = "uncertainty") {
            expected.extend(["uncertainty", "uncertainty-norm"]);
        }
        if cfg!(all(feature = "density", feature = "qbc")) {
            expected.extend(["qbc-js+density", "qbc-kl+density", "qbc-js+density+density"]);
        }
        if cfg!(all(feature = "density", feature = "uncertainty")) {
            expected.extend(["uncertainty+density", "uncertainty-norm+density"]);
        }
        // Run records and reports carry these names: they must not change.
        assert_eq!(names, expected);
    }

    #[test]
    fn utilities_carry_the_names_of_their_selectors() {
        for json in [
            r#"{"name": "qbc", "measure": "entropy"}"#,
            r#"{"name": "uncertainty", "rule": "norm"}"#,
            r#"{"name": "density", "inner": {"name": "qbc"}}"#,
            r#"{"name": "density", "inner": {"name": "uncertainty"}}"#,
        ] {
            let config = parse(json);
            let at = FieldPath::root().field("score_with");
            match (build(&config), build_utility(&config, &at)) {
                (Ok(selector), Ok(utility)) => assert_eq!(selector.name(), utility.name(), "{json}"),
                (Err(a), Err(b)) => assert_eq!(a, b, "{json}"),
                (a, b) => panic!(
                    "{json}: the selector and the utility disagree on building: {:?} vs {:?}",
                    a.err(),
                    b.err()
                ),
            }
        }
    }

    #[test]
    fn a_selector_without_a_utility_is_no_utility_and_no_score() {
        // Checked before anything is built, so whatever the features.
        for (json, name) in [(r#"{"name": "uniform"}"#, "uniform"), (r#"{"name": "all"}"#, "all")] {
            let err = build_utility(&parse(json), &FieldPath::root().field("score_with"))
                .err()
                .unwrap();
            assert_eq!(
                err.to_string(),
                format!(
                    "invalid config field `score_with.name` = {name}: \
                     must be a selector with a utility: qbc, uncertainty or density"
                )
            );
            assert!(matches!(err, BuildError::Config(_)));
        }
        let err = build_utility(
            &parse(r#"{"name": "density", "inner": {"name": "density", "inner": {"name": "uniform"}}}"#),
            &FieldPath::root().field("score_with"),
        )
        .err()
        .unwrap();
        let BuildError::Config(e) = err else { panic!("{err}") };
        assert_eq!(
            (e.field.as_str(), e.value.as_str()),
            ("score_with.inner.inner.name", "uniform")
        );
    }

    #[test]
    fn scored_selectors_name_each_path_once() {
        let at = FieldPath::root();
        let uniform = SelectorConfig::Uniform;
        let err = build_with_score(&uniform, Some(&uniform), &at)
            .err()
            .unwrap()
            .to_string();
        // With `uniform` compiled out the selector itself fails first.
        if cfg!(feature = "uniform") {
            assert_eq!(
                err,
                "invalid config field `score_with.name` = uniform: \
                 must be a selector with a utility: qbc, uncertainty or density"
            );
        } else {
            assert_eq!(
                err,
                "selector `uniform` is not compiled in: enable the il-select cargo feature `uniform`"
            );
        }
        // The selector's own errors sit below `selector`, once, also inside a list of methods.
        let bad_weight = parse(r#"{"name": "density", "inner": {"name": "qbc"}, "weight": -1.0}"#);
        let methods = FieldPath::root().field("methods").index(1);
        let err = build_with_score(&bad_weight, None, &methods).err().unwrap().to_string();
        assert_eq!(
            err,
            "invalid config field `methods[1].selector.weight` = -1: must be a finite number >= 0"
        );
        let bad_inner = parse(r#"{"name": "density", "inner": {"name": "all"}}"#);
        let err = build_with_score(&bad_inner, None, &at).err().unwrap().to_string();
        assert!(
            err.starts_with("invalid config field `selector.inner.name` = all: "),
            "{err}"
        );
        let scored_bad_inner = build_with_score(&SelectorConfig::All, Some(&bad_inner), &methods)
            .err()
            .unwrap()
            .to_string();
        if cfg!(feature = "all") {
            assert!(
                scored_bad_inner.starts_with("invalid config field `methods[1].score_with.inner.name` = all: "),
                "{scored_bad_inner}"
            );
        }
        let bad_similarity = parse(
            r#"{"name": "density", "inner": {"name": "qbc"}, "similarity": {"kind": "inverse_mean_distance", "epsilon": -1.0}}"#,
        );
        let err = build_utility(&bad_similarity, &at.field("score_with"))
            .err()
            .unwrap()
            .to_string();
        assert_eq!(
            err,
            "invalid config field `score_with.similarity.epsilon` = -1: must be a positive number"
        );
    }

    #[test]
    fn scoring_builds_with_every_utility_that_is_compiled_in() {
        let cases = [
            (r#"{"name": "qbc"}"#, cfg!(feature = "qbc")),
            (r#"{"name": "uncertainty"}"#, cfg!(feature = "uncertainty")),
            (
                r#"{"name": "density", "inner": {"name": "qbc"}}"#,
                cfg!(all(feature = "density", feature = "qbc")),
            ),
        ];
        for (json, compiled) in cases {
            let score = parse(json);
            match build_with_score(&SelectorConfig::Uniform, Some(&score), &FieldPath::root()) {
                Ok(s) => {
                    assert!(compiled, "{json}");
                    // The scored selector keeps the inner selector's name.
                    assert_eq!(s.name(), "uniform");
                    assert!(!s.labels_everything());
                }
                Err(e) => {
                    assert!(!compiled || !cfg!(feature = "uniform"), "{json}: {e}");
                    assert!(matches!(e, BuildError::NotCompiled { .. }), "{json}: {e}");
                }
            }
        }
        if let Ok(s) = build_with_score(
            &SelectorConfig::All,
            Some(&parse(r#"{"name": "qbc"}"#)),
            &FieldPath::root(),
        ) {
            assert_eq!(s.name(), "all");
            assert!(s.labels_everything());
        }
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
