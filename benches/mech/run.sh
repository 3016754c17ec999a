#!/usr/bin/env bash
# Mechanics at growing size, pennate beside the FEniCSx peers (issue 17 §3).
#
# Runs the bipennate block (benches/bipennate/block_16x4x4.toml with the mesh
# changed) and the Land ellipsoid problem 2 (benches/land/land_p2.toml, mesh
# changed) at the sizes asked for, each as a whole process under
# /usr/bin/time -v, pennate with PENNATE_PROFILE=1 so its stage times can be
# summed, and the DOLFINx peer scripts beside it (benches/peers). Prints one
# row per run and writes them as CSV (columns below) for the exponent fit and
# the log-log plot (`cargo run --release -p pennate-report --example
# mech_scaling -- CSV PNG`).
#
#   benches/mech/run.sh [-s "small medium"] [-f "bipennate ellipsoid"] [-p] [-l iterative] [-r amd] [-k 'key = value'] [-o rows.csv]
#
#   -s sizes: small (≈3 k unknowns), medium (≈20 k), large (≈60 k), xlarge (≈100 k);
#      bipennate only: b300k (56x14x14, ≈300 k), b500k (68x17x17), b1m (84x21x21, ≈1 M)
#   -f families
#   -p skip the peer runs (pennate only)
#   -l iterative: pennate with [solver] linear = "iterative" (its rows' tool is
#      pennate-iterative); default direct
#   -r ordering: pennate with [solver] ordering = "amd" | "nested_dissection"
#      (its rows' tool is pennate-amd / pennate-nested_dissection); default
#      the solver's own choice ("auto")
#   -k extra [solver] lines for pennate, e.g. -k 'linear_restart = 20' (each
#      -k adds one line; the rows' tool gets no tag: use a separate -o)
#   -o the CSV to write (default benches/mech/rows.csv)
#
# Environment: PENNATE (default target/release/pennate), FENICSX_VENV (default
# ~/.cache/pennate-peers/fenicsx, built by ../shared/peers/setup.sh),
# PROFILE_DIR (if set: each pennate run's profile log is kept there as
# TOOL_FAMILY_MESH.log, e.g. for the iterative path's per-system FGMRES counts).
#
# CSV columns: family, mesh, tool, unknowns, wall_s, cpu_s (user + system;
# the telling figure on a machine shared with other work), peak_rss_mb, then
# pennate's stage sums from its profile events (s): assembly (tangent +
# residual), factorisation (numeric LDLᵀ; with -l iterative the AMG
# hierarchy's set-up), symbolic (ordering + symbolic
# LDLᵀ), linear_solves (all linear solves, factorisations included),
# newton_iterations; the peer's rows leave the stage columns empty.
#
# pennate's element family is Q2/Q1 hexahedra in both families; the ellipsoid
# peer uses P2/P1 tetrahedra (its own mesh generator), so its unknown count
# differs from pennate's at the same mesh triple.
set -euo pipefail

here=$(cd "$(dirname "$0")" && pwd)
repo=$(cd "$here/../.." && pwd)
pennate=${PENNATE:-$repo/target/release/pennate}
venv=${FENICSX_VENV:-$HOME/.cache/pennate-peers/fenicsx}
sizes="small medium"
families="bipennate ellipsoid"
peer=1
linear=direct
ordering=auto
csv=$here/rows.csv
extra_keys=""
while getopts "s:f:pl:r:k:o:" opt; do
    case $opt in
        s) sizes=$OPTARG ;;
        f) families=$OPTARG ;;
        p) peer=0 ;;
        l) linear=$OPTARG ;;
        r) ordering=$OPTARG ;;
        # escaped for the sed replacement below: '/', '&' and '\' are literal
        k) key=${OPTARG//\\/\\\\}; key=${key//\//\\/}; key=${key//&/\\&}
           extra_keys="$extra_keys$key\n" ;;
        o) csv=$OPTARG ;;
        *) sed -n '2,31p' "$0"; exit 2 ;;
    esac
done
if [ "$linear" = iterative ] && [ "$ordering" != auto ]; then
    echo "-r orders the direct path's factor: it does not go with -l iterative" >&2; exit 2
fi
[ -x "$pennate" ] || { echo "no pennate binary at $pennate: cargo build --release -p pennate" >&2; exit 1; }
if [ "$peer" = 1 ] && [ ! -x "$venv/bin/python" ]; then
    echo "no FEniCSx venv at $venv (../shared/peers/setup.sh builds it; -p skips the peers)" >&2
    exit 1
fi

# mesh triple per family and size
mesh_of() {
    case "$1:$2" in
        bipennate:small) echo 12x3x3 ;;
        bipennate:medium) echo 24x6x6 ;;
        bipennate:large) echo 32x8x8 ;;
        bipennate:xlarge) echo 40x10x10 ;;
        bipennate:b300k) echo 56x14x14 ;;
        bipennate:b500k) echo 68x17x17 ;;
        bipennate:b1m) echo 84x21x21 ;;
        ellipsoid:small) echo 8x6x2 ;;
        ellipsoid:medium) echo 16x12x4 ;;
        ellipsoid:large) echo 24x18x6 ;;
        ellipsoid:xlarge) echo 28x21x7 ;;
        *) echo "unknown size $2" >&2; exit 2 ;;
    esac
}

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
echo "family,mesh,tool,unknowns,wall_s,cpu_s,peak_rss_mb,assembly_s,factorisation_s,symbolic_s,linear_solves_s,newton_iterations" >"$csv"

# wall seconds, CPU seconds (user + system) and peak RSS (MB) from a
# /usr/bin/time -v report
time_fields() {
    python3 - "$1" <<'EOF'
import re, sys
t = open(sys.argv[1]).read()
wall = re.search(r"Elapsed \(wall clock\) time.*: (.*)", t).group(1).strip()
parts = [float(p) for p in wall.split(":")]
secs = sum(p * 60 ** i for i, p in enumerate(reversed(parts)))
cpu = sum(float(re.search(rf"{k} time \(seconds\): ([0-9.]+)", t).group(1)) for k in ("User", "System"))
rss = int(re.search(r"Maximum resident set size \(kbytes\): (\d+)", t).group(1))
print(f"{secs:.2f},{cpu:.2f},{rss / 1024:.1f}")
EOF
}

# unknowns and stage sums from result.json and the profile events
pennate_fields() {
    python3 - "$1" "$2" <<'EOF'
import json, re, sys
res = json.load(open(sys.argv[1]))
sums = {"assembled": 0.0, "LDLᵀ factorised": 0.0, "LDLᵀ symbolic analysis": 0.0, "linear solve": 0.0}
for line in open(sys.argv[2], encoding="utf-8", errors="replace"):
    line = re.sub(r"\x1b\[[0-9;]*m", "", line)
    if "DEBUG " not in line:
        continue
    # "<time> DEBUG <message> key=value ..."
    rest = line.split("DEBUG ", 1)[1]
    message = re.split(r" \w+=", rest, maxsplit=1)[0].strip()
    m = re.search(r" ms=([0-9.eE+-]+)", rest)
    # the iterative path's preconditioner set-up (AMG hierarchy, Schur
    # diagonal) goes in the factorisation column: the stage it replaces
    setup = re.search(r" setup_ms=([0-9.eE+-]+)", rest)
    if setup and message.startswith("iterative solve"):
        sums["LDLᵀ factorised"] += float(setup.group(1)) / 1e3
    if m and message in sums:
        sums[message] += float(m.group(1)) / 1e3
print(f"{res['unknowns']},", end="")
print(",".join(f"{sums[k]:.2f}" for k in sums), end="")
print(f",{len(res['newton'])}")
EOF
}

for family in $families; do
    for size in $sizes; do
        mesh=$(mesh_of "$family" "$size")
        elements="[${mesh//x/, }]"
        case $family in
            bipennate) src=$repo/benches/bipennate/block_16x4x4.toml ;;
            ellipsoid) src=$repo/benches/land/land_p2.toml ;;
        esac
        prob=$work/${family}_$mesh.toml
        tool=pennate
        solver_keys=""
        if [ "$linear" = iterative ]; then
            tool=pennate-iterative
            solver_keys='linear = "iterative"\n'
        fi
        if [ "$ordering" != auto ]; then
            tool=$tool-$ordering
            solver_keys="${solver_keys}ordering = \"$ordering\"\n"
        fi
        solver_keys="$solver_keys$extra_keys"
        sed -e "s/^elements = .*/elements = $elements/" \
            -e "s/^\[output\]/[output]\nwrite_mesh = false/" \
            -e "s/^\[solver\]/[solver]\n$solver_keys/" \
            -e "s/^dir = .*/dir = \"out_${family}_$mesh\"/" "$src" >"$prob"
        PENNATE_PROFILE=1 /usr/bin/time -v -o "$work/time.txt" \
            "$pennate" solve "$prob" -q 2>"$work/profile.log" >/dev/null
        [ -z "${PROFILE_DIR:-}" ] || cp "$work/profile.log" "$PROFILE_DIR/${tool}_${family}_$mesh.log"
        t=$(time_fields "$work/time.txt")
        f=$(pennate_fields "$work/out_${family}_$mesh/result.json" "$work/profile.log")
        unknowns=${f%%,*}
        rest=${f#*,}
        row="$family,$mesh,$tool,$unknowns,$t,$rest"
        echo "$row" | tee -a "$csv"
        [ "$peer" = 1 ] || continue
        case $family in
            bipennate) cmd=("$repo/benches/peers/bipennate_dolfinx.py" --mesh "$mesh") ;;
            ellipsoid) cmd=("$repo/benches/peers/land_ellipsoid_dolfinx.py" --problem 2 --isochoric --mesh "$mesh") ;;
        esac
        LD_LIBRARY_PATH=$venv/lib /usr/bin/time -v -o "$work/time.txt" \
            "$venv/bin/python" "${cmd[@]}" >"$work/peer.log" 2>&1
        t=$(time_fields "$work/time.txt")
        dofs=$(grep -o 'dofs=[0-9]*' "$work/peer.log" | tail -1 | cut -d= -f2)
        row="$family,$mesh,dolfinx,$dofs,$t,,,,,"
        echo "$row" | tee -a "$csv"
    done
done
echo "wrote $csv"
