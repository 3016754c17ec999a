#!/usr/bin/env python3
"""External check: files pennate writes are read by cmlibs.zinc (the reference EX
reader) with the same node/element counts, the same coordinates at element + xi
(relative 1e-12; 1e-10 for cubic Lagrange, where Zinc's own evaluation is off the
exact affine box by up to 6e-12 while pennate's is exact to 1e-15), the same
volume (4x4x4 Gauss, relative 1e-10), and Zinc writes them back byte for byte as
pennate wrote them.

Usage: check_zinc.py --pennate PATH/TO/pennate [--shared ../shared] [--keep DIR]
Exit status 0 when every check passes. Requires: cmlibs.zinc (pip).
"""
import argparse
import os
import random
import subprocess
import sys
import tempfile

from cmlibs.zinc.context import Context
from cmlibs.zinc.field import Field
from cmlibs.zinc.result import RESULT_OK

HERE = os.path.dirname(os.path.abspath(__file__))
REPO = os.path.dirname(os.path.dirname(HERE))
FAILURES = []


def fail(msg):
    FAILURES.append(msg)
    print("FAIL:", msg)


def run(pennate, *args):
    p = subprocess.run([pennate, *args], capture_output=True, text=True)
    if p.returncode != 0:
        raise SystemExit("pennate %s failed:\n%s" % (" ".join(args), p.stderr))
    return p.stdout


def zinc_region(files):
    ctx = Context("check")
    region = ctx.getDefaultRegion()
    for f in files:
        if region.readFile(f) != RESULT_OK:
            log = ctx.getLogger()
            msgs = [log.getMessageTextAtIndex(i) for i in range(1, log.getNumberOfMessages() + 1)]
            return ctx, None, "Zinc failed to read %s: %s" % (f, "; ".join(msgs))
    return ctx, region, None


def pennate_info(pennate, files, xi_csv=None):
    args = ["mesh", "info", *files]
    if xi_csv:
        args += ["--xi", xi_csv]
    out = run(pennate, *args)
    info = {"evals": {}}
    in_evals = False
    for line in out.splitlines():
        if line.startswith("nodes:"):
            info["nodes"] = int(line.split()[1])
        elif line.startswith("elements:"):
            info["elements"] = {}
            for part in line[len("elements:"):].split(","):
                n, d = part.split()
                info["elements"][int(d.strip("()-D"))] = int(n)
        elif line.startswith("data points:"):
            info["datapoints"] = int(line.split()[2])
        elif line.startswith("volume:") and "mm" in line:
            info["volume"] = float(line.split()[1])
        elif line.startswith("evaluations:"):
            in_evals = True
        elif in_evals and "->" in line:
            lhs, rhs = line.split("->")
            key = tuple(float(v) for v in lhs.split())
            info["evals"][key] = [float(v) for v in rhs.split()]
    return info


def check_file(pennate, files, name, workdir, rng, tol=1e-12, exact=None):
    ctx, region, err = zinc_region(files)
    if err:
        fail("%s: %s" % (name, err))
        return
    fm = region.getFieldmodule()
    nodes = fm.findNodesetByFieldDomainType(Field.DOMAIN_TYPE_NODES)
    data = fm.findNodesetByFieldDomainType(Field.DOMAIN_TYPE_DATAPOINTS)
    meshes = {d: fm.findMeshByDimension(d) for d in (1, 2, 3)}
    top = max([d for d in (1, 2, 3) if meshes[d].getSize() > 0], default=None)
    # ξ points: centroid and two pseudo-random locations in every element
    rows = []
    if top is not None:
        it = meshes[top].createElementiterator()
        e = it.next()
        while e.isValid():
            for xi in ([0.5] * top, [rng.random() for _ in range(top)], [rng.random() for _ in range(top)]):
                rows.append((e.getIdentifier(), [round(v, 6) for v in xi]))
            e = it.next()
    csv = os.path.join(workdir, name + ".xi.csv")
    with open(csv, "w") as f:
        f.write("element_id,xi1,xi2,xi3\n")
        for eid, xi in rows:
            f.write("%d,%s\n" % (eid, ",".join(repr(v) for v in xi)))
    info = pennate_info(pennate, files, csv if rows else None)
    if nodes.getSize() != info["nodes"]:
        fail("%s: Zinc reads %d nodes, pennate %d" % (name, nodes.getSize(), info["nodes"]))
    if data.getSize() != info.get("datapoints", 0):
        fail("%s: Zinc reads %d data points, pennate %d" % (name, data.getSize(), info.get("datapoints", 0)))
    for d in (1, 2, 3):
        z = meshes[d].getSize()
        p = info.get("elements", {}).get(d, 0)
        if z != p:
            fail("%s: Zinc reads %d %d-D elements, pennate %d" % (name, z, d, p))
    coords = fm.findFieldByName("coordinates")
    worst = 0.0
    if rows and coords.isValid():
        cache = fm.createFieldcache()
        n = coords.getNumberOfComponents()
        for eid, xi in rows:
            cache.setMeshLocation(meshes[top].findElementByIdentifier(eid), xi)
            res, val = coords.evaluateReal(cache, n)
            if res != RESULT_OK:
                fail("%s: Zinc cannot evaluate element %d at %s" % (name, eid, xi))
                continue
            val = [val] if n == 1 else list(val)
            mine = info["evals"].get(tuple([float(eid)] + xi))
            if mine is None:
                fail("%s: pennate gave no value at element %d %s" % (name, eid, xi))
                continue
            scale = max(1.0, max(abs(v) for v in val))
            err = max(abs(a - b) for a, b in zip(val, mine)) / scale
            worst = max(worst, err)
            if err > tol:
                fail("%s: element %d xi %s: Zinc %s, pennate %s" % (name, eid, xi, val, mine))
            if exact is not None:
                want = exact(eid, xi)
                if max(abs(a - b) for a, b in zip(want, mine)) > 1e-13 * scale:
                    fail("%s: element %d xi %s: pennate %s, exact %s" % (name, eid, xi, mine, want))
    zv = None
    if top == 3 and coords.isValid():
        one = fm.createFieldConstant([1.0])
        integral = fm.createFieldMeshIntegral(one, coords, meshes[3])
        integral.setNumbersOfPoints([4])
        res, zv = integral.evaluateReal(fm.createFieldcache(), 1)
        pv = info.get("volume")
        if pv is None or abs(zv - pv) > 1e-10 * abs(zv):
            fail("%s: volume Zinc %r, pennate %r" % (name, zv, pv))
    # Zinc writes the file back exactly as pennate wrote it
    same = "n/a"
    if len(files) == 1:
        rewrite = os.path.join(workdir, name + ".zinc.exf")
        region.writeFile(rewrite)
        with open(files[0], "rb") as a, open(rewrite, "rb") as b:
            same = a.read() == b.read()
        if not same:
            fail("%s: Zinc's rewrite differs from pennate's file (%s)" % (name, rewrite))
    print("ok  %-34s nodes %4d  elements %s  points %3d  max rel err %.1e  volume %s  rewrite identical: %s"
          % (name, nodes.getSize(), [meshes[d].getSize() for d in (1, 2, 3)], len(rows), worst,
             "%.10g" % zv if zv is not None else "-", same))


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--pennate", required=True)
    ap.add_argument("--shared", default=os.path.join(REPO, "..", "shared"))
    ap.add_argument("--keep", help="keep the files in this directory")
    args = ap.parse_args()
    pennate = os.path.abspath(args.pennate)
    workdir = args.keep or tempfile.mkdtemp(prefix="pennate-zinc-")
    os.makedirs(workdir, exist_ok=True)
    rng = random.Random(7)
    cases = []

    def w(name, *cmd):
        out = os.path.join(workdir, name + ".exf")
        run(pennate, *cmd, "--out", out) if cmd[1] == "generate" else run(pennate, *cmd, out)
        cases.append((name, [out]))

    for basis in ("linear-lagrange", "quadratic-lagrange", "cubic-lagrange", "cubic-hermite"):
        w("box_" + basis, "mesh", "generate", "box", "--size", "30,20,10", "--elements", "3,2,2", "--basis", basis)
    w("spindle_collapsed", "mesh", "generate", "spindle", "--length", "60", "--radii", "9,6", "--bow", "4",
      "--elements", "4,2,6", "--ends", "collapsed")
    w("spindle_flat", "mesh", "generate", "spindle", "--length", "60", "--radii", "9,6", "--bow", "4",
      "--elements", "4,2,6", "--ends", "flat:0.3")
    w("ellipsoid", "mesh", "generate", "spindle", "--length", "50", "--radii", "8,8",
      "--elements", "6,2,8", "--ends", "ellipsoid")
    data = os.path.join(REPO, "crates", "pennate-io", "tests", "data")
    w("legacy_hermite", "mesh", "convert", os.path.join(data, "legacy_hermite_versions.exnode"),
      os.path.join(data, "legacy_hermite_versions.exelem"))
    csv = os.path.join(workdir, "points.csv")
    with open(csv, "w") as f:
        f.write("x,y,z,weight\n0,0,0,1\n1.5,-2,3.25,0.5\n10,20,30,2\n")
    out = os.path.join(workdir, "points.exdata")
    run(pennate, "mesh", "convert", csv, out)
    cases.append(("points_exdata", [out]))
    geometry = os.path.join(args.shared, "data", "geometry")
    if os.path.isdir(geometry):
        for f in sorted(os.listdir(geometry)):
            if f.endswith(".exf"):
                w("shared_" + f[:-4], "mesh", "convert", os.path.join(geometry, f))
        w("shared_cube_legacy", "mesh", "convert", os.path.join(geometry, "cube.exnode"),
          os.path.join(geometry, "cube.exelem"))
    else:
        print("note: no shared data at %s; skipping the shared files" % geometry)
    def box_exact(eid, xi):
        # generated box 30x20x10 mm, 3x2x2 elements, ids i + 3 (j + 2 k) + 1
        i, j, k = (eid - 1) % 3, ((eid - 1) // 3) % 2, (eid - 1) // 6
        return [10.0 * (i + xi[0]), 10.0 * (j + xi[1]), 5.0 * (k + xi[2])]

    for name, files in cases:
        box = name.startswith("box_")
        check_file(pennate, files, name, workdir, rng,
                   tol=1e-10 if name == "box_cubic-lagrange" else 1e-12,
                   exact=box_exact if box else None)
    if FAILURES:
        print("%d check(s) failed" % len(FAILURES))
        sys.exit(1)
    print("all %d files read by cmlibs.zinc as pennate wrote them" % len(cases))


if __name__ == "__main__":
    main()
