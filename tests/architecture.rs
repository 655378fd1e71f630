//! The invariants of ARCHITECTURE.md, checked on the workspace itself (as rust-analyzer's tidy
//! tests check its own): dependency directions, what il-core leaves out, where `unsafe` may be,
//! and what every source file owes a reader.

use std::collections::{BTreeMap, BTreeSet};
use std::path::{Path, PathBuf};
use std::process::Command;

use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).parent().unwrap().to_path_buf()
}

/// The host's target triple, so that `cargo metadata` needs no other platform's packages.
fn host() -> String {
    let out = Command::new("rustc").arg("-vV").output().expect("rustc runs");
    let text = String::from_utf8_lossy(&out.stdout).to_string();
    text.lines()
        .find_map(|l| l.strip_prefix("host: "))
        .expect("rustc -vV names the host")
        .to_string()
}

fn cargo_metadata() -> Value {
    let cargo = std::env::var("CARGO").unwrap_or_else(|_| "cargo".into());
    let out = Command::new(cargo)
        .args(["metadata", "--format-version", "1", "--filter-platform", &host()])
        .current_dir(root())
        .output()
        .expect("cargo metadata runs");
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    serde_json::from_slice(&out.stdout).unwrap()
}

/// Our crates' normal (not dev, not build) dependencies on each other.
fn workspace_edges(meta: &Value) -> BTreeMap<String, BTreeSet<String>> {
    let members: BTreeSet<&str> = meta["workspace_members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    let ours: Vec<&Value> = meta["packages"]
        .as_array()
        .unwrap()
        .iter()
        .filter(|p| members.contains(p["id"].as_str().unwrap()))
        .collect();
    let names: BTreeSet<&str> = ours.iter().map(|p| p["name"].as_str().unwrap()).collect();
    ours.iter()
        .map(|p| {
            let deps = p["dependencies"]
                .as_array()
                .unwrap()
                .iter()
                .filter(|d| d["kind"].is_null() && names.contains(d["name"].as_str().unwrap()))
                .map(|d| d["name"].as_str().unwrap().to_string())
                .collect();
            (p["name"].as_str().unwrap().to_string(), deps)
        })
        .collect()
}

#[test]
fn crates_depend_on_each_other_only_along_the_allowed_directions() {
    let allowed: BTreeMap<&str, &[&str]> = BTreeMap::from([
        ("il-core", &[][..]),
        ("il-select", &["il-core"][..]),
        ("il-nets", &["il-core"][..]),
        ("il-jsonl", &[][..]),
        ("il-envs", &["il-core", "il-jsonl"][..]),
        ("il-experts", &["il-core", "il-jsonl"][..]),
        ("il-experiments", &[][..]),
        ("il-tests", &[][..]),
        ("workspace-hack", &[][..]),
        (
            "xtask",
            &[
                "il-core",
                "il-select",
                "il-nets",
                "il-envs",
                "il-experts",
                "il-experiments",
                "workspace-hack",
            ][..],
        ),
    ]);
    for (krate, deps) in workspace_edges(&cargo_metadata()) {
        let ok = allowed
            .get(krate.as_str())
            .unwrap_or_else(|| panic!("crate `{krate}` is not in ARCHITECTURE.md's map; add it there and here"));
        for dep in deps {
            assert!(
                ok.contains(&dep.as_str()),
                "`{krate}` depends on `{dep}`, which ARCHITECTURE.md does not allow"
            );
        }
    }
}

#[test]
fn every_crate_takes_the_workspace_hack_and_the_libraries_only_for_their_tests() {
    // The hack gives every build one feature set (crates/workspace-hack/Cargo.toml); as a
    // dev-dependency it never reaches a user of the libraries, who would otherwise build burn
    // and rapier for il-core.
    let meta = cargo_metadata();
    let members: BTreeSet<&str> = meta["workspace_members"]
        .as_array()
        .unwrap()
        .iter()
        .map(|m| m.as_str().unwrap())
        .collect();
    for p in meta["packages"].as_array().unwrap() {
        let name = p["name"].as_str().unwrap();
        if !members.contains(p["id"].as_str().unwrap()) || name == "workspace-hack" {
            continue;
        }
        let kinds: Vec<&str> = p["dependencies"]
            .as_array()
            .unwrap()
            .iter()
            .filter(|d| d["name"] == "workspace-hack")
            .map(|d| d["kind"].as_str().unwrap_or("normal"))
            .collect();
        let want = if name == "xtask" { "normal" } else { "dev" };
        assert_eq!(
            kinds,
            [want],
            "`{name}` takes workspace-hack as {kinds:?}; it must be one {want} dependency"
        );
    }
}

#[test]
fn il_core_depends_on_no_net_physics_or_linear_algebra_crate() {
    let meta = cargo_metadata();
    let nodes: BTreeMap<&str, &Value> = meta["resolve"]["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .map(|n| (n["id"].as_str().unwrap(), n))
        .collect();
    let name_of = |id: &str| -> String {
        meta["packages"]
            .as_array()
            .unwrap()
            .iter()
            .find(|p| p["id"] == id)
            .unwrap()["name"]
            .as_str()
            .unwrap()
            .to_string()
    };
    let core = nodes.keys().find(|id| name_of(id) == "il-core").unwrap().to_string();
    let (mut seen, mut todo) = (BTreeSet::new(), vec![core]);
    while let Some(id) = todo.pop() {
        for dep in nodes[id.as_str()]["deps"].as_array().unwrap() {
            let normal = dep["dep_kinds"].as_array().unwrap().iter().any(|k| k["kind"].is_null());
            let dep_id = dep["pkg"].as_str().unwrap().to_string();
            if normal && seen.insert(dep_id.clone()) {
                todo.push(dep_id);
            }
        }
    }
    for id in seen {
        let name = name_of(&id);
        for forbidden in ["burn", "rapier", "parry", "faer"] {
            assert!(!name.starts_with(forbidden), "il-core depends on `{name}`");
        }
    }
}

/// Every Rust source file of the workspace, but build output.
fn sources() -> Vec<PathBuf> {
    fn walk(dir: &Path, out: &mut Vec<PathBuf>) {
        for entry in std::fs::read_dir(dir).unwrap() {
            let path = entry.unwrap().path();
            let name = path.file_name().unwrap().to_string_lossy().to_string();
            if path.is_dir() && name != "target" && !name.starts_with('.') {
                walk(&path, out);
            } else if name.ends_with(".rs") {
                out.push(path);
            }
        }
    }
    let mut out = Vec::new();
    for dir in ["crates", "xtask", "tests", "examples"] {
        if root().join(dir).is_dir() {
            walk(&root().join(dir), &mut out);
        }
    }
    out
}

#[test]
fn every_source_file_opens_with_its_purpose_and_stays_short() {
    let sources = sources();
    assert!(sources.len() > 50, "found only {} files", sources.len());
    for path in sources {
        let text = std::fs::read_to_string(&path).unwrap();
        let first = text.lines().next().unwrap_or_default();
        assert!(
            first.starts_with("//!") || first.starts_with("#![doc"),
            "{} does not open with a `//!` line saying what it is for",
            path.display()
        );
        let lines = text.lines().count();
        assert!(
            lines <= 600,
            "{} has {lines} lines; split it (at most 600)",
            path.display()
        );
    }
}

#[test]
fn unsafe_code_lives_only_in_the_cpu_module() {
    for path in sources() {
        if path.ends_with("il-nets/src/cpu.rs") || path.ends_with("tests/architecture.rs") {
            continue;
        }
        let text = std::fs::read_to_string(&path).unwrap();
        for (i, line) in text.lines().enumerate() {
            let code = line.split("//").next().unwrap_or_default();
            assert!(
                !(code.contains("unsafe {") || code.contains("unsafe fn") || code.contains("unsafe impl")),
                "{}:{}: unsafe code outside il-nets/src/cpu.rs",
                path.display(),
                i + 1
            );
        }
    }
}

#[test]
fn the_repository_cites_only_files_it_holds() {
    // The notes of ../shared are not shipped: facts the code relies on live in docs/.
    let mut files = sources();
    for dir in ["crates", "docs", "xtask"] {
        for entry in walk_md(&root().join(dir)) {
            files.push(entry);
        }
    }
    files.push(root().join("README.md"));
    files.push(root().join("ARCHITECTURE.md"));
    for path in files.into_iter().filter(|p| !p.ends_with("tests/architecture.rs")) {
        let text = std::fs::read_to_string(&path).unwrap();
        assert!(
            !text.contains("shared/specs"),
            "{} cites shared/specs, which users do not have",
            path.display()
        );
    }
}

fn walk_md(dir: &Path) -> Vec<PathBuf> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(dir) else {
        return out;
    };
    for entry in entries {
        let path = entry.unwrap().path();
        let name = path.file_name().unwrap().to_string_lossy().to_string();
        if path.is_dir() && name != "target" {
            out.extend(walk_md(&path));
        } else if name.ends_with(".md") {
            out.push(path);
        }
    }
    out
}
