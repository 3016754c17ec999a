#!/usr/bin/env bash
# External-reader checks: files written by pennate are opened by cmlibs.zinc (EX),
# meshio (VTU) and, with vtk installed, VTK (tract VTP; VTK-written surfaces read
# back by pennate) with the expected counts and values.
#
#   .ci/external_readers.sh
#
# Creates/reuses a virtual environment at ${PENNATE_VENV:-$HOME/.cache/pennate-ci/venv}
# (pip packages cmlibs.zinc, meshio, numpy), builds the pennate binary with cargo
# (honouring CARGO_TARGET_DIR) and runs tests/external/check_zinc.py and
# check_meshio.py. The shared example files are included when ../shared (or
# $PENNATE_SHARED) exists; PENNATE_CI_VTK=1 also installs `vtk` so the VTU files
# are read by VTK's own XML reader too. Exit status is non-zero if any check fails.
set -euo pipefail

ROOT="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
VENV="${PENNATE_VENV:-$HOME/.cache/pennate-ci/venv}"
SHARED="${PENNATE_SHARED:-$ROOT/../shared}"
TARGET="${CARGO_TARGET_DIR:-$ROOT/target}"

if [ ! -x "$VENV/bin/python" ]; then
    echo "creating virtual environment $VENV"
    python3 -m venv "$VENV"
fi
if ! "$VENV/bin/python" -c "import cmlibs.zinc, meshio, numpy" 2>/dev/null; then
    "$VENV/bin/pip" install --quiet --upgrade pip
    "$VENV/bin/pip" install --quiet "cmlibs.zinc>=4.2" meshio numpy
fi
# optional: the VTK library ParaView is built on (large download), for a second VTU reader
if [ "${PENNATE_CI_VTK:-0}" = 1 ] && ! "$VENV/bin/python" -c "import vtk" 2>/dev/null; then
    "$VENV/bin/pip" install --quiet vtk
fi
"$VENV/bin/python" -c "import cmlibs.zinc, meshio; print('cmlibs.zinc', cmlibs.zinc.__version__ if hasattr(cmlibs.zinc, '__version__') else '', 'meshio', meshio.__version__)"

(cd "$ROOT" && cargo build --quiet -p pennate)
BIN="$TARGET/debug/pennate"
[ -x "$BIN" ] || { echo "pennate binary not found at $BIN" >&2; exit 1; }

WORK="$(mktemp -d "${TMPDIR:-/tmp}/pennate-external.XXXXXX")"
trap 'rm -rf "$WORK"' EXIT

status=0
echo "== cmlibs.zinc reads pennate's EX files"
"$VENV/bin/python" "$ROOT/tests/external/check_zinc.py" --pennate "$BIN" --shared "$SHARED" --keep "$WORK/zinc" || status=1
echo "== meshio reads pennate's VTU files"
"$VENV/bin/python" "$ROOT/tests/external/check_meshio.py" --pennate "$BIN" --keep "$WORK/meshio" || status=1
# the tract VTPs (base64, raw, ascii) and VTK-written surfaces: needs vtk
if "$VENV/bin/python" -c "import vtk" 2>/dev/null; then
    echo "== VTK reads pennate's tract VTP files; pennate reads VTK's surfaces"
    "$VENV/bin/python" "$ROOT/tests/external/check_vtp.py" --pennate "$BIN" --keep "$WORK/vtp" || status=1
else
    echo "== VTP checks skipped: vtk not installed (PENNATE_CI_VTK=1 installs it)"
fi
if [ "$status" -ne 0 ]; then
    echo "external reader checks FAILED" >&2
fi
exit "$status"
