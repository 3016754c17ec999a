//! Point location in a mesh and orthogonal projection of points onto faces.
//!
//! Both are bounded Newton iterations in ξ on the exact polynomial expansion of the
//! geometry ([`ElementPoly`], [`FacePoly`]) with a robust start: the nearest point
//! of a coarse ξ sample. Candidates are pruned with inflated bounding boxes.

use crate::faces::FaceRef;
use crate::field::Field;
use crate::mesh::Mesh;
use crate::poly::{ElementPoly, FacePoly};

#[derive(Clone, Copy, Debug)]
struct Aabb {
    lo: [f64; 3],
    hi: [f64; 3],
}

impl Aabb {
    fn empty() -> Aabb {
        Aabb {
            lo: [f64::INFINITY; 3],
            hi: [f64::NEG_INFINITY; 3],
        }
    }
    fn add(&mut self, p: &[f64; 3]) {
        for i in 0..3 {
            self.lo[i] = self.lo[i].min(p[i]);
            self.hi[i] = self.hi[i].max(p[i]);
        }
    }
    fn inflate(&mut self, frac: f64, abs: f64) {
        let d = self.diagonal();
        for i in 0..3 {
            self.lo[i] -= frac * d + abs;
            self.hi[i] += frac * d + abs;
        }
    }
    fn diagonal(&self) -> f64 {
        (0..3)
            .map(|i| (self.hi[i] - self.lo[i]).powi(2))
            .sum::<f64>()
            .sqrt()
    }
    fn contains(&self, p: &[f64; 3]) -> bool {
        (0..3).all(|i| p[i] >= self.lo[i] && p[i] <= self.hi[i])
    }
    fn distance2(&self, p: &[f64; 3]) -> f64 {
        (0..3)
            .map(|i| {
                let d = (self.lo[i] - p[i]).max(0.0).max(p[i] - self.hi[i]);
                d * d
            })
            .sum()
    }
}

fn dist2(a: &[f64; 3], b: &[f64; 3]) -> f64 {
    (0..3).map(|i| (a[i] - b[i]).powi(2)).sum()
}

/// Solves a 3×3 system `m x = r` by Cramer's rule; `None` if singular.
fn solve3(m: &[[f64; 3]; 3], r: &[f64; 3]) -> Option<[f64; 3]> {
    let det = m[0][0] * (m[1][1] * m[2][2] - m[1][2] * m[2][1])
        - m[0][1] * (m[1][0] * m[2][2] - m[1][2] * m[2][0])
        + m[0][2] * (m[1][0] * m[2][1] - m[1][1] * m[2][0]);
    let scale: f64 = m.iter().flatten().map(|v| v.abs()).fold(0.0, f64::max);
    if det.abs() <= 1e-14 * scale.powi(3) || !det.is_finite() {
        return None;
    }
    let mut x = [0.0; 3];
    for (c, xc) in x.iter_mut().enumerate() {
        let mut mc = *m;
        for row in 0..3 {
            mc[row][c] = r[row];
        }
        let dc = mc[0][0] * (mc[1][1] * mc[2][2] - mc[1][2] * mc[2][1])
            - mc[0][1] * (mc[1][0] * mc[2][2] - mc[1][2] * mc[2][0])
            + mc[0][2] * (mc[1][0] * mc[2][1] - mc[1][1] * mc[2][0]);
        *xc = dc / det;
    }
    Some(x)
}

/// Finds the element and ξ containing a point.
pub struct ElementLocator {
    polys: Vec<Option<ElementPoly>>,
    boxes: Vec<Aabb>,
    /// Uniform bins over the mesh bounding box, each listing candidate elements.
    bins: Vec<Vec<usize>>,
    bin_lo: [f64; 3],
    bin_size: [f64; 3],
    bin_n: [usize; 3],
    scale: f64,
}

/// A point inside an element.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Location {
    /// Element index.
    pub element: usize,
    /// Element ξ of the point.
    pub xi: [f64; 3],
}

impl ElementLocator {
    /// Prepares location in a 3-D mesh with a 3-component geometric field.
    pub fn new(mesh: &Mesh, geometry: &Field) -> ElementLocator {
        let dim = mesh.dimension();
        let n = 5usize;
        let mut polys = Vec::new();
        let mut boxes = Vec::new();
        let mut all = Aabb::empty();
        for e in 0..mesh.element_count() {
            let p = ElementPoly::new(geometry, e);
            let mut b = Aabb::empty();
            if let Some(p) = &p {
                for k in 0..n {
                    for j in 0..n {
                        for i in 0..n {
                            let xi = [
                                i as f64 / (n - 1) as f64,
                                if dim > 1 {
                                    j as f64 / (n - 1) as f64
                                } else {
                                    0.0
                                },
                                if dim > 2 {
                                    k as f64 / (n - 1) as f64
                                } else {
                                    0.0
                                },
                            ];
                            let v = p.eval::<3>(xi, 0).value;
                            b.add(&v);
                        }
                    }
                }
                b.inflate(0.05, 1e-9);
                all.add(&b.lo);
                all.add(&b.hi);
            }
            polys.push(p);
            boxes.push(b);
        }
        let ne = polys.iter().filter(|p| p.is_some()).count().max(1);
        let per_axis = ((ne as f64).cbrt().ceil() as usize).clamp(1, 64);
        let bin_n = [per_axis; 3];
        let mut bin_size = [1.0; 3];
        for i in 0..3 {
            bin_size[i] = ((all.hi[i] - all.lo[i]) / per_axis as f64).max(1e-12);
        }
        let mut bins = vec![Vec::new(); per_axis * per_axis * per_axis];
        for (e, b) in boxes.iter().enumerate() {
            if polys[e].is_none() {
                continue;
            }
            let r = |v: f64, i: usize| -> usize {
                (((v - all.lo[i]) / bin_size[i]).floor().max(0.0) as usize).min(bin_n[i] - 1)
            };
            for k in r(b.lo[2], 2)..=r(b.hi[2], 2) {
                for j in r(b.lo[1], 1)..=r(b.hi[1], 1) {
                    for i in r(b.lo[0], 0)..=r(b.hi[0], 0) {
                        bins[i + per_axis * (j + per_axis * k)].push(e);
                    }
                }
            }
        }
        ElementLocator {
            polys,
            boxes,
            bins,
            bin_lo: all.lo,
            bin_size,
            bin_n,
            scale: all.diagonal().max(1e-300),
        }
    }

    fn candidates(&self, p: &[f64; 3]) -> &[usize] {
        let mut idx = [0usize; 3];
        for i in 0..3 {
            let f = (p[i] - self.bin_lo[i]) / self.bin_size[i];
            if !(0.0..=self.bin_n[i] as f64).contains(&f) {
                return &[];
            }
            idx[i] = (f.floor() as usize).min(self.bin_n[i] - 1);
        }
        &self.bins[idx[0] + self.bin_n[0] * (idx[1] + self.bin_n[1] * idx[2])]
    }

    /// The element and ξ whose geometry equals `p` (to 1e-10 of the mesh size), or
    /// `None` if no element contains it.
    pub fn locate(&self, p: [f64; 3]) -> Option<Location> {
        for &e in self.candidates(&p) {
            if !self.boxes[e].contains(&p) {
                continue;
            }
            let poly = self.polys[e].as_ref()?;
            if let Some(xi) = self.newton_in_element(poly, &p) {
                return Some(Location { element: e, xi });
            }
        }
        None
    }

    fn newton_in_element(&self, poly: &ElementPoly, p: &[f64; 3]) -> Option<[f64; 3]> {
        // start: nearest of a 3×3×3 sample
        let mut best = ([0.5; 3], f64::INFINITY);
        for k in 0..3 {
            for j in 0..3 {
                for i in 0..3 {
                    let xi = [
                        0.1 + 0.4 * i as f64,
                        0.1 + 0.4 * j as f64,
                        0.1 + 0.4 * k as f64,
                    ];
                    let d = dist2(&poly.eval::<3>(xi, 0).value, p);
                    if d < best.1 {
                        best = (xi, d);
                    }
                }
            }
        }
        let mut xi = best.0;
        let tol = 1e-10 * self.scale;
        for _ in 0..50 {
            let ev = poly.eval::<3>(xi, 1);
            let r = [p[0] - ev.value[0], p[1] - ev.value[1], p[2] - ev.value[2]];
            let rn = (r[0] * r[0] + r[1] * r[1] + r[2] * r[2]).sqrt();
            if rn < tol {
                let eps = 1e-7;
                if xi.iter().all(|&x| (-eps..=1.0 + eps).contains(&x)) {
                    return Some(xi.map(|x| x.clamp(0.0, 1.0)));
                }
                return None;
            }
            let j = [ev.d1[0], ev.d1[1], ev.d1[2]];
            // damped step if singular (collapsed element edges)
            let dx = match solve3(&j, &r) {
                Some(d) => d,
                None => {
                    let mut jt = [[0.0; 3]; 3];
                    for a in 0..3 {
                        for b in 0..3 {
                            jt[a][b] = (0..3).map(|c| j[c][a] * j[c][b]).sum::<f64>()
                                + if a == b {
                                    1e-12 * self.scale * self.scale
                                } else {
                                    0.0
                                };
                        }
                    }
                    let g = [
                        (0..3).map(|c| j[c][0] * r[c]).sum::<f64>(),
                        (0..3).map(|c| j[c][1] * r[c]).sum::<f64>(),
                        (0..3).map(|c| j[c][2] * r[c]).sum::<f64>(),
                    ];
                    solve3(&jt, &g)?
                }
            };
            // projected Newton with backtracking: iterates stay in the element
            // (outside it the polynomial extrapolates and can reach the point again
            // beyond a collapsed axis — a spurious root), and a step is halved until
            // the residual decreases. A point in another element leaves the
            // residual large at the boundary and is rejected.
            let mut alpha = 1.0;
            let mut moved = false;
            for _ in 0..30 {
                let cand: [f64; 3] =
                    std::array::from_fn(|a| (xi[a] + alpha * dx[a]).clamp(-1e-9, 1.0 + 1e-9));
                let v = poly.eval::<3>(cand, 0).value;
                if dist2(&v, p).sqrt() < rn {
                    xi = cand;
                    moved = true;
                    break;
                }
                alpha *= 0.5;
            }
            if !moved {
                return None;
            }
        }
        None
    }
}

/// The closest point on a set of faces.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Projection {
    /// Index into the face list given to [`FaceProjector::new`].
    pub face: usize,
    /// Face coordinates (the two free ξ, ascending axis order).
    pub st: [f64; 2],
    /// Element ξ of the projection.
    pub xi: [f64; 3],
    /// The closest point on the faces (mm).
    pub point: [f64; 3],
    /// Distance from the query point to it (mm).
    pub distance: f64,
}

/// Orthogonal projection of points onto the closest of a set of element faces.
pub struct FaceProjector {
    faces: Vec<FaceRef>,
    polys: Vec<FacePoly>,
    boxes: Vec<Aabb>,
    samples: Vec<Vec<([f64; 2], [f64; 3])>>,
}

const PROJECTION_SAMPLES: usize = 6;

impl FaceProjector {
    /// Faces of a 3-D mesh; the field must be a 3-component geometry.
    pub fn new(geometry: &Field, faces: &[FaceRef]) -> FaceProjector {
        let mut polys = Vec::new();
        let mut boxes = Vec::new();
        let mut samples = Vec::new();
        let mut kept = Vec::new();
        for f in faces {
            let Some(ep) = ElementPoly::new(geometry, f.element) else {
                continue;
            };
            let fp = ep.face(*f);
            let n = PROJECTION_SAMPLES;
            let mut b = Aabb::empty();
            let mut s = Vec::with_capacity(n * n);
            for j in 0..n {
                for i in 0..n {
                    let st = [i as f64 / (n - 1) as f64, j as f64 / (n - 1) as f64];
                    let x = fp.eval(st[0], st[1]).x;
                    b.add(&x);
                    s.push((st, x));
                }
            }
            // between samples a cubic patch can bulge; inflate generously
            b.inflate(0.15, 1e-12);
            polys.push(fp);
            boxes.push(b);
            samples.push(s);
            kept.push(*f);
        }
        FaceProjector {
            faces: kept,
            polys,
            boxes,
            samples,
        }
    }

    /// The faces projected onto.
    pub fn faces(&self) -> &[FaceRef] {
        &self.faces
    }

    /// Face `k`'s monomial expansion (position and its (s, t) derivatives):
    /// for a caller's own search structure or derivatives at a projection.
    pub fn face_poly(&self, k: usize) -> &FacePoly {
        &self.polys[k]
    }

    /// Closest point of a single face (bounded Newton from the nearest sample).
    pub fn project_on_face(&self, k: usize, p: &[f64; 3]) -> Projection {
        let mut start = ([0.5, 0.5], f64::INFINITY);
        for (st, x) in &self.samples[k] {
            let d = dist2(x, p);
            if d < start.1 {
                start = (*st, d);
            }
        }
        let (st, x, d2) = newton_face(&self.polys[k], p, start.0);
        let f = self.faces[k];
        Projection {
            face: k,
            st,
            xi: f.xi(3, &st),
            point: x,
            distance: d2.sqrt(),
        }
    }

    /// Closest point over all faces; `None` only if there are no faces.
    pub fn project(&self, p: &[f64; 3]) -> Option<Projection> {
        let mut order: Vec<(f64, usize)> = self
            .boxes
            .iter()
            .enumerate()
            .map(|(k, b)| (b.distance2(p), k))
            .collect();
        order.sort_by(|a, b| a.0.total_cmp(&b.0));
        let mut best: Option<Projection> = None;
        for (lb, k) in order {
            if let Some(b) = &best
                && lb > b.distance * b.distance
            {
                break;
            }
            let pr = self.project_on_face(k, p);
            if best.is_none_or(|b| pr.distance < b.distance) {
                best = Some(pr);
            }
        }
        best
    }
}

/// Minimises |x(s,t) − p|² over [0,1]² by Newton with the full Hessian (falling
/// back to Gauss–Newton when it is not positive definite), an active set for the
/// bounds and a backtracking line search. Returns (st, x, squared distance).
fn newton_face(poly: &FacePoly, p: &[f64; 3], start: [f64; 2]) -> ([f64; 2], [f64; 3], f64) {
    let mut st = start;
    let mut ev = poly.eval(st[0], st[1]);
    let mut f = dist2(&ev.x, p);
    for _ in 0..40 {
        let r = [ev.x[0] - p[0], ev.x[1] - p[1], ev.x[2] - p[2]];
        let dot = |a: &[f64; 3], b: &[f64; 3]| a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
        let g = [dot(&ev.ds, &r), dot(&ev.dt, &r)];
        let jtj = [
            [dot(&ev.ds, &ev.ds), dot(&ev.ds, &ev.dt)],
            [dot(&ev.ds, &ev.dt), dot(&ev.dt, &ev.dt)],
        ];
        let mut h = [
            [jtj[0][0] + dot(&ev.dss, &r), jtj[0][1] + dot(&ev.dst, &r)],
            [jtj[1][0] + dot(&ev.dst, &r), jtj[1][1] + dot(&ev.dtt, &r)],
        ];
        if !(h[0][0] > 0.0 && h[0][0] * h[1][1] - h[0][1] * h[1][0] > 0.0) {
            h = jtj;
        }
        // active set: a variable at a bound whose gradient pushes outward is fixed
        let mut free = [true; 2];
        for i in 0..2 {
            if (st[i] <= 0.0 && g[i] > 0.0) || (st[i] >= 1.0 && g[i] < 0.0) {
                free[i] = false;
            }
        }
        let mut step = [0.0; 2];
        match free {
            [true, true] => {
                let det = h[0][0] * h[1][1] - h[0][1] * h[1][0];
                let scale = (h[0][0].abs() + h[1][1].abs()).powi(2);
                if det.abs() > 1e-12 * scale && det.abs() > 1e-300 {
                    step[0] = -(h[1][1] * g[0] - h[0][1] * g[1]) / det;
                    step[1] = -(-h[1][0] * g[0] + h[0][0] * g[1]) / det;
                } else {
                    // Singular: on a collapsed edge one tangent vanishes (e.g. ∂x/∂t
                    // at a tip where a whole edge is one node). Step in each variable
                    // that has curvature, so the iterate leaves the edge instead of
                    // stopping at it.
                    for i in 0..2 {
                        if h[i][i] > 1e-12 * scale.sqrt() {
                            step[i] = -g[i] / h[i][i];
                        }
                    }
                }
            }
            [true, false] if h[0][0] > 0.0 => step[0] = -g[0] / h[0][0],
            [false, true] if h[1][1] > 0.0 => step[1] = -g[1] / h[1][1],
            _ => {}
        }
        if step[0] == 0.0 && step[1] == 0.0 {
            break;
        }
        let mut alpha = 1.0;
        let mut accepted = false;
        for _ in 0..30 {
            let cand = [
                (st[0] + alpha * step[0]).clamp(0.0, 1.0),
                (st[1] + alpha * step[1]).clamp(0.0, 1.0),
            ];
            let ev2 = poly.eval(cand[0], cand[1]);
            let f2 = dist2(&ev2.x, p);
            if f2 <= f {
                let moved = (cand[0] - st[0]).abs() + (cand[1] - st[1]).abs();
                st = cand;
                ev = ev2;
                let df = f - f2;
                f = f2;
                accepted = true;
                if moved < 1e-13 || df <= 1e-30 * (1.0 + f) && moved < 1e-10 {
                    return (st, ev.x, f);
                }
                break;
            }
            alpha *= 0.5;
        }
        if !accepted {
            break;
        }
    }
    (st, ev.x, f)
}
