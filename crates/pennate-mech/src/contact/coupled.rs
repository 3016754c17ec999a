//! Contact between two deformable bodies of one mesh ([`BodyPair`]): slave
//! face Gauss points of one body against the boundary faces of another, both
//! moving. The master's current surface (faces' expansions at the state x and
//! their face tree, [`MeshSurface`]) is rebuilt at every evaluation, so the
//! search is redone at every Newton iteration.
//!
//! Gauss-point-to-segment (Laursen 2002 §5.4; Wriggers 2006 §9.1): at a slave
//! point x_s with closest master point y(ξ̄) = Σ_J N_J(ξ̄) x_J, tangents a_α,
//! metric m_αβ, curvature b_αβ, unit normal n (out of the master, towards the
//! slave), the gap g = (x_s − y)·n has the variation δg = δu·n with
//! δu = δx_s − Σ_J N_J(ξ̄) δx_J (ξ̄ moves, but x_s − y ⟂ a_α), and its
//! linearisation, with δa_α = Σ_J N_J,α(ξ̄) δx_J,
//!
//! Δδg = −(n·δa_β) Δξ^β − m^{αβ} (δu·a_β) (n·Δa_α + b_αγ Δξ^γ),
//! A Δξ = [Δu·a_α + g n·Δa_α]_α,  A = m − g b,
//!
//! from the closest-point condition (x_s − y)·a_α = 0 and the derivative of
//! the unit normal, Δn = −m^{αβ} a_β (n·Δa_α + b_αγ Δξ^γ). With a rigid
//! master (δa = 0) it is the Hessian of [`super::mesh_master`]. The residual
//! and tangent are those of the rigid pairs with ∂g over both bodies' dofs:
//! `R = −w p_N ∂g`, `K = w (ε ∂g ∂gᵀ − p_N ∂²g)` — entries that couple a slave
//! element with a master element, outside the element pattern.
//!
//! The pattern reserves only the (slave element, master element) blocks
//! whose faces lie within the pair's reach ([`BodyPair::reach`]) in the
//! reference state, found through the face-box tree (n log n), so a pair
//! that is never in contact adds no nonzeros. Should a pressed point's
//! closest master face leave the reserved blocks during the solve, the
//! tangent entries it would need are not scattered, the element pair is
//! recorded ([`CoupledForms::take_escapes`]) and the solver reserves it,
//! rebuilds the pattern (a new symbolic analysis) and repeats the increment
//! (`contact/solve.rs`).

use std::sync::{Arc, Mutex};

use pennate_math::vec3::{cross, dot, norm, sub};
use pennate_mesh::{FaceProjector, FaceRef, Field};

use super::box_tree::{Aabb, BoxTree};
use super::forms::face_point;
use super::mesh_master::{MeshSurface, bernstein_box};
use super::{ContactMethod, ContactReport};
use crate::assembly::{Assembled, CONSTRAINED, Pattern};
use crate::error::MechError;
use crate::loads::{FaceGauss, FaceSpace};
use crate::space::{ElementSpace, Spaces, dof_basis};

/// A contact pair between two deformable bodies of the mesh: slave faces of
/// one body pressed against master faces of another.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyPair {
    /// Name (for messages and results).
    pub name: String,
    /// Name of the slave body (for messages).
    pub slave_body: String,
    /// Name of the master body (for messages).
    pub master_body: String,
    /// Slave faces (boundary faces of the slave body).
    pub slave: Vec<FaceRef>,
    /// Master faces (boundary faces of the master body).
    pub master: Vec<FaceRef>,
    /// Penalty ε (MPa/mm).
    pub penalty: f64,
    /// Penalty or augmented Lagrangian.
    pub method: ContactMethod,
    /// Gap tolerance (mm), as for [`super::ContactPair::tolerance`].
    pub tolerance: f64,
    /// Gauss points per direction on each slave face (default: as many as
    /// the element's volume rule has).
    pub quadrature: Option<usize>,
    /// Reach (mm): a slave and a master element are coupled in the sparsity
    /// pattern when the boxes of their pair faces lie within this distance
    /// of each other in the reference state. Default (`None`): the largest
    /// diagonal of the pair's reference face boxes (one element size). A
    /// contact that slides farther is still solved: the pattern is then
    /// rebuilt (see the module doc), at the cost of a symbolic analysis and
    /// a repeated increment; raise the reach to avoid that.
    pub reach: Option<f64>,
}

impl BodyPair {
    /// The second pass of a two-pass contact: the same interface with the
    /// roles swapped (named `NAME/reverse`). One pass with the finer side as
    /// slave passes the non-matching patch test; with the coarser side as
    /// slave it does not (the master nodes between slave points are free to
    /// move), and the two passes together pass it whichever side is finer
    /// (`tests/contact_bodies.rs`).
    pub fn reversed(&self) -> BodyPair {
        BodyPair {
            name: format!("{}/reverse", self.name),
            slave_body: self.master_body.clone(),
            master_body: self.slave_body.clone(),
            slave: self.master.clone(),
            master: self.slave.clone(),
            ..self.clone()
        }
    }
}

/// The (slave element, master element) pairs whose faces' reference boxes
/// lie within `reach` mm (`None`: the largest face box diagonal), sorted,
/// and the reach used. One tree query per slave face over the master face
/// boxes ([`BoxTree::within`]): O(n log n + pairs found).
fn reserved_couplings(
    reference: &Field,
    spec: &BodyPair,
) -> Result<(f64, Vec<(usize, usize)>), MechError> {
    let boxes = |faces: &[FaceRef]| -> Vec<(usize, Aabb)> {
        let projector = FaceProjector::new(reference, faces);
        (0..projector.faces().len())
            .map(|k| {
                let b = bernstein_box(projector.face_poly(k));
                (projector.faces()[k].element, b)
            })
            .collect()
    };
    let (slave, master) = (boxes(&spec.slave), boxes(&spec.master));
    let diagonal = |(lo, hi): &Aabb| norm(sub(*hi, *lo));
    let reach = match spec.reach {
        Some(r) => r,
        None => slave
            .iter()
            .chain(&master)
            .map(|(_, b)| diagonal(b))
            .fold(0.0, f64::max),
    };
    if !(reach.is_finite() && reach >= 0.0) {
        return Err(MechError::Setup(format!(
            "contact pair '{}': reach = {reach} must be finite and ≥ 0 (mm)",
            spec.name
        )));
    }
    let tree = BoxTree::new(master.iter().map(|(_, b)| *b).collect());
    let mut pairs: Vec<(usize, usize)> = slave
        .iter()
        .flat_map(|(e, b)| tree.within(b, reach).into_iter().map(|k| (*e, master[k].0)))
        .collect();
    pairs.sort_unstable();
    pairs.dedup();
    Ok((reach, pairs))
}

/// Element pairs a pressed point needed outside the reserved pattern
/// (recorded during a tangent assembly, which holds the forms shared).
#[derive(Debug, Default)]
struct Escapes(Mutex<Vec<(usize, usize)>>);

impl Clone for Escapes {
    fn clone(&self) -> Escapes {
        Escapes(Mutex::new(self.lock().clone()))
    }
}

impl Escapes {
    fn lock(&self) -> std::sync::MutexGuard<'_, Vec<(usize, usize)>> {
        // a panic elsewhere cannot leave the list inconsistent: take it
        self.0.lock().unwrap_or_else(|e| e.into_inner())
    }
}

/// One body pair's slave quadrature, multipliers and master data.
#[derive(Clone, Debug)]
pub(crate) struct CoupledForms {
    pub(crate) spec: BodyPair,
    reference: Arc<Field>,
    faces: Vec<FaceSpace>,
    offsets: Vec<usize>,
    pub(crate) multipliers: Vec<f64>,
    /// Outward sign of each master face (from the reference state).
    orientation: Vec<f64>,
    /// The reach used (mm; [`BodyPair::reach`] or its default).
    pub(crate) reach: f64,
    /// The (slave element, master element) blocks the pattern holds, sorted.
    reserved: Vec<(usize, usize)>,
    escapes: Escapes,
}

/// One dof's part in δu and δa_α at a contact point: global unknown,
/// component, φ (δu coefficient), ψ_α (δa_α coefficients).
struct DofTerm {
    unknown: usize,
    c: usize,
    phi: f64,
    psi: [f64; 2],
}

/// The kinematics of one slave point against the current master.
struct PointState {
    gap: f64,
    normal: [f64; 3],
    position: [f64; 3],
    master_face: usize,
    xi: [f64; 3],
    a: [[f64; 3]; 2],
    m_inv: [[f64; 2]; 2],
    b: [[f64; 2]; 2],
    a_inv: [[f64; 2]; 2],
}

fn inv2(q: [[f64; 2]; 2]) -> [[f64; 2]; 2] {
    let det = q[0][0] * q[1][1] - q[0][1] * q[1][0];
    [
        [q[1][1] / det, -q[0][1] / det],
        [-q[1][0] / det, q[0][0] / det],
    ]
}

impl CoupledForms {
    /// The pair's forms (the caller has validated it).
    pub(crate) fn new(
        reference: &Field,
        spaces: &Spaces,
        spec: BodyPair,
        orientation: Vec<f64>,
    ) -> Result<CoupledForms, MechError> {
        let mut faces = Vec::with_capacity(spec.slave.len());
        let mut offsets = Vec::with_capacity(spec.slave.len());
        let mut n = 0;
        for f in &spec.slave {
            let el = &spaces.elements[f.element];
            let order = spec
                .quadrature
                .unwrap_or_else(|| (el.gauss.len() as f64).cbrt().round() as usize);
            let fs = FaceSpace::new(reference, el, *f, order)?;
            offsets.push(n);
            n += fs.gauss.len();
            faces.push(fs);
        }
        let (reach, reserved) = reserved_couplings(reference, &spec)?;
        Ok(CoupledForms {
            spec,
            reference: Arc::new(reference.clone()),
            faces,
            offsets,
            multipliers: vec![0.0; n],
            orientation,
            reach,
            reserved,
            escapes: Escapes::default(),
        })
    }

    /// The (slave element, master element) pairs the pattern couples.
    pub(crate) fn couplings(&self) -> &[(usize, usize)] {
        &self.reserved
    }

    /// The element pairs pressed points needed outside [`Self::couplings`]
    /// since the last call (sorted, each once); the list is emptied.
    pub(crate) fn take_escapes(&self) -> Vec<(usize, usize)> {
        let mut found = std::mem::take(&mut *self.escapes.lock());
        found.sort_unstable();
        found.dedup();
        found
    }

    /// Puts back reserved couplings saved from [`Self::couplings`] (after
    /// a refused pattern rebuild, so they match the pattern kept).
    pub(crate) fn set_couplings(&mut self, reserved: Vec<(usize, usize)>) {
        self.reserved = reserved;
    }

    /// Reserves `pairs` too (the pattern must then be rebuilt).
    pub(crate) fn reserve(&mut self, pairs: &[(usize, usize)]) {
        self.reserved.extend_from_slice(pairs);
        self.reserved.sort_unstable();
        self.reserved.dedup();
    }

    /// The master surface at state `x` (positions in the reference field's layout).
    pub(crate) fn master(&self, x: &[f64]) -> MeshSurface {
        let mut current = (*self.reference).clone();
        let n = current.dof_count();
        current.values_mut().copy_from_slice(&x[..n]);
        let projector = FaceProjector::new(&current, &self.spec.master);
        MeshSurface::with_orientation(projector, self.orientation.clone())
    }

    /// The signed gap (mm) of point `p` to the master surface `master`.
    pub(crate) fn gap(&self, master: &MeshSurface, p: [f64; 3]) -> f64 {
        self.state(master, p).gap
    }

    fn state(&self, master: &MeshSurface, xs: [f64; 3]) -> PointState {
        let pr = master.closest(&xs);
        let ev = master
            .projector()
            .face_poly(pr.face)
            .eval(pr.st[0], pr.st[1]);
        let (a1, a2) = (ev.ds, ev.dt);
        let c = cross(a1, a2);
        let o = self.orientation[pr.face] / norm(c);
        let n = c.map(|v| v * o);
        let gap = dot(sub(xs, ev.x), n);
        let m = [[dot(a1, a1), dot(a1, a2)], [dot(a1, a2), dot(a2, a2)]];
        let b = [
            [dot(n, ev.dss), dot(n, ev.dst)],
            [dot(n, ev.dst), dot(n, ev.dtt)],
        ];
        let a_mat = [
            [m[0][0] - gap * b[0][0], m[0][1] - gap * b[0][1]],
            [m[1][0] - gap * b[1][0], m[1][1] - gap * b[1][1]],
        ];
        PointState {
            gap,
            normal: n,
            position: xs,
            master_face: pr.face,
            xi: pr.xi,
            a: [a1, a2],
            m_inv: inv2(m),
            b,
            a_inv: inv2(a_mat),
        }
    }

    /// The dofs of a contact point: the slave element's with φ = N_j, the
    /// master element's with φ = −N_J(ξ̄), ψ_α = N_J,α(ξ̄); zero terms dropped.
    fn terms(
        &self,
        spaces: &Spaces,
        slave: &ElementSpace,
        g: &FaceGauss,
        st: &PointState,
    ) -> Vec<DofTerm> {
        let face = self.spec.master[st.master_face];
        let master = &spaces.elements[face.element];
        let (nm, dnm) = dof_basis(&self.reference, face.element, 0, &st.xi);
        let free = face.free_axes(3);
        let mut out = Vec::new();
        for c in 0..3 {
            for (j, &d) in slave.u_dofs[c].iter().enumerate() {
                if g.n[j] != 0.0 {
                    out.push(DofTerm {
                        unknown: d,
                        c,
                        phi: g.n[j],
                        psi: [0.0; 2],
                    });
                }
            }
            for (j, &d) in master.u_dofs[c].iter().enumerate() {
                let psi = [dnm[j][free[0]], dnm[j][free[1]]];
                if nm[j] != 0.0 || psi != [0.0; 2] {
                    out.push(DofTerm {
                        unknown: d,
                        c,
                        phi: -nm[j],
                        psi,
                    });
                }
            }
        }
        out
    }

    /// Adds the pair's contact forces (and tangent) at state `x`, load `load`
    /// (unused: no prescribed master motion) into `out`; see the module doc.
    pub(crate) fn add_to(
        &self,
        spaces: &Spaces,
        pattern: &Pattern,
        x: &[f64],
        tangent: bool,
        increment: Option<&[f64]>,
        out: &mut Assembled,
    ) {
        let master = self.master(x);
        let eps = self.spec.penalty;
        for (fi, fs) in self.faces.iter().enumerate() {
            let el = &spaces.elements[fs.face.element];
            for (k, g) in fs.gauss.iter().enumerate() {
                let (xs, _, _) = face_point(g, el, x);
                let st = self.state(&master, xs);
                let lambda = self.multipliers[self.offsets[fi] + k];
                let pn = super::forms::normal_pressure(lambda, eps, st.gap);
                if pn <= 0.0 {
                    continue;
                }
                let w = g.weight * g.area;
                let terms = self.terms(spaces, el, g, &st);
                let dg: Vec<f64> = terms.iter().map(|t| t.phi * st.normal[t.c]).collect();
                for (t, d) in terms.iter().zip(&dg) {
                    out.residual[t.unknown] -= w * pn * d;
                }
                if !tangent {
                    continue;
                }
                let blocks = (fs.face.element, self.spec.master[st.master_face].element);
                if self.reserved.binary_search(&blocks).is_err() {
                    // outside the pattern: recorded, the solver rebuilds it
                    self.escapes.lock().push(blocks);
                    continue;
                }
                let hessian = gap_hessian(&terms, &st);
                let nq = terms.len();
                for (q, tq) in terms.iter().enumerate() {
                    let row = pattern.free[tq.unknown];
                    if row == CONSTRAINED {
                        continue;
                    }
                    for (r, tr) in terms.iter().enumerate() {
                        let v = w * (eps * dg[q] * dg[r] - pn * hessian[q * nq + r]);
                        let col = pattern.free[tr.unknown];
                        if col != CONSTRAINED {
                            out.values[position(pattern, row, col)] += v;
                        } else if let Some(inc) = increment {
                            out.predictor[row] += v * inc[tr.unknown];
                        }
                    }
                }
            }
        }
    }

    /// The Uzawa update (as [`super::ContactSet::augment`]): the largest
    /// |g| (mm) of a pressed point if beyond the tolerance (multipliers
    /// updated), else 0.
    pub(crate) fn augment(&mut self, spaces: &Spaces, x: &[f64]) -> f64 {
        if self.spec.method == ContactMethod::Penalty {
            return 0.0;
        }
        let master = self.master(x);
        let mut updated = self.multipliers.clone();
        let mut depth: f64 = 0.0;
        for (fi, fs) in self.faces.iter().enumerate() {
            let el = &spaces.elements[fs.face.element];
            for (k, g) in fs.gauss.iter().enumerate() {
                let (xs, _, _) = face_point(g, el, x);
                let st = self.state(&master, xs);
                let i = self.offsets[fi] + k;
                let pn =
                    super::forms::normal_pressure(self.multipliers[i], self.spec.penalty, st.gap);
                if pn > 0.0 {
                    depth = depth.max(st.gap.abs());
                }
                updated[i] = pn;
            }
        }
        if depth > self.spec.tolerance {
            self.multipliers = updated;
            depth
        } else {
            0.0
        }
    }

    /// The pair's contact at state `x`: force on the slave body (N), largest
    /// penetration, area in contact, every slave point.
    pub(crate) fn report(&self, spaces: &Spaces, x: &[f64]) -> ContactReport {
        let master = self.master(x);
        let mut r = ContactReport {
            name: self.spec.name.clone(),
            force: [0.0; 3],
            max_penetration: 0.0,
            contact_area: 0.0,
            points: Vec::new(),
        };
        for (fi, fs) in self.faces.iter().enumerate() {
            let el = &spaces.elements[fs.face.element];
            for (k, g) in fs.gauss.iter().enumerate() {
                let (xs, a, b) = face_point(g, el, x);
                let st = self.state(&master, xs);
                let pn = super::forms::normal_pressure(
                    self.multipliers[self.offsets[fi] + k],
                    self.spec.penalty,
                    st.gap,
                );
                let point = (fs.face, k, st.position, st.gap, st.normal);
                r.add_point(g, norm(cross(a, b)), pn, point);
            }
        }
        r
    }

    /// The largest overlap (mm) of the slave points at state `x`, with where.
    pub(crate) fn overlap(&self, spaces: &Spaces, x: &[f64]) -> (f64, [f64; 3]) {
        let master = self.master(x);
        let mut worst = (0.0, [0.0; 3]);
        for fs in &self.faces {
            let el = &spaces.elements[fs.face.element];
            for g in &fs.gauss {
                let (xs, _, _) = face_point(g, el, x);
                let st = self.state(&master, xs);
                if -st.gap > worst.0 {
                    worst = (-st.gap, xs);
                }
            }
        }
        worst
    }
}

/// ∂²g over the point's dofs (row-major, terms × terms): for dofs q, r,
/// H_qr = −(n·δa_β,q) Δξ_r^β − m^{αβ} (δu_q·a_β)(n·δa_α,r + b_αγ Δξ_r^γ)
/// with Δξ_r = A⁻¹ [δu_r·a_α + g n·δa_α,r] (module doc).
fn gap_hessian(terms: &[DofTerm], st: &PointState) -> Vec<f64> {
    let n = st.normal;
    // per dof: P_β = n·δa_β, Q_α = m^{αβ} δu·a_β, Δξ, S_α = n·δa_α + b_αγ Δξ^γ
    let rows: Vec<[[f64; 2]; 4]> = terms
        .iter()
        .map(|t| {
            let p = [t.psi[0] * n[t.c], t.psi[1] * n[t.c]];
            let ua = [t.phi * st.a[0][t.c], t.phi * st.a[1][t.c]];
            let q = [
                st.m_inv[0][0] * ua[0] + st.m_inv[0][1] * ua[1],
                st.m_inv[1][0] * ua[0] + st.m_inv[1][1] * ua[1],
            ];
            let rhs = [ua[0] + st.gap * p[0], ua[1] + st.gap * p[1]];
            let dxi = [
                st.a_inv[0][0] * rhs[0] + st.a_inv[0][1] * rhs[1],
                st.a_inv[1][0] * rhs[0] + st.a_inv[1][1] * rhs[1],
            ];
            let s = [
                p[0] + st.b[0][0] * dxi[0] + st.b[0][1] * dxi[1],
                p[1] + st.b[1][0] * dxi[0] + st.b[1][1] * dxi[1],
            ];
            [p, q, dxi, s]
        })
        .collect();
    let nq = terms.len();
    let mut h = vec![0.0; nq * nq];
    for (qi, [p, q, _, _]) in rows.iter().enumerate() {
        for (ri, [_, _, dxi, s]) in rows.iter().enumerate() {
            h[qi * nq + ri] = -(p[0] * dxi[0] + p[1] * dxi[1]) - (q[0] * s[0] + q[1] * s[1]);
        }
    }
    h
}

/// Position of free entry (row, col) in the CSC values; the caller has
/// checked that the pattern reserves the point's element pair.
fn position(pattern: &Pattern, row: usize, col: usize) -> usize {
    let range = pattern.column_range(col);
    let k = pattern.symbolic.row_idx()[range.clone()]
        .binary_search(&(row as crate::linear::FactorIndex))
        .expect("contact coupling in the pattern");
    range.start + k
}
