//! Fibre fields written as expressions of the reference coordinates in a
//! problem file (issue 17): `angle = "20 * tanh((Z - 5) / 1.5)"` (degrees,
//! a right-handed rotation of `direction` about `axis`) or `direction =
//! ["cos(t)", "0", "sin(t)"]`, with named intermediate values in
//! `[fibres.variables]`. The result is a [`FibreSource::Function`], which the
//! solver evaluates at every Gauss point, so the angle is exact where the
//! law sees it (a nodal field interpolated by hand moved the bipennate tip by
//! 0.15 % on 16×4×4).
//!
//! Parsing and evaluation are exmex's: MIT/Apache, maintained, parses once and
//! evaluates a flattened expression fast (evalexpr is AGPL; meval and fasteval
//! are no longer maintained). Its functions are radians-based (`sin`, `cos`,
//! `tan`, `tanh`, `exp`, `ln`, `sqrt`, `atan2`, `abs`, …) and `PI` is π.

use std::collections::BTreeMap;
use std::sync::Arc;

use anyhow::{Result, anyhow, bail};
use exmex::prelude::*;
use pennate_mech::FibreSource;

/// The reference coordinates (mm) an expression may use, in slot order.
const COORDINATES: [&str; 3] = ["X", "Y", "Z"];

/// One parsed expression and, per variable it uses (exmex's alphabetical
/// order), the slot holding that variable's value.
struct Compiled {
    expr: FlatEx<f64>,
    slots: Vec<usize>,
}

impl Compiled {
    fn eval(&self, values: &[f64]) -> f64 {
        let args: Vec<f64> = self.slots.iter().map(|&s| values[s]).collect();
        self.expr.eval(&args).unwrap_or(f64::NAN)
    }
}

/// What the expressions compute.
enum Output {
    /// Degrees of right-handed rotation of `zero` about the unit `axis`.
    Angle {
        angle: Box<Compiled>,
        axis: [f64; 3],
        zero: [f64; 3],
    },
    /// The three components of the fibre direction (any length).
    Direction(Box<[Compiled; 3]>),
}

/// A fibre field from expressions: the named variables in an order where each
/// uses only the coordinates and earlier ones, then the angle or direction.
pub struct FibreExpressions {
    variables: Vec<Compiled>,
    output: Output,
    sheet: [f64; 3],
}

/// The `[fibres]` keys of an expression field, as written.
pub struct ExpressionKeys<'a> {
    /// `angle` (degrees), if given.
    pub angle: Option<&'a str>,
    /// `axis` of the angle's rotation, a unit vector.
    pub axis: Option<[f64; 3]>,
    /// The zero-angle fibre (with `angle`; default x).
    pub zero: Option<[f64; 3]>,
    /// `direction` as three expressions (instead of `angle`).
    pub direction: Option<&'a [String; 3]>,
    /// `[fibres.variables]`.
    pub variables: &'a BTreeMap<String, String>,
    /// The sheet hint (orthogonalised against the fibre at each point).
    pub sheet: [f64; 3],
}

impl FibreExpressions {
    /// Parses and orders the expressions (errors name the key and the fix).
    pub fn new(keys: &ExpressionKeys) -> Result<FibreExpressions> {
        let (variables, names) = order_variables(keys.variables)?;
        let output = match (keys.angle, keys.direction) {
            (Some(a), None) => {
                let axis = keys.axis.ok_or_else(|| {
                    anyhow!(
                        "fibres.angle needs fibres.axis: \"x\", \"y\", \"z\" or a vector [x, y, z]"
                    )
                })?;
                let zero = keys.zero.unwrap_or([1.0, 0.0, 0.0]);
                let along = dot(zero, axis);
                if (dot(zero, zero) - along * along).sqrt() < 1e-8 * norm(zero) {
                    bail!(
                        "fibres.direction {zero:?} (the fibre at angle 0) lies along fibres.axis {axis:?}: \
                         rotating it changes nothing; give a direction across the axis"
                    );
                }
                Output::Angle {
                    angle: Box::new(compile(a, "fibres.angle", &names)?),
                    axis,
                    zero,
                }
            }
            (None, Some(d)) => {
                let key = |c: usize| format!("fibres.direction[{c}]");
                Output::Direction(Box::new([
                    compile(&d[0], &key(0), &names)?,
                    compile(&d[1], &key(1), &names)?,
                    compile(&d[2], &key(2), &names)?,
                ]))
            }
            _ => bail!(
                "fibres: give either `angle = \"…\"` (degrees, with `axis`) or `direction = [\"…\", \"…\", \"…\"]`, not both"
            ),
        };
        Ok(FibreExpressions {
            variables,
            output,
            sheet: keys.sheet,
        })
    }

    /// The fibre direction at reference position `x` (mm); not normalised.
    pub fn fibre(&self, x: [f64; 3]) -> [f64; 3] {
        let mut values = Vec::with_capacity(3 + self.variables.len());
        values.extend_from_slice(&x);
        for v in &self.variables {
            let value = v.eval(&values);
            values.push(value);
        }
        match &self.output {
            Output::Direction(d) => [d[0].eval(&values), d[1].eval(&values), d[2].eval(&values)],
            Output::Angle { angle, axis, zero } => {
                rotate(*zero, *axis, angle.eval(&values).to_radians())
            }
        }
    }

    /// Checks the field at `points` (the mesh's nodes): finite and non-zero,
    /// so a typo like `sqrt(Z - 20)` is reported with the place, before a solve.
    pub fn check_at(&self, points: &[[f64; 3]]) -> Result<()> {
        for p in points {
            let f = self.fibre(*p);
            if !f.iter().all(|v| v.is_finite()) || norm(f) == 0.0 {
                bail!(
                    "fibres: the expression gives the fibre {f:?} at the reference point {p:?} mm \
                     (not a finite non-zero direction): change the expression so it is defined over the whole mesh"
                );
            }
        }
        Ok(())
    }

    /// The solver's fibre source: these expressions evaluated at every Gauss
    /// point, the sheet hint orthogonalised against the fibre there.
    pub fn into_source(self) -> FibreSource {
        let me = Arc::new(self);
        FibreSource::Function(Arc::new(move |x| (me.fibre(x), me.sheet)))
    }
}

/// Parses `text` (`key` names it in errors); every variable it uses must be
/// one of `names` (the coordinates, then the variables defined so far).
fn compile(text: &str, key: &str, names: &[String]) -> Result<Compiled> {
    let expr = exmex::parse::<f64>(text)
        .map_err(|e| anyhow!("{key} = \"{text}\": cannot parse it ({e})"))?;
    let slots = expr
        .var_names()
        .iter()
        .map(|v| {
            names.iter().position(|n| n == v).ok_or_else(|| {
                anyhow!(
                    "{key} = \"{text}\": `{v}` is not known: use the reference coordinates X, Y, Z (mm){}",
                    if names.len() > 3 {
                        format!(" or the variables {}", names[3..].join(", "))
                    } else {
                        " or define it in [fibres.variables]".to_string()
                    }
                )
            })
        })
        .collect::<Result<Vec<usize>>>()?;
    Ok(Compiled { expr, slots })
}

/// The `[fibres.variables]` in an order where each uses only X, Y, Z and the
/// ones before it, with the slot names (X, Y, Z, then the variables in that
/// order). Refuses names that are coordinates, constants or functions, names
/// no one defines and definitions that refer to each other in a circle.
fn order_variables(defs: &BTreeMap<String, String>) -> Result<(Vec<Compiled>, Vec<String>)> {
    for name in defs.keys() {
        check_variable_name(name)?;
    }
    let mut parsed = BTreeMap::new();
    for (name, text) in defs {
        let key = format!("fibres.variables.{name}");
        let expr = exmex::parse::<f64>(text)
            .map_err(|e| anyhow!("{key} = \"{text}\": cannot parse it ({e})"))?;
        let uses: Vec<String> = expr.var_names().to_vec();
        if let Some(u) = uses
            .iter()
            .find(|u| !COORDINATES.contains(&u.as_str()) && !defs.contains_key(*u))
        {
            bail!(
                "{key} = \"{text}\": `{u}` is not known: use X, Y, Z (mm) or another entry of [fibres.variables]"
            );
        }
        parsed.insert(name.clone(), (text.clone(), uses));
    }
    let mut names: Vec<String> = COORDINATES.iter().map(|s| s.to_string()).collect();
    let mut compiled = Vec::new();
    while !parsed.is_empty() {
        let ready = parsed
            .iter()
            .find(|(_, (_, uses))| uses.iter().all(|u| names.contains(u)))
            .map(|(n, _)| n.clone());
        let Some(name) = ready else {
            let circle: Vec<&str> = parsed.keys().map(String::as_str).collect();
            bail!(
                "[fibres.variables]: {} refer to each other in a circle: define one of them from X, Y, Z",
                circle.join(", ")
            );
        };
        let (text, _) = parsed.remove(&name).unwrap();
        compiled.push(compile(&text, &format!("fibres.variables.{name}"), &names)?);
        names.push(name);
    }
    Ok((compiled, names))
}

/// A variable name must be exmex's variable (not a constant such as `PI` or
/// `E`, nor a function) and not a coordinate.
fn check_variable_name(name: &str) -> Result<()> {
    if COORDINATES.contains(&name) {
        bail!(
            "fibres.variables.{name}: X, Y and Z are the reference coordinates; choose another name"
        );
    }
    let is_variable = exmex::parse::<f64>(name)
        .map(|e| e.var_names().len() == 1 && e.var_names()[0] == name)
        .unwrap_or(false);
    if !is_variable {
        bail!(
            "fibres.variables.{name}: not usable as a name (it is a constant or function, or has \
             characters other than letters, digits and _): choose another name"
        );
    }
    Ok(())
}

fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
    a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
}

fn norm(a: [f64; 3]) -> f64 {
    dot(a, a).sqrt()
}

/// Rodrigues' rotation of `v` by `theta` (radians, right-handed) about the
/// unit vector `k`: v cos θ + (k × v) sin θ + k (k·v)(1 − cos θ).
fn rotate(v: [f64; 3], k: [f64; 3], theta: f64) -> [f64; 3] {
    let (s, c) = theta.sin_cos();
    let kxv = [
        k[1] * v[2] - k[2] * v[1],
        k[2] * v[0] - k[0] * v[2],
        k[0] * v[1] - k[1] * v[0],
    ];
    let kv = dot(k, v);
    std::array::from_fn(|i| v[i] * c + kxv[i] * s + k[i] * kv * (1.0 - c))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn keys<'a>(vars: &'a BTreeMap<String, String>) -> ExpressionKeys<'a> {
        ExpressionKeys {
            angle: None,
            axis: None,
            zero: None,
            direction: None,
            variables: vars,
            sheet: [0.0, 1.0, 0.0],
        }
    }

    #[test]
    fn angle_about_y_rotates_x_right_handed() {
        let vars = BTreeMap::new();
        let k = ExpressionKeys {
            angle: Some("20 * tanh((Z - 5) / 1.5)"),
            axis: Some([0.0, 1.0, 0.0]),
            ..keys(&vars)
        };
        let f = FibreExpressions::new(&k).unwrap();
        for z in [0.0, 2.5, 5.0, 7.3, 10.0] {
            let t = (20.0 * ((z - 5.0) / 1.5_f64).tanh()).to_radians();
            let got = f.fibre([3.0, 1.0, z]);
            // right-handed about +y: x → (cos t, 0, −sin t)
            let want = [t.cos(), 0.0, -t.sin()];
            for c in 0..3 {
                assert!((got[c] - want[c]).abs() < 1e-15, "{got:?} vs {want:?}");
            }
        }
    }

    #[test]
    fn direction_with_chained_variables() {
        let vars: BTreeMap<String, String> = [
            ("t".to_string(), "deg * PI / 180".to_string()),
            ("deg".to_string(), "20 * tanh((Z - 5) / 1.5)".to_string()),
        ]
        .into();
        let d = ["cos(t)".to_string(), "0".to_string(), "sin(t)".to_string()];
        let k = ExpressionKeys {
            direction: Some(&d),
            ..keys(&vars)
        };
        let f = FibreExpressions::new(&k).unwrap();
        let t = (20.0 * (2.0 / 1.5_f64).tanh()).to_radians();
        let got = f.fibre([0.0, 0.0, 7.0]);
        assert!((got[0] - t.cos()).abs() < 1e-15 && (got[2] - t.sin()).abs() < 1e-15);
    }

    #[test]
    fn bad_expressions_name_the_key() {
        let vars = BTreeMap::new();
        let bad = |angle: &str| {
            let k = ExpressionKeys {
                angle: Some(angle),
                axis: Some([0.0, 0.0, 1.0]),
                ..keys(&vars)
            };
            FibreExpressions::new(&k).err().unwrap().to_string()
        };
        assert!(bad("20 * (Z").contains("fibres.angle"));
        let e = bad("20 * z");
        assert!(
            e.contains("`z` is not known") && e.contains("X, Y, Z"),
            "{e}"
        );
        let circle: BTreeMap<String, String> =
            [("a".into(), "b + X".into()), ("b".into(), "2 * a".into())].into();
        let d = ["a".to_string(), "0".to_string(), "1".to_string()];
        let e = FibreExpressions::new(&ExpressionKeys {
            direction: Some(&d),
            ..keys(&circle)
        })
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("circle"), "{e}");
        let constant: BTreeMap<String, String> = [("PI".into(), "3".into())].into();
        let e = FibreExpressions::new(&ExpressionKeys {
            direction: Some(&d),
            ..keys(&constant)
        })
        .err()
        .unwrap()
        .to_string();
        assert!(e.contains("fibres.variables.PI"), "{e}");
    }

    #[test]
    fn undefined_places_are_reported_with_the_point() {
        let vars = BTreeMap::new();
        let d = ["sqrt(5 - X)".to_string(), "0".to_string(), "0".to_string()];
        let f = FibreExpressions::new(&ExpressionKeys {
            direction: Some(&d),
            ..keys(&vars)
        })
        .unwrap();
        assert!(f.check_at(&[[1.0, 0.0, 0.0]]).is_ok());
        let e = f.check_at(&[[6.0, 0.0, 0.0]]).unwrap_err().to_string();
        assert!(e.contains("[6.0, 0.0, 0.0]"), "{e}");
        // exactly zero (sqrt(0)) is refused too
        assert!(f.check_at(&[[5.0, 0.0, 0.0]]).is_err());
    }
}
