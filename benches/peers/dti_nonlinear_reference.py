#!/usr/bin/env python3
"""DIPY's nonlinear tensor fits on a DWI, for pennate's NLLS / NLLS-PD / RESTORE
comparison (crates/pennate-dti/tests/dipy_nonlinear.rs, docs/notes/dti.md).

An outside reference only, never a pennate dependency. Run it in a venv with
DIPY (../shared/peers/setup.sh builds one):

    python benches/peers/dti_nonlinear_reference.py ../shared/data/dti/small_64D.nii \
        --out-dir crates/pennate-dti/tests/data

Reads the DWI with its .bval/.bvec beside it (FSL; DIPY's reader takes 3 x N
and N x 3, NaN rows of b0s become zero), masks mean(b0) > 0 (b0: b <= 50), and
writes one CSV per method, one row per masked voxel in C order of (i, j, k):

    i,j,k,fa,md,l1,l2,l3,e1x,e1y,e1z,s0,sse

  * nlls: dipy.reconst.dti.TensorModel(fit_method="NLLS"): scipy leastsq
    (MINPACK lmder, analytic Jacobian) on sum_n (S_n - exp(X_n beta))^2 from
    the OLS beta; eigenvalues clipped at 1e-6 / -min(X).
  * restore: fit_method="RESTORE" with sigma=None (per-voxel
    1.4826 sqrt(N/(N-7)) MAD of the NLLS residuals, DIPY's default), and
    restore_sigmaS with the fixed sigma given by --sigma (default 20 signal
    units). DIPY's RESTORE clips eigenvalues at 0 (no min_diffusivity).
  * pd: not a DIPY method. Where DIPY's NLLS tensor is positive definite it is
    kept; elsewhere the same objective is minimised over D = L L^T (lower
    triangular L, Cholesky parametrisation, Koay et al. 2006) with
    scipy.optimize.least_squares (method="lm", xtol=ftol=1e-15) from the NLLS
    tensor with eigenvalues raised to 1e-6 / -min(X). A second optimiser on the
    same objective, to check pennate's constrained fit.

`s0` is exp(-beta_7); `sse` the sum of squared signal residuals at the
solution (unweighted, all volumes; restore: over the volumes it kept).
Numbers are written with 12 significant digits; e1 is sign-canonicalised
(largest-magnitude component positive). A sidecar JSON records versions and
counts.
"""

import argparse
import json
import os
import time

import numpy as np


def canonical_sign(v):
    idx = np.argmax(np.abs(v), axis=-1)
    s = np.sign(np.take_along_axis(v, idx[..., None], axis=-1))
    s[s == 0] = 1.0
    return v * s


def lower_to_beta(lt):
    return np.asarray(lt, dtype=np.float64)


def sse_of(X, y, beta):
    return float(np.sum((y - np.exp(X @ beta)) ** 2))


def cholesky_fit(X, y, beta0, min_diff):
    """Minimise sum (y - exp(X beta(L)))^2 over lower-triangular L (D = L L^T)."""
    from scipy.optimize import least_squares

    D = np.array([[beta0[0], beta0[1], beta0[3]],
                  [beta0[1], beta0[2], beta0[4]],
                  [beta0[3], beta0[4], beta0[5]]])
    w, v = np.linalg.eigh(D)
    w = np.maximum(w, min_diff)
    L = np.linalg.cholesky((v * w) @ v.T)
    p0 = np.array([L[0, 0], L[1, 0], L[1, 1], L[2, 0], L[2, 1], L[2, 2], beta0[6]])

    def beta_of(p):
        l11, l21, l22, l31, l32, l33, b7 = p
        return np.array([l11 * l11, l11 * l21, l21 * l21 + l22 * l22, l11 * l31,
                         l21 * l31 + l22 * l32, l31 * l31 + l32 * l32 + l33 * l33, b7])

    def res(p):
        return y - np.exp(X @ beta_of(p))

    r = least_squares(res, p0, method="lm", xtol=1e-15, ftol=1e-15, gtol=1e-15,
                      max_nfev=20000)
    return beta_of(r.x)


def table(fit, mask, ijk, s0, sse):
    evals = fit.evals[mask]
    e1 = canonical_sign(fit.evecs[mask][:, :, 0])
    fa = np.nan_to_num(fit.fa[mask])
    md = fit.md[mask]
    return np.column_stack([ijk, fa, md, evals, e1, s0, sse])


def write_csv(path, rows):
    with open(path, "w") as fh:
        fh.write("i,j,k,fa,md,l1,l2,l3,e1x,e1y,e1z,s0,sse\n")
        for row in rows:
            fh.write("%d,%d,%d," % tuple(int(x) for x in row[:3]))
            fh.write(",".join("%.12g" % x for x in row[3:]) + "\n")


def main():
    import dipy
    import nibabel as nib
    import scipy
    from dipy.core.gradients import gradient_table
    from dipy.io.gradients import read_bvals_bvecs
    from dipy.reconst.dti import (TensorModel, decompose_tensor, from_lower_triangular,
                                  nlls_fit_tensor, ols_fit_tensor, fractional_anisotropy,
                                  mean_diffusivity)

    ap = argparse.ArgumentParser(description=__doc__,
                                 formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("dwi")
    ap.add_argument("--out-dir", required=True)
    ap.add_argument("--sigma", type=float, default=20.0)
    a = ap.parse_args()

    stem = a.dwi[: -len(".nii.gz")] if a.dwi.endswith(".nii.gz") else a.dwi[: -len(".nii")]
    name = os.path.basename(stem)
    img = nib.load(a.dwi)
    data = img.get_fdata(dtype=np.float64)
    bvals, bvecs = read_bvals_bvecs(stem + ".bval", stem + ".bvec")
    gtab = gradient_table(bvals, bvecs=bvecs, b0_threshold=50)
    mask = data[..., gtab.b0s_mask].mean(axis=-1) > 0
    ijk = np.argwhere(mask)
    y_all = np.maximum(data[mask], 1e-4)  # what TensorModel.fit passes on
    meta = {"dwi": os.path.basename(a.dwi), "dipy": dipy.__version__,
            "numpy": np.__version__, "scipy": scipy.__version__,
            "mask_voxels": int(mask.sum()), "sigma_fixed": a.sigma, "outputs": {}}
    os.makedirs(a.out_dir, exist_ok=True)

    model = TensorModel(gtab, fit_method="NLLS", return_S0_hat=True)
    X = model.design_matrix
    min_diff = 1e-6 / -X.min()
    t0 = time.perf_counter()
    nlls = model.fit(data, mask=mask)
    t_nlls = time.perf_counter() - t0
    beta_nlls, _ = nlls_fit_tensor(X, y_all, return_lower_triangular=True)
    sse = np.array([sse_of(X, y_all[v], beta_nlls[v]) for v in range(len(y_all))])
    rows = table(nlls, mask, ijk, nlls.S0_hat[mask], sse)
    write_csv(os.path.join(a.out_dir, f"{name}_dipy_nlls.csv"), rows)
    meta["outputs"]["nlls"] = {"seconds": t_nlls, "fa_mean": float(rows[:, 3].mean())}

    for label, sigma in (("restore", None), (f"restore_sigma{a.sigma:g}", a.sigma)):
        m = TensorModel(gtab, fit_method="RESTORE", sigma=sigma, return_S0_hat=True)
        t0 = time.perf_counter()
        f = m.fit(data, mask=mask)
        dt = time.perf_counter() - t0
        robust = m.extra["robust"][mask].astype(bool)
        # the SSE of the kept volumes at DIPY's solution
        lt = f.lower_triangular()[mask]
        s0 = f.S0_hat[mask]
        sse = []
        for v in range(len(y_all)):
            beta = np.append(lt[v], -np.log(s0[v]))
            keep = robust[v]
            sse.append(sse_of(X[keep], y_all[v][keep], beta))
        rows = table(f, mask, ijk, s0, np.array(sse))
        write_csv(os.path.join(a.out_dir, f"{name}_dipy_{label}.csv"), rows)
        meta["outputs"][label] = {
            "seconds": dt, "sigma": sigma,
            "voxels_with_excluded_volumes": int((~robust).any(axis=-1).sum()),
            "excluded_volumes": int((~robust).sum()),
        }

    # positive-definite fit: NLLS where PD, else the Cholesky-parametrised fit
    pd_rows = []
    refitted = 0
    for v in range(len(y_all)):
        beta = beta_nlls[v]
        w = np.linalg.eigvalsh(from_lower_triangular(beta[:6]))
        if w.min() <= 0:
            beta = cholesky_fit(X, y_all[v], beta, min_diff)
            refitted += 1
        evals, evecs = decompose_tensor(from_lower_triangular(beta[:6]), min_diffusivity=min_diff)
        pd_rows.append(np.concatenate([
            ijk[v], [fractional_anisotropy(evals), mean_diffusivity(evals)], evals,
            canonical_sign(evecs[:, 0]), [np.exp(-beta[6]), sse_of(X, y_all[v], beta)]]))
    write_csv(os.path.join(a.out_dir, f"{name}_scipy_pd.csv"), np.array(pd_rows))
    meta["outputs"]["pd"] = {"refitted_voxels": refitted, "optimiser": "scipy least_squares lm"}

    with open(os.path.join(a.out_dir, f"{name}_dipy_nonlinear.json"), "w") as fh:
        json.dump(meta, fh, indent=2)
        fh.write("\n")
    print(json.dumps(meta, indent=2))


if __name__ == "__main__":
    main()
