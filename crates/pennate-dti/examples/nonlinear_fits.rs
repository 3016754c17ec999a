//! The nonlinear fits side by side with OLS and WLS, from arrays in memory:
//! `cargo run -p pennate-dti --example nonlinear_fits`.
//!
//! 1. 400 voxels of one muscle-like tensor (λ = 2.2, 1.2, 1.0 × 10⁻³ mm²/s,
//!    FA ≈ 0.41, e1 along x), S0 = 1000, the thesis's 21-volume table
//!    (b = 500 s/mm²), Gaussian noise σ = 25 (SNR 40 in the b0).
//! 2. In every voxel one diffusion-weighted sample is tripled (a corrupted
//!    volume, as motion or a spike gives): RESTORE should find and drop it.
//! 3. Fits by each method; per method the mean objective on the signal,
//!    `Σ (S − Ŝ)²` (the one NLLS minimises — so NLLS is lowest on clean data),
//!    the mean FA and the FA error against the truth, the voxels the
//!    positive-definite fit refitted as `L Lᵀ`, and RESTORE's exclusions.
//!
//! Expected: on the clean copy NLLS has the lowest signal objective (it
//! minimises it; `nlls-pd` equals it where the tensor is positive definite)
//! and every method is within ~0.005 of the true FA; RESTORE drops a few
//! samples as 3σ false positives (~0.6 % here). On the corrupted copy
//! OLS/WLS/NLLS are pulled off by ~0.1–0.2 in FA, while RESTORE excludes the
//! corrupted sample in (nearly) every voxel and comes back to the clean-data
//! FA — its objective is then the highest, because it is summed over every
//! sample, the outlier included.

use pennate_dti::eig3::compose_sym3;
use pennate_dti::nonlinear::{self, VoxelProblem};
use pennate_dti::synth::{Rng, signal, thesis_table};
use pennate_dti::{DwiSamples, FitMethod, GradientTable, TensorModel, metrics};
use pennate_io::gradients::VectorConvention;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let evals = [2.2e-3, 1.2e-3, 1.0e-3];
    let d = compose_sym3(&evals, &[[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]]);
    let (bvals, bvecs) = thesis_table();
    let gtab = GradientTable::new(
        &bvals,
        &bvecs,
        50.0,
        1e-3,
        VectorConvention::FslImage,
        "thesis table",
    )?;
    let (n, nt) = (400, bvals.len());
    let clean = signal(&d, 1000.0, &bvals, &bvecs);
    let mut rng = Rng::new(11);
    let mut noisy = vec![0.0; n * nt];
    for v in 0..n {
        for t in 0..nt {
            noisy[v + n * t] = clean[t] + 25.0 * rng.normal();
        }
    }
    let mut corrupted = noisy.clone();
    for v in 0..n {
        let t = 1 + v % (nt - 1); // a diffusion-weighted volume
        corrupted[v + n * t] *= 3.0;
    }
    let rows = gtab.design().x.clone();
    println!(
        "truth: FA {:.4}; {n} voxels, σ = 25, S0 = 1000",
        metrics::fa(&evals)
    );
    for (what, data) in [("clean", &noisy), ("one sample ×3 per voxel", &corrupted)] {
        println!("{what}:");
        for method in [
            FitMethod::Ols,
            FitMethod::Wls,
            FitMethod::Nlls,
            FitMethod::NllsPd,
            FitMethod::Restore,
        ] {
            let model = TensorModel::new(gtab.clone(), method)?;
            let dwi = DwiSamples {
                dims: [n, 1, 1, nt],
                data,
            };
            let fit = model.fit(&dwi, &vec![true; n])?;
            let mut objective = 0.0;
            let mut fa = 0.0;
            for (v, t) in fit.voxels.iter().enumerate() {
                let dv = compose_sym3(&t.evals, &t.evecs);
                let beta = [dv[0], dv[1], dv[2], dv[3], dv[4], dv[5], -t.s0.ln()];
                let y: Vec<f64> = (0..nt).map(|k| data[v + n * k].max(1e-4)).collect();
                let p = VoxelProblem {
                    rows: &rows,
                    signal: &y,
                    weights: None,
                };
                objective += nonlinear::sse(&p, &beta) / n as f64;
                fa += metrics::fa(&t.evals) / n as f64;
            }
            let c = fit.counts();
            println!(
                "  {:<8} mean Σ(S−Ŝ)² {objective:>9.0}, mean FA {fa:.4} (error {:+.4}), refitted L Lᵀ {}, RESTORE dropped {} samples in {} voxels, not converged {}",
                method.name(),
                fa - metrics::fa(&evals),
                c.constrained,
                c.outlier_samples,
                c.outlier_voxels,
                c.not_converged
            );
        }
    }
    Ok(())
}
