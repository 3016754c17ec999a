//! Which parameters, or combinations of them, the measurements determine: the
//! eigen-decomposition of the scaled JᵀJ at a point (the start, or the
//! optimum), the correlation matrix, and a plain sentence for each combination
//! the data do not determine.
//!
//! The scaling is that of Brun, Reichert & Künsch (2001, *Practical
//! identifiability analysis of large environmental simulation models*, Water
//! Resources Research 37(4), 1015–1030): each column of the Jacobian is taken
//! with respect to ln θ (∂r/∂ln θ = θ ∂r/∂θ: a relative change of the
//! parameter; with respect to θ/(upper − lower) when a value is not positive)
//! and divided by its length, so JᵀJ becomes the matrix of cosines between the
//! parameters' effects on the residuals. Its eigenvalues lie in [0, p] and do
//! not depend on units or weights; an eigenvalue λ means that moving the
//! parameters along its eigenvector can be compensated by the others except
//! for a fraction √λ of the change. The collinearity index γ = 1/√λ_min:
//!
//! - an eigenvalue below 1/[`COLLINEARITY_LIMIT`]² (γ above 10, Brun et al.'s
//!   critical range 10–15: a 10 % change of the combination is undone to 1 %
//!   by the others) marks a combination that is **not determined**; its
//!   members are the parameters whose eigenvector component is at least
//!   [`MEMBER_ABOVE`] in magnitude;
//! - a parameter whose sensitivity (the length of its column) is below
//!   [`INSENSITIVE_BELOW`] of the largest barely changes the fit at all and is
//!   not determined by itself.
//!
//! For two members the note names what the data do determine — the
//! combination constant along the weak direction: with the direction (u_a, u_b)
//! in ln θ, θ_a · θ_b^(−u_a/u_b), written as a ratio or a product when the
//! exponent is within 0.1 of ±1 (`k11/a11 ≈ 0.0096`).

use nalgebra::DMatrix;

use crate::parameters::Parameter;

/// γ above this (an eigenvalue of the scaled JᵀJ below 1/γ² = 0.01) marks a
/// combination the data do not determine (Brun et al. 2001: 10–15).
pub const COLLINEARITY_LIMIT: f64 = 10.0;
/// A parameter belongs to a weak combination when its component of the
/// (unit) eigenvector is at least this in magnitude.
pub const MEMBER_ABOVE: f64 = 0.2;
/// A parameter whose column length is below this fraction of the largest one
/// barely changes the fit.
pub const INSENSITIVE_BELOW: f64 = 1e-3;

/// How the Jacobian's columns were scaled before normalising.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Scaling {
    /// ∂r/∂ln θ (every value positive).
    Log,
    /// ∂r/∂(θ/(upper − lower)) (some value ≤ 0).
    Range,
}

/// A combination of parameters the data do not determine.
#[derive(Clone, Debug, PartialEq)]
pub struct Unidentified {
    /// Its parameters.
    pub parameters: Vec<String>,
    /// The plain sentence for the user.
    pub note: String,
}

/// The identifiability of the parameters at one point.
#[derive(Clone, Debug, PartialEq)]
pub struct Identifiability {
    /// Parameter names, in order.
    pub names: Vec<String>,
    /// The values it was taken at.
    pub values: Vec<f64>,
    /// The columns' scaling.
    pub scaling: Scaling,
    /// Per parameter, the RMS change of the residuals for a unit change of
    /// the scaled parameter (Brun et al.'s δ^msqr; for [`Scaling::Log`] a
    /// 100 % change), in residual units (mm for surface targets of weight 1).
    pub sensitivity: Vec<f64>,
    /// Eigenvalues of the scaled JᵀJ, ascending (weakest first).
    pub eigenvalues: Vec<f64>,
    /// `eigenvectors[i]` (one component per parameter) belongs to
    /// `eigenvalues[i]`.
    pub eigenvectors: Vec<Vec<f64>>,
    /// γ = 1/√λ_min (infinite when λ_min is 0).
    pub collinearity_index: f64,
    /// Correlation of the parameters from (JᵀJ)⁻¹; `None` when JᵀJ is
    /// numerically singular.
    pub correlation: Option<DMatrix<f64>>,
    /// The combinations not determined, each with its sentence.
    pub unidentified: Vec<Unidentified>,
}

/// What the user can do about an undetermined combination.
fn remedy(has_force_target: bool, one: &str) -> String {
    if has_force_target {
        format!("fix {one}, or add a larger load")
    } else {
        format!("fix {one}, or add a force target / a larger load")
    }
}

/// Numbers in a note: four significant digits.
fn sig(v: f64) -> String {
    if v == 0.0 || !v.is_finite() {
        return format!("{v}");
    }
    let digits = (3 - v.abs().log10().floor() as i32).max(0) as usize;
    if v.abs() >= 1e-4 && v.abs() < 1e6 {
        format!("{v:.digits$}")
    } else {
        format!("{v:.3e}")
    }
}

/// What the data determine of two parameters along the weak direction
/// `u` (in the scaled coordinates of `scaling`, before normalising).
fn pair_combination(names: [&str; 2], values: [f64; 2], u: [f64; 2], scaling: Scaling) -> String {
    let [a, b] = names;
    if u[1] == 0.0 {
        return format!("{a} is not determined");
    }
    let e = u[0] / u[1];
    match scaling {
        Scaling::Log => {
            let (text, v) = if (e - 1.0).abs() < 0.1 {
                (format!("{a}/{b}"), values[0] / values[1])
            } else if (e + 1.0).abs() < 0.1 {
                (format!("{a}·{b}"), values[0] * values[1])
            } else if e > 0.0 {
                let e = (e * 100.0).round() / 100.0;
                (format!("{a}/{b}^{e}"), values[0] / values[1].powf(e))
            } else {
                let e = (-e * 100.0).round() / 100.0;
                (format!("{a}·{b}^{e}"), values[0] * values[1].powf(e))
            };
            format!("{text} ≈ {}", sig(v))
        }
        // θ_a − e θ_b is constant along (u_a, u_b)
        Scaling::Range => format!("{a} − {}·{b} ≈ {}", sig(e), sig(values[0] - e * values[1])),
    }
}

/// The columns' scaling, their lengths and the matrix of cosines between them
/// (the scaled, normalised JᵀJ).
fn scaled_gram(
    params: &[Parameter],
    values: &[f64],
    jacobian: &DMatrix<f64>,
) -> (Scaling, Vec<f64>, DMatrix<f64>) {
    let scaling = if values.iter().all(|v| *v > 0.0) {
        Scaling::Log
    } else {
        Scaling::Range
    };
    let mut s = jacobian.clone();
    for (k, (q, v)) in params.iter().zip(values).enumerate() {
        let c = match scaling {
            Scaling::Log => *v,
            Scaling::Range => q.upper - q.lower,
        };
        s.column_mut(k).scale_mut(c);
    }
    let norms: Vec<f64> = (0..params.len()).map(|k| s.column(k).norm()).collect();
    for (k, n) in norms.iter().enumerate() {
        if *n > 0.0 {
            s.column_mut(k).scale_mut(1.0 / n);
        }
    }
    (scaling, norms, s.transpose() * &s)
}

/// Eigenvalues ascending (clamped at 0) with their eigenvectors, each with its
/// largest component positive.
fn sorted_eigen(gram: &DMatrix<f64>) -> (Vec<f64>, Vec<Vec<f64>>) {
    let p = gram.nrows();
    let eig = gram.clone().symmetric_eigen();
    let mut order: Vec<usize> = (0..p).collect();
    order.sort_by(|a, b| eig.eigenvalues[*a].total_cmp(&eig.eigenvalues[*b]));
    let eigenvalues = order.iter().map(|&i| eig.eigenvalues[i].max(0.0)).collect();
    let eigenvectors = order
        .iter()
        .map(|&i| {
            let v = eig.eigenvectors.column(i);
            let big = (0..p).max_by(|a, b| v[*a].abs().total_cmp(&v[*b].abs()));
            let sign = big.map_or(1.0, |k| v[k].signum());
            (0..p).map(|k| sign * v[k]).collect()
        })
        .collect();
    (eigenvalues, eigenvectors)
}

/// The sentence for a weak eigenvector `v` (eigenvalue `lambda`) over
/// `members`; `u` is the direction in the scaled coordinates.
#[allow(clippy::too_many_arguments)]
fn weak_note(
    names: &[String],
    values: &[f64],
    members: &[usize],
    u: &[f64],
    lambda: f64,
    scaling: Scaling,
    has_force_target: bool,
) -> String {
    let gamma = if lambda > 0.0 {
        sig(1.0 / lambda.sqrt())
    } else {
        "∞".into()
    };
    if let [a, b] = members {
        return format!(
            "{} and {} are determined only as {} (collinearity index {gamma} > {COLLINEARITY_LIMIT}); {}",
            names[*a],
            names[*b],
            pair_combination(
                [&names[*a], &names[*b]],
                [values[*a], values[*b]],
                [u[*a], u[*b]],
                scaling
            ),
            remedy(has_force_target, "one")
        );
    }
    let big = members
        .iter()
        .map(|k| u[*k].abs())
        .fold(0.0, f64::max)
        .max(1e-300);
    let axis = match scaling {
        Scaling::Log => "ln ",
        Scaling::Range => "",
    };
    let dir: Vec<String> = members
        .iter()
        .map(|k| format!("{:.2}", u[*k] / big))
        .collect();
    let member_names: Vec<&str> = members.iter().map(|k| names[*k].as_str()).collect();
    let lhs: Vec<String> = member_names.iter().map(|n| format!("{axis}{n}")).collect();
    format!(
        "{} are not determined separately: moving along {} = {} hardly changes the fit \
         (collinearity index {gamma} > {COLLINEARITY_LIMIT}); {}",
        member_names.join(", "),
        lhs.join(" : "),
        dir.join(" : "),
        remedy(has_force_target, "all but one of them")
    )
}

/// The combinations not determined: parameters that barely change the fit,
/// then the members of each weak eigenvector.
fn undetermined(
    id: &Identifiability,
    norms: &[f64],
    residuals: usize,
    has_force_target: bool,
) -> Vec<Unidentified> {
    let (names, p) = (&id.names, id.names.len());
    let largest = norms.iter().cloned().fold(0.0, f64::max);
    let insensitive: Vec<bool> = norms
        .iter()
        .map(|n| !(*n > INSENSITIVE_BELOW * largest))
        .collect();
    let what = match id.scaling {
        Scaling::Log => "a 100 % change",
        Scaling::Range => "a change by its whole range",
    };
    let mut out: Vec<Unidentified> = (0..p)
        .filter(|k| insensitive[*k])
        .map(|k| Unidentified {
            parameters: vec![names[k].clone()],
            note: format!(
                "{} barely changes the fit at these values ({what} moves the residuals by {} RMS, \
                 under {INSENSITIVE_BELOW} of the most influential parameter): the data do not \
                 determine it; {}",
                names[k],
                sig(norms[k] / (residuals as f64).sqrt()),
                remedy(has_force_target, "it")
            ),
        })
        .collect();
    let weak = 1.0 / (COLLINEARITY_LIMIT * COLLINEARITY_LIMIT);
    for (lambda, v) in id.eigenvalues.iter().zip(&id.eigenvectors) {
        let members: Vec<usize> = (0..p)
            .filter(|k| v[*k].abs() >= MEMBER_ABOVE && !insensitive[*k])
            .collect();
        if *lambda >= weak || members.is_empty() {
            continue;
        }
        // the weak direction in the scaled coordinates (ln θ or θ/range)
        let u: Vec<f64> = (0..p).map(|k| v[k] / norms[k].max(1e-300)).collect();
        out.push(Unidentified {
            parameters: members.iter().map(|k| names[*k].clone()).collect(),
            note: weak_note(
                names,
                &id.values,
                &members,
                &u,
                *lambda,
                id.scaling,
                has_force_target,
            ),
        });
    }
    out
}

/// The identifiability at `values` from the residual Jacobian in parameter
/// units (rows residuals, columns parameters). `has_force_target` tailors the
/// advice.
pub fn identifiability(
    params: &[Parameter],
    values: &[f64],
    jacobian: &DMatrix<f64>,
    has_force_target: bool,
) -> Identifiability {
    let p = params.len();
    let m = jacobian.nrows().max(1);
    let (scaling, norms, gram) = scaled_gram(params, values, jacobian);
    let (eigenvalues, eigenvectors) = sorted_eigen(&gram);
    let lambda_min = eigenvalues.first().copied().unwrap_or(0.0);
    let lambda_max = eigenvalues.last().copied().unwrap_or(0.0);
    let collinearity_index = if lambda_min > 0.0 {
        1.0 / lambda_min.sqrt()
    } else {
        f64::INFINITY
    };
    let correlation = (lambda_min > 1e-12 * lambda_max.max(1e-300))
        .then(|| gram.try_inverse())
        .flatten()
        .map(|inv| {
            DMatrix::from_fn(p, p, |a, b| {
                inv[(a, b)] / (inv[(a, a)] * inv[(b, b)]).sqrt()
            })
        });
    let mut id = Identifiability {
        names: params.iter().map(|q| q.name.clone()).collect(),
        values: values.to_vec(),
        scaling,
        sensitivity: norms.iter().map(|n| n / (m as f64).sqrt()).collect(),
        eigenvalues,
        eigenvectors,
        collinearity_index,
        correlation,
        unidentified: Vec::new(),
    };
    id.unidentified = undetermined(&id, &norms, m, has_force_target);
    id
}

#[cfg(test)]
mod tests {
    use super::*;

    fn params() -> Vec<Parameter> {
        vec![
            Parameter::new("k11", 0.001, 1.0, 0.01),
            Parameter::new("a11", 0.05, 2.0, 1.0),
        ]
    }

    /// Residuals r_i = x_i k/a (the small-strain pole-zero fibre term with
    /// b = 1): only k/a is seen, ∂r/∂k = x/a, ∂r/∂a = −x k/a².
    fn ratio_jacobian(k: f64, a: f64, eps: f64) -> DMatrix<f64> {
        DMatrix::from_fn(20, 2, |i, j| {
            let x = 0.1 + i as f64 * 0.05;
            match j {
                0 => x / a,
                // a small separate effect of a, so the matrix is not singular
                _ => -x * k / (a * a) + eps * x * x,
            }
        })
    }

    #[test]
    fn a_ratio_the_data_see_is_named_with_its_value() {
        let (k, a) = (0.0096, 1.0);
        let id = identifiability(&params(), &[k, a], &ratio_jacobian(k, a, 1e-5), false);
        assert_eq!(id.scaling, Scaling::Log);
        assert!(id.collinearity_index > 100.0, "{id:?}");
        assert_eq!(id.unidentified.len(), 1, "{id:?}");
        let u = &id.unidentified[0];
        assert_eq!(u.parameters, ["k11", "a11"]);
        assert!(
            u.note
                .starts_with("k11 and a11 are determined only as k11/a11 ≈ 0.009600")
                && u.note
                    .contains("fix one, or add a force target / a larger load"),
            "{}",
            u.note
        );
        let rho = id.correlation.unwrap();
        assert!(rho[(0, 1)] > 0.999, "{rho}");
        // eigenvalues ascending, summing to p (the trace of a cosine matrix)
        assert!(id.eigenvalues[0] < id.eigenvalues[1]);
        assert!((id.eigenvalues.iter().sum::<f64>() - 2.0).abs() < 1e-12);
    }

    #[test]
    fn independent_effects_are_determined_and_a_dead_parameter_is_named() {
        let j = DMatrix::from_fn(10, 2, |i, c| {
            if c == 0 {
                i as f64
            } else {
                (i as f64 / 3.0).powi(3)
            }
        });
        let id = identifiability(&params(), &[0.5, 1.0], &j, true);
        assert!(id.unidentified.is_empty(), "{:?}", id.unidentified);
        assert!(id.collinearity_index < COLLINEARITY_LIMIT);
        // a parameter with no effect: eigenvalue 0, its own note only
        let j = DMatrix::from_fn(10, 2, |i, c| if c == 0 { i as f64 } else { 0.0 });
        let id = identifiability(&params(), &[0.01, 1.0], &j, true);
        assert_eq!(id.unidentified.len(), 1, "{:?}", id.unidentified);
        assert_eq!(id.unidentified[0].parameters, ["a11"]);
        assert!(id.unidentified[0].note.contains("barely changes the fit"));
        assert!(
            id.unidentified[0]
                .note
                .ends_with("fix it, or add a larger load")
        );
        assert!(id.correlation.is_none());
        assert_eq!(id.eigenvalues[0], 0.0);
    }

    #[test]
    fn a_product_and_a_power_are_written_as_such() {
        let n = ["k", "a"];
        assert_eq!(
            pair_combination(n, [2.0, 3.0], [1.0, -1.0], Scaling::Log),
            "k·a ≈ 6.000"
        );
        assert_eq!(
            pair_combination(n, [2.0, 4.0], [1.0, 2.0], Scaling::Log),
            "k/a^0.5 ≈ 1.000"
        );
        assert_eq!(
            pair_combination(n, [2.0, 4.0], [1.0, 0.5], Scaling::Range),
            "k − 2.000·a ≈ -6.000"
        );
    }
}
