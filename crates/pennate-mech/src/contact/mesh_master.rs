//! A rigid master surface given as faces of a mesh (a bone's boundary faces):
//! the gap of a point is measured to its closest point on the faces
//! (pennate-mesh's [`FaceProjector`], bounded Newton on each face's
//! monomial expansion, so Lagrange and Hermite faces alike), found through a
//! bounding-volume tree of the face boxes, so that a query costs O(log n)
//! faces and the search of m slave points O(m log n). The search is redone
//! at every evaluation of the contact forms, so at every Newton iteration.
//!
//! The tree is `contact::box_tree`, shared with the triangle masters (why it
//! is written by hand is said there).
//!
//! Gap and its derivatives at the closest point y(s, t) with tangents
//! a_α = ∂y/∂s_α, metric m_αβ = a_α·a_β, unit normal n (out of the master
//! element, towards the body) and curvature b_αβ = n·∂²y/∂s_α∂s_β:
//! g = (x − y)·n, ∂g/∂x = n, and from the closest-point condition
//! (x − y)·a_α = 0, ∂s/∂x = A⁻¹ [a_α]ᵀ with A = m − g b, so with
//! Weingarten's n_,α = −b_αγ m^γδ a_δ (Laursen 2002, §9.2; Wriggers,
//! *Computational Contact Mechanics*, 2006, §4.1):
//! ∂²g/∂x² = −Σ a_δ m^δγ b_γα (A⁻¹)_αβ a_βᵀ. For a cylinder of radius R
//! this is a aᵀ/(R + g), the analytic surface's Hessian.

use std::collections::HashSet;
use std::sync::Arc;

use pennate_math::vec3::{cross, dot, norm, sub};
use pennate_mesh::faces::external_faces;
use pennate_mesh::{FaceProjector, FaceRef, Field, Mesh};

use super::box_tree::BoxTree;
use super::surface::GapPoint;

/// A rigid surface made of faces of a mesh; see the module doc.
pub struct MeshSurface {
    projector: FaceProjector,
    /// The faces' boxes (lo, hi): the range of each face's Bernstein
    /// coefficients (convex hull property), tight for flat faces.
    tree: BoxTree,
    /// ±1 per face: the sign that turns x_s × x_t into the outward normal.
    orientation: Vec<f64>,
    /// Faces visited by queries so far (for the cost measurement).
    visits: std::sync::atomic::AtomicUsize,
}

impl std::fmt::Debug for MeshSurface {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "MeshSurface({} faces)", self.orientation.len())
    }
}

impl MeshSurface {
    /// The faces `faces` of `mesh` with geometry `geometry` (mm). Refused (the
    /// message names the element): no faces, a face not on the mesh's
    /// boundary (the master must be a surface bounding a solid), a face index
    /// outside the mesh, non-finite coordinates, or a face whose geometry
    /// cannot be expanded.
    pub fn new(mesh: &Mesh, geometry: &Field, faces: &[FaceRef]) -> Result<MeshSurface, String> {
        if faces.is_empty() {
            return Err("the master face group has no faces".into());
        }
        if let Some(v) = geometry.values().iter().find(|v| !v.is_finite()) {
            return Err(format!("the master mesh has a non-finite coordinate {v}"));
        }
        let boundary: HashSet<_> = external_faces(mesh, geometry).into_iter().collect();
        for f in faces {
            if f.element >= mesh.element_count() {
                return Err(format!(
                    "a master face names element index {}; the master mesh has {} elements",
                    f.element,
                    mesh.element_count()
                ));
            }
            if !boundary.contains(f) {
                return Err(format!(
                    "the master face ξ{} = {} of element {} is not on the boundary of the \
                     master mesh: the master must be a surface of the bone (its boundary faces)",
                    f.axis() + 1,
                    f.side(),
                    mesh.element(f.element).id
                ));
            }
        }
        let projector = FaceProjector::new(geometry, faces);
        if projector.faces().len() != faces.len() {
            return Err("a master face's geometry cannot be evaluated".into());
        }
        let orientation = faces
            .iter()
            .enumerate()
            .map(|(k, f)| outward_sign(&projector, k, geometry, f.element))
            .collect::<Result<Vec<_>, _>>()?;
        Ok(MeshSurface::with_orientation(projector, orientation))
    }

    /// The surface of `projector`'s faces with outward signs `orientation`
    /// already known (a deformable master rebuilt at each state: the signs
    /// of its reference faces hold while det F > 0).
    pub(crate) fn with_orientation(projector: FaceProjector, orientation: Vec<f64>) -> MeshSurface {
        let n = orientation.len();
        let boxes = (0..n)
            .map(|k| bernstein_box(projector.face_poly(k)))
            .collect();
        MeshSurface {
            projector,
            tree: BoxTree::new(boxes),
            orientation,
            visits: Default::default(),
        }
    }

    /// The outward sign of each face (see [`Self::with_orientation`]).
    pub(crate) fn orientation(&self) -> &[f64] {
        &self.orientation
    }

    /// The face projector (faces' expansions, for derivatives at a projection).
    pub(crate) fn projector(&self) -> &FaceProjector {
        &self.projector
    }

    /// Number of faces.
    pub fn face_count(&self) -> usize {
        self.orientation.len()
    }

    /// Faces projected onto by all queries so far.
    pub fn faces_visited(&self) -> usize {
        self.visits.load(std::sync::atomic::Ordering::Relaxed)
    }

    /// The closest face point to `p`: (face index, projection).
    pub(crate) fn closest(&self, p: &[f64; 3]) -> pennate_mesh::Projection {
        let mut visited = 0;
        let found = self.tree.nearest(p, |k| {
            visited += 1;
            let pr = self.projector.project_on_face(k, p);
            (pr.distance * pr.distance, pr)
        });
        self.visits
            .fetch_add(visited, std::sync::atomic::Ordering::Relaxed);
        found.expect("a master surface has faces").0
    }

    /// Gap, normal and the gap's Hessian at `x` (mm): see the module doc.
    pub fn gap(&self, x: [f64; 3]) -> GapPoint {
        let pr = self.closest(&x);
        let ev = self.projector.face_poly(pr.face).eval(pr.st[0], pr.st[1]);
        let (a1, a2) = (ev.ds, ev.dt);
        let c = cross(a1, a2);
        let l = norm(c);
        let o = self.orientation[pr.face] / l;
        let n = c.map(|v| v * o);
        let g = dot(sub(x, ev.x), n);
        let m = [[dot(a1, a1), dot(a1, a2)], [dot(a1, a2), dot(a2, a2)]];
        let b = [
            [dot(n, ev.dss), dot(n, ev.dst)],
            [dot(n, ev.dst), dot(n, ev.dtt)],
        ];
        let a = [
            [m[0][0] - g * b[0][0], m[0][1] - g * b[0][1]],
            [m[1][0] - g * b[1][0], m[1][1] - g * b[1][1]],
        ];
        let inv2 = |q: [[f64; 2]; 2]| {
            let det = q[0][0] * q[1][1] - q[0][1] * q[1][0];
            [
                [q[1][1] / det, -q[0][1] / det],
                [-q[1][0] / det, q[0][0] / det],
            ]
        };
        let (mi, ai) = (inv2(m), inv2(a));
        // K = m⁻¹ b A⁻¹ (2 × 2); H = −Σ_δβ K_δβ a_δ a_βᵀ
        let mut k = [[0.0; 2]; 2];
        for (d, row) in k.iter_mut().enumerate() {
            for (bb, v) in row.iter_mut().enumerate() {
                for gg in 0..2 {
                    for al in 0..2 {
                        *v += mi[d][gg] * b[gg][al] * ai[al][bb];
                    }
                }
            }
        }
        let t = [a1, a2];
        let mut hessian = [[0.0; 3]; 3];
        let flat = b.iter().flatten().all(|v| *v == 0.0);
        if !flat && k.iter().flatten().all(|v| v.is_finite()) {
            for i in 0..3 {
                for j in 0..3 {
                    hessian[i][j] = -(0..2)
                        .flat_map(|d| (0..2).map(move |bb| (d, bb)))
                        .map(|(d, bb)| k[d][bb] * t[d][i] * t[bb][j])
                        .sum::<f64>();
                }
            }
        }
        GapPoint {
            gap: g,
            normal: n,
            hessian,
        }
    }
}

/// The box of a face from the Bernstein coefficients of its bicubic (or
/// lower) expansion: the patch lies in their convex hull, so the box holds
/// it exactly, with no inflation (a sampled box must be inflated for the
/// bulge between samples, and an inflated box prunes a search poorly: the
/// faces visited would grow as √n for points off a plane). Monomial to
/// Bernstein of degree 3: b_i = Σ_{k ≤ i} C(i,k)/C(3,k) a_k, per direction.
pub(crate) fn bernstein_box(poly: &pennate_mesh::poly::FacePoly) -> ([f64; 3], [f64; 3]) {
    const M: [[f64; 4]; 4] = [
        [1.0, 0.0, 0.0, 0.0],
        [1.0, 1.0 / 3.0, 0.0, 0.0],
        [1.0, 2.0 / 3.0, 1.0 / 3.0, 0.0],
        [1.0, 1.0, 1.0, 1.0],
    ];
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for (c, coef) in poly.coef.iter().take(3).enumerate() {
        for i in 0..4 {
            for j in 0..4 {
                let mut b = 0.0;
                for (l, row) in coef.iter().enumerate() {
                    for (k, a) in row.iter().enumerate() {
                        b += M[i][k] * M[j][l] * a;
                    }
                }
                lo[c] = lo[c].min(b);
                hi[c] = hi[c].max(b);
            }
        }
    }
    // round-off only
    let pad = 1e-12 * (0..3).map(|c| hi[c] - lo[c]).fold(0.0, f64::max) + 1e-300;
    (lo.map(|v| v - pad), hi.map(|v| v + pad))
}

/// +1 if face `k`'s x_s × x_t points away from its element's centre, −1 if
/// towards it.
fn outward_sign(
    projector: &FaceProjector,
    k: usize,
    geometry: &Field,
    element: usize,
) -> Result<f64, String> {
    let ev = projector.face_poly(k).eval(0.5, 0.5);
    let centre = geometry
        .evaluate(element, &[0.5, 0.5, 0.5], 0)
        .ok_or_else(|| format!("the master element index {element} has no geometry"))?;
    let inward = sub([centre.value[0], centre.value[1], centre.value[2]], ev.x);
    let s = dot(cross(ev.ds, ev.dt), inward);
    if !(s.abs() > 0.0) {
        return Err(format!(
            "a face of master element index {element} has no normal (collapsed face)"
        ));
    }
    Ok(if s > 0.0 { -1.0 } else { 1.0 })
}

/// A shared handle on a [`MeshSurface`] (the surface is built once and the
/// pair cloned freely); two handles are equal when they are the same surface.
#[derive(Clone, Debug)]
pub struct MeshMaster(pub Arc<MeshSurface>);

impl PartialEq for MeshMaster {
    fn eq(&self, other: &Self) -> bool {
        Arc::ptr_eq(&self.0, &other.0)
    }
}
