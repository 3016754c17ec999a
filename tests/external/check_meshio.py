#!/usr/bin/env python3
"""External check: VTU files pennate writes open in meshio (the common Python VTK
reader) with the expected point and cell counts, cell types, point/cell data
arrays, and point positions (generated boxes are affine, so exact). When the `vtk`
package (the library ParaView is built on) is installed, every file is also read
with vtkXMLUnstructuredGridReader: same counts, no reader error, and positive
volume of every hexahedron (vtkMeshQuality).

Usage: check_meshio.py --pennate PATH/TO/pennate [--keep DIR]
Requires: meshio, numpy (pip).
"""
import argparse
import os
import subprocess
import sys
import tempfile

import meshio
import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
FAILURES = []


def check(cond, msg):
    if not cond:
        FAILURES.append(msg)
        print("FAIL:", msg)


def run(pennate, *args):
    p = subprocess.run([pennate, *args], capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("pennate %s failed:\n%s" % (" ".join(args), p.stderr))
    return p.stdout


try:
    import vtk  # optional: the VTK XML reader ParaView uses
except ImportError:
    vtk = None


def vtk_check(path, name, points, cells):
    r = vtk.vtkXMLUnstructuredGridReader()
    r.SetFileName(path)
    r.Update()
    g = r.GetOutput()
    check(r.GetErrorCode() == 0, "%s: VTK reader error %d" % (name, r.GetErrorCode()))
    check(g.GetNumberOfPoints() == points and g.GetNumberOfCells() == cells,
          "%s: VTK reads %d points %d cells" % (name, g.GetNumberOfPoints(), g.GetNumberOfCells()))
    if g.GetNumberOfCells() and g.GetCellType(0) == vtk.VTK_HEXAHEDRON:
        q = vtk.vtkMeshQuality()
        q.SetInputData(g)
        q.SetHexQualityMeasureToVolume()
        q.Update()
        a = q.GetOutput().GetCellData().GetArray("Quality")
        low = min(a.GetValue(i) for i in range(a.GetNumberOfTuples()))
        check(low > 0, "%s: a hexahedron has volume %g in VTK" % (name, low))


def expect(path, name, points, cells, cell_type, point_arrays=(), cell_arrays=()):
    if vtk is not None:
        vtk_check(path, name, points, cells)
    m = meshio.read(path)
    np_, nc = len(m.points), sum(len(b.data) for b in m.cells)
    check(np_ == points, "%s: %d points, expected %d" % (name, np_, points))
    check(nc == cells, "%s: %d cells, expected %d" % (name, nc, cells))
    types = {b.type for b in m.cells}
    check(types == {cell_type}, "%s: cell types %s, expected %s" % (name, types, cell_type))
    for a, ncomp in point_arrays:
        d = m.point_data.get(a)
        check(d is not None, "%s: point data %s missing (have %s)" % (name, a, list(m.point_data)))
        if d is not None:
            shape = (points,) if ncomp == 1 else (points, ncomp)
            check(d.shape == shape, "%s: point data %s shape %s, expected %s" % (name, a, d.shape, shape))
    for a in cell_arrays:
        d = m.cell_data.get(a)
        check(d is not None, "%s: cell data %s missing (have %s)" % (name, a, list(m.cell_data)))
        if d is not None:
            check(sum(len(x) for x in d) == cells, "%s: cell data %s length" % (name, a))
    print("ok  %-24s %6d points %6d %s cells  point data %s  cell data %s"
          % (name, np_, nc, cell_type, sorted(m.point_data), sorted(m.cell_data)))
    return m


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pennate", required=True)
    ap.add_argument("--keep")
    args = ap.parse_args()
    pennate = os.path.abspath(args.pennate)
    work = args.keep or tempfile.mkdtemp(prefix="pennate-meshio-")
    os.makedirs(work, exist_ok=True)

    # linear box: one hexahedron per element, points on the exact grid
    p = os.path.join(work, "box_linear.vtu")
    run(pennate, "mesh", "generate", "box", "--size", "30,20,10", "--elements", "3,2,2",
        "--basis", "linear-lagrange", "--out", p)
    m = expect(p, "box_linear", 12 * 8, 12, "hexahedron", [("coordinates", 3)], ["element_id"])
    check(np.allclose(m.points.min(axis=0), [0, 0, 0]) and np.allclose(m.points.max(axis=0), [30, 20, 10]),
          "box_linear: bounding box %s %s" % (m.points.min(axis=0), m.points.max(axis=0)))
    check(np.array_equal(m.point_data["coordinates"], m.points), "box_linear: coordinates array = points")
    ids = np.concatenate(m.cell_data["element_id"])
    check(sorted(ids.tolist()) == list(range(1, 13)), "box_linear: element ids %s" % ids)
    # every hexahedron has positive volume: VTK corner order (0,0,0) (1,0,0) (1,1,0) (0,1,0) …
    hexes = m.cells_dict["hexahedron"]
    a, b, d, e = (m.points[hexes[:, k]] for k in (0, 1, 3, 4))
    vol = np.einsum("ij,ij->i", np.cross(b - a, d - a), e - a)
    check(np.allclose(vol, 10 * 10 * 5), "box_linear: hexahedron volumes %s" % vol[:3])

    # tricubic Hermite box, resolution 3: 27 hexahedra and 64 points per element
    p = os.path.join(work, "box_hermite.vtu")
    run(pennate, "mesh", "generate", "box", "--size", "30,20,10", "--elements", "2,1,1",
        "--basis", "cubic-hermite", "--resolution", "3", "--out", p)
    m = expect(p, "box_hermite", 2 * 64, 2 * 27, "hexahedron", [("coordinates", 3)], ["element_id"])
    check(np.allclose(m.points.max(axis=0), [30, 20, 10]), "box_hermite: extent")

    # collapsed spindle through EX: 48 elements, resolution 2
    exf = os.path.join(work, "spindle.exf")
    run(pennate, "mesh", "generate", "spindle", "--length", "60", "--radii", "9,6", "--bow", "4",
        "--elements", "4,2,6", "--out", exf)
    p = os.path.join(work, "spindle.vtu")
    run(pennate, "mesh", "convert", "--resolution", "2", exf, p)
    m = expect(p, "spindle", 48 * 27, 48 * 8, "hexahedron", [("coordinates", 3)], ["element_id"])
    check(abs(m.points[:, 2].max() - 60) < 1e-9 and abs(m.points[:, 2].min()) < 1e-9, "spindle: z range")

    # legacy pair converted directly
    data = os.path.join(REPO, "crates", "pennate-io", "tests", "data")
    p = os.path.join(work, "legacy.vtu")
    run(pennate, "mesh", "convert", os.path.join(data, "legacy_hermite_versions.exnode"),
        os.path.join(data, "legacy_hermite_versions.exelem"), p)
    expect(p, "legacy", 2 * 125, 2 * 64, "hexahedron", [("coordinates", 3)], ["element_id", "group:block"])

    # point cloud from CSV
    csv = os.path.join(work, "points.csv")
    with open(csv, "w") as f:
        f.write("x,y,z,weight\n0,0,0,1\n1.5,-2,3.25,0.5\n10,20,30,2\n4,4,4,0\n5,6,7,1\n")
    p = os.path.join(work, "points.vtu")
    run(pennate, "mesh", "convert", csv, p)
    m = expect(p, "points", 5, 5, "vertex", [("weight", 1), ("id", 1)])
    check(np.allclose(m.points[1], [1.5, -2, 3.25]), "points: second point %s" % m.points[1])
    check(np.allclose(m.point_data["weight"], [1, 0.5, 2, 0, 1]), "points: weights")

    if FAILURES:
        print("%d check(s) failed" % len(FAILURES))
        sys.exit(1)
    print("all VTU files read by meshio %s%s as expected" % (
        meshio.__version__,
        " and VTK %s" % vtk.vtkVersion.GetVTKVersion() if vtk is not None else " (vtk not installed: VTK reader check skipped)"))


if __name__ == "__main__":
    main()
