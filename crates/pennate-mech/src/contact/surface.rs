//! Rigid analytic master surfaces: the signed normal gap of a point, the unit
//! outward normal (the gap's gradient) and the gap's Hessian (the surface's
//! curvature seen from the point), which the consistent contact tangent needs.
//!
//! Each surface bounds a rigid solid; the deformable body lies outside it, so
//! the gap g is the signed distance to the surface, positive outside the solid,
//! and penetration is g < 0. Written by hand: the three closed forms are a few
//! lines each, and no crate provides signed distances with their second
//! derivatives.

use pennate_math::vec3::{dot, norm, sub};

use super::mesh_master::MeshMaster;
use super::triangles::TriangleMaster;

/// A rigid master surface (mm), analytic or faces of a mesh, in its position
/// at load 0; the pair's prescribed rigid motion translates it with the load.
#[derive(Clone, Debug, PartialEq)]
pub enum RigidSurface {
    /// The plane through `point` with unit `normal` pointing towards the body
    /// (the rigid half-space is behind it).
    Plane {
        /// A point of the plane (mm).
        point: [f64; 3],
        /// Unit normal towards the deformable body.
        normal: [f64; 3],
    },
    /// A solid circular cylinder (a bone shaft): its axis through `point` along
    /// the unit vector `axis`, radius `radius`; the body lies outside it.
    Cylinder {
        /// A point on the axis (mm).
        point: [f64; 3],
        /// Unit axis direction.
        axis: [f64; 3],
        /// Radius (mm).
        radius: f64,
    },
    /// A solid sphere; the body lies outside it.
    Sphere {
        /// Centre (mm).
        centre: [f64; 3],
        /// Radius (mm).
        radius: f64,
    },
    /// Boundary faces of a rigid mesh (a bone); the body lies on the side the
    /// faces' outward normals point to ([`super::mesh_master`]).
    Mesh(MeshMaster),
    /// A closed, outward-oriented triangle surface (an STL bone); the body
    /// lies outside it ([`super::triangles`]).
    Triangles(TriangleMaster),
}

/// Gap, normal and curvature of a surface at one point.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct GapPoint {
    /// Signed normal gap (mm): positive apart, negative in penetration.
    pub gap: f64,
    /// Unit normal of the surface at the closest point, towards the body (∂g/∂x).
    pub normal: [f64; 3],
    /// ∂²g/∂x² (1/mm): zero for a plane, (I − n nᵀ)/r for a sphere of radius
    /// r seen at distance r, (I − a aᵀ − n nᵀ)/r for a cylinder.
    pub hessian: [[f64; 3]; 3],
}

const ZERO3: [[f64; 3]; 3] = [[0.0; 3]; 3];

impl RigidSurface {
    /// The surface's name in the problem file (`plane`, `cylinder`, `sphere`,
    /// `mesh`, `stl`).
    pub fn kind(&self) -> &'static str {
        match self {
            RigidSurface::Plane { .. } => "plane",
            RigidSurface::Cylinder { .. } => "cylinder",
            RigidSurface::Sphere { .. } => "sphere",
            RigidSurface::Mesh(_) => "mesh",
            RigidSurface::Triangles(_) => "stl",
        }
    }

    /// Checks the parameters: finite, unit directions (within 1e-9), positive
    /// radii. The error names the parameter.
    pub fn validate(&self) -> Result<(), String> {
        let finite = |name: &str, v: &[f64]| {
            if v.iter().all(|x| x.is_finite()) {
                Ok(())
            } else {
                Err(format!("{} {name} {v:?} is not finite", self.kind()))
            }
        };
        let unit = |name: &str, v: [f64; 3]| {
            finite(name, &v)?;
            if (norm(v) - 1.0).abs() > 1e-9 {
                return Err(format!(
                    "{} {name} {v:?} is not a unit vector (length {})",
                    self.kind(),
                    norm(v)
                ));
            }
            Ok(())
        };
        let radius = |r: f64| {
            if r.is_finite() && r > 0.0 {
                Ok(())
            } else {
                Err(format!(
                    "{} radius {r} must be finite and > 0 (mm)",
                    self.kind()
                ))
            }
        };
        match *self {
            RigidSurface::Plane { point, normal } => {
                finite("point", &point)?;
                unit("normal", normal)
            }
            RigidSurface::Cylinder {
                point,
                axis,
                radius: r,
            } => {
                finite("point", &point)?;
                unit("axis", axis)?;
                radius(r)
            }
            RigidSurface::Sphere { centre, radius: r } => {
                finite("centre", &centre)?;
                radius(r)
            }
            // checked when it was built (MeshSurface::new)
            RigidSurface::Mesh(_) | RigidSurface::Triangles(_) => Ok(()),
        }
    }

    /// Gap, normal and Hessian at point `x` (mm) with the surface translated
    /// by `shift` (mm).
    pub fn gap(&self, x: [f64; 3], shift: [f64; 3]) -> GapPoint {
        match *self {
            RigidSurface::Mesh(ref m) => m.0.gap(sub(x, shift)),
            RigidSurface::Triangles(ref t) => t.0.gap(sub(x, shift)),
            RigidSurface::Plane { point, normal } => {
                let d = sub(sub(x, point), shift);
                GapPoint {
                    gap: dot(d, normal),
                    normal,
                    hessian: ZERO3,
                }
            }
            RigidSurface::Sphere { centre, radius } => {
                let d = sub(sub(x, centre), shift);
                radial(d, radius, None)
            }
            RigidSurface::Cylinder {
                point,
                axis,
                radius,
            } => {
                let d = sub(sub(x, point), shift);
                let along = dot(d, axis);
                let perp = [
                    d[0] - along * axis[0],
                    d[1] - along * axis[1],
                    d[2] - along * axis[2],
                ];
                radial(perp, radius, Some(axis))
            }
        }
    }
}

/// Gap of a point at offset `d` from a sphere's centre (or, with `axis`, at
/// perpendicular offset `d` from a cylinder's axis): g = |d| − R, n = d/|d|,
/// ∂²g/∂x² = (I − [a aᵀ] − n nᵀ)/|d|.
fn radial(d: [f64; 3], radius: f64, axis: Option<[f64; 3]>) -> GapPoint {
    let r = norm(d);
    if !(r > 1e-12 * radius) {
        // on the centre (axis): no closest point; any direction is one, and the
        // point is a full radius deep, far outside any tolerance
        let normal = match axis {
            Some(a) if a[0].abs() < 0.9 => orthogonal(a, [1.0, 0.0, 0.0]),
            Some(a) => orthogonal(a, [0.0, 1.0, 0.0]),
            None => [1.0, 0.0, 0.0],
        };
        return GapPoint {
            gap: -radius,
            normal,
            hessian: ZERO3,
        };
    }
    let n = [d[0] / r, d[1] / r, d[2] / r];
    let mut h = ZERO3;
    for i in 0..3 {
        for j in 0..3 {
            let delta = if i == j { 1.0 } else { 0.0 };
            let aa = axis.map_or(0.0, |a| a[i] * a[j]);
            h[i][j] = (delta - aa - n[i] * n[j]) / r;
        }
    }
    GapPoint {
        gap: r - radius,
        normal: n,
        hessian: h,
    }
}

/// The unit vector along the part of `v` orthogonal to the unit vector `a`.
fn orthogonal(a: [f64; 3], v: [f64; 3]) -> [f64; 3] {
    let s = dot(a, v);
    let w = [v[0] - s * a[0], v[1] - s * a[1], v[2] - s * a[2]];
    let l = norm(w);
    [w[0] / l, w[1] / l, w[2] / l]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn surfaces() -> Vec<RigidSurface> {
        let a = [0.6, 0.0, 0.8];
        vec![
            RigidSurface::Plane {
                point: [0.1, 0.2, 0.3],
                normal: [0.0, 0.6, 0.8],
            },
            RigidSurface::Cylinder {
                point: [0.0, 0.0, 0.0],
                axis: a,
                radius: 0.7,
            },
            RigidSurface::Sphere {
                centre: [0.2, -0.1, 0.0],
                radius: 0.5,
            },
        ]
    }

    /// The normal is the gap's gradient and the Hessian the normal's, by
    /// central differences.
    #[test]
    fn normal_and_hessian_are_the_gap_derivatives() {
        let x = [0.9, 0.4, -0.3];
        let shift = [0.05, -0.02, 0.01];
        let h = 1e-6;
        for s in surfaces() {
            let g = s.gap(x, shift);
            for k in 0..3 {
                let mut xp = x;
                let mut xm = x;
                xp[k] += h;
                xm[k] -= h;
                let (gp, gm) = (s.gap(xp, shift), s.gap(xm, shift));
                let dg = (gp.gap - gm.gap) / (2.0 * h);
                assert!((dg - g.normal[k]).abs() < 1e-8, "{}: ∂g/∂x{k}", s.kind());
                for i in 0..3 {
                    let dn = (gp.normal[i] - gm.normal[i]) / (2.0 * h);
                    assert!((dn - g.hessian[i][k]).abs() < 1e-7, "{}: H{i}{k}", s.kind());
                }
            }
        }
    }

    #[test]
    fn gaps_are_signed_distances() {
        let s = RigidSurface::Sphere {
            centre: [0.0; 3],
            radius: 2.0,
        };
        assert!((s.gap([0.0, 3.0, 0.0], [0.0; 3]).gap - 1.0).abs() < 1e-15);
        assert!((s.gap([0.0, 3.0, 0.0], [0.0, 1.5, 0.0]).gap + 0.5).abs() < 1e-15);
        let c = RigidSurface::Cylinder {
            point: [0.0; 3],
            axis: [0.0, 0.0, 1.0],
            radius: 1.0,
        };
        assert!((c.gap([0.0, 0.5, 7.0], [0.0; 3]).gap + 0.5).abs() < 1e-15);
        let bad = RigidSurface::Plane {
            point: [0.0, f64::NAN, 0.0],
            normal: [0.0, 0.0, 1.0],
        };
        assert!(bad.validate().unwrap_err().contains("point"));
        let bad = RigidSurface::Sphere {
            centre: [0.0; 3],
            radius: f64::INFINITY,
        };
        assert!(bad.validate().unwrap_err().contains("radius"));
    }
}
