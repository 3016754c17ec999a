//! Honest uncertainty on the synthetic block: profile-likelihood intervals
//! beside the linearised ones, their coverage of the truth over repeated noise
//! draws, the lack-of-fit warning when the residuals exceed the stated noise,
//! and per-point weights.

use pennate_calib::{Calibration, CalibrationOptions, IntervalOptions, Noise, Position, Target};

mod common;
use common::*;

/// Two positions (2 and 5 N), 3 × 3 points per face, Gaussian noise σ on
/// every coordinate: a small, fast version of the recovery tests' problem.
fn small_noisy(sigma: f64, seed: u64) -> Calibration {
    let mut rng = seed.wrapping_mul(0x2545F4914F6CDD1D).wrapping_add(17);
    let g = mesh();
    let faces = surface_faces(&g);
    let positions = [2.0, 5.0]
        .iter()
        .map(|&n| {
            let mut s = solver(&g, &truth(), &End::Force(n));
            let sol = s.solve(&opts()).unwrap();
            let d = s.deformed_field(&sol);
            let mut points = Vec::new();
            for f in &faces {
                for j in 0..3 {
                    for i in 0..3 {
                        let st = [(i as f64 + 0.5) / 3.0, (j as f64 + 0.5) / 3.0];
                        let v = d.evaluate(f.element, &f.xi(3, &st), 0).unwrap().value;
                        let mut p = [v[0], v[1], v[2]];
                        for c in p.iter_mut() {
                            *c += sigma * gaussian(&mut rng);
                        }
                        points.push(p);
                    }
                }
            }
            Position {
                name: format!("force {n} N"),
                solver: solver(&g, &start_material(), &End::Force(n)),
                targets: vec![Target::Surface {
                    points,
                    weights: None,
                    faces: faces.clone(),
                }],
                options: opts(),
                last: None,
            }
        })
        .collect();
    Calibration::new(start_material(), params(), positions)
}

const TRUTH: [f64; 2] = [0.1, 0.3];

/// One draw: the profile interval holds the fitted value, its τ grows away
/// from it on both sides and crosses t at the ends; along the k11–a11 valley
/// (correlation 0.98) it is lopsided where the linearised one is symmetric.
#[test]
fn profile_intervals_follow_the_objective() {
    let mut cal = small_noisy(0.1, 1);
    let options = CalibrationOptions::default();
    let res = cal.run(&options).unwrap();
    let iv = cal.intervals(&res, &options, &IntervalOptions::default());
    for i in &iv {
        let [lo, hi] = i.linearised.unwrap();
        let [plo, phi] = i.profile.unwrap();
        let (plo, phi) = (plo.unwrap(), phi.unwrap());
        eprintln!(
            "{} = {:.5}: linearised [{lo:.5}, {hi:.5}], profile [{plo:.5}, {phi:.5}]",
            i.name, i.value
        );
        assert!(plo < i.value && i.value < phi, "{i:?}");
        assert!(((i.value - lo) - (hi - i.value)).abs() < 1e-12 * i.value);
        // the profile's two halves differ (the valley is curved); both are
        // within a factor 2 of the linearised half-width here
        let (down, up) = (i.value - plo, phi - i.value);
        assert!((down - up).abs() > 0.05 * (down + up), "{i:?}");
        for half in [down, up] {
            assert!(
                half > 0.5 * (hi - lo) / 2.0 && half < 2.0 * (hi - lo) / 2.0,
                "{i:?}"
            );
        }
        assert!(i.notes.is_empty(), "{:?}", i.notes);
    }
    // the warm starts are back at the fitted values: the next evaluation there
    // reproduces the fitted objective
    let again = cal.evaluate(&res.values, &options.weights);
    assert!((again.cost - res.evaluation.cost).abs() < 1e-9 * res.evaluation.cost);
}

/// Coverage: over repeated noise draws the 95 % intervals hold the truth
/// about 95 % of the time (binomial: 100 draws give 95 ± 2.2; the bounds
/// [88, 100] fail a correct interval with probability < 0.1 %).
/// PENNATE_COVERAGE_DRAWS changes the count.
#[test]
#[ignore = "100 calibrations with profiles, about 4 minutes on 2 cores; .ci/run runs it"]
fn the_95_percent_intervals_cover_the_truth_95_percent_of_the_time() {
    let draws: u64 = std::env::var("PENNATE_COVERAGE_DRAWS")
        .ok()
        .and_then(|v| v.parse().ok())
        .unwrap_or(100);
    let options = CalibrationOptions::default();
    let mut linear = [0usize; 2];
    let mut profile = [0usize; 2];
    for seed in 0..draws {
        let mut cal = small_noisy(0.1, 1000 + seed);
        let res = cal.run(&options).unwrap();
        let iv = cal.intervals(&res, &options, &IntervalOptions::default());
        for k in 0..2 {
            let [lo, hi] = iv[k].linearised.unwrap();
            linear[k] += usize::from(lo <= TRUTH[k] && TRUTH[k] <= hi);
            let [plo, phi] = iv[k].profile.unwrap();
            let (plo, phi) = (
                plo.unwrap_or(f64::NEG_INFINITY),
                phi.unwrap_or(f64::INFINITY),
            );
            profile[k] += usize::from(plo <= TRUTH[k] && TRUTH[k] <= phi);
        }
    }
    eprintln!(
        "coverage over {draws} draws: linearised k11 {} a11 {}, profile k11 {} a11 {}",
        linear[0], linear[1], profile[0], profile[1]
    );
    let lo = (0.88 * draws as f64).floor() as usize;
    for c in [linear, profile].concat() {
        assert!(c >= lo, "coverage {c} of {draws} below {lo}");
    }
}

/// Stated noise: residuals at the level of the noise pass, residuals five
/// times the stated noise are reported as systematic.
#[test]
fn residuals_far_above_the_stated_noise_are_called_systematic() {
    let run = |stated: f64| {
        let mut cal = small_noisy(0.1, 3);
        let options = CalibrationOptions {
            noise: Noise {
                surface_mm: Some(stated),
                force_n: None,
            },
            ..Default::default()
        };
        cal.run(&options).unwrap().warnings
    };
    let honest = run(0.1);
    assert!(honest.is_empty(), "{honest:?}");
    let understated = run(0.02);
    assert_eq!(understated.len(), 1, "{understated:?}");
    assert!(
        understated[0].contains("systematic")
            && understated[0].contains("understate")
            && !understated[0].contains("  "),
        "{}",
        understated[0]
    );
}

/// Per-point weights enter the objective: ten gross errors (5 mm off) of
/// weight 0 leave a noise-free fit exact; with weight 1 they bias it.
#[test]
fn weights_enter_the_objective() {
    let outliers = |weight: f64| {
        let mut cal = shape_calibration(start_material(), params());
        for pos in cal.positions.iter_mut() {
            if let Target::Surface {
                points, weights, ..
            } = &mut pos.targets[0]
            {
                let n = points.len();
                let mut w = vec![1.0; n];
                for i in 0..10 {
                    points[i * 7][1] += 5.0;
                    w[i * 7] = weight;
                }
                *weights = Some(w);
            }
        }
        let res = cal.run(&CalibrationOptions::default()).unwrap();
        (res.values, res.evaluation)
    };
    let (v, ev) = outliers(0.0);
    for k in 0..2 {
        assert!(((v[k] - TRUTH[k]) / TRUTH[k]).abs() < 1e-5, "{v:?}");
    }
    assert!(ev.surface_rms().unwrap() < 1e-5);
    assert!(
        ev.positions[0].max_mm.unwrap() < 1e-4,
        "weight-0 points not fitted"
    );
    let (v, ev) = outliers(1.0);
    assert!(((v[0] - TRUTH[0]) / TRUTH[0]).abs() > 1e-3, "{v:?}");
    assert!(ev.surface_rms().unwrap() > 0.1);
}
