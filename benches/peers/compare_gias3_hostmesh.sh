#!/usr/bin/env bash
# Host-mesh fitting side by side: `pennate hostmesh fit` and the GIAS3 script
# (benches/peers/gias3_hostmesh.py) on the SAME thesis-like case (9 fibres,
# σ = 0.2 mm, four stretch stages; `cargo run -p pennate-demo --example
# primitive_case`), whole-process wall times by /usr/bin/time, then each
# tool's per-stage lines. Numbers in docs/notes/host.md.
#
#   benches/peers/compare_gias3_hostmesh.sh [OUT_DIR=target/peer-hostmesh]
#
# Needs a Python with GIAS3: GIAS3_PY (default python3) must import
# gias3.fieldwork (`pip install gias3.fieldwork` into a venv of your own).
set -euo pipefail
OUT=${1:-target/peer-hostmesh}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
PY=${GIAS3_PY:-python3}
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
"$PY" -c "import gias3.fieldwork" 2>/dev/null || {
    echo "$PY cannot import gias3.fieldwork (set GIAS3_PY)" >&2
    exit 1
}
(cd "$ROOT" && cargo build -q --release -p pennate --bin pennate && cargo build -q --release -p pennate-demo --example primitive_case)
mkdir -p "$OUT"
"$TARGET/release/examples/primitive_case" "$OUT/case" >/dev/null
C="$OUT/case"
echo "cores: $(nproc)"
echo "== pennate hostmesh fit"
rm -rf "$OUT/pennate"
/usr/bin/time -f "whole process %e s" "$TARGET/release/pennate" hostmesh fit \
    --landmarks "$C/rest.csv" --targets "$C/stretch25.csv" --targets "$C/stretch50.csv" \
    --targets "$C/stretch75.csv" --targets "$C/stretch100.csv" --fibre-points "$C/points.csv" \
    --out "$OUT/pennate" | grep -v '^wrote'
echo "== GIAS3 hostMeshFitPoints"
/usr/bin/time -f "whole process %e s" "$PY" "$ROOT/benches/peers/gias3_hostmesh.py" "$C" 2>&1 |
    grep -v -e RuntimeWarning -e 'host_x_opt = leastsq'
