//! Issue 16 §4/§5 for subject files: every numeric key of the demo's complete
//! subject file (every section a run reads), set to NaN, ±Inf, −1 and 0, is
//! refused by `SubjectFile::read` — before the first stage — with the key
//! named, or (−1 and 0 only) accepted where the value means something. The
//! keys come from the file, not from a list kept by hand.

use pennate_project::subject::SubjectFile;
use toml::Value;

#[path = "../../pennate-project/tests/common/toml_leaves.rs"]
mod toml_leaves;
use toml_leaves::{numeric_leaves, set};

#[test]
fn every_numeric_subject_key_refuses_nan_inf_before_any_stage_and_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    pennate_demo::write_subject(dir.path()).unwrap();
    let path = dir.path().join("subject.toml");
    let text = std::fs::read_to_string(&path).unwrap();
    SubjectFile::read(&path).expect("the demo's subject file is valid");
    let doc: Value = toml::from_str(&text).unwrap();
    let mut leaves = Vec::new();
    numeric_leaves(&doc, &mut Vec::new(), "", &mut leaves);
    let mutated = dir.path().join("mutated.toml");
    let (mut checked, mut failures) = (0, Vec::new());
    for (p, key) in &leaves {
        let at = p.join(".");
        for (what, to, must_refuse) in [
            ("NaN", Value::Float(f64::NAN), true),
            ("Inf", Value::Float(f64::INFINITY), true),
            ("-Inf", Value::Float(f64::NEG_INFINITY), true),
            ("-1", Value::Integer(-1), false),
            ("0", Value::Integer(0), false),
        ] {
            let mut d = doc.clone();
            set(&mut d, p, to);
            std::fs::write(&mutated, toml::to_string(&d).unwrap()).unwrap();
            checked += 1;
            match SubjectFile::read(&mutated) {
                Ok(_) if must_refuse => failures.push(format!("{at} = {what}: accepted")),
                Ok(_) => {}
                Err(e) => {
                    let e = format!("{e:#}");
                    if !e.contains(key.as_str()) {
                        failures.push(format!(
                            "{at} = {what}: the error does not name `{key}`: {e}"
                        ));
                    }
                }
            }
        }
    }
    assert!(checked > 100, "only {checked} cases");
    assert!(
        failures.is_empty(),
        "{} of {checked} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
