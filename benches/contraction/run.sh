#!/usr/bin/env bash
# Time per quasi-static step against the passive solve of the same mesh
# (issue 11): whole `pennate solve` runs of passive.toml and quasi_static.toml,
# REPEATS times each, with the solve times from result.json's timings_s.
# Usage: benches/contraction/run.sh [PENNATE_BINARY] [REPEATS]
# (default target/release/pennate, 3). Prints one line per run.
set -euo pipefail
here="$(cd "$(dirname "${BASH_SOURCE[0]}")" && pwd)"
bin="${1:-$here/../../target/release/pennate}"
repeats="${2:-3}"
tmp="$(mktemp -d)"
trap 'rm -rf "$tmp"' EXIT
echo "cores: $(nproc); binary: $bin"
for r in $(seq "$repeats"); do
    for p in passive quasi_static; do
        start=$(date +%s.%N)
        "$bin" solve "$here/$p.toml" --out "$tmp/$p$r" -q > /dev/null
        end=$(date +%s.%N)
        python3 - "$tmp/$p$r/result.json" "$p" "$(echo "$end - $start" | bc)" <<'PY'
import json, sys
r = json.load(open(sys.argv[1]))
t = r["timings_s"]
if "states" in r and isinstance(r["states"], list):
    its = [s["newton_iterations"] for s in r["states"]]
    print(f"{sys.argv[2]}: wall {float(sys.argv[3]):.2f} s, solve {t['solve']:.2f} s, "
          f"{len(its)} states, {t['solve_per_state']:.3f} s per state, Newton iterations {its}")
else:
    print(f"{sys.argv[2]}: wall {float(sys.argv[3]):.2f} s, solve {t['solve']:.2f} s")
PY
    done
done
