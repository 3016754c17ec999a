//! The nonlinear fits (`nlls`, `nlls-pd`, `restore`) against truths that do not
//! come from the code: noise-free tensors are recovered exactly; the NLLS
//! minimum is a stationary point of the signal objective (its gradient, by
//! finite differences, vanishes) and no worse than the WLS tensor; the
//! positive-definite fit is PSD where NLLS is not, never better than the
//! unconstrained minimum and never worse than the feasible clipped start;
//! RESTORE finds an injected outlier and recovers the tensor NLLS misses.

use pennate_dti::eig3::compose_sym3;
use pennate_dti::gradient_table::GradientTable;
use pennate_dti::nonlinear::{self, Parametrisation, VoxelProblem};
use pennate_dti::synth::{Rng, signal, thesis_table};
use pennate_dti::{DwiSamples, FitMethod, FitOptions, TensorModel, VoxelTensor, metrics};
use pennate_io::gradients::VectorConvention;

fn table(b: &[f64], g: &[[f64; 3]]) -> GradientTable {
    GradientTable::new(b, g, 50.0, 1e-3, VectorConvention::FslImage, "test").unwrap()
}

fn axes(a: f64) -> [[f64; 3]; 3] {
    let (s, c) = a.sin_cos();
    [[c, s, 0.0], [-s, c, 0.0], [0.0, 0.0, 1.0]]
}

/// One voxel's truth: eigenvalues (mm²/s), eigenvectors, S0.
type Truth = ([f64; 3], [[f64; 3]; 3], f64);

/// Voxels of tensors with random eigenvalues and rotations about z, S0 from 200 to 2000.
fn voxels(n: usize, seed: u64) -> Vec<Truth> {
    let mut rng = Rng::new(seed);
    (0..n)
        .map(|_| {
            let mut l = [
                0.5e-3 + 2.5e-3 * rng.uniform(),
                0.3e-3 + 1.5e-3 * rng.uniform(),
                0.1e-3 + 1.0e-3 * rng.uniform(),
            ];
            l.sort_by(|a, b| b.total_cmp(a));
            (l, axes(3.0 * rng.uniform()), 200.0 + 1800.0 * rng.uniform())
        })
        .collect()
}

fn volume(b: &[f64], g: &[[f64; 3]], truth: &[Truth]) -> Vec<f64> {
    let (n, nt) = (truth.len(), b.len());
    let mut data = vec![0.0; n * nt];
    for (v, (l, r, s0)) in truth.iter().enumerate() {
        let s = signal(&compose_sym3(l, r), *s0, b, g);
        for t in 0..nt {
            data[v + n * t] = s[t];
        }
    }
    data
}

#[test]
fn noise_free_tensors_recovered_to_1e10_by_every_nonlinear_method() {
    let (b, g) = thesis_table();
    let truth = voxels(70, 5);
    let data = volume(&b, &g, &truth);
    let dwi = DwiSamples {
        dims: [truth.len(), 1, 1, b.len()],
        data: &data,
    };
    for method in [FitMethod::Nlls, FitMethod::NllsPd, FitMethod::Restore] {
        let model = TensorModel::new(table(&b, &g), method).unwrap();
        let fit = model.fit(&dwi, &vec![true; truth.len()]).unwrap();
        for (v, (l, _, s0)) in truth.iter().enumerate() {
            let t = &fit.voxels[v];
            for k in 0..3 {
                assert!(
                    (t.evals[k] - l[k]).abs() < 1e-10 * l[0],
                    "{method:?} {v}: λ{k} {} vs {}",
                    t.evals[k],
                    l[k]
                );
            }
            assert!((t.s0 - s0).abs() < 1e-10 * s0, "{method:?} {v}: S0");
            assert_eq!(t.flags & VoxelTensor::NOT_CONVERGED, 0, "{method:?} {v}");
            assert_eq!(t.excluded, 0, "{method:?} {v}: exact data have no outlier");
        }
        let c = fit.counts();
        assert_eq!((c.not_converged, c.constrained), (0, 0), "{method:?}");
    }
}

/// Noisy voxels of one tensor (Gaussian noise σ on the signal).
fn noisy(b: &[f64], g: &[[f64; 3]], l: [f64; 3], s0: f64, sigma: f64, rng: &mut Rng) -> Vec<f64> {
    signal(&compose_sym3(&l, &axes(0.4)), s0, b, g)
        .into_iter()
        .map(|s| (s + sigma * rng.normal()).max(1.0))
        .collect()
}

fn problem<'a>(rows: &'a [[f64; 7]], y: &'a [f64]) -> VoxelProblem<'a> {
    VoxelProblem {
        rows,
        signal: y,
        weights: None,
    }
}

#[test]
fn nlls_minimum_is_stationary_and_beats_wls_on_the_signal_objective() {
    let (b, g) = thesis_table();
    let gt = table(&b, &g);
    let rows = gt.design().x.clone();
    let nlls = TensorModel::new(gt.clone(), FitMethod::Nlls).unwrap();
    let wls = TensorModel::new(gt.clone(), FitMethod::Wls).unwrap();
    let ols = TensorModel::new(gt, FitMethod::Ols).unwrap();
    let mut rng = Rng::new(11);
    for _ in 0..40 {
        let y = noisy(&b, &g, [1.8e-3, 0.9e-3, 0.5e-3], 600.0, 25.0, &mut rng);
        // β from the library's own pieces: OLS start, then the minimiser
        let start = beta_of(&ols.fit_voxel(&y).unwrap());
        let p = problem(&rows, &y);
        let r = nonlinear::minimise(&p, start, Parametrisation::Linear);
        assert!(r.converged);
        // the fit through the model gives the same tensor
        let t = nlls.fit_voxel(&y).unwrap();
        let e = pennate_dti::eig3::eig_sym3(&[
            r.beta[0], r.beta[1], r.beta[2], r.beta[3], r.beta[4], r.beta[5],
        ]);
        // The model starts from the WLS β, this call from the OLS β: the two
        // stop at different points of the flat bottom allowed by the stopping
        // rule (predicted decrease < DECREASE_TOL = 1e-14 of the objective),
        // measured ≤ 7.6e-9 apart in FA over these 40 voxels.
        let dfa = (metrics::fa(&e.values) - metrics::fa(&t.evals)).abs();
        assert!(dfa < 5e-8, "FA {dfa:e} apart");
        let model_sse = nonlinear::sse(&p, &beta_of(&t));
        assert!(
            (model_sse - r.sse).abs() <= 1e-12 * r.sse,
            "same minimum: {model_sse} vs {}",
            r.sse
        );
        // gradient of the objective by central differences, relative to its scale
        let dmax = r.beta[..6].iter().fold(0.0, |m: f64, x| m.max(x.abs()));
        for c in 0..7 {
            let h = 1e-6 * if c < 6 { dmax } else { r.beta[6].abs() };
            let (mut a, mut m) = (r.beta, r.beta);
            a[c] += h;
            m[c] -= h;
            let grad = (nonlinear::sse(&p, &a) - nonlinear::sse(&p, &m)) / (2.0 * h);
            let curv = (nonlinear::sse(&p, &a) + nonlinear::sse(&p, &m) - 2.0 * r.sse) / (h * h);
            // at a minimum the gradient is below the curvature times the step scale
            assert!(
                grad.abs() <= 1e-3 * curv.abs() * h.max(1e-12) + 1e-6 * r.sse,
                "c {c}: grad {grad:e} curv {curv:e}"
            );
        }
        let w = beta_of(&wls.fit_voxel(&y).unwrap());
        assert!(
            r.sse <= nonlinear::sse(&p, &w) * (1.0 + 1e-12),
            "NLLS beats WLS on its objective"
        );
        assert!(r.sse <= nonlinear::sse(&p, &start) * (1.0 + 1e-12));
    }
}

/// The kernel's minimiser (cached predictions, Hessian from precomputed row
/// products, work buffers reused across voxels) takes the same steps as the
/// reference one from the same start, weighted or not: same minimum to
/// rounding, same number of steps.
#[test]
fn fast_minimiser_takes_the_reference_steps() {
    let (b, g) = thesis_table();
    let gt = table(&b, &g);
    let rows = gt.design().x.clone();
    let products = nonlinear::row_products(&rows);
    let ols = TensorModel::new(gt, FitMethod::Ols).unwrap();
    let mut work = nonlinear::LmWork::default();
    let mut rng = Rng::new(29);
    for k in 0..60 {
        let y = noisy(&b, &g, [1.8e-3, 0.9e-3, 0.5e-3], 600.0, 25.0, &mut rng);
        let w: Vec<f64> = (0..y.len()).map(|i| 0.5 + (i % 3) as f64 * 0.25).collect();
        let mut p = problem(&rows, &y);
        if k % 2 == 1 {
            p.weights = Some(&w);
        }
        let start = beta_of(&ols.fit_voxel(&y).unwrap());
        let slow = nonlinear::minimise(&p, start, Parametrisation::Linear);
        let fast = nonlinear::minimise_linear(&p, &products, start, &mut work);
        assert!(slow.converged && fast.converged);
        assert_eq!(slow.iterations, fast.iterations, "voxel {k}");
        assert!((slow.sse - fast.sse).abs() <= 1e-13 * slow.sse, "voxel {k}");
        for c in 0..7 {
            let scale = if c < 6 {
                slow.beta[0].abs()
            } else {
                slow.beta[6].abs()
            };
            assert!(
                (slow.beta[c] - fast.beta[c]).abs() <= 1e-8 * scale,
                "voxel {k} β{c}: {} vs {}",
                slow.beta[c],
                fast.beta[c]
            );
        }
    }
}

/// β of a fitted voxel: the tensor rebuilt from its eigen-decomposition, −ln S0.
fn beta_of(t: &VoxelTensor) -> [f64; 7] {
    let d = compose_sym3(&t.evals, &t.evecs);
    [d[0], d[1], d[2], d[3], d[4], d[5], -t.s0.ln()]
}

#[test]
fn positive_definite_fit_where_nlls_is_not() {
    // A very anisotropic tensor at high noise: the NLLS minimum often has a
    // negative eigenvalue.
    let (b, g) = thesis_table();
    let gt = table(&b, &g);
    let rows = gt.design().x.clone();
    let opts = FitOptions {
        eigen_rule: pennate_dti::EigenRule::None,
        ..Default::default()
    };
    let nlls = TensorModel::with_options(gt.clone(), FitMethod::Nlls, opts).unwrap();
    let pd = TensorModel::with_options(gt, FitMethod::NllsPd, opts).unwrap();
    let mut rng = Rng::new(3);
    let (mut refitted, mut kept) = (0, 0);
    for _ in 0..300 {
        let y = noisy(&b, &g, [2.6e-3, 0.15e-3, 0.02e-3], 300.0, 30.0, &mut rng);
        let a = nlls.fit_voxel(&y).unwrap();
        let c = pd.fit_voxel(&y).unwrap();
        let p = problem(&rows, &y);
        let (fa, fc) = (
            nonlinear::sse(&p, &beta_of(&a)),
            nonlinear::sse(&p, &beta_of(&c)),
        );
        if a.raw_min_eval > 0.0 {
            kept += 1;
            assert_eq!(c.flags & VoxelTensor::CONSTRAINED, 0);
            assert_eq!(c.evals, a.evals, "a positive-definite NLLS minimum is kept");
            continue;
        }
        refitted += 1;
        assert_ne!(c.flags & VoxelTensor::CONSTRAINED, 0);
        assert!(
            c.raw_min_eval >= -1e-15,
            "L Lᵀ is positive semi-definite: {}",
            c.raw_min_eval
        );
        assert!(
            fc >= fa * (1.0 - 1e-12),
            "the constrained minimum is not below the unconstrained one"
        );
        let start = nonlinear::cholesky_start(&beta_of(&a), nlls.min_diffusivity());
        let fs = nonlinear::sse(&p, &start_beta(&start));
        assert!(
            fc <= fs * (1.0 + 1e-9),
            "the fit improves on its feasible start"
        );
    }
    assert!(
        refitted > 20 && kept > 20,
        "both cases met: {refitted} refitted, {kept} kept"
    );
}

fn start_beta(p: &[f64; 7]) -> [f64; 7] {
    let [l11, l21, l22, l31, l32, l33, b7] = *p;
    [
        l11 * l11,
        l11 * l21,
        l21 * l21 + l22 * l22,
        l11 * l31,
        l21 * l31 + l22 * l32,
        l31 * l31 + l32 * l32 + l33 * l33,
        b7,
    ]
}

#[test]
fn restore_excludes_an_injected_outlier_and_recovers_the_tensor() {
    let (b, g) = thesis_table();
    let gt = table(&b, &g);
    let l = [1.9e-3, 0.8e-3, 0.45e-3];
    let nlls = TensorModel::new(gt.clone(), FitMethod::Nlls).unwrap();
    let restore = TensorModel::new(gt.clone(), FitMethod::Restore).unwrap();
    let with_sigma = TensorModel::with_options(
        gt,
        FitMethod::Restore,
        FitOptions {
            restore_sigma: Some(5.0),
            ..Default::default()
        },
    )
    .unwrap();
    let mut rng = Rng::new(8);
    let (mut better, mut found) = (0, 0);
    for trial in 0..30 {
        let mut y = noisy(&b, &g, l, 800.0, 5.0, &mut rng);
        let bad = 1 + trial % 20;
        y[bad] *= 0.45; // a corrupted volume (motion, a spike)
        let a = nlls.fit_voxel(&y).unwrap();
        for (m, name) in [(&restore, "MAD"), (&with_sigma, "sigma 5")] {
            let r = m.fit_voxel(&y).unwrap();
            if r.excluded >= 1 {
                found += 1;
            }
            let (ea, er) = (
                metrics::fa(&a.evals) - metrics::fa(&l),
                metrics::fa(&r.evals) - metrics::fa(&l),
            );
            if er.abs() < ea.abs() {
                better += 1;
            }
            // noise alone (σ = 5 on S0 = 800, 20 volumes) moves FA by ~0.01
            assert!(
                er.abs() < 0.03,
                "{name} trial {trial}: RESTORE FA error {er}, NLLS {ea}, excluded {}",
                r.excluded
            );
        }
    }
    assert!(
        found >= 58,
        "the outlier was excluded in {found} of 60 fits"
    );
    assert!(
        better >= 55,
        "RESTORE was closer than NLLS in {better} of 60 fits"
    );
}

#[test]
fn bad_restore_sigma_and_short_tables_are_refused() {
    let (b, g) = thesis_table();
    let e = TensorModel::with_options(
        table(&b, &g),
        FitMethod::Restore,
        FitOptions {
            restore_sigma: Some(-1.0),
            ..Default::default()
        },
    )
    .unwrap_err();
    assert!(e.to_string().contains("sigma"), "{e}");
    let e = TensorModel::new(table(&b[..7], &g[..7]), FitMethod::Nlls).unwrap_err();
    assert!(e.to_string().contains("at least 8 volumes"), "{e}");
}
