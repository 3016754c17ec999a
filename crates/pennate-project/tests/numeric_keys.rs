//! Issue 16 §4/§5: every numeric key of the problem file, set to NaN, ±Inf,
//! a negative number and zero, is either refused by `ProblemFile::build` with
//! the key named, or (negative and zero only) accepted because the value has
//! a meaning there (a coordinate, a zero load). NaN and Inf are never
//! accepted. The keys are not listed by hand: they are every numeric leaf
//! of a set of complete problem files (the documented example and variants
//! that switch on the other laws, the active models, the activation
//! sequence and the spindle generator), so a key added to those files is
//! covered without touching this test.

use pennate_project::ProblemFile;
use toml::Value;

#[path = "common/toml_leaves.rs"]
mod toml_leaves;
use toml_leaves::{numeric_leaves, set};

/// Complete, valid problem files; between them every numeric key of
/// docs/problem-file.md.
const FILES: &[&str] = &[
    // the documented example, with every [solver] and [output] key
    r#"
[mesh]
generator = "box"
size = [10.0, 1.0, 1.0]
elements = [4, 1, 1]
basis = "quadratic-lagrange"
[material]
law = "guccione"
C = 0.002
bf = 8.0
bt = 2.0
bfs = 4.0
[fibres]
direction = [1.0, 0.0, 0.0]
sheet = [0.0, 1.0, 0.0]
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[[boundary]]
face = "z0"
pressure = 4.0e-6
[[boundary]]
face = "x1"
force = [0.0, 0.0, 0.001]
[[boundary]]
face = "y1"
displacement = { y = 0.01 }
[solver]
load_steps = 4
max_iterations = 25
tolerance = 1e-10
volumetric_stabilisation = 0.01
linear = "iterative"
linear_tolerance = 1e-10
linear_max_iterations = 1000
linear_restart = 100
linear_augmentation = 1.0
[[probe]]
point = [10.0, 0.5, 1.0]
[output]
dir = "out"
resolution = 3
"#,
    // Mooney–Rivlin, incompressibility by penalty, Hunter active tension
    r#"
[mesh]
generator = "box"
size = [4.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "linear-lagrange"
[material]
law = "mooney-rivlin"
c1 = 0.01
c2 = 0.005
[fibres]
direction = [1.0, 0.0, 0.0]
sheet = [0.0, 1.0, 0.0]
[active]
model = "hunter"
t_ref = 0.1
beta = 1.45
hill = 3.0
c50 = 0.5
ca = 1.0
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
[solver]
incompressibility = "penalty"
bulk_modulus = 100.0
"#,
    // pole-zero on a spindle, Hill-type activation over a twitch
    r#"
[mesh]
generator = "spindle"
length = 60.0
radii = [10.0, 7.0]
bow = 4.0
elements = [2, 1, 4]
basis = "cubic-hermite"
[material]
law = "pole-zero"
k = [1.937, 0.028, 0.310, 1.0, 1.0, 1.0]
a = [0.523, 0.681, 1.037, 0.731, 0.731, 0.731]
b = [1.351, 5.991, 0.398, 2.0, 2.0, 2.0]
[fibres]
direction = [0.0, 0.0, 1.0]
sheet = [1.0, 0.0, 0.0]
[active]
model = "hill"
sigma_max = 0.25
optimal_stretch = 1.05
gamma = 0.45
max_velocity = 10.0
curvature = 0.25
eccentric_force = 1.8
[activation]
waveform = "twitch"
peak_time = 0.05
duration = 0.25
steps = 10
[[boundary]]
face = "origin"
fix = ["x", "y", "z"]
"#,
    // neo-Hookean with an activation table
    r#"
[mesh]
generator = "box"
size = [4.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "linear-lagrange"
[material]
law = "neo-hookean"
c1 = 0.01
[fibres]
direction = [1.0, 0.0, 0.0]
sheet = [0.0, 1.0, 0.0]
[active]
t_ref = 0.1
[activation]
table = [[0.0, 0.0], [0.1, 1.0]]
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
"#,
    // Hill-type active stress in a static solve
    r#"
[mesh]
generator = "box"
size = [4.0, 1.0, 1.0]
elements = [2, 1, 1]
basis = "linear-lagrange"
[material]
law = "neo-hookean"
C = 0.01
[fibres]
direction = [1.0, 0.0, 0.0]
sheet = [0.0, 1.0, 0.0]
[active]
model = "hill"
sigma_max = 0.25
activation = 0.5
[[boundary]]
face = "x0"
fix = ["x", "y", "z"]
"#,
    // two bodies pressed together (the [[body]], [body.material] and body-pair keys)
    r#"
[[body]]
name = "lower"
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [1, 1, 1]
basis = "linear-lagrange"
[[body]]
name = "upper"
offset = [0.0, 0.0, 1.0]
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [1, 1, 1]
basis = "linear-lagrange"
[body.material]
law = "mooney-rivlin"
c1 = 0.02
c2 = 0.01
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "lower.z0"
fix = ["x", "y", "z"]
[[boundary]]
face = "upper.z1"
displacement = { z = -0.1 }
[[contact]]
face = "upper.z0"
surface = "body"
master_body = "lower"
penalty = 10.0
tolerance = 1e-9
quadrature = 2
max_updates = 10
"#,
];

/// Every numeric leaf: (path of keys and indices, the key's own name).
/// The outcome of building a problem file's text: `None` when accepted.
fn refusal(text: &str) -> Option<String> {
    let dir = tempfile::tempdir().unwrap();
    match ProblemFile::parse(text).and_then(|f| f.build(dir.path()).map(|_| ())) {
        Ok(()) => None,
        Err(e) => Some(format!("{e:#}")),
    }
}

#[test]
fn every_numeric_key_refuses_nan_inf_and_names_the_key() {
    let mut checked = 0;
    let mut failures = Vec::new();
    for (n, text) in FILES.iter().enumerate() {
        assert_eq!(refusal(text), None, "file {n} must be valid as it is");
        let doc: Value = toml::from_str(text).unwrap();
        let mut leaves = Vec::new();
        numeric_leaves(&doc, &mut Vec::new(), "", &mut leaves);
        for (path, key) in &leaves {
            let at = path.join(".");
            for (what, to, must_refuse) in [
                ("NaN", Value::Float(f64::NAN), true),
                ("Inf", Value::Float(f64::INFINITY), true),
                ("-Inf", Value::Float(f64::NEG_INFINITY), true),
                ("-1", Value::Integer(-1), false),
                ("0", Value::Integer(0), false),
            ] {
                let mut d = doc.clone();
                set(&mut d, path, to);
                let mutated = toml::to_string(&d).unwrap();
                checked += 1;
                match refusal(&mutated) {
                    None if must_refuse => {
                        failures.push(format!("file {n} {at} = {what}: accepted"))
                    }
                    None => {}
                    Some(e) if !e.contains(key.as_str()) => failures.push(format!(
                        "file {n} {at} = {what}: the error does not name `{key}`: {e}"
                    )),
                    Some(_) => {}
                }
            }
        }
    }
    assert!(checked > 200, "only {checked} cases");
    assert!(
        failures.is_empty(),
        "{} of {checked} cases:\n{}",
        failures.len(),
        failures.join("\n")
    );
}
