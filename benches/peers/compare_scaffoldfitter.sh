#!/usr/bin/env bash
# Like-for-like geometry fit: pennate vs scaffoldfitter on the SAME mesh
# (../shared/data/geometry/ellipsoid_4x4x6_8x8x25mm.exf) and the SAME 3000 points
# (σ = 0.3 mm on the bowed analytic ellipsoid, crates/pennate/examples/ellipsoid_points.rs),
# 4 iterations each. Whole-process wall times by /usr/bin/time (median of RUNS),
# and every fitted mesh measured by the same tool: `pennate mesh distance` to the
# noisy points, to their noise-free originals and to 20 000 noise-free points.
#
#   benches/peers/compare_scaffoldfitter.sh [RUNS=5] [OUT_DIR=target/peer-compare]
#
# Needs the zinc environment of ../shared/peers/setup.sh (PEERS_HOME, default
# ~/.cache/pennate-peers). Prints a markdown table (docs/notes/fit.md).
set -euo pipefail
RUNS=${1:-5}
OUT=${2:-target/peer-compare}
ROOT=$(cd "$(dirname "$0")/../.." && pwd)
SHARED=${PENNATE_SHARED:-$ROOT/../shared}
MESH=$SHARED/data/geometry/ellipsoid_4x4x6_8x8x25mm.exf
PY=${PEERS_HOME:-$HOME/.cache/pennate-peers}/zinc/bin/python
SF=$ROOT/benches/peers/scaffoldfitter_ellipsoid.py
TARGET=${CARGO_TARGET_DIR:-$ROOT/target}
[ -f "$MESH" ] || { echo "missing $MESH (set PENNATE_SHARED)" >&2; exit 1; }
[ -x "$PY" ] || { echo "missing $PY (run ../shared/peers/setup.sh)" >&2; exit 1; }
(cd "$ROOT" && cargo build -q --release -p pennate --bin pennate --example ellipsoid_points)
BIN=$TARGET/release/pennate
mkdir -p "$OUT"
"$TARGET/release/examples/ellipsoid_points" "$OUT" --points 3000 --sigma 0.3 --seed 42 --bow 5 >/dev/null

# name | command (run from $OUT; writes NAME.exf)
declare -a NAMES CMDS
add() { NAMES+=("$1"); CMDS+=("$2"); }
P="$BIN fit surface --mesh $MESH --points noisy.csv --iterations 4 --min-improvement 0 --no-vtu -q"
add "pennate defaults" "$P --out pennate_default.exf --report pennate_default.json"
add "pennate point-to-point (sliding 1)" "$P --sliding 1 --out pennate_p2p.exf --report pennate_p2p.json"
add "pennate light smoothing" "$P --smoothing arc=1e-5,curvature=1e-5,area=1e-5 --volume-smoothing arc=1e-5,curvature=1e-5,area=1e-5,volume=1e-5 --out pennate_light.exf --report pennate_light.json"
S="$PY $SF --model $MESH --points noisy.csv --iterations 4 --quiet"
add "scaffoldfitter strain 1e-3 + curvature 1e-2" "$S --strain 0.001 --curvature 0.01 --out sf_strain_curv.exf"
add "scaffoldfitter curvature 1e-2" "$S --curvature 0.01 --out sf_curv.exf"
add "scaffoldfitter strain 1e-3" "$S --strain 0.001 --out sf_strain.exf"

median() { sort -g | awk '{a[NR]=$1} END {if (NR % 2) print a[(NR+1)/2]; else print (a[NR/2]+a[NR/2+1])/2}'; }
rms() { "$BIN" mesh distance --mesh "$1" --points "$2" --json | sed 's/.*"rms": \([^,]*\),.*/\1/'; }
outfile() { echo "$1" | sed 's/.*--out \([^ ]*\).*/\1/'; }

echo "| run | wall s (median of $RUNS; all runs) | RMS to noisy points | to their noise-free originals | to 20 000 noise-free points | det J ≤ 0 (pennate check) |"
echo "| --- | --- | --- | --- | --- | --- |"
for k in "${!NAMES[@]}"; do
  times=()
  for ((r = 1; r <= RUNS; r++)); do
    (cd "$OUT" && /usr/bin/time -f "%e" -o time.txt bash -c "${CMDS[$k]}" >/dev/null)
    times+=("$(tail -1 "$OUT/time.txt")")
  done
  f=$OUT/$(outfile "${CMDS[$k]}")
  med=$(printf '%s\n' "${times[@]}" | median)
  bad=$("$BIN" mesh info "$f" | grep -c "det J ≤ 0" || true)
  det=$([ "$bad" = 0 ] && echo "none" || "$BIN" mesh info "$f" | grep "det J ≤ 0" | sed 's/warning: \([0-9]*\) elements.*/\1 elements/')
  printf '| %s | %s (%s) | %.5f | %.5f | %.5f | %s |\n' "${NAMES[$k]}" "$med" "${times[*]}" \
    "$(rms "$f" "$OUT/noisy.csv")" "$(rms "$f" "$OUT/clean.csv")" "$(rms "$f" "$OUT/truth.csv")" "$det"
done
echo
echo "machine: $(nproc) cores, load average $(cut -d' ' -f1-3 /proc/loadavg)"
