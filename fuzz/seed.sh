#!/usr/bin/env bash
# Seeds the corpora of the fuzz targets from files in this repository and in
# ../../shared (run from anywhere; corpora are not committed: fuzz/corpus is ignored).
set -euo pipefail
cd "$(dirname "${BASH_SOURCE[0]}")"
SHARED="${PENNATE_SHARED:-$(pwd)/../../shared}"
mkdir -p corpus/ex_reader corpus/nifti_header corpus/gradients corpus/csv_points corpus/toml_files
cp ../crates/pennate-io/tests/data/*.ex* corpus/ex_reader/ 2>/dev/null || true
cp "$SHARED"/data/geometry/*.ex* corpus/ex_reader/ 2>/dev/null || true
SHARED="$SHARED" python3 - <<'PY'
import glob, os, re, shutil, struct
shared = os.environ["SHARED"]
# NIfTI: small_64D's header cut down to 2x2x2x2 (and 2x2x2) with a few of its voxels;
# the first byte 0 selects a plain .nii in the target
src = f"{shared}/data/dti/small_64D.nii"
if os.path.exists(src):
    b = open(src, "rb").read()
    hdr = bytearray(b[:352])
    bp = struct.unpack("<h", hdr[72:74])[0]
    off = int(struct.unpack("<f", hdr[108:112])[0])
    for name, dim, n in [("seed_4d.nii", [4, 2, 2, 2, 2, 1, 1, 1], 16), ("seed_3d.nii", [3, 2, 2, 2, 1, 1, 1, 1], 8)]:
        hdr[40:56] = struct.pack("<8h", *dim)
        open(f"corpus/nifti_header/{name}", "wb").write(b"\x00" + bytes(hdr) + b[off:off + n * bp // 8])
# gradients: the first byte says where the .bval text ends and the .bvec begins
bval_p, bvec_p = f"{shared}/data/dti/small_64D.bval", f"{shared}/data/dti/small_64D.bvec"
if os.path.exists(bval_p):
    bval, bvec = open(bval_p, "rb").read(), open(bvec_p, "rb").read()
    cut = int(255 * len(bval) / (len(bval) + len(bvec)))
    open("corpus/gradients/seed_fsl", "wb").write(bytes([cut]) + bval + bvec)
open("corpus/gradients/seed_small", "wb").write(bytes([60]) + b"0 1000 1000\n0 1 0\n0 0 1\n0 0 0\n")
# CSV points
for f in glob.glob(f"{shared}/data/geometry/*.csv")[:3]:
    shutil.copy(f, "corpus/csv_points/" + os.path.basename(f))
open("corpus/csv_points/seed_xyz.csv", "w").write("x,y,z\n1,2,3\n4.5,-1e-3,6e2\n")
# TOML: the first byte picks problem (0), calibration (1) or subject (2) file
for i, f in enumerate(glob.glob("../benches/**/*.toml", recursive=True)):
    open(f"corpus/toml_files/problem_{i}.toml", "wb").write(b"\x00" + open(f, "rb").read())
for doc, k in [("calibration-file", 1), ("subject-file", 2), ("problem-file", 0)]:
    for i, block in enumerate(re.findall(r"```toml\n(.*?)```", open(f"../docs/{doc}.md").read(), re.S)):
        open(f"corpus/toml_files/{doc}_{i}.toml", "wb").write(bytes([k]) + block.encode())
PY
echo "corpora seeded under fuzz/corpus"
