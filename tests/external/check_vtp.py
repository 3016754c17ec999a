#!/usr/bin/env python3
"""External check: the tract VTP files pennate writes (`dti track`, `dti
architecture`) in each --vtp-format (base64, raw, ascii) open in VTK's own
vtkXMLPolyDataReader (the reader ParaView uses) with the same points, lines and
point arrays bit for bit, and the points match the .tck written beside them
(float32); and triangle surfaces that VTK's vtkXMLPolyDataWriter saves
(appended raw and base64, inline binary, UInt32 and UInt64 headers) are read
by `dti architecture --aponeurosis-surface` with the same result as the ASCII
one.

Usage: check_vtp.py --pennate PATH/TO/pennate [--keep DIR]
Requires: vtk, numpy (pip). The DWI phantom is written here (NIfTI-1 by hand):
a uniform tensor along (1, 1, 0.5)/1.5, b = 500, six directions and one b0.
"""
import argparse
import os
import struct
import subprocess
import sys
import tempfile

import numpy as np
import vtk
from vtk.util.numpy_support import vtk_to_numpy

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


def write_nifti(path, data, voxel_mm):
    """float32 NIfTI-1, sform = diag(voxel size)."""
    dims = list(data.shape) + [1] * (7 - data.ndim)
    h = bytearray(352)
    struct.pack_into("<i", h, 0, 348)
    struct.pack_into("<8h", h, 40, data.ndim, *dims)
    struct.pack_into("<hh", h, 70, 16, 32)  # datatype float32, bitpix
    struct.pack_into("<8f", h, 76, 1.0, *voxel_mm, 1, 1, 1, 1)
    struct.pack_into("<f", h, 108, 352.0)  # vox_offset
    struct.pack_into("<f", h, 112, 1.0)  # scl_slope
    struct.pack_into("<hh", h, 252, 0, 1)  # qform_code, sform_code
    for r in range(3):
        row = [0.0] * 4
        row[r] = voxel_mm[r]
        struct.pack_into("<4f", h, 280 + 16 * r, *row)
    h[344:348] = b"n+1\0"
    with open(path, "wb") as f:
        f.write(bytes(h))
        f.write(np.asarray(data, "<f4").tobytes(order="F"))


def phantom(d):
    dirs = np.array([[1, 0, 0], [0, 1, 0], [0, 0, 1], [1, 1, 0], [1, 0, 1], [0, 1, 1]], float)
    dirs /= np.linalg.norm(dirs, axis=1)[:, None]
    bvec = np.vstack([[0, 0, 0], dirs])
    bval = np.array([0] + [500] * 6, float)
    e1 = np.array([1, 1, 0.5]) / 1.5
    D = 1.0e-3 * np.eye(3) + 1.2e-3 * np.outer(e1, e1)
    s = 1000 * np.exp(-bval * np.einsum("ij,jk,ik->i", bvec, D, bvec))
    data = np.broadcast_to(s, (12, 12, 12, 7)).copy()
    write_nifti(os.path.join(d, "dwi.nii"), data, [2.0, 2.0, 2.0])
    np.savetxt(os.path.join(d, "dwi.bval"), bval[None, :], fmt="%g")
    np.savetxt(os.path.join(d, "dwi.bvec"), bvec.T, fmt="%.8f")


def read_vtp(path):
    r = vtk.vtkXMLPolyDataReader()
    r.SetFileName(path)
    r.Update()
    check(r.GetErrorCode() == 0, "%s: VTK reader error %d" % (path, r.GetErrorCode()))
    return r.GetOutput()


def contents(pd):
    """points, line connectivity and offsets, point arrays: numpy arrays."""
    lines = pd.GetLines()
    out = {
        "points": vtk_to_numpy(pd.GetPoints().GetData()) if pd.GetPoints() else np.zeros((0, 3)),
        "connectivity": vtk_to_numpy(lines.GetConnectivityArray()),
        "offsets": vtk_to_numpy(lines.GetOffsetsArray()),
    }
    p = pd.GetPointData()
    for i in range(p.GetNumberOfArrays()):
        out[p.GetArrayName(i)] = vtk_to_numpy(p.GetArray(i))
    return out


def same(a, b, name):
    check(sorted(a) == sorted(b), "%s: arrays %s vs %s" % (name, sorted(a), sorted(b)))
    for k in a:
        if k in b:
            x, y = np.asarray(a[k]), np.asarray(b[k])
            check(x.shape == y.shape and x.tobytes() == y.tobytes(),
                  "%s: %s differs (%s vs %s)" % (name, k, x.shape, y.shape))


def read_tck(path):
    with open(path, "rb") as f:
        raw = f.read()
    head = raw.split(b"\nEND\n")[0].decode()
    offset = int([l for l in head.splitlines() if l.startswith("file:")][0].split()[-1])
    v = np.frombuffer(raw[offset:], "<f4").reshape(-1, 3)
    return v[np.isfinite(v).all(axis=1)]


def surface(path, mode, header64, encode):
    """A 40 x 40 mm square in z = 1 as two triangles, saved by VTK's writer."""
    pts = vtk.vtkPoints()
    for p in [(-20, -20, 1), (20, -20, 1), (20, 20, 1), (-20, 20, 1)]:
        pts.InsertNextPoint(*p)
    polys = vtk.vtkCellArray()
    for tri in [(0, 1, 2), (0, 2, 3)]:
        polys.InsertNextCell(3, tri)
    pd = vtk.vtkPolyData()
    pd.SetPoints(pts)
    pd.SetPolys(polys)
    w = vtk.vtkXMLPolyDataWriter()
    w.SetFileName(path)
    w.SetInputData(pd)
    w.SetCompressorTypeToNone()
    {"ascii": w.SetDataModeToAscii, "binary": w.SetDataModeToBinary,
     "appended": w.SetDataModeToAppended}[mode]()
    w.SetEncodeAppendedData(encode)
    w.SetHeaderTypeToUInt64() if header64 else w.SetHeaderTypeToUInt32()
    check(w.Write() == 1, "VTK could not write %s" % path)


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pennate", required=True)
    ap.add_argument("--keep")
    a = ap.parse_args()
    if a.keep:
        os.makedirs(a.keep, exist_ok=True)
        checks(a.pennate, a.keep)
    else:
        with tempfile.TemporaryDirectory(prefix="pennate-vtp-") as d:
            checks(a.pennate, d)
    if FAILURES:
        print("%d VTP check(s) FAILED" % len(FAILURES))
        sys.exit(1)
    print("VTP checks passed (VTK %s)" % vtk.vtkVersion.GetVTKVersion())


def checks(pennate, d):
    phantom(d)
    fit = os.path.join(d, "fit")
    run(pennate, "dti", "fit", "--dwi", os.path.join(d, "dwi.nii"), "--bval",
        os.path.join(d, "dwi.bval"), "--bvec", os.path.join(d, "dwi.bvec"), "--out", fit)

    tracks = {}
    for fmt in ["base64", "raw", "ascii"]:
        tck = os.path.join(d, fmt, "tracks.tck")
        run(pennate, "dti", "track", "--fit", fit, "--out", tck, "--min-length", "5",
            "--vtp-format", fmt)
        tracks[fmt] = contents(read_vtp(tck[:-4] + ".vtp"))
        n = len(tracks[fmt]["points"])
        check(n > 100, "%s: dti track wrote %d points" % (fmt, n))
        t = read_tck(tck)
        check(t.shape == tracks[fmt]["points"].shape and
              np.abs(t - tracks[fmt]["points"]).max() < 1e-4,
              "%s: .vtp points differ from the .tck's" % fmt)
        print("dti track --vtp-format %s: %d points, %d lines, %d bytes" % (
            fmt, n, len(tracks[fmt]["offsets"]) - 1, os.path.getsize(tck[:-4] + ".vtp")))
    same(tracks["base64"], tracks["ascii"], "dti track base64 vs ascii")
    same(tracks["raw"], tracks["ascii"], "dti track raw vs ascii")

    arch = {}
    for fmt in ["base64", "raw", "ascii"]:
        out = os.path.join(d, "arch-" + fmt)
        run(pennate, "dti", "architecture", "--tracks", os.path.join(d, "ascii", "tracks.tck"),
            "--aponeurosis-plane", "0,0,0,0,0,1", "--min-length", "5", "--vtp-format", fmt,
            "--out", out)
        arch[fmt] = contents(read_vtp(os.path.join(out, "tracts.vtp")))
        check({"curvature_per_m", "length_mm", "pennation_deg", "tract"} <= set(arch[fmt]),
              "%s: tracts.vtp arrays %s" % (fmt, sorted(arch[fmt])))
        print("dti architecture --vtp-format %s: %d points, %d bytes" % (
            fmt, len(arch[fmt]["points"]), os.path.getsize(os.path.join(out, "tracts.vtp"))))
    same(arch["base64"], arch["ascii"], "dti architecture base64 vs ascii")
    same(arch["raw"], arch["ascii"], "dti architecture raw vs ascii")

    results = {}
    for mode, header64, encode in [("ascii", True, False), ("appended", False, False),
                                   ("appended", True, False), ("appended", True, True),
                                   ("appended", False, True), ("binary", False, True),
                                   ("binary", True, True)]:
        name = "%s-%s-%s" % (mode, "u64" if header64 else "u32", "b64" if encode else "raw")
        path = os.path.join(d, "surface-%s.vtp" % name)
        surface(path, mode, header64, encode)
        out = os.path.join(d, "seeded-" + name)
        run(pennate, "dti", "architecture", "--fit", fit, "--aponeurosis-surface", path,
            "--seed-spacing", "4", "--min-length", "5", "--out", out)
        with open(os.path.join(out, "tracts.csv")) as f:
            results[name] = f.read()
        check(results[name].count("\n") > 5, "%s: few tracts seeded" % name)
    ref = results["ascii-u64-raw"]
    for name, text in results.items():
        check(text == ref, "surface %s: tracts.csv differs from the ASCII surface's" % name)
    print("dti architecture --aponeurosis-surface: %d VTK-written surfaces, %d tracts each"
          % (len(results), ref.count("\n") - 1))


if __name__ == "__main__":
    main()
