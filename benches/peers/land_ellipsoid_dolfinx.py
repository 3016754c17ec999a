#!/usr/bin/env python3
"""Peer run for Land et al. (2015) benchmark problems 2 and 3 (truncated thick
ellipsoid, incompressible Guccione, follower endocardial pressure, problem 3 with
constant active tension along the fibres), solved with FEniCSx / DOLFINx 0.11.

An outside reference only, never a pennate dependency. It prints the deformed
z of the endocardial apex (0,0,-17) and the epicardial apex (0,0,-20) in mm.

Mesh: structured in (theta, nu, t): NTH x NNU x NT "cubes" in index space, each
split into 6 Kuhn tetrahedra (diagonal along +i+j+k, so the split is conforming,
also across the periodic seam in theta). All theta nodes of the apex ring (nu =
-pi) are merged into one node per transmural level; the tets that collapse there
are dropped (each apex cube becomes a wedge of 3 tets). Node positions use
nu(s, t) = -pi + s (nu_base(t) + pi), s = j/NNU, so the base is the plane z = 5.
With --geom-degree 2 (default) the edge midpoints are placed on the exact
parametric surface (curved P2 geometry). Unknowns: Taylor-Hood P_k / P_(k-1)
(k = --degree, default 2) in mixed (u, p) form, W = Psi(E) - p (J - 1).

Units: mm, MPa, N. Run (the venv needs its own lib dir on LD_LIBRARY_PATH for
libmpi; the script tries to preload it too):

    LD_LIBRARY_PATH=~/.cache/pennate-peers/fenicsx/lib \
    ~/.cache/pennate-peers/fenicsx/bin/python benches/peers/land_ellipsoid_dolfinx.py \
        --problem 3 --mesh 8x6x2 [--steps 10] [--degree 2] [--geom-degree 2] \
        [--qdeg 4] [--fibre-space quad|P1|P2] [--isochoric] [--monitor]

--isochoric puts E_bar = (J^(-2/3) C - I)/2 into the Guccione energy (identical
when J = 1 pointwise, but not for the discrete P2/P1 solution). Problem 2 needs it:
with plain W(E) - p (J - 1) load control stalls at 28-33 % (8x6x2) / 28 % (16x12x4)
load, where the endocardium next to the base is compressed to a principal stretch
of about 0.25, so the tangent becomes singular there; with --isochoric it reaches
100 % in 6-10 steps. Each step starts from a linear extrapolation of the last two
solutions (--no-predictor to switch off); failed steps are halved.

Last line printed: `problem=… mesh=… cells=… dofs=… steps_done=… newton_total=…
apex_endo_z=… apex_epi_z=… seconds=…`.
"""

import argparse
import ctypes
import os
import sys
import time

T_START = time.perf_counter()

_VENV_LIB = os.path.join(sys.prefix, "lib", "libmpi.so.12")
if os.path.exists(_VENV_LIB):
    try:
        ctypes.CDLL(_VENV_LIB, mode=ctypes.RTLD_GLOBAL)
    except OSError:
        pass

import numpy as np  # noqa: E402
from mpi4py import MPI  # noqa: E402
from petsc4py import PETSc  # noqa: E402

import basix  # noqa: E402
import basix.ufl  # noqa: E402
import dolfinx  # noqa: E402
import dolfinx.fem.petsc  # noqa: E402
import ufl  # noqa: E402
from dolfinx import fem, mesh as dmesh  # noqa: E402

# ----------------------------------------------------------------------------
# geometry


def radii(t):
    return 7.0 + 3.0 * t, 17.0 + 3.0 * t


def nu_base(t):
    _, rl = radii(t)
    return -np.arccos(5.0 / rl)


def param_to_x(th, s, t):
    rs, rl = radii(t)
    nu = -np.pi + s * (nu_base(t) + np.pi)
    return np.stack(
        [rs * np.sin(nu) * np.cos(th), rs * np.sin(nu) * np.sin(th), rl * np.cos(nu)], axis=-1
    )


def build_mesh(nth, nnu, nt, geom_degree):
    """Structured Kuhn tet mesh of the truncated ellipsoid (see module docstring)."""
    # vertex ids: apex nodes (j = 0) first, one per k; then (i, j>=1, k)
    def vid(i, j, k):
        if j == 0:
            return k
        return (nt + 1) + ((j - 1) * nth + (i % nth)) * (nt + 1) + k

    nv = (nt + 1) + nnu * nth * (nt + 1)
    par = np.zeros((nv, 3))  # (theta, s, t)
    is_apex = np.zeros(nv, dtype=bool)
    for k in range(nt + 1):
        par[vid(0, 0, k)] = (0.0, 0.0, k / nt)
        is_apex[vid(0, 0, k)] = True
    for j in range(1, nnu + 1):
        for i in range(nth):
            for k in range(nt + 1):
                par[vid(i, j, k)] = (2 * np.pi * i / nth, j / nnu, k / nt)

    perms = [(0, 1, 2), (0, 2, 1), (1, 0, 2), (1, 2, 0), (2, 0, 1), (2, 1, 0)]
    tets = []
    for i in range(nth):
        for j in range(nnu):
            for k in range(nt):
                for p in perms:
                    c = [0, 0, 0]
                    ids = [vid(i, j, k)]
                    for ax in p:
                        c[ax] += 1
                        ids.append(vid(i + c[0], j + c[1], k + c[2]))
                    if len(set(ids)) == 4:
                        tets.append(ids)
    tets = np.array(tets, dtype=np.int64)

    xv = param_to_x(par[:, 0], par[:, 1], par[:, 2])
    if geom_degree == 1:
        return tets, xv

    # P2 geometry: one node per edge, placed at the parametric midpoint
    edges_ref = basix.topology(basix.CellType.tetrahedron)[1]
    edge_id = {}
    mid_par = []
    cells = np.zeros((tets.shape[0], 10), dtype=np.int64)
    cells[:, :4] = tets
    for c, tet in enumerate(tets):
        for e, (a, b) in enumerate(edges_ref):
            va, vb = int(tet[a]), int(tet[b])
            key = (min(va, vb), max(va, vb))
            if key not in edge_id:
                pa, pb = par[va].copy(), par[vb].copy()
                if is_apex[va] and not is_apex[vb]:
                    pa[0] = pb[0]
                elif is_apex[vb] and not is_apex[va]:
                    pb[0] = pa[0]
                elif abs(pa[0] - pb[0]) > np.pi:  # periodic seam
                    if pa[0] < pb[0]:
                        pa[0] += 2 * np.pi
                    else:
                        pb[0] += 2 * np.pi
                edge_id[key] = nv + len(mid_par)
                mid_par.append(0.5 * (pa + pb))
            cells[c, 4 + e] = edge_id[key]
    mid_par = np.array(mid_par)
    xm = param_to_x(mid_par[:, 0], mid_par[:, 1], mid_par[:, 2])
    return cells, np.vstack([xv, xm])


# ----------------------------------------------------------------------------
# fibres


def transmural(x):
    """t of points x (shape (3, N)): the root of rho^2/rs(t)^2 + z^2/rl(t)^2 = 1."""
    rho = np.hypot(x[0], x[1])
    z = x[2]
    lo = np.full(rho.shape, -0.5)
    hi = np.full(rho.shape, 1.5)
    for _ in range(60):
        mid = 0.5 * (lo + hi)
        rs, rl = radii(mid)
        g = (rho / rs) ** 2 + (z / rl) ** 2 - 1.0  # decreasing in t
        lo = np.where(g > 0, mid, lo)
        hi = np.where(g > 0, hi, mid)
    return 0.5 * (lo + hi)


def fibre_field(x):
    """Land et al. 2015 problem 3: f = cos(a) e_c + sin(a) e_l, a = 90 - 180 t deg.

    The frame is taken at the point itself (issue 11): e_c = (-y, x, 0)/rho
    circumferential, e_l the apex-to-base tangent of the meridian of the
    surface of constant t through the point, proportional to
    -(rs z / rl) e_rho + (rl rho / rs) e_z, which is orthogonal to the wall
    normal (rho/rs^2) e_rho + (z/rl^2) e_z. (The earlier version took
    d/dnu of the parametrisation at the point's own azimuth; with nu < 0 that
    is the tangent of the opposite point, leaning out of the wall.)
    """
    t = transmural(x)
    rs, rl = radii(t)
    rho = np.hypot(x[0], x[1])
    safe = np.maximum(rho, 1e-12)
    e_rho = np.stack([x[0] / safe, x[1] / safe, np.zeros_like(rho)])
    e_c = np.stack([-x[1] / safe, x[0] / safe, np.zeros_like(rho)])
    e_z = np.stack([np.zeros_like(rho), np.zeros_like(rho), np.ones_like(rho)])
    e_l = -(rs * x[2] / rl) * e_rho + (rl * rho / rs) * e_z
    e_l /= np.maximum(np.linalg.norm(e_l, axis=0), 1e-300)
    alpha = np.pi / 2 - np.pi * np.clip(t, 0.0, 1.0)
    f = np.cos(alpha) * e_c + np.sin(alpha) * e_l
    # on the axis (the apex) the frame is undefined: any tangent direction
    axis = rho < 1e-12
    f[:, axis] = np.array([[0.0], [1.0], [0.0]])
    return f / np.linalg.norm(f, axis=0)


# ----------------------------------------------------------------------------


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--problem", type=int, choices=(2, 3), default=3)
    ap.add_argument("--mesh", default="8x6x2", help="NTHxNNUxNT cubes in (theta, nu, t)")
    ap.add_argument("--steps", type=int, default=10, help="initial number of equal load steps")
    ap.add_argument("--degree", type=int, default=2, help="displacement degree k (pressure k-1)")
    ap.add_argument("--geom-degree", type=int, default=2, choices=(1, 2))
    ap.add_argument("--qdeg", type=int, default=4, help="quadrature degree of the volume terms")
    ap.add_argument("--fibre-space", default="quad", choices=("quad", "P1", "P2"),
                    help="fibres at quadrature points (exact) or interpolated and normalised")
    ap.add_argument("--p-endo", type=float, default=None, help="override endocardial pressure (MPa)")
    ap.add_argument("--ta", type=float, default=None, help="override active tension T_a (MPa)")
    ap.add_argument("--isochoric", action="store_true",
                    help="use E_bar = (J^(-2/3) C - I)/2 in the Guccione energy (same at J = 1)")
    ap.add_argument("--no-predictor", dest="predictor", action="store_false",
                    help="start each step from the last solution instead of extrapolating")
    ap.add_argument("--monitor", action="store_true", help="print the SNES residual history")
    ap.add_argument("--max-cuts", type=int, default=8, help="step halvings allowed per step")
    ap.add_argument("--min-step", type=float, default=1e-4, help="give up below this load step")
    ap.add_argument("--linesearch", default="none", help="SNES line search (none, bt, ...)")
    ap.add_argument("--active-from-start", action="store_true",
                    help="full active tension from the first load step (default: ramped with the pressure)")
    args = ap.parse_args()

    nth, nnu, nt = (int(v) for v in args.mesh.lower().split("x"))
    cells, x = build_mesh(nth, nnu, nt, args.geom_degree)
    comm = MPI.COMM_WORLD
    coord_el = basix.ufl.element("Lagrange", "tetrahedron", args.geom_degree, shape=(3,))
    if comm.rank != 0:
        cells, x = np.empty((0, cells.shape[1]), dtype=np.int64), np.empty((0, 3))
    domain = dmesh.create_mesh(comm, cells, ufl.Mesh(coord_el), x)
    tdim = domain.topology.dim
    domain.topology.create_connectivity(tdim - 1, tdim)

    # material / load
    if args.problem == 2:
        Cmat, bf, bt, bfs, p_endo, Ta = 0.010, 1.0, 1.0, 1.0, 0.010, 0.0
    else:
        Cmat, bf, bt, bfs, p_endo, Ta = 0.002, 8.0, 2.0, 4.0, 0.015, 0.060
    if args.p_endo is not None:
        p_endo = args.p_endo
    if args.ta is not None:
        Ta = args.ta

    # spaces
    k = args.degree
    Pu = basix.ufl.element("Lagrange", "tetrahedron", k, shape=(3,))
    Pp = basix.ufl.element("Lagrange", "tetrahedron", k - 1)
    W = fem.functionspace(domain, basix.ufl.mixed_element([Pu, Pp]))
    V, _ = W.sub(0).collapse()
    w = fem.Function(W)
    u, p = ufl.split(w)
    wt = ufl.TestFunction(W)
    dw = ufl.TrialFunction(W)

    # boundaries
    def on_base(xx):
        return np.isclose(xx[2], 5.0, atol=1e-8)

    def on_endo(xx):
        return np.abs((xx[0] ** 2 + xx[1] ** 2) / 49.0 + xx[2] ** 2 / 289.0 - 1.0) < 1e-8

    base_f = dmesh.locate_entities_boundary(domain, tdim - 1, on_base)
    endo_f = dmesh.locate_entities_boundary(domain, tdim - 1, on_endo)
    ft_idx = np.concatenate([base_f, endo_f])
    ft_val = np.concatenate([np.full(len(base_f), 1, np.int32), np.full(len(endo_f), 2, np.int32)])
    order = np.argsort(ft_idx)
    ft = dmesh.meshtags(domain, tdim - 1, ft_idx[order], ft_val[order])
    base_dofs = fem.locate_dofs_topological((W.sub(0), V), tdim - 1, base_f)
    u0 = fem.Function(V)
    bcs = [fem.dirichletbc(u0, base_dofs, W.sub(0))]

    md = {"quadrature_degree": args.qdeg}
    dx = ufl.Measure("dx", domain=domain, metadata=md)
    ds = ufl.Measure("ds", domain=domain, subdomain_data=ft, metadata={"quadrature_degree": args.qdeg})

    load = fem.Constant(domain, PETSc.ScalarType(0.0))
    Id = ufl.Identity(3)
    F = Id + ufl.grad(u)
    J = ufl.det(F)
    E = 0.5 * (F.T * F - Id)
    E_act = E  # active term always S_a = T_a f0 (x) f0
    if args.isochoric:
        E = 0.5 * (J ** (-2.0 / 3.0) * F.T * F - Id)

    if args.problem == 2:
        Q = ufl.inner(E, E)  # bf = bt = bfs = 1
        active = 0
    else:
        if args.fibre_space == "quad":
            Qe = basix.ufl.quadrature_element("tetrahedron", value_shape=(3,), degree=args.qdeg)
            Fq = fem.functionspace(domain, Qe)
            f_h = fem.Function(Fq)
            f_h.interpolate(fibre_field)
            f0 = f_h
        else:
            deg = int(args.fibre_space[1])
            Fv = fem.functionspace(domain, ("Lagrange", deg, (3,)))
            f_h = fem.Function(Fv)
            f_h.interpolate(fibre_field)
            f0 = f_h / ufl.sqrt(ufl.dot(f_h, f_h))
        Ef = E * f0
        E11 = ufl.dot(f0, Ef)
        Efs2 = ufl.dot(Ef, Ef) - E11 ** 2  # E12^2 + E13^2
        Ecross = ufl.inner(E, E) - 2 * ufl.dot(Ef, Ef) + E11 ** 2  # E22^2+E33^2+2E23^2
        Q = bf * E11 ** 2 + bt * Ecross + 2 * bfs * Efs2
        ramp = 1.0 if args.active_from_start else load
        active = ramp * Ta * ufl.dot(f0, E_act * f0)  # d/dE -> Ta f0 (x) f0

    psi = 0.5 * Cmat * (ufl.exp(Q) - 1) - p * (J - 1) + active
    N = ufl.FacetNormal(domain)
    v = ufl.split(wt)[0]
    R = ufl.derivative(psi * dx, w, wt) + load * p_endo * J * ufl.dot(ufl.inv(F).T * N, v) * ds(2)
    Jac = ufl.derivative(R, w, dw)

    opts = {
        "snes_type": "newtonls",
        "snes_linesearch_type": args.linesearch,
        "snes_atol": 1e-10,
        "snes_rtol": 1e-9,
        "snes_stol": 0.0,
        "snes_max_it": 25,
        "snes_divergence_tolerance": 1e8,
        "ksp_type": "preonly",
        "pc_type": "lu",
        "pc_factor_mat_solver_type": "mumps",
        "mat_mumps_icntl_14": 200,
    }
    if args.monitor:
        opts["snes_monitor"] = None
    problem = dolfinx.fem.petsc.NonlinearProblem(
        R, w, bcs=bcs, J=Jac, petsc_options_prefix="land_", petsc_options=opts
    )
    snes = problem.solver

    # apex dofs
    Vz, z_to_W = W.sub(0).sub(2).collapse()
    if isinstance(z_to_W, (list, tuple)):  # 0.11 returns a list of one array
        z_to_W = np.concatenate([np.asarray(a) for a in z_to_W])
    Vx = Vz.tabulate_dof_coordinates()

    def apex_z(z0):
        hits = np.where(np.linalg.norm(Vx - np.array([0.0, 0.0, z0]), axis=1) < 1e-9)[0]
        if len(hits) != 1:
            return float("nan")
        return z0 + float(w.x.array[z_to_W[hits[0]]])

    ndofs = W.dofmap.index_map.size_global * W.dofmap.index_map_bs
    vol = comm.allreduce(fem.assemble_scalar(fem.form(1.0 * dx)), op=MPI.SUM)
    print(f"mesh {args.mesh}: {cells.shape[0]} tets, geometry P{args.geom_degree}, "
          f"P{k}/P{k-1}, dofs={ndofs}, base facets={len(base_f)}, endo facets={len(endo_f)}, "
          f"wall volume={vol:.3f} mm^3",
          flush=True)

    lam, dlam = 0.0, 1.0 / args.steps
    newton_total, steps_done = 0, 0
    w_old = w.x.array.copy()
    hist = [(0.0, w.x.array.copy())]
    cuts = 0
    while lam < 1.0 - 1e-12:
        trial = min(1.0, lam + dlam)
        load.value = trial
        w_old[:] = w.x.array
        if args.predictor and len(hist) >= 2:  # linear extrapolation in the load
            (l0, w0), (l1, w1) = hist[-2], hist[-1]
            w.x.array[:] = w1 + (trial - l1) / (l1 - l0) * (w1 - w0)
            w.x.scatter_forward()
        ts = time.perf_counter()
        try:
            problem.solve()
            reason = snes.getConvergedReason()
        except Exception as exc:  # noqa: BLE001
            print(f"  solve raised {exc!r}")
            reason = -100
        its = snes.getIterationNumber()
        newton_total += its
        ok = reason > 0 and np.all(np.isfinite(w.x.array))
        if ok:
            lam = trial
            hist = (hist + [(lam, w.x.array.copy())])[-2:]
            steps_done += 1
            cuts = 0
            print(f"step {steps_done:3d} load={lam:.5f} newton={its:2d} reason={reason} "
                  f"|F|={snes.getFunctionNorm():.2e} endo_z={apex_z(-17.0):.5f} "
                  f"epi_z={apex_z(-20.0):.5f} ({time.perf_counter() - ts:.1f}s)", flush=True)
            if dlam < 1.0 / args.steps:
                dlam = min(1.0 / args.steps, dlam * 1.5)
        else:
            w.x.array[:] = w_old
            w.x.scatter_forward()
            cuts += 1
            print(f"  fail at load={trial:.5f} (reason={reason}, its={its}); halving step", flush=True)
            dlam *= 0.5
            if cuts > args.max_cuts or dlam < args.min_step:
                print(f"giving up at load={lam:.5f} (step would be {dlam:.2e})")
                break

    print(f"problem={args.problem} mesh={args.mesh} cells={cells.shape[0]} dofs={ndofs} "
          f"load={lam:.5f} steps_done={steps_done} newton_total={newton_total} "
          f"apex_endo_z={apex_z(-17.0):.5f} apex_epi_z={apex_z(-20.0):.5f} "
          f"seconds={time.perf_counter() - T_START:.1f}", flush=True)


if __name__ == "__main__":
    main()
