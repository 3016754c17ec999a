//! Where the iterative path's convergence rate is lost on the bipennate block
//! (issue 17; docs/notes/iterative.md, third session): the displacement block
//! alone under the AMG V-cycle, and the pressure Schur approximation alone
//! with an exact displacement solve, at the stretched state of the issue's
//! block (pole-zero rabbit set, ±20° fibres, 4 N on x = 40) at three sizes.

use std::sync::Arc;

use pennate_mesh::generate::{BoxBasis, generate_box};

use super::augmented::Augmentation;
use super::tests::narrow;
use super::*;
use crate::law::PoleZero;
use crate::linear::{LinearSolver, LinearStrategy};
use crate::{
    Constraint, FibreSource, Incompressibility, Level, Load, Problem, Solver, SolverOptions, Target,
};

/// The bipennate block of benches/bipennate/block_16x4x4.toml at `counts`
/// Q2/Q1 elements: 40 × 10 × 10 mm, pole-zero (rabbit), x = 0 fixed, a dead
/// 4 N force along x over x = 40, fibres at 20°·tanh((Z − 5)/1.5) turned
/// right-handedly about +y from x, at every Gauss point.
pub(super) fn bipennate(counts: [usize; 3]) -> Solver {
    let g = generate_box([40.0, 10.0, 10.0], counts, BoxBasis::QuadraticLagrange);
    let faces = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let fibre = |x: [f64; 3]| {
        let t = (20.0 * ((x[2] - 5.0) / 1.5).tanh()).to_radians();
        ([t.cos(), 0.0, -t.sin()], [0.0, 1.0, 0.0])
    };
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: Arc::new(PoleZero::rabbit()),
        fibres: FibreSource::Function(Arc::new(fibre)),
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints: vec![Constraint {
            target: Target::Faces(faces("x0")),
            displacement: [Some(0.0); 3],
        }],
        loads: vec![Load::FaceForce {
            faces: faces("x1"),
            force: [4.0, 0.0, 0.0],
        }],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    Solver::new(problem).unwrap()
}

/// The block's tangent at its converged, loaded state (4 load steps, as the
/// problem file), a fixed right-hand side and the pressure flags.
pub(super) struct Stretched {
    pub s: Solver,
    pub values: Vec<f64>,
    pub b: Vec<f64>,
    pub is_pressure: Vec<bool>,
}

pub(super) fn stretched(counts: [usize; 3]) -> Stretched {
    let mut s = bipennate(counts);
    let opts = SolverOptions {
        load_steps: 4,
        ..Default::default()
    };
    let sol = s.solve(&opts).unwrap();
    let level = Level {
        load: 1.0,
        activation: 0.0,
    };
    let sys = s.assemble(&sol.x, &sol.p, level, true, true, None).unwrap();
    let n = s.pattern.n_free;
    let b = (0..n).map(|i| ((i as f64) * 0.731).sin()).collect();
    let is_pressure = crate::solver::pressure_flags(&s.pattern, s.spaces.n_u);
    Stretched {
        s,
        values: sys.values,
        b,
        is_pressure,
    }
}

pub(super) fn geometry(s: &Solver) -> DofGeometry {
    DofGeometry::new(
        &s.spaces.elements,
        &s.pattern.free,
        s.pattern.n_free,
        s.reference.values(),
    )
}

/// Preconditioned CG on the SPD-or-not `a` (V-cycle `m`) from zero to `tol`:
/// iterations, relative residual, and whether a direction of non-positive
/// curvature pᵀAp ≤ 0 was met (A indefinite along it).
fn pcg(
    a: &dyn Fn(&[f64]) -> Vec<f64>,
    m: &dyn Fn(&[f64]) -> Vec<f64>,
    b: &[f64],
    tol: f64,
    max: usize,
) -> (usize, f64, bool) {
    let dot = |x: &[f64], y: &[f64]| x.iter().zip(y).map(|(a, b)| a * b).sum::<f64>();
    let bn = dot(b, b).sqrt();
    let mut x = vec![0.0; b.len()];
    let mut r = b.to_vec();
    let mut z = m(&r);
    let mut p = z.clone();
    let mut rz = dot(&r, &z);
    let mut negative = false;
    for it in 1..=max {
        let ap = a(&p);
        let pap = dot(&p, &ap);
        negative |= pap <= 0.0;
        let alpha = rz / pap;
        x.iter_mut().zip(&p).for_each(|(xi, pi)| *xi += alpha * pi);
        r.iter_mut().zip(&ap).for_each(|(ri, a)| *ri -= alpha * a);
        let rel = dot(&r, &r).sqrt() / bn;
        if rel <= tol || !rel.is_finite() {
            return (it, rel, negative);
        }
        z = m(&r);
        let rz_new = dot(&r, &z);
        p.iter_mut()
            .zip(&z)
            .for_each(|(pi, zi)| *pi = zi + rz_new / rz * *pi);
        rz = rz_new;
    }
    (max, f64::NAN, negative)
}

/// FGMRES iterations (restart 40) to `tol` on the whole tangent with the
/// block preconditioner of [`IterativeSolver`] and `a_solve` for Â⁻¹.
fn block_fgmres(
    st: &Stretched,
    layout: &Layout,
    blocks: &Blocks,
    a_solve: &dyn Fn(&[f64]) -> Vec<f64>,
    tol: f64,
) -> (usize, f64) {
    let pattern = narrow(&st.s);
    let apply = |x: &[f64]| full_product(&pattern, &st.values, &layout.transpose, x);
    let mut precond = |v: &[f64]| -> Vec<f64> {
        let vp: Vec<f64> = layout.p_free.iter().map(|&f| v[f]).collect();
        let zp = blocks.schur_solve(&layout.mass, &vp);
        let kz = blocks.k_up.mul(&zp);
        let vu: Vec<f64> = layout
            .u_free
            .iter()
            .zip(&kz)
            .map(|(&f, k)| v[f] - k)
            .collect();
        let zu = a_solve(&vu);
        let mut z = vec![0.0; v.len()];
        layout.u_free.iter().zip(zu).for_each(|(&f, x)| z[f] = x);
        layout.p_free.iter().zip(zp).for_each(|(&f, x)| z[f] = x);
        z
    };
    let (_, its, rel) = fgmres(&apply, &mut precond, &st.b, tol, 40, 25);
    (its, rel)
}

/// An exact solve with the displacement block `a` (its symmetric part:
/// sparse LDLᵀ, LU where it is indefinite, then GMRES to 1e-12).
fn exact_displacement_solve(a: &Csr) -> impl Fn(&[f64]) -> Vec<f64> {
    let n = a.n_rows();
    // a CSR of a symmetric matrix is its CSC
    let pattern = SymbolicSparseColMat::new_checked(
        n,
        n,
        a.rp.clone(),
        None,
        a.ci.iter().map(|&c| c as usize).collect(),
    );
    let solver = std::sync::Mutex::new(LinearSolver::new(
        pattern,
        vec![false; n],
        LinearStrategy::LdltGmres,
    ));
    let values = a.v.clone();
    move |b: &[f64]| solver.lock().unwrap().solve(&values, b).unwrap()
}

/// One size's figures (rows of the notes' table).
#[derive(Debug)]
#[allow(dead_code)] // read through Debug in the printed table
struct Rate {
    unknowns: usize,
    /// Displacement block: PCG iterations to 1e-8 with the V-cycle, whether
    /// non-positive curvature was met, FGMRES iterations to 1e-8.
    a_pcg: (usize, bool),
    a_fgmres: usize,
    /// Whole tangent to 1e-10: with the AMG V-cycle, with an exact Â.
    full_amg: usize,
    full_exact_a: usize,
    /// Whole tangent to 1e-10 through [`IterativeSolver`] with the
    /// augmentation γ = 1, 10, 100 (iterations; the one at γ = 0 is the plain
    /// solver's).
    full_al: [(f64, usize); 4],
    /// Displacement block A_γ (γ = 10) alone: PCG to 1e-8 with its V-cycle.
    a_gamma_pcg: (usize, bool),
    symmetric: bool,
}

fn measure(counts: [usize; 3], options: AmgOptions) -> Rate {
    let st = stretched(counts);
    let pattern = narrow(&st.s);
    let layout = Layout::new(&pattern, &st.is_pressure, &geometry(&st.s)).unwrap();
    let mut blocks = Blocks::new(
        &pattern,
        &st.values,
        &layout,
        SchurApproximation::PressureMass,
        Reuse::Build,
    )
    .unwrap();
    let a = blocks.a.take().unwrap();
    let exact = exact_displacement_solve(&a);
    let amg = Amg::with_options(
        a.clone(),
        rigid_body_modes(&layout, &geometry(&st.s)),
        options,
    )
    .unwrap();
    let bu: Vec<f64> = layout.u_free.iter().map(|&f| st.b[f]).collect();
    let a_mul = |x: &[f64]| a.mul(x);
    let v = |x: &[f64]| amg.vcycle(x);
    let (a_pcg, _, negative) = pcg(&a_mul, &v, &bu, 1e-8, 2000);
    let mut vm = |x: &[f64]| amg.vcycle(x);
    let (_, a_fgmres, _) = fgmres(&a_mul, &mut vm, &bu, 1e-8, 40, 50);
    let (full_amg, _) = block_fgmres(&st, &layout, &blocks, &v, 1e-10);
    let (full_exact_a, _) = block_fgmres(&st, &layout, &blocks, &exact, 1e-10);
    let full_al = [0.0, 1.0, 10.0, 100.0].map(|gamma| {
        let mut it = IterativeSolver::new(IterativeOptions::default(), geometry(&st.s))
            .with_augmentation((gamma > 0.0).then_some(gamma))
            .with_amg_options(options);
        let its = it
            .solve(&pattern, &st.values, &st.b, &st.is_pressure, 1e-12)
            .map_or(usize::MAX, |(_, stats)| stats.gmres_iterations);
        (gamma, its)
    });
    let al = Augmentation::new(10.0, &pattern, &st.values, &layout, &blocks);
    let a_gamma = al.augment_block(&a, &blocks.k_up);
    let amg_gamma = Amg::with_options(
        a_gamma.clone(),
        rigid_body_modes(&layout, &geometry(&st.s)),
        options,
    )
    .unwrap();
    let ag_mul = |x: &[f64]| a_gamma.mul(x);
    let vg = |x: &[f64]| amg_gamma.vcycle(x);
    let (ag_its, _, ag_negative) = pcg(&ag_mul, &vg, &bu, 1e-8, 2000);
    Rate {
        unknowns: st.s.pattern.n_free,
        a_pcg: (a_pcg, negative),
        a_fgmres,
        full_amg,
        full_exact_a,
        full_al,
        a_gamma_pcg: (ag_its, ag_negative),
        symmetric: blocks.symmetric,
    }
}

/// The study (three sizes; its figures are in docs/notes/iterative.md,
/// third session: `cargo test -p pennate-mech --lib rate -- --ignored
/// --nocapture`), and its finding checked: on the stretched bipennate
/// tangent the augmentation γ = 1 needs at least a third fewer FGMRES
/// iterations than the plain system (measured 2.3–2.7× fewer). The AMG
/// levers (strength θ, Chebyshev degree) were studied by hand with
/// [`measure`]'s `options`; only θ = 0 was run (worse at every size).
#[test]
#[ignore = "a study of minutes (three bipennate sizes); .ci/run runs it"]
fn where_the_rate_is_lost_on_the_bipennate_block() {
    for counts in [[12usize, 3, 3], [16, 4, 4], [20, 5, 5]] {
        let r = measure(counts, AmgOptions::default());
        eprintln!("{counts:?} {r:?}");
        let (plain, augmented) = (r.full_al[0], r.full_al[1]);
        assert_eq!((plain.0, augmented.0), (0.0, 1.0));
        assert!(
            // usize::MAX marks a solve that failed: compared as f64, no overflow
            (augmented.1 as f64) < (plain.1 as f64) * 2.0 / 3.0,
            "{counts:?}: γ = 1 took {} iterations against {} without",
            augmented.1,
            plain.1
        );
    }
}
