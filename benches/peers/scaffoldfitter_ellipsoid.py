#!/usr/bin/env python3
"""Peer run for the geometry-fit comparison in docs/notes/fit.md: fit the
scaffoldmaker ellipsoid (../shared/data/geometry/ellipsoid_4x4x6_8x8x25mm.exf) to
CSV surface points with scaffoldfitter (cmlibs.zinc), and print the projection
RMS per iteration and the times.

An outside reference only, never a pennate dependency. Run it in the zinc
environment that ../shared/peers/setup.sh builds:

    ~/.cache/pennate-peers/zinc/bin/python benches/peers/scaffoldfitter_ellipsoid.py \
        --model ../shared/data/geometry/ellipsoid_4x4x6_8x8x25mm.exf \
        --points noisy.csv --out sf_fit.exf [--iterations 4] \
        [--strain 0] [--curvature 0] [--sliding 0.1] [--group shell]

The points (x,y,z in mm, header line) are put into the data group GROUP (default
`shell`, the ellipsoid's exterior face group) so that scaffoldfitter projects
them onto that face group, as it does for annotated digitised data. The fitted
mesh is written with the field `fitted coordinates` (scaffoldfitter's
`writeModel`), readable by `pennate mesh distance`.

Last line printed: `rms=… max=… iterations=… seconds_fit=… seconds_total=…`
(mm, s; seconds_total from the start of the script, imports included).
"""

import argparse
import csv
import os
import sys
import tempfile
import time

T_START = time.perf_counter()

from cmlibs.zinc.context import Context  # noqa: E402
from cmlibs.zinc.field import Field  # noqa: E402
from cmlibs.zinc.result import RESULT_OK  # noqa: E402
from scaffoldfitter.fitter import Fitter  # noqa: E402
from scaffoldfitter.fitterstepfit import FitterStepFit  # noqa: E402


def read_points(path):
    pts = []
    with open(path, newline="") as f:
        rows = (r for r in csv.reader(f) if r and not r[0].lstrip().startswith("#"))
        header = [c.strip().lower() for c in next(rows)]
        if header[:3] != ["x", "y", "z"]:
            sys.exit(f"{path}: expected the header x,y,z, found {','.join(header)}")
        for line, r in enumerate(rows, start=2):
            p = [float(c) for c in r[:3]]
            pts.append(p)
    if not pts:
        sys.exit(f"{path}: no points")
    return pts


def write_data_file(points, group_name, path):
    """EX data points with a `data_coordinates` field, all in group `group_name`."""
    context = Context("data")
    region = context.getDefaultRegion()
    fm = region.getFieldmodule()
    fm.beginChange()
    coords = fm.createFieldFiniteElement(3)
    coords.setName("data_coordinates")
    coords.setTypeCoordinate(True)
    coords.setManaged(True)
    datapoints = fm.findNodesetByFieldDomainType(Field.DOMAIN_TYPE_DATAPOINTS)
    template = datapoints.createNodetemplate()
    template.defineField(coords)
    group = fm.createFieldGroup()
    group.setName(group_name)
    group.setManaged(True)
    nodeset_group = group.createNodesetGroup(datapoints)
    cache = fm.createFieldcache()
    for i, p in enumerate(points, start=1):
        node = datapoints.createNode(i, template)
        cache.setNode(node)
        coords.assignReal(cache, p)
        nodeset_group.addNode(node)
    fm.endChange()
    assert region.writeFile(path) == RESULT_OK, "cannot write " + path


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--model", required=True)
    ap.add_argument("--points", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--iterations", type=int, default=4)
    ap.add_argument("--strain", type=float, default=0.0, help="strain penalty (scaffoldfitter default 0)")
    ap.add_argument("--curvature", type=float, default=0.0, help="curvature penalty (default 0)")
    ap.add_argument("--sliding", type=float, default=0.1, help="data sliding factor (default 0.1)")
    ap.add_argument("--group", default="shell")
    ap.add_argument("--quiet", action="store_true")
    ap.add_argument("--verbose", action="store_true", help="scaffoldfitter diagnostics (RMS per iteration)")
    a = ap.parse_args()

    points = read_points(a.points)
    t0 = time.perf_counter()
    with tempfile.TemporaryDirectory() as tmp:
        data_file = os.path.join(tmp, "data.exf")
        write_data_file(points, a.group, data_file)
        t_data = time.perf_counter() - t0
        fitter = Fitter(a.model, data_file)
        fitter.load()
    t_load = time.perf_counter() - t0
    rms0, max0 = fitter.getDataRMSAndMaximumProjectionError()
    projected = fitter.getActiveDataNodesetGroup().getSize()
    if projected != len(points):
        sys.exit(f"only {projected} of {len(points)} points were projected (group `{a.group}`?)")
    if not a.quiet:
        print(f"points {len(points)}, initial RMS {rms0:.6f} mm, max {max0:.6f} mm "
              f"(data file {t_data:.3f} s, load {t_load:.3f} s)")
    step = FitterStepFit()
    fitter.addFitterStep(step)
    step.setGroupStrainPenalty(None, [a.strain])
    step.setGroupCurvaturePenalty(None, [a.curvature])
    step.setGroupDataSlidingFactor(None, a.sliding)
    step.setNumberOfIterations(a.iterations)
    if a.verbose:
        fitter.setDiagnosticLevel(1)  # prints the projection RMS after every iteration
    t1 = time.perf_counter()
    step.run()
    rms, mx = fitter.getDataRMSAndMaximumProjectionError()
    t_fit = time.perf_counter() - t1
    fitter.writeModel(a.out)
    jac = fitter.getLowestElementJacobian()
    if not a.quiet:
        print(f"lowest element Jacobian {jac}")
    print(f"rms={rms:.6f} max={mx:.6f} iterations={a.iterations} seconds_fit={t_fit:.3f} "
          f"seconds_load={t_load:.3f} seconds_total={time.perf_counter() - T_START:.3f}")


if __name__ == "__main__":
    main()
