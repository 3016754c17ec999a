"""GIAS3 host-mesh fit of the thesis-like primitive (the peer of `pennate hostmesh fit`).

    python gias3_hostmesh.py CASE_DIR [--pad 3] [--sob-w 1e-5]

Reads CASE_DIR/rest.csv, stretch25..100.csv (columns id,fibre,end,x,y,z, mm),
builds GIAS3's triquadratic 3x1x1 host around the landmarks (makeHostMeshMulti,
the same padded box as pennate's default), and fits each stage with
hostMeshFitPoints (scipy leastsq on the landmark distances plus GIAS3's Sobolev
penalty on the absolute host geometry), warm-starting each stage from the last.
Prints one line per stage: landmark RMS and max (mm), volume change of the host,
RMS to the noise-free last stage (truth100.csv) and the wall time of the fits.
"""
import csv
import sys
import time

import numpy as np
import scipy

# GIAS3 3.0 calls numpy functions through the scipy namespace (scipy.dot, …),
# which scipy ≥ 1.12 no longer re-exports: put them back before importing it.
for _name in dir(np):
    if not _name.startswith("_") and not hasattr(scipy, _name):
        setattr(scipy, _name, getattr(np, _name))

from gias3.fieldwork.field import geometric_field_fitter as GFF
from gias3.fieldwork.field.tools import fitting_tools


def read(path):
    with open(path) as f:
        rows = list(csv.DictReader(f))
    return np.array([[float(r[k]) for k in "xyz"] for r in rows])


def host_volume(host):
    # the host's volume by its own quadrature (GIAS3's element Jacobians)
    return float(host.calc_volume()) if hasattr(host, "calc_volume") else float("nan")


def main():
    case = sys.argv[1]
    pad = float(sys.argv[sys.argv.index("--pad") + 1]) if "--pad" in sys.argv else 3.0
    sob_w = float(sys.argv[sys.argv.index("--sob-w") + 1]) if "--sob-w" in sys.argv else 1e-5
    rest = read(f"{case}/rest.csv")
    stages = [read(f"{case}/stretch{p}.csv") for p in (25, 50, 75, 100)]
    truth = read(f"{case}/truth100.csv")
    t_all = time.perf_counter()
    host = GFF.makeHostMeshMulti(rest.T, pad, "quad333", [3, 1, 1])
    v0 = host_volume(host)
    xi = None
    for k, target in enumerate(stages):
        t0 = time.perf_counter()

        def slave_func(p, target=target):
            return ((p - target) ** 2).sum(1)

        _, fitted, xi, rmse = fitting_tools.hostMeshFitPoints(
            host, rest, slave_func, slave_xi=xi, max_it=200, sob_w=sob_w, verbose=False
        )
        d = np.sqrt(((fitted - target) ** 2).sum(1))
        line = (
            f"stage {k + 1}: rms {np.sqrt((d**2).mean()):.4f} mm, max {d.max():.4f} mm, "
            f"volume change {host_volume(host) / v0 - 1:+.4%}, {time.perf_counter() - t0:.3f} s"
        )
        if k == len(stages) - 1:
            e = np.sqrt(((fitted - truth) ** 2).sum(1).mean())
            line += f", {e:.4f} mm from the noise-free targets"
        print(line)
    print(f"total {time.perf_counter() - t_all:.3f} s (host construction and all stages)")


if __name__ == "__main__":
    main()
