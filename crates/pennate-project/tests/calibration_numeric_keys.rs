//! Issue 16 §4/§5 for calibration files: every numeric key of a complete
//! calibration file (the documented example's keys, with multistart and a
//! force noise), set to NaN, ±Inf, −1 and 0, is refused — by reading,
//! building and taking the options, as `pennate calibrate` does before its
//! first evaluation — with the key named, or (−1 and 0 only) accepted where
//! the value means something. The keys come from the file.

use pennate_project::CalibrationFile;
use toml::Value;

#[path = "common/toml_leaves.rs"]
mod toml_leaves;
use toml_leaves::{numeric_leaves, set};

const BASE: &str = r#"
[mesh]
generator = "box"
size = [10.0, 4.0, 4.0]
elements = [2, 1, 1]
basis = "linear-lagrange"
[material]
law = "pole-zero"
preset = "human1"
[fibres]
direction = [1.0, 0.0, 0.0]
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[solver]
load_steps = 2
"#;

const CALIB: &str = r#"
problem = "base.toml"

[[position]]
name = "1 N"
[[position.boundary]]
face = "x1"
force = [1.0, 0.0, 0.05]
[position.target]
force = 1.0
reaction = "x1"
direction = [1.0, 0.0, 0.0]

[[position]]
name = "10 % stretch"
[[position.boundary]]
face = "x1"
displacement = { x = 1.0 }
[position.target]
force = 2.5
reaction = "x1"
direction = [1.0, 0.0, 0.0]

[[parameter]]
name = "k11"
lower = 0.01
upper = 1.0
start = 0.15

[objective]
surface_weight = 1.0
force_weight = 1.0
relative_force = true
force_noise_N = 0.05

[uncertainty]
level = 0.95
profile = true

[optimizer]
max_iterations = 40
global = "multistart"
starts = 8
keep = 2
seed = 1
"#;

/// What `pennate calibrate` checks before its first evaluation.
fn refusal(path: &std::path::Path) -> Option<String> {
    let r = CalibrationFile::read(path).and_then(|f| {
        f.build(path)?;
        f.options()?;
        f.interval_options()?;
        f.noise()?;
        Ok(())
    });
    r.err().map(|e| format!("{e:#}"))
}

#[test]
fn every_numeric_calibration_key_refuses_nan_inf_and_names_the_key() {
    let dir = tempfile::tempdir().unwrap();
    std::fs::write(dir.path().join("base.toml"), BASE).unwrap();
    let path = dir.path().join("calib.toml");
    std::fs::write(&path, CALIB).unwrap();
    assert_eq!(refusal(&path), None, "the file must be valid as it is");
    let doc: Value = toml::from_str(CALIB).unwrap();
    let mut leaves = Vec::new();
    numeric_leaves(&doc, &mut Vec::new(), "", &mut leaves);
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
            std::fs::write(&path, toml::to_string(&d).unwrap()).unwrap();
            checked += 1;
            match refusal(&path) {
                None if must_refuse => failures.push(format!("{at} = {what}: accepted")),
                None => {}
                Some(e) if !e.contains(key.as_str()) => failures.push(format!(
                    "{at} = {what}: the error does not name `{key}`: {e}"
                )),
                Some(_) => {}
            }
        }
    }
    assert!(checked > 80, "only {checked} cases");
    assert!(
        failures.is_empty(),
        "{} of {checked} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
