#!/usr/bin/env python3
"""DIPY's NLLS tensor fit as a whole process, for the side-by-side timing with
`pennate dti fit --method nlls` (docs/notes/dti.md, issue 15 §2). An outside
reference only, never a pennate dependency; run in a venv with DIPY:

    OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 /usr/bin/time python \
        benches/peers/dti_nlls_bench.py DWI.nii.gz OUT_DIR   # dwi.bval/dwi.bvec in the cwd

OUT_DIR is created. `benches/peers/dti_side_by_side.sh nlls PAIRS PENNATE` runs
it paired with pennate (the crop it reads is described there).

Reads the DWI, masks mean(b0) > 0, fits, writes FA, MD and the eigenvectors
(what `dipy_fit_dti --save_metrics fa md evec` writes) and prints its phases.
"""
# Whole process, as dipy_fit_dti would with --fit_method NLLS --save_metrics fa md evec
# (dipy_fit_dti 1.12.1 itself fails on NLLS: "nlls_fit_tensor() got an unexpected keyword argument 'sigma'").
import os, sys, time, numpy as np, nibabel as nib
from dipy.core.gradients import gradient_table
from dipy.io.gradients import read_bvals_bvecs
from dipy.reconst.dti import TensorModel
t0 = time.perf_counter()
img = nib.load(sys.argv[1]); data = np.asarray(img.dataobj)
bv, bc = read_bvals_bvecs("dwi.bval", "dwi.bvec")
gt = gradient_table(bv, bvecs=bc)
mask = data[..., bv <= 50].mean(-1) > 0
t1 = time.perf_counter()
f = TensorModel(gt, fit_method="NLLS").fit(data, mask=mask)
t2 = time.perf_counter()
out = sys.argv[2]
os.makedirs(out, exist_ok=True)
nib.save(nib.Nifti1Image(f.fa.astype(np.float32), img.affine), f"{out}/fa.nii.gz")
nib.save(nib.Nifti1Image(f.md.astype(np.float32), img.affine), f"{out}/md.nii.gz")
nib.save(nib.Nifti1Image(f.evecs.astype(np.float32), img.affine), f"{out}/evecs.nii.gz")
print(f"voxels {mask.sum()}, read {t1-t0:.2f} s, fit {t2-t1:.2f} s, write {time.perf_counter()-t2:.2f} s")
