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
    /// `surface` turned with the load about a point ([`RigidRotation`]; a
    /// bone rotating about its joint), then translated by the pair's motion.
    Rotated {
        /// The surface at load 0 (not itself `Rotated`).
        surface: Box<RigidSurface>,
        /// The rotation at full load and its centre.
        rotation: RigidRotation,
    },
}

/// A rigid rotation ramped with the load: the rotation vector `rotation`
/// (rad; axis × angle, right-handed) at full load, scaled by the load, about
/// `centre` (mm, at load 0). With a translation t (the pair's motion), a
/// point p of the body moves to c + R(L ω)(p − c) + L t at load L: the
/// rotation first, about the body's own (material) centre, then the
/// translation, which carries the centre along — so the centre is where the
/// body's joint is at rest, and its path is the translation alone (the
/// convention of a bone turning about its joint while the joint moves).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RigidRotation {
    /// Rotation vector at full load (rad).
    pub rotation: [f64; 3],
    /// Centre of rotation at load 0 (mm).
    pub centre: [f64; 3],
}

impl RigidRotation {
    /// The rotation matrix at `load` (Rodrigues' formula, by nalgebra).
    pub fn matrix(&self, load: f64) -> [[f64; 3]; 3] {
        let w = self.rotation.map(|v| v * load);
        let r = nalgebra::Rotation3::new(nalgebra::Vector3::new(w[0], w[1], w[2]));
        let m = r.matrix();
        [0, 1, 2].map(|i| [0, 1, 2].map(|j| m[(i, j)]))
    }

    /// Where point `p` (mm, at load 0) of the body is at `load` with the
    /// translation `motion` (mm at full load): c + R (p − c) + load·motion.
    pub fn place(&self, p: [f64; 3], motion: [f64; 3], load: f64) -> [f64; 3] {
        let r = self.matrix(load);
        let d = sub(p, self.centre);
        let rd = mat_vec(&r, d);
        [0, 1, 2].map(|i| self.centre[i] + rd[i] + load * motion[i])
    }
}

/// `m v`.
fn mat_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    m.map(|row| dot(row, v))
}

/// `mᵀ v`.
fn mat_t_vec(m: &[[f64; 3]; 3], v: [f64; 3]) -> [f64; 3] {
    [0, 1, 2].map(|j| m[0][j] * v[0] + m[1][j] * v[1] + m[2][j] * v[2])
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
            RigidSurface::Rotated { surface, .. } => surface.kind(),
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
            RigidSurface::Rotated {
                ref surface,
                rotation,
            } => {
                finite("rotation", &rotation.rotation)?;
                finite("rotation centre", &rotation.centre)?;
                if matches!(**surface, RigidSurface::Rotated { .. }) {
                    return Err("a rotated surface is rotated once: combine the rotations".into());
                }
                surface.validate()
            }
        }
    }

    /// Gap, normal and Hessian at point `x` (mm) at load `load` of a pair
    /// whose surface moves by `motion` (mm at full load): translated by
    /// load·motion, and a [`RigidSurface::Rotated`] turned first
    /// ([`RigidRotation`]). The point is taken into the surface's load-0
    /// frame, X = c + Rᵀ(x − load·motion − c), and the surface's normal and
    /// Hessian there turned back: n = R n₀, H = R H₀ Rᵀ (the gap is a
    /// distance, unchanged by the rigid motion).
    pub fn gap_at_load(&self, x: [f64; 3], motion: [f64; 3], load: f64) -> GapPoint {
        let shift = motion.map(|m| m * load);
        let RigidSurface::Rotated { surface, rotation } = self else {
            return self.gap(x, shift);
        };
        let r = rotation.matrix(load);
        let d = mat_t_vec(&r, sub(sub(x, shift), rotation.centre));
        let local = [0, 1, 2].map(|i| rotation.centre[i] + d[i]);
        let g0 = surface.gap(local, [0.0; 3]);
        let mut hessian = ZERO3;
        for (i, row) in hessian.iter_mut().enumerate() {
            for (j, h) in row.iter_mut().enumerate() {
                for k in 0..3 {
                    for l in 0..3 {
                        *h += r[i][k] * g0.hessian[k][l] * r[j][l];
                    }
                }
            }
        }
        GapPoint {
            gap: g0.gap,
            normal: mat_vec(&r, g0.normal),
            hessian,
        }
    }

    /// Gap, normal and Hessian at point `x` (mm) with the surface translated
    /// by `shift` (mm); a [`RigidSurface::Rotated`] unturned (its load-0
    /// position; [`Self::gap_at_load`] turns it).
    pub fn gap(&self, x: [f64; 3], shift: [f64; 3]) -> GapPoint {
        match *self {
            RigidSurface::Rotated { ref surface, .. } => surface.gap(x, shift),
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

    /// A rotated cylinder (axis and point turned in closed form) is the
    /// cylinder whose axis and point are turned and translated: gap, normal
    /// and Hessian to 1e-12 at loads 1 and 0.4; the rotation matrix is the
    /// closed-form one for 90° about z; a sphere turned about its own
    /// centre is unchanged; non-finite rotations are refused.
    #[test]
    fn a_rotated_surface_is_the_surface_moved_in_closed_form() {
        let rot = RigidRotation {
            rotation: [0.3, -0.5, 0.9],
            centre: [1.0, 2.0, -0.5],
        };
        let motion = [0.2, -0.1, 0.4];
        let (point, axis) = ([0.1, 0.3, 0.0], [0.6, 0.0, 0.8]);
        let base = RigidSurface::Cylinder {
            point,
            axis,
            radius: 0.7,
        };
        let turned = RigidSurface::Rotated {
            surface: Box::new(base.clone()),
            rotation: rot,
        };
        for load in [1.0, 0.4] {
            let r = rot.matrix(load);
            let moved = RigidSurface::Cylinder {
                point: rot.place(point, motion, load),
                axis: mat_vec(&r, axis),
                radius: 0.7,
            };
            for x in [[0.9, 0.4, -0.3], [2.0, 1.0, 1.5], [-1.0, 0.5, 0.2]] {
                let (a, b) = (turned.gap_at_load(x, motion, load), moved.gap(x, [0.0; 3]));
                assert!((a.gap - b.gap).abs() < 1e-12, "{load}: {a:?} {b:?}");
                for i in 0..3 {
                    assert!((a.normal[i] - b.normal[i]).abs() < 1e-12);
                    for j in 0..3 {
                        assert!((a.hessian[i][j] - b.hessian[i][j]).abs() < 1e-12);
                    }
                }
            }
        }
        let quarter = RigidRotation {
            rotation: [0.0, 0.0, std::f64::consts::FRAC_PI_2],
            centre: [0.0; 3],
        };
        let m = quarter.matrix(1.0);
        let want = [[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]];
        for i in 0..3 {
            for j in 0..3 {
                assert!((m[i][j] - want[i][j]).abs() < 1e-15);
            }
        }
        let sphere = RigidSurface::Sphere {
            centre: rot.centre,
            radius: 0.5,
        };
        let spun = RigidSurface::Rotated {
            surface: Box::new(sphere.clone()),
            rotation: rot,
        };
        let x = [1.3, 2.2, -0.1];
        let (a, b) = (spun.gap_at_load(x, motion, 1.0), sphere.gap(x, motion));
        assert!(
            (a.gap - b.gap).abs() < 1e-14
                && (0..3).all(|i| (a.normal[i] - b.normal[i]).abs() < 1e-14)
        );
        assert_eq!(turned.kind(), "cylinder");
        assert!(turned.validate().is_ok());
        for bad in [
            RigidRotation {
                rotation: [f64::NAN, 0.0, 0.0],
                ..rot
            },
            RigidRotation {
                centre: [0.0, f64::INFINITY, 0.0],
                ..rot
            },
        ] {
            let s = RigidSurface::Rotated {
                surface: Box::new(base.clone()),
                rotation: bad,
            };
            assert!(s.validate().unwrap_err().contains("rotation"), "{bad:?}");
        }
        let twice = RigidSurface::Rotated {
            surface: Box::new(turned.clone()),
            rotation: rot,
        };
        assert!(twice.validate().is_err());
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
