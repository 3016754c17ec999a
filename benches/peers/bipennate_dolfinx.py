#!/usr/bin/env python3
"""Peer run for the bipennate block of issue 17, solved with FEniCSx / DOLFINx 0.11.

An outside reference only, never a pennate dependency. The problem is the one
`benches/bipennate/block_*.toml` describes for `pennate solve`:

  * block [0, 40] x [0, 10] x [0, 10] mm, NX x NY x NZ hexahedra, Q2/Q1
    Taylor-Hood (continuous trilinear pressure), W(E) - p (J - 1)
  * pole-zero law (Nash & Hunter 2000), W = sum k_ab E_ab^2 / (a_ab - E_ab)^b_ab
    over the fibre-axis components 11 22 33 12 13 23 (tensor shear components,
    each written once); --preset rabbit (thesis: k11 = 0.01 MPa, a11 = 1,
    all other k = 0.221 MPa, a = 0.097, b = 1) or human1..human4
  * fibre angle theta(Z) = A tanh((Z - 5) / w) degrees (A = 20, w = 1.5),
    a right-handed rotation of x about +y: f = (cos t, 0, -sin t), sheet y,
    normal f x s; evaluated at the quadrature points (UFL SpatialCoordinate
    of the reference mesh), so no nodal interpolation
  * x = 0 fixed (all components); total force F (default 4 N) along +x on x = 40
    as a uniform dead traction F / 100 mm^2
  * quadrature degree 5 (3 Gauss points per direction on hexahedra, as pennate)

Units: mm, MPa, N. Run (the venv needs its own lib dir for libmpi; see
benches/peers/README.md):

    LD_LIBRARY_PATH=~/.cache/pennate-peers/fenicsx/lib \\
    ~/.cache/pennate-peers/fenicsx/bin/python benches/peers/bipennate_dolfinx.py \\
        --mesh 16x4x4 [--steps 4] [--force 4] [--preset rabbit]

Last line printed: `mesh=... dofs=... newton_total=... tip=(x,y,z) seconds=... rss_mb=...`
with tip the deformed position of the reference point (40, 5, 5) in mm.
"""

import argparse
import ctypes
import os
import resource
import sys
import time

T_START = time.perf_counter()

_VENV_LIB = os.path.join(sys.prefix, "lib", "libmpi.so.12")
if os.path.exists(_VENV_LIB):
    try:
        ctypes.CDLL(_VENV_LIB, mode=ctypes.RTLD_GLOBAL)
    except OSError:
        pass

try:
    import dolfinx_solver  # noqa: F401  (binary wheel: orders MPI before dolfinx/petsc4py)
except ImportError:
    pass

import numpy as np  # noqa: E402
from mpi4py import MPI  # noqa: E402
import basix.ufl  # noqa: E402
import dolfinx  # noqa: E402
import dolfinx.fem.petsc  # noqa: E402
import ufl  # noqa: E402

# (k, a, b) per term 11 22 33 12 13 23, the thesis sets as pennate's presets
TRANSVERSE = (0.221, 0.097)
PRESETS = {
    "rabbit": ([0.01] + [TRANSVERSE[0]] * 5, [1.0] + [TRANSVERSE[1]] * 5, [1.0] * 6),
}
for _i, _a11 in enumerate([0.12755, 0.656, 0.3047, 0.494], start=1):
    PRESETS[f"human{_i}"] = ([0.1] * 6, [_a11] + [0.8] * 5, [1.0] * 6)


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--mesh", default="16x4x4", help="hexahedra along x, y, z")
    ap.add_argument("--steps", type=int, default=4, help="equal load steps")
    ap.add_argument("--force", type=float, default=4.0, help="total force on x = 40 (N)")
    ap.add_argument("--preset", default="rabbit", choices=sorted(PRESETS))
    ap.add_argument("--amplitude", type=float, default=20.0, help="fibre angle amplitude (degrees)")
    ap.add_argument("--width", type=float, default=1.5, help="tanh width across the thickness (mm)")
    ap.add_argument("--qdeg", type=int, default=5, help="quadrature degree")
    args = ap.parse_args(argv)

    comm = MPI.COMM_WORLD
    nx, ny, nz = (int(v) for v in args.mesh.split("x"))
    size = np.array([40.0, 10.0, 10.0])
    mesh = dolfinx.mesh.create_box(
        comm, [np.zeros(3), size], [nx, ny, nz], dolfinx.mesh.CellType.hexahedron)
    cell = mesh.basix_cell()
    Ue = basix.ufl.element("Lagrange", cell, 2, shape=(3,))
    Pe = basix.ufl.element("Lagrange", cell, 1)
    W = dolfinx.fem.functionspace(mesh, basix.ufl.mixed_element([Ue, Pe]))
    w = dolfinx.fem.Function(W)
    u, p = ufl.split(w)
    v, q = ufl.TestFunctions(W)
    Vu, _ = W.sub(0).collapse()

    X = ufl.SpatialCoordinate(mesh)
    t = args.amplitude * ufl.pi / 180.0 * ufl.tanh((X[2] - 5.0) / args.width)
    f0 = ufl.as_vector([ufl.cos(t), 0.0, -ufl.sin(t)])
    s0 = ufl.as_vector([0.0, 1.0, 0.0])
    n0 = ufl.cross(f0, s0)
    Q = ufl.as_matrix([[f0[i], s0[i], n0[i]] for i in range(3)])  # columns f s n

    I = ufl.Identity(3)
    F = ufl.variable(I + ufl.grad(u))
    J = ufl.det(F)
    E = 0.5 * (F.T * F - I)
    Ef = Q.T * E * Q
    k, a, b = PRESETS[args.preset]
    comps = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)]
    psi = sum(k[m] * Ef[i, j] ** 2 / (a[m] - Ef[i, j]) ** b[m] for m, (i, j) in enumerate(comps))
    P = ufl.diff(psi, F) - p * J * ufl.inv(F).T

    fdim = 2
    right = dolfinx.mesh.locate_entities_boundary(mesh, fdim, lambda x: np.isclose(x[0], 40.0))
    ft = dolfinx.mesh.meshtags(mesh, fdim, right, np.full(len(right), 1, dtype=np.int32))
    md = {"quadrature_degree": args.qdeg}
    dx = ufl.Measure("dx", domain=mesh, metadata=md)
    ds = ufl.Measure("ds", domain=mesh, subdomain_data=ft, metadata=md)
    traction = dolfinx.fem.Constant(mesh, dolfinx.default_scalar_type(0.0))  # MPa, dead, along x
    R = (ufl.inner(P, ufl.grad(v)) * dx - traction * v[0] * ds(1) - q * (J - 1.0) * dx)

    left = dolfinx.mesh.locate_entities_boundary(mesh, fdim, lambda x: np.isclose(x[0], 0.0))
    u0 = dolfinx.fem.Function(Vu)
    dofs = dolfinx.fem.locate_dofs_topological((W.sub(0), Vu), fdim, left)
    bcs = [dolfinx.fem.dirichletbc(u0, dofs, W.sub(0))]

    opts = {
        "snes_type": "newtonls",
        "snes_linesearch_type": "basic",
        "snes_rtol": 1e-10,
        "snes_atol": 1e-12,
        "snes_stol": 0.0,
        "snes_max_it": 40,
        "snes_divergence_tolerance": -1,
        "ksp_type": "preonly",
        "pc_type": "lu",
        "pc_factor_mat_solver_type": "mumps",
    }
    problem = dolfinx.fem.petsc.NonlinearProblem(
        R, w, bcs=bcs, petsc_options=opts, petsc_options_prefix="bipennate_")
    snes = problem.solver
    area = size[1] * size[2]
    newton_total = 0
    for s in range(1, args.steps + 1):
        traction.value = args.force / area * s / args.steps
        problem.solve()
        reason = snes.getConvergedReason()
        its = snes.getIterationNumber()
        newton_total += its
        print(f"step {s}/{args.steps} traction={float(traction.value):.6f} MPa newton={its} reason={reason}",
              flush=True)
        if reason <= 0:
            sys.exit(f"Newton failed at step {s} (reason {reason})")

    uh = w.sub(0).collapse()
    pt = np.array([[40.0, 5.0, 5.0]])
    tree = dolfinx.geometry.bb_tree(mesh, mesh.topology.dim)
    cand = dolfinx.geometry.compute_collisions_points(tree, pt)
    cells = dolfinx.geometry.compute_colliding_cells(mesh, cand, pt)
    val = np.asarray(uh.eval(pt, np.array([cells.links(0)[0]], dtype=np.int32))).reshape(-1)[:3]
    tip = pt[0] + val
    dofs_total = W.dofmap.index_map.size_global * W.dofmap.index_map_bs
    rss_mb = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    secs = time.perf_counter() - T_START
    print(f"mesh={args.mesh} dofs={dofs_total} newton_total={newton_total} "
          f"tip=({tip[0]:.10f},{tip[1]:.10f},{tip[2]:.10f}) seconds={secs:.2f} rss_mb={rss_mb:.0f}")


if __name__ == "__main__":
    main()
