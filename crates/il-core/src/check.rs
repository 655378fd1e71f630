//! One convention for checking configs: the [`Check`] trait and the [`FieldPath`] its errors name.

use crate::error::ConfigError;

/// A dotted path to a config field (`loop.budget.start`, `panels[2].smooth`), built one way everywhere.
///
/// The root is the empty path; [`field`](FieldPath::field) appends `.name` (just `name` at the
/// root) and [`index`](FieldPath::index) appends `[i]`.
#[derive(Clone, Debug, Default, PartialEq, Eq, Hash)]
pub struct FieldPath(String);

impl FieldPath {
    /// The empty path: a top-level config.
    pub fn root() -> FieldPath {
        FieldPath(String::new())
    }

    /// The field `name` below this path: `loop` at the root, `loop.budget` below `loop`.
    pub fn field(&self, name: &str) -> FieldPath {
        if self.0.is_empty() {
            FieldPath(name.to_string())
        } else {
            FieldPath(format!("{}.{name}", self.0))
        }
    }

    /// Element `i` of the list at this path: `panels[2]` below `panels`.
    pub fn index(&self, i: usize) -> FieldPath {
        FieldPath(format!("{}[{i}]", self.0))
    }

    /// An error naming this path, the value found there and why it is invalid.
    pub fn error(&self, value: impl std::fmt::Display, reason: impl Into<String>) -> ConfigError {
        ConfigError::new(self.0.clone(), value, reason)
    }

    /// The path as written in errors (empty at the root).
    pub fn as_str(&self) -> &str {
        &self.0
    }
}

impl std::fmt::Display for FieldPath {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

/// A config that checks itself once; every error names the field (its path below `at`) and the value.
pub trait Check {
    /// What a passed check gives: the checked form (`LoopParams`) or `()`.
    type Checked;

    /// Checks every field; errors name paths below `at`.
    fn check_at(&self, at: &FieldPath) -> Result<Self::Checked, ConfigError>;

    /// Checks a top-level config.
    fn check(&self) -> Result<Self::Checked, ConfigError> {
        self.check_at(&FieldPath::root())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paths_are_dotted_fields_and_bracketed_indices() {
        let root = FieldPath::root();
        assert_eq!(root.as_str(), "");
        assert_eq!(root.field("loop").as_str(), "loop");
        assert_eq!(root.field("loop").field("budget").to_string(), "loop.budget");
        assert_eq!(
            root.field("panels").index(2).field("smooth").as_str(),
            "panels[2].smooth"
        );
        assert_eq!(FieldPath::default(), root);
    }

    #[test]
    fn errors_name_the_path_and_the_value() {
        let err = FieldPath::root()
            .field("budget")
            .field("start")
            .error(0, "a budget must be at least 1");
        assert_eq!(err.field, "budget.start");
        assert_eq!(err.value, "0");
        assert_eq!(
            err.to_string(),
            "invalid config field `budget.start` = 0: a budget must be at least 1"
        );
    }
}
