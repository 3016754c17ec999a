//! A rigid master given as a closed, consistently oriented triangle surface
//! (a bone segmented and exported as STL): the gap of a point is its signed
//! distance to the closest triangle, found through the median-split box tree
//! shared with the mesh masters (`contact::box_tree`)
//! (O(log n) triangles per query).
//!
//! The sign comes from the angle-weighted pseudo-normal of the closest
//! feature (Bærentzen & Aanæs, *IEEE TVCG* 11, 2005): the face normal inside a
//! triangle, the sum of the two faces' normals on an edge, the
//! angle-weighted sum of the faces' normals at a vertex — the sign is then
//! right wherever the point lies, which is why the surface must be closed and
//! oriented (each edge shared by exactly two triangles, traversed in opposite
//! directions; vertices welded by exactly equal coordinates, as STL exporters
//! write them) and outward (counter-clockwise seen from outside, positive
//! enclosed volume).
//!
//! Gap g = (x − y)·n inside a face, or on its border with x − y along its
//! normal (∂g/∂x = n, ∂²g/∂x² = 0, a plane); at an edge or vertex otherwise,
//! g = ±|x − y| with n = (x − y)/g and the distance's
//! Hessian (I − e eᵀ − n nᵀ)/g (edge direction e) or (I − n nᵀ)/g (vertex):
//! the curvature of the rounded edge the distance sees. Written by hand:
//! closest point on a triangle is Ericson's closed form (*Real-Time Collision
//! Detection*, 2005, §5.1.5), and the box tree's query needs the pseudo-normal
//! of the feature found, which no spatial-index crate returns.

use std::collections::HashMap;

use pennate_math::vec3::{cross, dot, norm, sub};

use super::box_tree::{Aabb, BoxTree};
use super::surface::GapPoint;

/// The closest feature of a triangle: its interior, an edge (local vertices
/// i, i+1 mod 3), or a vertex.
#[derive(Clone, Copy, Debug, PartialEq)]
enum Feature {
    Face,
    Edge(usize),
    Vertex(usize),
}

/// A closed, oriented triangle surface; see the module doc.
#[derive(Clone, Debug)]
pub struct TriangleSurface {
    vertices: Vec<[f64; 3]>,
    triangles: Vec<[usize; 3]>,
    face_normals: Vec<[f64; 3]>,
    /// Per triangle, the pseudo-normals of its edges (i, i+1).
    edge_normals: Vec<[[f64; 3]; 3]>,
    vertex_normals: Vec<[f64; 3]>,
    tree: BoxTree,
}

/// The box of triangle `t` (vertex indices into `vertices`).
fn bounds(vertices: &[[f64; 3]], t: &[usize; 3]) -> Aabb {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for &v in t {
        for c in 0..3 {
            lo[c] = lo[c].min(vertices[v][c]);
            hi[c] = hi[c].max(vertices[v][c]);
        }
    }
    (lo, hi)
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let l = norm(v);
    v.map(|c| c / l)
}

fn add(a: [f64; 3], b: [f64; 3]) -> [f64; 3] {
    [a[0] + b[0], a[1] + b[1], a[2] + b[2]]
}

fn scale(a: [f64; 3], s: f64) -> [f64; 3] {
    a.map(|c| c * s)
}

impl TriangleSurface {
    /// The surface of `triangles` (mm, vertex order counter-clockwise seen
    /// from outside). Refused, naming the triangle (counted from 1): a
    /// non-finite coordinate, a degenerate triangle, an edge not shared by
    /// exactly two triangles in opposite directions (open or inconsistently
    /// oriented surface), or a negative enclosed volume (inside out).
    pub fn new(triangles: &[[[f64; 3]; 3]]) -> Result<TriangleSurface, String> {
        if triangles.is_empty() {
            return Err("the surface has no triangles".into());
        }
        let mut index: HashMap<[u64; 3], usize> = HashMap::new();
        let mut vertices = Vec::new();
        let mut tris = Vec::with_capacity(triangles.len());
        for (t, tri) in triangles.iter().enumerate() {
            let mut ids = [0; 3];
            for (k, v) in tri.iter().enumerate() {
                if v.iter().any(|c| !c.is_finite()) {
                    return Err(format!("triangle {}: vertex {v:?} is not finite", t + 1));
                }
                // +0.0 and −0.0 are the same vertex
                let key = v.map(|c| (c + 0.0).to_bits());
                ids[k] = *index.entry(key).or_insert_with(|| {
                    vertices.push(*v);
                    vertices.len() - 1
                });
            }
            let n = cross(sub(tri[1], tri[0]), sub(tri[2], tri[0]));
            if !(norm(n) > 0.0) || ids[0] == ids[1] || ids[1] == ids[2] || ids[0] == ids[2] {
                return Err(format!("triangle {}: degenerate (zero area)", t + 1));
            }
            tris.push(ids);
        }
        check_closed(&tris)?;
        let volume: f64 = triangles
            .iter()
            .map(|t| dot(t[0], cross(t[1], t[2])) / 6.0)
            .sum();
        if !(volume > 0.0) {
            return Err(format!(
                "the surface encloses a volume of {volume:.4e} mm³: it is inside out (order \
                 each triangle's vertices counter-clockwise seen from outside)"
            ));
        }
        Ok(TriangleSurface::oriented(vertices, tris))
    }

    /// Normals, pseudo-normals and the box tree of a checked surface.
    fn oriented(vertices: Vec<[f64; 3]>, triangles: Vec<[usize; 3]>) -> TriangleSurface {
        let corner = |t: &[usize; 3], k: usize| vertices[t[k]];
        let face_normals: Vec<[f64; 3]> = triangles
            .iter()
            .map(|t| {
                unit(cross(
                    sub(corner(t, 1), corner(t, 0)),
                    sub(corner(t, 2), corner(t, 0)),
                ))
            })
            .collect();
        let mut edge_sum: HashMap<(usize, usize), [f64; 3]> = HashMap::new();
        let mut vertex_normals = vec![[0.0; 3]; vertices.len()];
        for (t, tri) in triangles.iter().enumerate() {
            for k in 0..3 {
                let (a, b) = (tri[k], tri[(k + 1) % 3]);
                let e = edge_sum.entry((a.min(b), a.max(b))).or_insert([0.0; 3]);
                *e = add(*e, face_normals[t]);
                // the angle at corner k
                let u = unit(sub(corner(tri, (k + 1) % 3), corner(tri, k)));
                let v = unit(sub(corner(tri, (k + 2) % 3), corner(tri, k)));
                let angle = dot(u, v).clamp(-1.0, 1.0).acos();
                vertex_normals[a] = add(vertex_normals[a], scale(face_normals[t], angle));
            }
        }
        let edge_normals = triangles
            .iter()
            .map(|tri| {
                std::array::from_fn(|k| {
                    let (a, b) = (tri[k], tri[(k + 1) % 3]);
                    edge_sum[&(a.min(b), a.max(b))]
                })
            })
            .collect();
        let tree = BoxTree::new(triangles.iter().map(|t| bounds(&vertices, t)).collect());
        TriangleSurface {
            vertices,
            triangles,
            face_normals,
            edge_normals,
            vertex_normals,
            tree,
        }
    }

    /// Number of triangles.
    pub fn triangle_count(&self) -> usize {
        self.triangles.len()
    }

    /// The closest triangle to `p`: (triangle, closest point, feature, distance²).
    fn closest(&self, p: [f64; 3]) -> (usize, [f64; 3], Feature, f64) {
        let found = self.tree.nearest(&p, |t| {
            let tri = self.triangles[t].map(|v| self.vertices[v]);
            let (y, f) = closest_on_triangle(p, tri);
            (dot(sub(p, y), sub(p, y)), (t, y, f))
        });
        let ((t, y, f), d2) = found.expect("a triangle surface has triangles");
        (t, y, f, d2)
    }

    /// Gap, normal and the gap's Hessian at `x` (mm): see the module doc.
    pub fn gap(&self, x: [f64; 3]) -> GapPoint {
        let (t, y, mut feature, _) = self.closest(x);
        let d = sub(x, y);
        // on an edge or vertex yet along the face's normal to 1e-10 of the
        // triangle's size (a point over the diagonal of a flat quad, rounding
        // at a triangle's border): the face's plane, not a rounded edge of
        // curvature 1/g, which for a point this close to the face would be huge
        if feature != Feature::Face {
            let n = self.face_normals[t];
            let lateral = norm(sub(d, scale(n, dot(d, n))));
            let tri = self.triangles[t].map(|v| self.vertices[v]);
            let size = (0..3)
                .map(|k| norm(sub(tri[(k + 1) % 3], tri[k])))
                .fold(0.0, f64::max);
            if lateral <= 1e-10 * size {
                feature = Feature::Face;
            }
        }
        let pseudo = match feature {
            Feature::Face => {
                let n = self.face_normals[t];
                return GapPoint {
                    gap: dot(d, n),
                    normal: n,
                    hessian: [[0.0; 3]; 3],
                };
            }
            Feature::Edge(k) => self.edge_normals[t][k],
            Feature::Vertex(k) => self.vertex_normals[self.triangles[t][k]],
        };
        let dist = norm(d);
        let g = if dot(d, pseudo) >= 0.0 { dist } else { -dist };
        if dist == 0.0 {
            return GapPoint {
                gap: 0.0,
                normal: unit(pseudo),
                hessian: [[0.0; 3]; 3],
            };
        }
        let n = scale(d, 1.0 / g);
        let e = match feature {
            Feature::Edge(k) => {
                let tri = self.triangles[t];
                unit(sub(self.vertices[tri[(k + 1) % 3]], self.vertices[tri[k]]))
            }
            _ => [0.0; 3],
        };
        let hessian = std::array::from_fn(|i| {
            std::array::from_fn(|j| {
                let delta = if i == j { 1.0 } else { 0.0 };
                (delta - e[i] * e[j] - n[i] * n[j]) / g
            })
        });
        GapPoint {
            gap: g,
            normal: n,
            hessian,
        }
    }
}

/// Every edge shared by exactly two triangles, once in each direction.
fn check_closed(tris: &[[usize; 3]]) -> Result<(), String> {
    let mut directed: HashMap<(usize, usize), usize> = HashMap::new();
    for (t, tri) in tris.iter().enumerate() {
        for k in 0..3 {
            let e = (tri[k], tri[(k + 1) % 3]);
            if let Some(other) = directed.insert(e, t) {
                return Err(format!(
                    "triangles {} and {} run along a shared edge in the same direction: the \
                     surface is not consistently oriented",
                    other + 1,
                    t + 1
                ));
            }
        }
    }
    for (&(a, b), &t) in &directed {
        if !directed.contains_key(&(b, a)) {
            return Err(format!(
                "an edge of triangle {} belongs to no other triangle: the surface is not \
                 closed (a master surface given as triangles must enclose the bone)",
                t + 1
            ));
        }
    }
    Ok(())
}

/// Closest point of triangle `t` to `p` and its feature (Ericson 2005,
/// §5.1.5: Voronoi regions of the vertices, edges, face).
fn closest_on_triangle(p: [f64; 3], t: [[f64; 3]; 3]) -> ([f64; 3], Feature) {
    let [a, b, c] = t;
    let (ab, ac, ap) = (sub(b, a), sub(c, a), sub(p, a));
    let (d1, d2) = (dot(ab, ap), dot(ac, ap));
    if d1 <= 0.0 && d2 <= 0.0 {
        return (a, Feature::Vertex(0));
    }
    let bp = sub(p, b);
    let (d3, d4) = (dot(ab, bp), dot(ac, bp));
    if d3 >= 0.0 && d4 <= d3 {
        return (b, Feature::Vertex(1));
    }
    let vc = d1 * d4 - d3 * d2;
    if vc <= 0.0 && d1 >= 0.0 && d3 <= 0.0 {
        let v = d1 / (d1 - d3);
        return (add(a, scale(ab, v)), Feature::Edge(0));
    }
    let cp = sub(p, c);
    let (d5, d6) = (dot(ab, cp), dot(ac, cp));
    if d6 >= 0.0 && d5 <= d6 {
        return (c, Feature::Vertex(2));
    }
    let vb = d5 * d2 - d1 * d6;
    if vb <= 0.0 && d2 >= 0.0 && d6 <= 0.0 {
        let w = d2 / (d2 - d6);
        return (add(a, scale(ac, w)), Feature::Edge(2));
    }
    let va = d3 * d6 - d5 * d4;
    if va <= 0.0 && (d4 - d3) >= 0.0 && (d5 - d6) >= 0.0 {
        let w = (d4 - d3) / ((d4 - d3) + (d5 - d6));
        return (add(b, scale(sub(c, b), w)), Feature::Edge(1));
    }
    let denom = 1.0 / (va + vb + vc);
    let (v, w) = (vb * denom, vc * denom);
    (add(a, add(scale(ab, v), scale(ac, w))), Feature::Face)
}

/// A shared handle on a [`TriangleSurface`]; equal when the same surface.
#[derive(Clone, Debug)]
pub struct TriangleMaster(pub std::sync::Arc<TriangleSurface>);

impl PartialEq for TriangleMaster {
    fn eq(&self, other: &Self) -> bool {
        std::sync::Arc::ptr_eq(&self.0, &other.0)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The box [lo, hi] as 12 outward triangles.
    pub(crate) fn box_triangles(lo: [f64; 3], hi: [f64; 3]) -> Vec<[[f64; 3]; 3]> {
        let v = |i: usize| {
            [
                if i & 1 == 1 { hi[0] } else { lo[0] },
                if i & 2 == 2 { hi[1] } else { lo[1] },
                if i & 4 == 4 { hi[2] } else { lo[2] },
            ]
        };
        // quads with outward counter-clockwise corners
        let quads = [
            [0, 2, 3, 1],
            [4, 5, 7, 6],
            [0, 1, 5, 4],
            [2, 6, 7, 3],
            [0, 4, 6, 2],
            [1, 3, 7, 5],
        ];
        quads
            .iter()
            .flat_map(|q| [[v(q[0]), v(q[1]), v(q[2])], [v(q[0]), v(q[2]), v(q[3])]])
            .collect()
    }

    #[test]
    fn a_box_gives_signed_distances_and_bad_surfaces_are_refused() {
        let tris = box_triangles([0.0; 3], [2.0, 1.0, 1.0]);
        let s = TriangleSurface::new(&tris).unwrap();
        // above the top face, inside, beyond an edge and a corner
        let g = s.gap([0.5, 0.5, 1.3]);
        assert!((g.gap - 0.3).abs() < 1e-14 && g.normal == [0.0, 0.0, 1.0]);
        assert!((s.gap([0.5, 0.5, 0.9]).gap + 0.1).abs() < 1e-14);
        let e = s.gap([2.3, 0.5, 1.4]);
        assert!((e.gap - 0.5).abs() < 1e-14, "{e:?}");
        // the rounded edge's curvature 1/g across it, none along y
        assert!((e.hessian[1][1]).abs() < 1e-14 && (e.hessian[0][0] - 0.64 / 0.5).abs() < 1e-12);
        let c = s.gap([-1.0, -1.0, -1.0]);
        assert!((c.gap - 3f64.sqrt()).abs() < 1e-14);
        // the hessian is ∂n/∂x: central differences at the edge point
        let h = 1e-6;
        for j in 0..3 {
            let mut p = [2.3, 0.5, 1.4];
            let mut m = p;
            p[j] += h;
            m[j] -= h;
            for i in 0..3 {
                let fd = (s.gap(p).normal[i] - s.gap(m).normal[i]) / (2.0 * h);
                assert!(
                    (fd - e.hessian[i][j]).abs() < 1e-8,
                    "{i}{j}: {fd} vs {:?}",
                    e.hessian
                );
            }
        }
        let mut open = tris.clone();
        open.pop();
        assert!(
            TriangleSurface::new(&open)
                .unwrap_err()
                .contains("not closed")
        );
        let mut flipped = tris.clone();
        flipped[3].swap(1, 2);
        assert!(
            TriangleSurface::new(&flipped)
                .unwrap_err()
                .contains("not consistently")
        );
        let inside_out: Vec<_> = tris.iter().map(|t| [t[0], t[2], t[1]]).collect();
        assert!(
            TriangleSurface::new(&inside_out)
                .unwrap_err()
                .contains("inside out")
        );
        let mut bad = tris.clone();
        bad[5][1][0] = f64::NAN;
        assert!(
            TriangleSurface::new(&bad)
                .unwrap_err()
                .contains("triangle 6")
        );
    }
}
