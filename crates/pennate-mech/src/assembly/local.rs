//! Residual and tangent of one element at its Gauss points (local; no
//! sparse-matrix plumbing).
//!
//! Total Lagrangian, mixed u–p (Simo & Taylor 1991; Bonet & Wood, *Nonlinear
//! Continuum Mechanics for FEA*, ch. 6). With the Lagrangian
//! `Π = ∫ [W(E) − p (J − 1)] dV − Π_ext`, the second Piola–Kirchhoff stress is
//! `S = ∂W/∂E − p J C⁻¹` and the residuals are
//! `R_u = ∫ S : δE dV`, `R_p = −∫ ψ (J − 1) dV`. The consistent tangent adds
//! `∂(−p J C⁻¹)/∂E = p J (2 𝕀_{C⁻¹} − C⁻¹⊗C⁻¹)` to the material tangent and the
//! geometric term `∇N_a · S ∇N_b`. Everything is computed in the local fibre
//! frame (reference gradients were rotated by Qᵀ), so the law sees E in fibre axes.
//!
//! Voigt notation: stresses as tensor components [S11, S22, S33, S12, S13, S23],
//! strain variations as engineering components [δE11, δE22, δE33, 2δE12, 2δE13,
//! 2δE23]; the tangent entry D_IK is the tensor component ℂ_{ijkl}. With W given as
//! a function of the six independent components e, S = w ⊙ ∂W/∂e and
//! D = diag(w) ∂²W/∂e² diag(w), w = (1, 1, 1, ½, ½, ½).

use crate::active::{ActiveModel, FibreRate};
use crate::error::{GaussPointError, GaussPointLocation, PointFailure};
use crate::law::Law;
use crate::space::ElementSpace;

const W: [f64; 6] = [1.0, 1.0, 1.0, 0.5, 0.5, 0.5];
/// Voigt index pairs.
const VOIGT: [(usize, usize); 6] = [(0, 0), (1, 1), (2, 2), (0, 1), (0, 2), (1, 2)];

/// Material state handed to the element kernel.
#[derive(Clone, Copy, Debug)]
pub struct Constitutive<'a> {
    /// The strain-energy law.
    pub law: &'a dyn Law,
    /// Active tension model and its current activation factor.
    pub active: Option<(&'a ActiveModel, f64)>,
    /// `Some(κ)` for the penalty form (no pressure unknowns).
    pub penalty: Option<f64>,
    /// κ_s (MPa) of a volumetric penalty beside the pressure unknowns; 0 = none
    /// ([`crate::Solver::set_volumetric_stabilisation`]).
    pub stabilisation: f64,
    /// The previous state of a timed sequence, for a velocity-dependent
    /// active tension ([`ActiveModel::is_rate_dependent`]); `None` otherwise.
    pub rate: Option<PreviousState<'a>>,
}

/// The converged previous state of a timed sequence: each Gauss point's
/// previous fibre stretch is evaluated from it with the point's own
/// gradients, so no per-point history is stored.
#[derive(Clone, Copy, Debug)]
pub struct PreviousState<'a> {
    /// Nodal parameters of the previous geometry (as `x_global`).
    pub x: &'a [f64],
    /// Time from the previous state to the current one (s, > 0).
    pub time_step: f64,
}

/// The fibre stretch √C11 at a Gauss point of an element whose dof values
/// per component are `x` (fibre-frame gradients `dndx`).
pub(crate) fn fibre_stretch(dndx: &[[f64; 3]], x: &[Vec<f64>; 3]) -> f64 {
    let mut c11 = 0.0;
    for xc in x {
        let f0: f64 = dndx.iter().zip(xc).map(|(g, v)| v * g[0]).sum();
        c11 += f0 * f0;
    }
    c11.sqrt()
}

/// Local residual (length 3·nloc + np) and, optionally, the dense tangent
/// (row-major, size²). Local order: x-dofs, y-dofs, z-dofs, pressure.
#[derive(Clone, Debug, Default)]
pub struct LocalSystem {
    /// Residual, local order.
    pub residual: Vec<f64>,
    /// Dense tangent, row-major size × size (empty when not requested).
    pub tangent: Vec<f64>,
    /// 3·nloc + np.
    pub size: usize,
}

/// Quantities at one Gauss point of the current state.
#[derive(Clone, Copy, Debug)]
pub struct PointState {
    /// Deformation gradient in (global spatial) × (fibre-frame material) axes.
    pub f: [[f64; 3]; 3],
    /// Green strain in fibre axes, Voigt tensor components.
    pub e: [f64; 6],
    /// Second Piola–Kirchhoff stress in fibre axes (Voigt tensor components), with
    /// the pressure term.
    pub s: [f64; 6],
    /// J = det F.
    pub j: f64,
    /// Pressure (MPa): interpolated, or −κ(J − 1) in the penalty form.
    pub p: f64,
}

fn inverse_sym(c: &[[f64; 3]; 3], det: f64) -> [[f64; 3]; 3] {
    let inv = 1.0 / det;
    let mut r = [[0.0; 3]; 3];
    r[0][0] = (c[1][1] * c[2][2] - c[1][2] * c[2][1]) * inv;
    r[0][1] = (c[0][2] * c[2][1] - c[0][1] * c[2][2]) * inv;
    r[0][2] = (c[0][1] * c[1][2] - c[0][2] * c[1][1]) * inv;
    r[1][1] = (c[0][0] * c[2][2] - c[0][2] * c[2][0]) * inv;
    r[1][2] = (c[0][2] * c[1][0] - c[0][0] * c[1][2]) * inv;
    r[2][2] = (c[0][0] * c[1][1] - c[0][1] * c[1][0]) * inv;
    r[1][0] = r[0][1];
    r[2][0] = r[0][2];
    r[2][1] = r[1][2];
    r
}

fn det3(m: &[[f64; 3]; 3]) -> f64 {
    m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0])
}

/// Point state, material tangent D (Voigt, tensor components) and C⁻¹ (Voigt).
pub(crate) type PointResponse = (PointState, [[f64; 6]; 6], [f64; 6]);

/// Stress, tangent and kinematics at one Gauss point. `x[c][j]` are the element's
/// current dof values per component, `p` the interpolated pressure, `rate`
/// the point's previous fibre stretch and the time step (timed sequences).
pub(crate) fn point_response(
    dndx: &[[f64; 3]],
    x: &[Vec<f64>; 3],
    p_interp: f64,
    law: &Constitutive,
    rate: Option<FibreRate>,
    want_tangent: bool,
) -> Result<PointResponse, PointFailure> {
    let n = dndx.len();
    let mut f = [[0.0; 3]; 3];
    for c in 0..3 {
        let xc = &x[c];
        for j in 0..n {
            let g = dndx[j];
            let v = xc[j];
            f[c][0] += v * g[0];
            f[c][1] += v * g[1];
            f[c][2] += v * g[2];
        }
    }
    let j = det3(&f);
    if !j.is_finite() {
        return Err(PointFailure::NotFinite);
    }
    if j <= 0.0 {
        return Err(PointFailure::Inverted { jacobian: j });
    }
    let mut cm = [[0.0; 3]; 3];
    for a in 0..3 {
        for b in a..3 {
            let v = f[0][a] * f[0][b] + f[1][a] * f[1][b] + f[2][a] * f[2][b];
            cm[a][b] = v;
            cm[b][a] = v;
        }
    }
    let e: [f64; 6] = std::array::from_fn(|k| {
        let (a, b) = VOIGT[k];
        0.5 * (cm[a][b] - if a == b { 1.0 } else { 0.0 })
    });
    let mut dm = [[0.0; 6]; 6];
    let gradient = if want_tangent {
        let d = law.law.derivatives(&e).map_err(PointFailure::Pole)?;
        for a in 0..6 {
            for b in 0..6 {
                dm[a][b] = W[a] * d.hessian[a][b] * W[b];
            }
        }
        d.gradient
    } else {
        law.law.gradient(&e).map_err(PointFailure::Pole)?
    };
    let mut s: [f64; 6] = std::array::from_fn(|k| W[k] * gradient[k]);
    if let Some((act, level)) = law.active
        && level > 0.0
    {
        let lambda = cm[0][0].sqrt();
        let (t, dt) = act.tension_at_rate(lambda, level, rate);
        s[0] += t;
        dm[0][0] += dt / lambda;
    }
    let ci = inverse_sym(&cm, j * j);
    let civ: [f64; 6] = std::array::from_fn(|k| {
        let (a, b) = VOIGT[k];
        ci[a][b]
    });
    // the penalty form's pressure, or the mixed form's (optionally with the
    // stabilising penalty beside it); `kappa_t` is the penalty's stiffness
    let (p, kappa_t) = match law.penalty {
        Some(kappa) => (-kappa * (j - 1.0), kappa),
        None if law.stabilisation > 0.0 => {
            (p_interp - law.stabilisation * (j - 1.0), law.stabilisation)
        }
        None => (p_interp, 0.0),
    };
    let pj = p * j;
    for k in 0..6 {
        s[k] -= pj * civ[k];
    }
    if want_tangent {
        for a in 0..6 {
            let (i, jj) = VOIGT[a];
            for b in 0..6 {
                let (k, l) = VOIGT[b];
                let isym = 0.5 * (ci[i][k] * ci[jj][l] + ci[i][l] * ci[jj][k]);
                dm[a][b] += pj * (2.0 * isym - civ[a] * civ[b]);
                if kappa_t > 0.0 {
                    dm[a][b] += kappa_t * j * j * civ[a] * civ[b];
                }
            }
        }
    }
    if s.iter().any(|v| !v.is_finite()) {
        return Err(PointFailure::NotFinite);
    }
    Ok((PointState { f, e, s, j, p }, dm, civ))
}

/// Element residual and tangent at the current state.
///
/// Dispatches at run time to a copy compiled for AVX2+FMA when the processor has
/// them (the tangent loops are written structure-of-arrays so they vectorise).
pub fn element_system(
    el: &ElementSpace,
    element_id: u32,
    x_global: &[f64],
    p_global: &[f64],
    law: &Constitutive,
    want_tangent: bool,
    out: &mut LocalSystem,
) -> Result<(), GaussPointError> {
    #[cfg(target_arch = "x86_64")]
    {
        if std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
        {
            // SAFETY: the features were detected at run time.
            return unsafe {
                element_system_avx2(el, element_id, x_global, p_global, law, want_tangent, out)
            };
        }
    }
    element_system_impl(el, element_id, x_global, p_global, law, want_tangent, out)
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx2,fma")]
unsafe fn element_system_avx2(
    el: &ElementSpace,
    element_id: u32,
    x_global: &[f64],
    p_global: &[f64],
    law: &Constitutive,
    want_tangent: bool,
    out: &mut LocalSystem,
) -> Result<(), GaussPointError> {
    element_system_impl(el, element_id, x_global, p_global, law, want_tangent, out)
}

#[inline(always)]
fn element_system_impl(
    el: &ElementSpace,
    element_id: u32,
    x_global: &[f64],
    p_global: &[f64],
    law: &Constitutive,
    want_tangent: bool,
    out: &mut LocalSystem,
) -> Result<(), GaussPointError> {
    let n = el.nloc();
    let np = el.np();
    let nu = 3 * n;
    let size = nu + np;
    out.size = size;
    out.residual.clear();
    out.residual.resize(size, 0.0);
    if want_tangent {
        out.tangent.clear();
        out.tangent.resize(size * size, 0.0);
    }
    let x: [Vec<f64>; 3] =
        std::array::from_fn(|c| el.u_dofs[c].iter().map(|&d| x_global[d]).collect());
    let pl: Vec<f64> = el.p_dofs.iter().map(|&d| p_global[d]).collect();
    let previous = law.rate.map(|r| {
        let xp: [Vec<f64>; 3] =
            std::array::from_fn(|c| el.u_dofs[c].iter().map(|&d| r.x[d]).collect());
        (xp, r.time_step)
    });
    // structure of arrays: b[v][k], db[v][k] for Voigt index v and local dof k
    let mut b: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; nu]);
    let mut db: [Vec<f64>; 6] = std::array::from_fn(|_| vec![0.0; nu]);
    let mut cb = vec![0.0f64; nu];
    for (g, gp) in el.gauss.iter().enumerate() {
        let p_interp: f64 = gp.psi.iter().zip(&pl).map(|(a, b)| a * b).sum();
        let rate = previous.as_ref().map(|(xp, dt)| FibreRate {
            previous_stretch: fibre_stretch(&gp.dndx, xp),
            time_step: *dt,
        });
        let (st, dm, civ) = point_response(&gp.dndx, &x, p_interp, law, rate, want_tangent)
            .map_err(|failure| GaussPointError {
                at: GaussPointLocation {
                    element: element_id,
                    gauss_point: g as u32,
                    xi: gp.xi,
                    position: gp.position,
                },
                failure,
            })?;
        let w = gp.weight;
        add_point_residual(gp, &st, &civ, &mut b, &mut cb, &mut out.residual);
        if !want_tangent {
            continue;
        }
        add_material_tangent(&dm, w, &b, &mut db, &mut out.tangent, nu, size);
        add_geometric_tangent(gp, &st.s, w, &mut out.tangent, n, size);
        // pressure coupling K_up = −w ψ_m J C⁻¹·B_k
        for k in 0..nu {
            let row = &mut out.tangent[k * size + nu..(k + 1) * size];
            for m in 0..np {
                row[m] -= w * gp.psi[m] * cb[k];
            }
        }
    }
    if want_tangent {
        mirror_tangent(&mut out.tangent, nu, np, size);
    }
    Ok(())
}

/// One Gauss point's share of the residual, `R_u += w S : B`, `R_p −= w ψ (J − 1)`;
/// fills B (the strain–displacement rows, `b[v][k]`) and `cb[k] = J C⁻¹ : B_k`
/// for the tangent.
#[inline(always)]
fn add_point_residual(
    gp: &crate::space::GaussPoint,
    st: &PointState,
    civ: &[f64; 6],
    b: &mut [Vec<f64>; 6],
    cb: &mut [f64],
    residual: &mut [f64],
) {
    let n = gp.dndx.len();
    let nu = 3 * n;
    let w = gp.weight;
    let f = &st.f;
    for c in 0..3 {
        for jn in 0..n {
            let gr = gp.dndx[jn];
            let k = c * n + jn;
            let bv = [
                f[c][0] * gr[0],
                f[c][1] * gr[1],
                f[c][2] * gr[2],
                f[c][0] * gr[1] + f[c][1] * gr[0],
                f[c][0] * gr[2] + f[c][2] * gr[0],
                f[c][1] * gr[2] + f[c][2] * gr[1],
            ];
            let mut r = 0.0;
            let mut q = 0.0;
            for v in 0..6 {
                b[v][k] = bv[v];
                r += st.s[v] * bv[v];
                q += civ[v] * bv[v];
            }
            residual[k] += w * r;
            cb[k] = st.j * q;
        }
    }
    for m in 0..gp.psi.len() {
        residual[nu + m] -= w * gp.psi[m] * (st.j - 1.0);
    }
}

/// The material part `K[k][l] += B_kᵀ (w D B_l)` of the u–u block (upper
/// triangle l ≥ k), through `db = w D B`.
#[inline(always)]
fn add_material_tangent(
    dm: &[[f64; 6]; 6],
    w: f64,
    b: &[Vec<f64>; 6],
    db: &mut [Vec<f64>; 6],
    tangent: &mut [f64],
    nu: usize,
    size: usize,
) {
    // D·B, scaled by the weight
    for a in 0..6 {
        let row = dm[a].map(|v| v * w);
        let dba = &mut db[a];
        for k in 0..nu {
            dba[k] = row[0] * b[0][k]
                + row[1] * b[1][k]
                + row[2] * b[2][k]
                + row[3] * b[3][k]
                + row[4] * b[4][k]
                + row[5] * b[5][k];
        }
    }
    for k in 0..nu {
        let bk = [b[0][k], b[1][k], b[2][k], b[3][k], b[4][k], b[5][k]];
        let row = &mut tangent[k * size..k * size + nu];
        for l in k..nu {
            row[l] += bk[0] * db[0][l]
                + bk[1] * db[1][l]
                + bk[2] * db[2][l]
                + bk[3] * db[3][l]
                + bk[4] * db[4][l]
                + bk[5] * db[5][l];
        }
    }
}

/// The geometric stiffness δ_cd ∇N_j · S ∇N_l (the same block for each
/// component; upper triangle).
#[inline(always)]
fn add_geometric_tangent(
    gp: &crate::space::GaussPoint,
    s: &[f64; 6],
    w: f64,
    tangent: &mut [f64],
    n: usize,
    size: usize,
) {
    let sm = [[s[0], s[3], s[4]], [s[3], s[1], s[5]], [s[4], s[5], s[2]]];
    for jn in 0..n {
        let gj = gp.dndx[jn];
        let sg = [
            w * (sm[0][0] * gj[0] + sm[0][1] * gj[1] + sm[0][2] * gj[2]),
            w * (sm[1][0] * gj[0] + sm[1][1] * gj[1] + sm[1][2] * gj[2]),
            w * (sm[2][0] * gj[0] + sm[2][1] * gj[1] + sm[2][2] * gj[2]),
        ];
        for ln in jn..n {
            let gl = gp.dndx[ln];
            let v = sg[0] * gl[0] + sg[1] * gl[1] + sg[2] * gl[2];
            for c in 0..3 {
                tangent[(c * n + jn) * size + c * n + ln] += v;
            }
        }
    }
}

/// Mirrors the upper triangle of the u–u block and the u–p block.
#[inline(always)]
fn mirror_tangent(tangent: &mut [f64], nu: usize, np: usize, size: usize) {
    for k in 0..nu {
        for l in (k + 1)..nu {
            tangent[l * size + k] = tangent[k * size + l];
        }
        for m in 0..np {
            tangent[(nu + m) * size + k] = tangent[k * size + nu + m];
        }
    }
}
