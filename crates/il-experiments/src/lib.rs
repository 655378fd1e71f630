#![doc = include_str!("../README.md")]

use std::path::{Path, PathBuf};

use serde_json::{Map, Value};

/// Why a figure's or method's file could not be read or merged.
#[derive(Debug, thiserror::Error)]
pub enum Error {
    /// The file could not be read.
    #[error("cannot read {path}")]
    Read {
        /// The file.
        path: PathBuf,
        /// The cause.
        source: std::io::Error,
    },
    /// The file is not JSON.
    #[error("{path}: invalid config")]
    Json {
        /// The file.
        path: PathBuf,
        /// The cause, with line and column.
        source: serde_json::Error,
    },
    /// The file is JSON but not of the expected shape.
    #[error("{path}: {message}")]
    Shape {
        /// The file.
        path: PathBuf,
        /// What is wrong, naming the field.
        message: String,
    },
}

/// The folder of the experiment files.
pub fn experiments_dir() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("../../data/experiments")
}

/// Reads a JSON file.
pub fn read(path: &Path) -> Result<Value, Error> {
    let text = std::fs::read_to_string(path).map_err(|source| Error::Read {
        path: path.to_path_buf(),
        source,
    })?;
    serde_json::from_str(&text).map_err(|source| Error::Json {
        path: path.to_path_buf(),
        source,
    })
}

/// The run config of method `method` of figure `figure` in [`experiments_dir`], merged.
pub fn method_config(figure: &str, method: &str) -> Result<Value, Error> {
    let dir = experiments_dir().join(figure);
    let figure_file = read(&dir.join("figure.json"))?;
    let method_path = dir.join(format!("{method}.json"));
    merge_method(
        &dir.join("figure.json"),
        &figure_file,
        &method_path,
        read(&method_path)?,
    )
}

/// The learner of figure `figure`'s defaults (what its methods share), merged with method
/// `method`'s overrides when one is given.
pub fn learner(figure: &str, method: Option<&str>) -> Result<Value, Error> {
    match method {
        Some(m) => Ok(method_config(figure, m)?["learner"].clone()),
        None => {
            let path = experiments_dir().join(figure).join("figure.json");
            Ok(defaults(&path, &read(&path)?)?.remove("learner").unwrap_or(Value::Null))
        }
    }
}

fn object<'a>(path: &Path, value: &'a Value, field: &str) -> Result<&'a Map<String, Value>, Error> {
    value.as_object().ok_or_else(|| Error::Shape {
        path: path.to_path_buf(),
        message: format!("`{field}` must be an object"),
    })
}

fn defaults(figure_path: &Path, figure: &Value) -> Result<Map<String, Value>, Error> {
    let file = object(figure_path, figure, "")?;
    let defaults = file.get("defaults").ok_or_else(|| Error::Shape {
        path: figure_path.to_path_buf(),
        message: "`defaults` is missing: it holds the `loop` and `learner` every method starts from".into(),
    })?;
    Ok(object(figure_path, defaults, "defaults")?.clone())
}

/// The fields a method file may have.
const METHOD_FIELDS: [&str; 4] = ["label", "selector", "score_with", "overrides"];
/// The sections of a run config that `defaults` and `overrides` may set.
const SECTIONS: [&str; 2] = ["loop", "learner"];

/// Merges one method file (`method`, read from `method_path`) with its figure's defaults: the run
/// config `{label, env, selector, score_with, loop, learner}` as JSON.
pub fn merge_method(figure_path: &Path, figure: &Value, method_path: &Path, method: Value) -> Result<Value, Error> {
    let shape = |message: String| Error::Shape {
        path: method_path.to_path_buf(),
        message,
    };
    let mut run = defaults(figure_path, figure)?;
    if let Some(k) = run.keys().find(|k| !SECTIONS.contains(&k.as_str())) {
        return Err(Error::Shape {
            path: figure_path.to_path_buf(),
            message: format!("`defaults.{k}`: defaults may set only {}", SECTIONS.join(" and ")),
        });
    }
    let env = object(figure_path, figure, "")?
        .get("env")
        .cloned()
        .unwrap_or(Value::Null);
    run.insert("env".into(), env);
    let Value::Object(method) = method else {
        return Err(shape("a method file must be a JSON object".into()));
    };
    for (key, value) in method {
        match key.as_str() {
            "overrides" => {
                let Value::Object(patch) = value else {
                    return Err(shape("`overrides` must be an object".into()));
                };
                for (section, patch) in patch {
                    if !SECTIONS.contains(&section.as_str()) {
                        return Err(shape(format!(
                            "`overrides.{section}`: overrides may change only {} (the env is the figure's)",
                            SECTIONS.join(" and ")
                        )));
                    }
                    let base = run.remove(&section).unwrap_or(Value::Null);
                    run.insert(section, apply_overrides(base, patch));
                }
            }
            k if METHOD_FIELDS.contains(&k) => {
                run.insert(key, value);
            }
            k => {
                return Err(shape(format!(
                    "unknown field `{k}`; a method file has {}",
                    METHOD_FIELDS.join(", ")
                )));
            }
        }
    }
    Ok(Value::Object(run))
}

/// The tag of a tagged object: its `kind` or `name` field.
fn tag(object: &Map<String, Value>) -> Option<&Value> {
    object.get("kind").or_else(|| object.get("name"))
}

/// `base` with `patch` applied (see the crate docs for the rules).
pub fn apply_overrides(base: Value, patch: Value) -> Value {
    match (base, patch) {
        (Value::Object(mut base), Value::Object(patch)) => {
            if tag(&patch).is_some() && tag(&base) != tag(&patch) {
                return Value::Object(patch);
            }
            for (k, v) in patch {
                let merged = match base.remove(&k) {
                    Some(old) => apply_overrides(old, v),
                    None => v,
                };
                base.insert(k, merged);
            }
            Value::Object(base)
        }
        (_, patch) => patch,
    }
}

#[cfg(test)]
mod tests {
    use serde_json::json;

    use super::*;

    #[test]
    fn objects_merge_key_by_key_and_other_values_replace() {
        let base = json!({"training": {"epochs": 10, "max_steps": 50}, "act_passes": 0});
        let patch = json!({"training": {"max_steps": null}, "act_passes": 32});
        assert_eq!(
            apply_overrides(base, patch),
            json!({"training": {"epochs": 10, "max_steps": null}, "act_passes": 32})
        );
    }

    #[test]
    fn a_tagged_object_with_another_tag_replaces_the_default_whole() {
        let base = json!({"dropout": {"kind": "mc", "rate": 0.05}});
        let patch = json!({"dropout": {"kind": "concrete", "init_rate": 0.1}});
        assert_eq!(apply_overrides(base.clone(), patch.clone()), patch);
        // The same tag merges.
        let same = json!({"dropout": {"kind": "mc", "rate": 0.1}});
        assert_eq!(apply_overrides(base, same.clone()), same);
        let head = json!({"kind": "gaussian", "max_action": [1.0], "loss": "mse"});
        assert_eq!(
            apply_overrides(head, json!({"loss": "heteroscedastic"})),
            json!({"kind": "gaussian", "max_action": [1.0], "loss": "heteroscedastic"})
        );
    }

    fn merged(method: Value) -> Result<Value, Error> {
        let figure =
            json!({"env": "point-mass", "defaults": {"loop": {"iterations": 5}, "learner": {"act_passes": 0}}});
        merge_method(Path::new("figure.json"), &figure, Path::new("m.json"), method)
    }

    #[test]
    fn a_method_is_the_defaults_with_its_overrides_and_the_figure_env() {
        let run =
            merged(json!({"label": "L", "selector": {"name": "uniform"}, "overrides": {"loop": {"iterations": 9}}}))
                .unwrap();
        assert_eq!(
            run,
            json!({"label": "L", "env": "point-mass", "selector": {"name": "uniform"}, "loop": {"iterations": 9}, "learner": {"act_passes": 0}})
        );
    }

    #[test]
    fn methods_may_not_change_the_env_or_add_unknown_fields() {
        let e = merged(json!({"label": "L", "overrides": {"env": "other"}}))
            .unwrap_err()
            .to_string();
        assert!(e.contains("m.json") && e.contains("`overrides.env`"), "{e}");
        let e = merged(json!({"label": "L", "lable": "x"})).unwrap_err().to_string();
        assert!(e.contains("unknown field `lable`"), "{e}");
    }

    #[test]
    fn the_shipped_methods_merge() {
        let run = method_config("lunar-lander", "dagger").unwrap();
        assert_eq!(run["selector"]["name"], "all");
        assert!(learner("fetch-reach", None).unwrap()["trunk"].is_object());
    }
}
