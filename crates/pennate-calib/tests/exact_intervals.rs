//! The interval machinery on problems whose answers are known without it:
//! a linear least-squares fit, where the profile-likelihood interval is
//! exactly the linearised one (τ(θ) = (θ − θ̂)/SE), both equal to the textbook
//! θ̂ ± t·s·√[(XᵀX)⁻¹]_kk; and a nonlinear one (Bates & Watts's BOD model
//! y = θ₁(1 − e^(−θ₂x))), where the 95 % profile intervals must hold the truth
//! about 95 % of the time over repeated noise draws.

use nalgebra::{DMatrix, DVector};
use pennate_calib::lm::EvalKind;
use pennate_calib::stats::student_t_quantile;
use pennate_calib::{
    IntervalOptions, LmOptions, Parameter, least_squares_intervals, levenberg_marquardt,
};

/// A reproducible standard normal draw (xorshift64* and Box–Muller).
fn gaussian(state: &mut u64) -> f64 {
    let mut uniform = || {
        *state ^= *state >> 12;
        *state ^= *state << 25;
        *state ^= *state >> 27;
        ((state.wrapping_mul(0x2545_F491_4F6C_DD1D) >> 11) as f64 + 0.5) / (1u64 << 53) as f64
    };
    let (u1, u2) = (uniform(), uniform());
    (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
}

/// y = 1 + 2x − 0.5x² + noise on 25 points; the fit of a quadratic.
#[test]
fn for_a_linear_model_profile_and_linearised_intervals_coincide_exactly() {
    let mut rng = 7u64;
    let xs: Vec<f64> = (0..25).map(|i| i as f64 * 0.2).collect();
    let ys: Vec<f64> = xs
        .iter()
        .map(|x| 1.0 + 2.0 * x - 0.5 * x * x + 0.3 * gaussian(&mut rng))
        .collect();
    let design = DMatrix::from_fn(xs.len(), 3, |i, j| xs[i].powi(j as i32));
    let y = DVector::from_vec(ys.clone());
    // the textbook answer, from the normal equations
    let xtx_inv = (design.transpose() * &design).try_inverse().unwrap();
    let theta = &xtx_inv * design.transpose() * &y;
    let rss = (&y - &design * &theta).norm_squared();
    let nu = (xs.len() - 3) as f64;
    let t = student_t_quantile(0.975, nu);
    let half: Vec<f64> = (0..3)
        .map(|k| t * (rss / nu * xtx_inv[(k, k)]).sqrt())
        .collect();

    let params = vec![
        Parameter::new("c0", -10.0, 10.0, 0.0),
        Parameter::new("c1", -10.0, 10.0, 0.0),
        Parameter::new("c2", -10.0, 10.0, 0.0),
    ];
    let mut residual = |c: &[f64]| -> Option<Vec<f64>> {
        Some(
            xs.iter()
                .zip(&ys)
                .map(|(x, y)| y - (c[0] + c[1] * x + c[2] * x * x))
                .collect(),
        )
    };
    let options = IntervalOptions {
        tolerance: 1e-9,
        lm: LmOptions {
            max_iterations: 50,
            cost_tolerance: 1e-15,
            step_tolerance: 1e-13,
            ..LmOptions::default()
        },
        ..IntervalOptions::default()
    };
    let values: Vec<f64> = theta.iter().copied().collect();
    let iv = least_squares_intervals(&mut residual, &params, &values, &options).unwrap();
    for (k, i) in iv.iter().enumerate() {
        let [lo, hi] = i.linearised.unwrap();
        assert!(
            (lo - (theta[k] - half[k])).abs() < 1e-8 * half[k]
                && (hi - (theta[k] + half[k])).abs() < 1e-8 * half[k],
            "{i:?} vs ±{}",
            half[k]
        );
        let [plo, phi] = i.profile.unwrap();
        let (plo, phi) = (plo.unwrap(), phi.unwrap());
        eprintln!(
            "{}: linearised [{lo:.9}, {hi:.9}], profile [{plo:.9}, {phi:.9}]",
            i.name
        );
        assert!(
            (plo - lo).abs() < 1e-6 * half[k] && (phi - hi).abs() < 1e-6 * half[k],
            "{i:?}"
        );
        // τ is exactly linear in θ: every profile point on the line
        let se = half[k] / t;
        for (th, tau) in &i.points {
            assert!(
                (tau - (th - theta[k]) / se).abs() < 1e-6,
                "{}: τ({th}) = {tau}, (θ − θ̂)/SE = {}",
                i.name,
                (th - theta[k]) / se
            );
        }
        assert!(i.notes.is_empty(), "{:?}", i.notes);
    }
}

/// The BOD model on x = 1, 2, 3, 4, 5, 7 d (Bates & Watts 1988, A1.4), truth
/// θ = (19 mg/l, 0.53 /d), σ = 1 mg/l; 400 draws with a fixed seed.
#[test]
fn nonlinear_profile_intervals_cover_the_truth_at_the_stated_rate() {
    let xs = [1.0, 2.0, 3.0, 4.0, 5.0, 7.0];
    let truth = [19.0, 0.53];
    let model = |c: &[f64], x: f64| c[0] * (1.0 - (-c[1] * x).exp());
    let params = vec![
        Parameter::new("theta1", 1.0, 100.0, 10.0),
        Parameter::new("theta2", 0.01, 5.0, 1.0),
    ];
    let lm = LmOptions {
        max_iterations: 100,
        cost_tolerance: 1e-14,
        step_tolerance: 1e-12,
        ..LmOptions::default()
    };
    let draws = 400;
    let (mut linear, mut profile) = ([0usize; 2], [0usize; 2]);
    let mut rng = 2026u64;
    for _ in 0..draws {
        let ys: Vec<f64> = xs
            .iter()
            .map(|x| model(&truth, *x) + gaussian(&mut rng))
            .collect();
        let mut residual = |c: &[f64]| -> Option<Vec<f64>> {
            Some(xs.iter().zip(&ys).map(|(x, y)| y - model(c, *x)).collect())
        };
        let to_values = |u: &[f64]| -> Vec<f64> {
            params.iter().zip(u).map(|(p, x)| p.from_unit(*x)).collect()
        };
        let u0: Vec<f64> = params.iter().map(|p| p.to_unit(p.start)).collect();
        let mut in_unit = |u: &[f64], _: EvalKind| residual(&to_values(u));
        let fit = levenberg_marquardt(&mut in_unit, &u0, &lm, &mut |_, _, _| {});
        let values = to_values(&fit.u);
        let iv = least_squares_intervals(
            &mut residual,
            &params,
            &values,
            &IntervalOptions {
                lm: lm.clone(),
                ..IntervalOptions::default()
            },
        )
        .unwrap();
        for k in 0..2 {
            if let Some([lo, hi]) = iv[k].linearised {
                linear[k] += usize::from(lo <= truth[k] && truth[k] <= hi);
            }
            let [lo, hi] = iv[k].profile.unwrap();
            let (lo, hi) = (lo.unwrap_or(f64::NEG_INFINITY), hi.unwrap_or(f64::INFINITY));
            profile[k] += usize::from(lo <= truth[k] && truth[k] <= hi);
        }
    }
    eprintln!(
        "coverage over {draws} draws: linearised θ1 {} θ2 {}, profile θ1 {} θ2 {}",
        linear[0], linear[1], profile[0], profile[1]
    );
    // binomial(400, 0.95): 380 ± 4.4; [368, 392] is ±2.8 standard deviations
    for c in profile {
        assert!((368..=392).contains(&c), "profile coverage {c} of {draws}");
    }
}
