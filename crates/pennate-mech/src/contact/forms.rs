//! The contact forms: per slave face Gauss point, the gap, the pressure
//! ⟨λ − ε g⟩ and their contribution to the parent element's local system; the
//! Uzawa update of the multipliers; the per-pair summary of a state.

use pennate_math::vec3::{cross, norm};
use pennate_mesh::{FaceRef, Field};

use super::coupled::CoupledForms;
use super::surface::GapPoint;
use super::{ContactMethod, ContactPair};
use crate::assembly::{Assembled, LocalSystem, Pattern};
use crate::error::MechError;
use crate::loads::{FaceGauss, FaceSpace};
use crate::space::{ElementSpace, Spaces};

/// One pair's faces, their quadrature and multipliers.
#[derive(Clone, Debug)]
struct PairForms {
    spec: ContactPair,
    faces: Vec<FaceSpace>,
    /// Index of each face's first Gauss point in `multipliers`.
    offsets: Vec<usize>,
    /// λ (MPa, per reference area) per slave Gauss point.
    multipliers: Vec<f64>,
}

/// All contact pairs of a problem, their faces sorted by parent element for the
/// assembly. Empty by default (no contact, no cost).
#[derive(Clone, Debug, Default)]
pub(crate) struct ContactSet {
    pairs: Vec<PairForms>,
    /// Per element: (pair, face index within the pair).
    by_element: Vec<Vec<(usize, usize)>>,
    /// Pairs between deformable bodies ([`super::coupled`]).
    pub(crate) coupled: Vec<CoupledForms>,
    /// Pattern rebuilds so far (a body pair's contact left its reach).
    pub(crate) pattern_rebuilds: usize,
    /// How the Uzawa updates are relaxed.
    pub(crate) relaxation: super::ContactRelaxation,
}

/// The contact state at one slave Gauss point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactPoint {
    /// The slave face.
    pub face: FaceRef,
    /// Gauss point index on the face.
    pub gauss_point: usize,
    /// Current position (mm).
    pub position: [f64; 3],
    /// Signed normal gap (mm; negative = penetration).
    pub gap: f64,
    /// Contact pressure (MPa) per current area (Cauchy).
    pub pressure: f64,
    /// Current area the point represents (mm²).
    pub area: f64,
}

/// A pair's contact at one state.
#[derive(Clone, Debug, PartialEq)]
pub struct ContactReport {
    /// The pair's name.
    pub name: String,
    /// Total contact force on the body (N).
    pub force: [f64; 3],
    /// Largest penetration (mm, ≥ 0).
    pub max_penetration: f64,
    /// Current area in contact (mm²): the slave area whose pressure is > 0.
    pub contact_area: f64,
    /// Every slave Gauss point, face by face.
    pub points: Vec<ContactPoint>,
}

impl ContactReport {
    /// Adds one slave Gauss point `g` of face `face` (index `k` on it) at
    /// `position` with `gap` and master `normal`, nominal pressure `pn` and
    /// current area density `jacobian` = |x_s × x_t|: its share of the force,
    /// the area in contact, the penetration, and the point itself.
    pub(crate) fn add_point(
        &mut self,
        g: &FaceGauss,
        jacobian: f64,
        pn: f64,
        (face, k, position, gap, normal): (FaceRef, usize, [f64; 3], f64, [f64; 3]),
    ) {
        let da = g.weight * jacobian;
        let w0 = g.weight * g.area;
        for c in 0..3 {
            self.force[c] += w0 * pn * normal[c];
        }
        if pn > 0.0 {
            self.contact_area += da;
        }
        self.max_penetration = self.max_penetration.max(-gap);
        self.points.push(ContactPoint {
            face,
            gauss_point: k,
            position,
            gap,
            pressure: if da > 0.0 { pn * w0 / da } else { 0.0 },
            area: da,
        });
    }
}

/// Position (mm) and tangents x_s, x_t of a face Gauss point.
pub(super) fn face_point(
    g: &FaceGauss,
    el: &ElementSpace,
    x: &[f64],
) -> ([f64; 3], [f64; 3], [f64; 3]) {
    let mut xp = [0.0; 3];
    let mut xs = [0.0; 3];
    let mut xt = [0.0; 3];
    for c in 0..3 {
        for (j, &d) in el.u_dofs[c].iter().enumerate() {
            xp[c] += g.n[j] * x[d];
            xs[c] += g.dn_s[j] * x[d];
            xt[c] += g.dn_t[j] * x[d];
        }
    }
    (xp, xs, xt)
}

/// The nominal pressure ⟨λ − ε g⟩ (MPa) of multiplier `lambda`, penalty
/// `penalty` and gap `gap` (mm). A non-finite gap (a degenerate master
/// point with no normal) gives NaN, not 0: `f64::max` would turn NaN into
/// "no contact" silently, where NaN makes the residual non-finite and the
/// Newton step is rejected.
pub(super) fn normal_pressure(lambda: f64, penalty: f64, gap: f64) -> f64 {
    let trial = lambda - penalty * gap;
    if trial.is_nan() {
        f64::NAN
    } else {
        trial.max(0.0)
    }
}

impl PairForms {
    /// Gap and nominal pressure ⟨λ − ε g⟩ (MPa per reference area) at Gauss
    /// point `k` of face `f`.
    fn point(&self, f: usize, k: usize, x_point: [f64; 3], load: f64) -> (GapPoint, f64) {
        let gp = self
            .spec
            .surface
            .gap_at_load(x_point, self.spec.motion, load);
        let lambda = self.multipliers[self.offsets[f] + k];
        let pn = normal_pressure(lambda, self.spec.penalty, gp.gap);
        (gp, pn)
    }
}

impl ContactSet {
    /// Adds `pair` (already validated by the caller) with its face quadrature.
    pub(crate) fn push(
        &mut self,
        reference: &Field,
        spaces: &Spaces,
        pair: ContactPair,
    ) -> Result<(), MechError> {
        if self.by_element.is_empty() {
            self.by_element = vec![Vec::new(); spaces.elements.len()];
        }
        let index = self.pairs.len();
        let mut faces = Vec::with_capacity(pair.faces.len());
        let mut offsets = Vec::with_capacity(pair.faces.len());
        let mut n = 0;
        for (fi, f) in pair.faces.iter().enumerate() {
            let el = &spaces.elements[f.element];
            let order = pair
                .quadrature
                .unwrap_or_else(|| (el.gauss.len() as f64).cbrt().round() as usize);
            let fs = FaceSpace::new(reference, el, *f, order)?;
            offsets.push(n);
            n += fs.gauss.len();
            faces.push(fs);
            self.by_element[f.element].push((index, fi));
        }
        self.pairs.push(PairForms {
            spec: pair,
            faces,
            offsets,
            multipliers: vec![0.0; n],
        });
        Ok(())
    }

    /// Whether there are no rigid-master pairs (those with nodal fields).
    pub(crate) fn is_empty(&self) -> bool {
        self.pairs.is_empty()
    }

    /// Adds the forces and tangent of every pair between bodies at state `x`
    /// into `out` (coupling entries outside the element pattern).
    pub(crate) fn add_coupled(
        &self,
        spaces: &Spaces,
        pattern: &Pattern,
        x: &[f64],
        tangent: bool,
        increment: Option<&[f64]>,
        out: &mut Assembled,
    ) {
        for pair in &self.coupled {
            pair.add_to(spaces, pattern, x, tangent, increment, out);
        }
    }

    /// The signed gap (mm) of point `x` to pair `pair`'s master at load `load`.
    pub(crate) fn gap(&self, pair: usize, x: [f64; 3], load: f64) -> f64 {
        let p = &self.pairs[pair];
        p.spec.surface.gap_at_load(x, p.spec.motion, load).gap
    }

    /// Whether any pair uses the augmented Lagrangian.
    pub(crate) fn augmented(&self) -> Option<usize> {
        self.pairs
            .iter()
            .map(|p| p.spec.method)
            .chain(self.coupled.iter().map(|p| p.spec.method))
            .filter_map(|m| match m {
                ContactMethod::AugmentedLagrangian { max_updates } => Some(max_updates),
                ContactMethod::Penalty => None,
            })
            .max()
    }

    /// Every multiplier, pair after pair (to restore after a failed increment).
    pub(crate) fn multipliers(&self) -> Vec<Vec<f64>> {
        self.pairs
            .iter()
            .map(|p| p.multipliers.clone())
            .chain(self.coupled.iter().map(|p| p.multipliers.clone()))
            .collect()
    }

    /// Restores multipliers saved by [`Self::multipliers`].
    pub(crate) fn restore(&mut self, saved: Vec<Vec<f64>>) {
        let mut saved = saved.into_iter();
        for p in &mut self.pairs {
            p.multipliers = saved.next().unwrap_or_default();
        }
        for p in &mut self.coupled {
            p.multipliers = saved.next().unwrap_or_default();
        }
    }

    /// Sets every multiplier to zero (a solve from the reference state).
    pub(crate) fn reset(&mut self) {
        for p in &mut self.pairs {
            p.multipliers.fill(0.0);
        }
        for p in &mut self.coupled {
            p.multipliers.fill(0.0);
        }
    }

    /// The pairs' names and specifications.
    pub(crate) fn specs(&self) -> impl Iterator<Item = &ContactPair> {
        self.pairs.iter().map(|p| &p.spec)
    }

    /// Adds the contact forces of element `e`'s slave faces at state `x` and
    /// load fraction `load` to its local system (residual = internal −
    /// external), with their tangent when `tangent`.
    pub(crate) fn add_to(
        &self,
        e: usize,
        el: &ElementSpace,
        x: &[f64],
        load: f64,
        tangent: bool,
        ls: &mut LocalSystem,
    ) {
        let Some(list) = self.by_element.get(e) else {
            return;
        };
        let n = el.nloc();
        let size = ls.size;
        for &(pi, fi) in list {
            let pair = &self.pairs[pi];
            let eps = pair.spec.penalty;
            for (k, g) in pair.faces[fi].gauss.iter().enumerate() {
                let (xp, _, _) = face_point(g, el, x);
                let (gp, pn) = pair.point(fi, k, xp, load);
                if pn <= 0.0 {
                    continue;
                }
                let w = g.weight * g.area;
                for c in 0..3 {
                    for j in 0..n {
                        ls.residual[c * n + j] -= w * pn * gp.normal[c] * g.n[j];
                    }
                }
                if !tangent {
                    continue;
                }
                for c in 0..3 {
                    for kk in 0..3 {
                        let d = w * (eps * gp.normal[c] * gp.normal[kk] - pn * gp.hessian[c][kk]);
                        if d == 0.0 {
                            continue;
                        }
                        for j in 0..n {
                            let row = (c * n + j) * size + kk * n;
                            let dj = d * g.n[j];
                            for l in 0..n {
                                ls.tangent[row + l] += dj * g.n[l];
                            }
                        }
                    }
                }
            }
        }
    }

    /// The Uzawa update at a converged state: for each augmented pair with a
    /// point in contact (p_N > 0) whose gap is off zero by more than the
    /// tolerance (mm) — penetrating, or apart yet still pressed by its
    /// multiplier — λ ← ⟨λ − ε g⟩ at every point. Returns the largest such
    /// |g| (mm) of the pairs not yet converged (0 when all are). The test is
    /// on the gap (FEBio's `gaptol`, with the complementarity side too), not
    /// on the multipliers' change: that stalls on the slowly converging,
    /// nearly rigid pressure modes of incompressible elements (a pressure
    /// alternating between neighbouring Gauss points barely moves the
    /// surface) long after the gap is closed.
    pub(crate) fn augment(&mut self, spaces: &Spaces, x: &[f64], load: f64) -> f64 {
        let mut worst: f64 = 0.0;
        for pair in &mut self.pairs {
            if pair.spec.method == ContactMethod::Penalty {
                continue;
            }
            let mut updated = pair.multipliers.clone();
            let mut depth: f64 = 0.0;
            for (fi, fs) in pair.faces.iter().enumerate() {
                let el = &spaces.elements[fs.face.element];
                for (k, g) in fs.gauss.iter().enumerate() {
                    let (xp, _, _) = face_point(g, el, x);
                    let (gp, pn) = pair.point(fi, k, xp, load);
                    if pn > 0.0 {
                        depth = depth.max(gp.gap.abs());
                    }
                    updated[pair.offsets[fi] + k] = pn;
                }
            }
            if depth > pair.spec.tolerance {
                pair.multipliers = updated;
                worst = worst.max(depth);
            }
        }
        for pair in &mut self.coupled {
            worst = worst.max(pair.augment(spaces, x));
        }
        worst
    }

    /// Each pair's contact at state `x` and load fraction `load`.
    pub(crate) fn report(&self, spaces: &Spaces, x: &[f64], load: f64) -> Vec<ContactReport> {
        self.pairs
            .iter()
            .map(|pair| {
                let mut r = ContactReport {
                    name: pair.spec.name.clone(),
                    force: [0.0; 3],
                    max_penetration: 0.0,
                    contact_area: 0.0,
                    points: Vec::new(),
                };
                for (fi, fs) in pair.faces.iter().enumerate() {
                    let el = &spaces.elements[fs.face.element];
                    for (k, g) in fs.gauss.iter().enumerate() {
                        let (xp, xs, xt) = face_point(g, el, x);
                        let (gp, pn) = pair.point(fi, k, xp, load);
                        let point = (fs.face, k, xp, gp.gap, gp.normal);
                        r.add_point(g, norm(cross(xs, xt)), pn, point);
                    }
                }
                r
            })
            .collect()
    }

    /// The largest overlap (mm) of each pair's slave Gauss points at state `x`
    /// and load 0, with where it is.
    pub(crate) fn overlaps(&self, spaces: &Spaces, x: &[f64]) -> Vec<(f64, [f64; 3])> {
        self.pairs
            .iter()
            .map(|pair| {
                let mut worst = (0.0, [0.0; 3]);
                for fs in &pair.faces {
                    let el = &spaces.elements[fs.face.element];
                    for g in &fs.gauss {
                        let (xp, _, _) = face_point(g, el, x);
                        let gap = pair.spec.surface.gap(xp, [0.0; 3]).gap;
                        if -gap > worst.0 {
                            worst = (-gap, xp);
                        }
                    }
                }
                worst
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::normal_pressure;

    /// ⟨λ − ε g⟩ for finite gaps (closed form), NaN for a NaN gap rather
    /// than the silent 0 of `f64::max`.
    #[test]
    fn the_normal_pressure_keeps_a_nan_gap_visible() {
        assert_eq!(normal_pressure(0.0, 2.0, -0.5), 1.0);
        assert_eq!(normal_pressure(0.5, 2.0, 0.5), 0.0);
        assert_eq!(normal_pressure(1.0, 2.0, 0.25), 0.5);
        assert!(normal_pressure(0.0, 2.0, f64::NAN).is_nan());
    }
}
