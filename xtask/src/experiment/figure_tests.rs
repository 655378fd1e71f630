//! The checks of `figure.json` files: every shipped figure passes, and each kind of mistake is
//! refused with the field and the value it names.

use il_core::Check;

use super::figure::*;
use super::*;

#[test]
fn every_shipped_figure_and_method_checks() {
    let ids: Vec<String> = figure_ids().unwrap().into_iter().map(|(id, _)| id).collect();
    assert!(ids.contains(&"lunar-lander".to_string()), "{ids:?}");
    for id in ids {
        let figure = Figure::read(&experiments_dir().join(&id)).unwrap().check().unwrap();
        assert_eq!(figure.runs.len(), figure.config.methods.len());
        assert!(figure.runs.iter().any(|r| r.method() == figure.config.baseline));
    }
}

fn lunar() -> FigureConfig {
    crate::files::read_json(&experiments_dir().join("lunar-lander/figure.json")).unwrap()
}

fn error(c: &FigureConfig) -> String {
    c.check().unwrap_err().to_string()
}

#[test]
fn figure_files_name_the_bad_field() {
    let mut c = lunar();
    c.baseline = "dager".into();
    assert!(error(&c).contains("`baseline` = \"dager\""), "{}", error(&c));
    let mut c = lunar();
    c.methods.push("dagger.json".into());
    assert!(
        error(&c).contains("`methods[8]`") && error(&c).contains("twice"),
        "{}",
        error(&c)
    );
    let mut c = lunar();
    c.panels[1].smooth = 0;
    assert!(error(&c).contains("`panels[1].smooth` = 0"), "{}", error(&c));
    let mut c = lunar();
    c.protocols.quick.seeds = 0;
    assert!(error(&c).contains("`protocols.quick.seeds` = 0"), "{}", error(&c));
    let mut c = lunar();
    c.protocols.budget.max_queries.remove("default");
    let e = error(&c);
    assert!(
        e.contains("`protocols.budget.max_queries`") && e.contains("`uniform`"),
        "{e}"
    );
    let mut c = lunar();
    c.protocols.thesis.max_queries.insert("dager".into(), 5);
    assert!(
        error(&c).contains("`protocols.thesis.max_queries.dager`"),
        "{}",
        error(&c)
    );
    let mut c = lunar();
    c.thresholds[0]
        .thesis
        .insert("nope".into(), ThesisValue::Reached { queries: 1.0 });
    assert!(error(&c).contains("`thresholds[0].thesis.nope`"), "{}", error(&c));
    let mut c = lunar();
    c.thresholds[0]
        .thesis
        .insert("uniform-2-epochs".into(), ThesisValue::Reached { queries: 200.0 });
    assert!(
        error(&c).contains("`thresholds[0].thesis.uniform-2-epochs`") && error(&c).contains("a reference"),
        "{}",
        error(&c)
    );
    let mut c = lunar();
    c.deviations[0].methods = vec!["uniform".into(), "qcb".into()];
    assert!(
        error(&c).contains("`deviations[0].methods[1]` = \"qcb\""),
        "{}",
        error(&c)
    );
    let mut c = lunar();
    c.thesis_line_of.insert("uniform".into(), "qbc".into());
    assert!(
        error(&c).contains("`thesis_line_of.uniform` = \"uniform\"") && error(&c).contains("no reference"),
        "{}",
        error(&c)
    );
    let mut c = lunar();
    c.deviations[0].why = " ".into();
    assert!(error(&c).contains("`deviations[0].why`"), "{}", error(&c));
}

#[test]
fn misspelt_fields_of_method_files_are_rejected_with_the_file_and_field() {
    let dir = std::env::temp_dir().join(format!("qe-xtask-cfg-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::copy(
        experiments_dir().join("lunar-lander/figure.json"),
        dir.join("figure.json"),
    )
    .unwrap();
    let path = dir.join("bad.json");
    std::fs::write(&path, r#"{"lable": "x", "selector": {"name": "all"}}"#).unwrap();
    let e = format!("{:#}", RunConfig::read(&path).unwrap_err());
    assert!(e.contains("bad.json") && e.contains("unknown field `lable`"), "{e}");
    std::fs::write(
        &path,
        r#"{"label": "x", "selector": {"name": "all"}, "overrides": {"loop": {"iteratons": 3}}}"#,
    )
    .unwrap();
    let e = format!("{:#}", RunConfig::read(&path).unwrap_err());
    assert!(e.contains("bad.json") && e.contains("unknown field `iteratons`"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
