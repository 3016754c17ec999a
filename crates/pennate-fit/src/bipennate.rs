//! A whole muscle's fibres from the ultrasound primitive (issue 13 §4; thesis
//! ch. 6): the primitive's bipennate field — fibres at the pennation angle θ
//! to the muscle's line of action, on either side of a central tendon, each
//! side's fibres running towards the tendon as they go along the axis —
//! mapped onto a whole-muscle mesh as a nodal fibre field.
//!
//! At a reference point X with line of action `a` (unit), tendon normal `n`
//! (unit, made perpendicular to `a`) and tendon point `p(X)` — one given
//! point (a tendon plane), or by default the muscle's centre line at X's
//! axial position (a Gaussian-weighted mean of the nodes, so the tendon
//! follows a bowed muscle) — the signed distance to the tendon is
//! s = (X − p(X))·n and the fibre is
//!
//! f = cos θ a − sign(s) sin θ n,
//!
//! a unit vector at angle θ to `a` whose transverse part points at the tendon
//! (towards s = 0). On the tendon itself (|s| within 1e-9 of the mesh size,
//! or within [`BipennateOptions::tendon_half_width_mm`]) sign(s) = 0 and f = a: the mean of the two sides, which is what a
//! continuous nodal field takes there anyway. The primitive's own field
//! (`angle = "-20 * signum(Y - 8)"` about z, tendon at Y = 8) is this formula
//! with a = x, n = y, p = (·, 8, ·), θ = 20°.
//!
//! The line of action is either one global direction ([`MuscleAxis::Global`],
//! "along a named axis") or, element by element, the mesh's ξk direction
//! ([`MuscleAxis::Xi`]): at each node the normalised mean of dx/dξk at the
//! centres of the elements around it, so the fibres follow a curved muscle's
//! elements. Written here (no crate maps a pennation pattern onto a finite
//! element mesh); the field uses the geometry's interpolation
//! ([`crate::fibre::fibre_field_on_mesh`] with [`FibreBasis::Geometry`]), its
//! derivative parameters (cubic Hermite) zero.

use pennate_math::vec3::{dot, norm, scale, sub};
use pennate_mesh::{CoordinateSystem, Field, FieldKind, Mesh, ValueLabel};

use crate::error::FitError;
use crate::fibre::{FibreBasis, fibre_field_on_mesh};

/// The muscle's line of action.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum MuscleAxis {
    /// One direction for the whole muscle (any length, not zero).
    Global([f64; 3]),
    /// Element by element: the elements' ξk direction (k = 0, 1, 2 for ξ1,
    /// ξ2, ξ3), averaged at the nodes.
    Xi(usize),
}

/// How the primitive's fibres are laid into the muscle.
#[derive(Clone, Debug, PartialEq)]
pub struct BipennateOptions {
    /// The line of action.
    pub axis: MuscleAxis,
    /// The primitive's pennation angle θ (degrees, in [0, 90)).
    pub pennation_deg: f64,
    /// Normal of the central tendon plane; `None`: the direction across the
    /// axis in which the nodes spread most (the muscle's width; principal
    /// axis of the nodes' positions projected across the mean axis).
    pub tendon_normal: Option<[f64; 3]>,
    /// A point of the tendon plane (mm); `None`: the tendon follows the
    /// muscle's centre line — at each node the mean of the nodes weighted by
    /// a Gaussian of their axial distance (width: the axial extent over
    /// [`CENTRE_BANDWIDTH_DIVISOR`]), so a bowed muscle's tendon bows with it.
    pub tendon_point: Option<[f64; 3]>,
    /// Nodes within this distance of the tendon (mm) count as on it (f = a):
    /// on a fitted mesh the nodes meant to lie on the centre line lie there
    /// only to the fit's accuracy. 0: within round-off (1e-9 of the mesh size).
    pub tendon_half_width_mm: f64,
}

/// The mapped field and what was used.
#[derive(Clone, Debug)]
pub struct BipennateField {
    /// Field `fibres` (3 components x, y, z; unit vectors at the nodes).
    pub field: Field,
    /// The mean line of action (unit).
    pub axis: [f64; 3],
    /// The tendon plane's normal (unit, across the mean axis).
    pub tendon_normal: [f64; 3],
    /// The tendon plane's point (mm): the one given, else the mean of the
    /// nodes (the centre line passes near it).
    pub tendon_point: [f64; 3],
    /// Nodes on the side s > 0, on the side s < 0, and on the tendon.
    pub nodes_per_side: [usize; 3],
}

/// Reference position of each node that carries `geometry` (mm).
fn node_points(mesh: &Mesh, geometry: &Field) -> Vec<Option<[f64; 3]>> {
    (0..mesh.node_count())
        .map(|n| {
            let mut x = [0.0; 3];
            for (c, v) in x.iter_mut().enumerate() {
                *v = geometry.node_value(n, c, ValueLabel::Value, 0)?;
            }
            Some(x)
        })
        .collect()
}

fn unit(v: [f64; 3]) -> Option<[f64; 3]> {
    let l = norm(v);
    (l.is_finite() && l > 1e-12).then(|| scale(v, 1.0 / l))
}

/// `v` without its part along the unit vector `a`.
fn across(v: [f64; 3], a: [f64; 3]) -> [f64; 3] {
    sub(v, scale(a, dot(v, a)))
}

/// The line of action at each node (unit; `None` where the node has none).
fn node_axes(
    mesh: &Mesh,
    geometry: &Field,
    axis: MuscleAxis,
) -> Result<Vec<Option<[f64; 3]>>, FitError> {
    let k = match axis {
        MuscleAxis::Global(a) => {
            let a = unit(a).ok_or(FitError::BadOption {
                name: "axis",
                value: format!("{a:?}"),
                reason: "the line of action must be a finite non-zero vector",
            })?;
            return Ok(vec![Some(a); mesh.node_count()]);
        }
        MuscleAxis::Xi(k) if k < 3 => k,
        MuscleAxis::Xi(k) => {
            return Err(FitError::BadOption {
                name: "axis",
                value: format!("xi{}", k + 1),
                reason: "an element direction is xi1, xi2 or xi3",
            });
        }
    };
    let mut sums: Vec<Option<[f64; 3]>> = vec![None; mesh.node_count()];
    for e in 0..mesh.element_count() {
        let Some(ev) = geometry.evaluate(e, &[0.5; 3], 1) else {
            continue;
        };
        let t = [ev.dxi[0][k], ev.dxi[1][k], ev.dxi[2][k]];
        let Some(t) = unit(t) else { continue };
        for &n in &mesh.element(e).nodes {
            let s = sums[n].get_or_insert([0.0; 3]);
            // elements may run either way along the muscle: align with the first
            let t = if dot(*s, t) < 0.0 { scale(t, -1.0) } else { t };
            *s = [s[0] + t[0], s[1] + t[1], s[2] + t[2]];
        }
    }
    Ok(sums.into_iter().map(|s| s.and_then(unit)).collect())
}

/// The principal direction of largest spread of `points` about their
/// `centres` across the unit vector `a`: the leading eigenvector of the
/// covariance of the deviations projected across `a` (nalgebra's symmetric
/// eigensolver).
fn widest_across(points: &[[f64; 3]], centres: &[[f64; 3]], a: [f64; 3]) -> Option<[f64; 3]> {
    let mut c = nalgebra::Matrix3::<f64>::zeros();
    for (p, m) in points.iter().zip(centres) {
        let d = nalgebra::Vector3::from(across(sub(*p, *m), a));
        c += d * d.transpose();
    }
    let eig = c.symmetric_eigen();
    let k = eig.eigenvalues.imax();
    if eig.eigenvalues[k] <= 1e-12 * c.trace().max(f64::MIN_POSITIVE) {
        return None;
    }
    let v = eig.eigenvectors.column(k);
    unit(across([v[0], v[1], v[2]], a))
}

/// The central tendon line's point for a node at `x`: the mean of the nodes
/// weighted by exp(−(axial distance / h)²), so the line follows a curved
/// (bowed) muscle's centre from end to end.
fn centre_at(x: [f64; 3], used: &[[f64; 3]], axis: [f64; 3], h: f64) -> [f64; 3] {
    let t = dot(x, axis);
    let (mut sum, mut w) = ([0.0; 3], 0.0);
    for p in used {
        let wi = (-((dot(*p, axis) - t) / h).powi(2)).exp();
        sum = [0, 1, 2].map(|i| sum[i] + wi * p[i]);
        w += wi;
    }
    scale(sum, 1.0 / w)
}

/// The mean line of action, the tendon normal and the tendon point of each
/// node that carries the geometry.
type TendonFrame = ([f64; 3], [f64; 3], Vec<[f64; 3]>);

/// The [`TendonFrame`] of the nodes `used`.
fn tendon_frame(
    used: &[[f64; 3]],
    axes: &[Option<[f64; 3]>],
    options: &BipennateOptions,
) -> Result<TendonFrame, FitError> {
    let axis_sum =
        (axes.iter().flatten()).fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]);
    let axis = unit(axis_sum).ok_or(FitError::BadOption {
        name: "axis",
        value: format!("{:?}", options.axis),
        reason: "the mesh gives no line of action along it",
    })?;
    let (lo, hi) = (used.iter().map(|p| dot(*p, axis)))
        .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), t| {
            (l.min(t), h.max(t))
        });
    let h = ((hi - lo) / CENTRE_BANDWIDTH_DIVISOR).max(1e-9);
    let centres: Vec<[f64; 3]> = match options.tendon_point {
        Some(p) => vec![p; used.len()],
        None => used.iter().map(|x| centre_at(*x, used, axis, h)).collect(),
    };
    let normal = match options.tendon_normal {
        Some(n) => unit(across(n, axis)).ok_or(FitError::BadOption {
            name: "tendon_normal",
            value: format!("{n:?}"),
            reason: "the tendon normal must be finite and not along the line of action",
        })?,
        None => widest_across(used, &centres, axis).ok_or(FitError::BadOption {
            name: "tendon_normal",
            value: "none".into(),
            reason: "the mesh has no width across the line of action; name the normal",
        })?,
    };
    Ok((axis, normal, centres))
}

/// The tendon line's kernel width is the axial extent over this (an eighth:
/// wide enough to average a cross-section's nodes, narrow enough to follow a
/// bow of one belly length).
pub const CENTRE_BANDWIDTH_DIVISOR: f64 = 8.0;

/// Maps the bipennate primitive onto `mesh` (reference geometry `geometry`).
pub fn bipennate_field(
    mesh: &Mesh,
    geometry: &Field,
    options: &BipennateOptions,
) -> Result<BipennateField, FitError> {
    let w = options.tendon_half_width_mm;
    if !(w.is_finite() && w >= 0.0) {
        return Err(FitError::BadOption {
            name: "tendon_half_width",
            value: w.to_string(),
            reason: "the tendon's half-width is a distance in mm, at least 0",
        });
    }
    let theta = options.pennation_deg;
    if !(theta.is_finite() && (0.0..90.0).contains(&theta)) {
        return Err(FitError::BadOption {
            name: "pennation",
            value: theta.to_string(),
            reason: "the pennation angle is in degrees, at least 0 and below 90",
        });
    }
    let points = node_points(mesh, geometry);
    let axes = node_axes(mesh, geometry, options.axis)?;
    let used: Vec<[f64; 3]> = points.iter().flatten().copied().collect();
    if used.is_empty() {
        return Err(FitError::NoPoints);
    }
    let (axis, normal, centres) = tendon_frame(&used, &axes, options)?;
    let mean = scale(
        used.iter()
            .fold([0.0; 3], |s, p| [s[0] + p[0], s[1] + p[1], s[2] + p[2]]),
        1.0 / used.len() as f64,
    );
    let size = (used.iter().map(|p| norm(sub(*p, mean)))).fold(1.0, f64::max);
    let mut field = fibre_field_on_mesh(
        mesh,
        geometry,
        FibreBasis::Geometry,
        "fibres",
        FieldKind::General,
        CoordinateSystem::RectangularCartesian,
        &["x", "y", "z"],
    )?;
    let (c, s) = (theta.to_radians().cos(), theta.to_radians().sin());
    let mut sides = [0; 3];
    let mut k = 0; // index into `used` / `centres`
    for n in 0..mesh.node_count() {
        let Some(x) = points[n] else { continue };
        let centre = centres[k];
        k += 1;
        let Some(a) = axes[n] else { continue };
        // the tendon plane's normal across this node's own axis
        let nn = unit(across(normal, a)).unwrap_or(normal);
        let d = dot(sub(x, centre), normal);
        let side = if d.abs() <= (1e-9 * size).max(options.tendon_half_width_mm) {
            0.0
        } else {
            d.signum()
        };
        sides[if side == 0.0 {
            2
        } else if side > 0.0 {
            0
        } else {
            1
        }] += 1;
        let f = match side {
            0.0 => a,
            _ => [0, 1, 2].map(|i| c * a[i] - side * s * nn[i]),
        };
        for (dof, comp, label, _) in field.node_parameters(n) {
            field.values_mut()[dof] = if label == ValueLabel::Value {
                f[comp]
            } else {
                0.0
            };
        }
    }
    Ok(BipennateField {
        field,
        axis,
        tendon_normal: normal,
        tendon_point: options.tendon_point.unwrap_or(mean),
        nodes_per_side: sides,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pennate_mesh::generate::{BoxBasis, generate_box};

    fn box_mesh(basis: BoxBasis) -> pennate_mesh::generate::Generated {
        generate_box([48.0, 16.0, 8.0], [4, 4, 1], basis)
    }

    /// The pennation angle (degrees) of the fibre at (element, ξ) and its length.
    fn at(f: &Field, e: usize, xi: [f64; 3]) -> ([f64; 3], f64) {
        let v = f.evaluate(e, &xi, 0).unwrap().value;
        ([v[0], v[1], v[2]], norm([v[0], v[1], v[2]]))
    }

    #[test]
    fn a_box_gets_the_pennation_angle_on_each_side_and_unit_fibres() {
        let r = box_mesh(BoxBasis::QuadraticLagrange);
        let g = &r.coordinates;
        let opts = BipennateOptions {
            axis: MuscleAxis::Global([2.0, 0.0, 0.0]),
            pennation_deg: 20.0,
            tendon_normal: None,
            tendon_point: None,
            tendon_half_width_mm: 0.0,
        };
        let m = bipennate_field(&r.mesh, g, &opts).unwrap();
        // the box is widest along y: the tendon plane is y = 8
        assert!(
            (m.tendon_normal[1].abs() - 1.0).abs() < 1e-12,
            "{:?}",
            m.tendon_normal
        );
        assert!((m.tendon_point[1] - 8.0).abs() < 1e-12);
        let pts = node_points(&r.mesh, g);
        let t = 20f64.to_radians();
        let mut on = 0;
        for n in 0..r.mesh.node_count() {
            let x = pts[n].unwrap();
            let f = [0, 1, 2].map(|c| m.field.node_value(n, c, ValueLabel::Value, 0).unwrap());
            assert!(
                (norm(f) - 1.0).abs() < 1e-14,
                "node {n} at {x:?}: {f:?}, normal {:?}",
                m.tendon_normal
            );
            let want = if (x[1] - 8.0).abs() < 1e-9 {
                on += 1;
                [1.0, 0.0, 0.0]
            } else {
                // towards y = 8 as x grows: +y below the tendon, −y above
                let dir = -(x[1] - 8.0).signum();
                [t.cos(), dir * t.sin(), 0.0]
            };
            for c in 0..3 {
                assert!(
                    (f[c] - want[c]).abs() < 1e-14,
                    "node {n} at {x:?}: {f:?}, want {want:?}"
                );
            }
        }
        assert_eq!(on, m.nodes_per_side[2]);
        assert_eq!(on, 9 * 3, "one plane of 9 × 3 nodes on the tendon");
        // inside the elements that do not touch the tendon the interpolated
        // fibres keep the angle and unit length; the elements along it
        // interpolate between the sides (a nodal field cannot jump)
        let mut checked = 0;
        for e in 0..r.mesh.element_count() {
            let y = |xi: [f64; 3]| g.evaluate(e, &xi, 0).unwrap().value[1];
            let (y0, y1) = (y([0.0; 3]), y([1.0; 3]));
            if (y0 - 8.0).abs() < 1e-9 || (y1 - 8.0).abs() < 1e-9 {
                continue;
            }
            checked += 1;
            for xi in [[0.3, 0.2, 0.7], [0.9, 0.5, 0.1]] {
                let (f, len) = at(&m.field, e, xi);
                assert!((len - 1.0).abs() < 1e-12, "element {e}: length {len}");
                let deg = (f[0] / len).acos().to_degrees();
                assert!((deg - 20.0).abs() < 1e-9, "element {e}: {deg}°");
                assert!(
                    f[1] * (8.0 - y(xi)) > 0.0,
                    "element {e}: {f:?} not towards the tendon"
                );
            }
        }
        assert_eq!(checked, 8, "two of four element rows across the width");
    }

    #[test]
    fn the_element_axis_follows_the_elements_and_bad_options_are_refused() {
        let r = box_mesh(BoxBasis::LinearLagrange);
        let g = &r.coordinates;
        let mut opts = BipennateOptions {
            axis: MuscleAxis::Xi(0),
            pennation_deg: 15.0,
            tendon_normal: Some([0.0, 1.0, 0.3]),
            tendon_point: Some([0.0, 4.0, 0.0]),
            tendon_half_width_mm: 0.0,
        };
        let m = bipennate_field(&r.mesh, g, &opts).unwrap();
        assert!((m.axis[0] - 1.0).abs() < 1e-12, "{:?}", m.axis);
        // the named normal is taken across the axis as given (z part kept)
        assert!(m.tendon_normal[2] > 0.2);
        assert_eq!(m.nodes_per_side.iter().sum::<usize>(), r.mesh.node_count());
        for bad in [
            BipennateOptions {
                pennation_deg: 90.0,
                ..opts.clone()
            },
            BipennateOptions {
                pennation_deg: f64::NAN,
                ..opts.clone()
            },
            BipennateOptions {
                axis: MuscleAxis::Xi(3),
                ..opts.clone()
            },
            BipennateOptions {
                axis: MuscleAxis::Global([0.0; 3]),
                ..opts.clone()
            },
            BipennateOptions {
                tendon_normal: Some([1.0, 0.0, 0.0]),
                ..opts.clone()
            },
            BipennateOptions {
                tendon_half_width_mm: -1.0,
                ..opts.clone()
            },
        ] {
            let e = bipennate_field(&r.mesh, g, &bad).unwrap_err().to_string();
            assert!(e.starts_with("option "), "{e}");
        }
        opts.tendon_normal = None;
        assert!(bipennate_field(&r.mesh, g, &opts).is_ok());
    }

    #[test]
    fn the_tendon_follows_a_bowed_muscle_s_centre_line() {
        let mut r = box_mesh(BoxBasis::QuadraticLagrange);
        let rest = node_points(&r.mesh, &r.coordinates);
        // bow the box sideways (y) by 6 mm at mid-length
        for (n, x) in rest.iter().enumerate() {
            let x = x.unwrap();
            let y = x[1] + 6.0 * (std::f64::consts::PI * x[0] / 48.0).sin();
            r.coordinates.set_node_value(n, 1, ValueLabel::Value, 0, y);
        }
        let g = &r.coordinates;
        let mut opts = BipennateOptions {
            axis: MuscleAxis::Global([1.0, 0.0, 0.0]),
            pennation_deg: 20.0,
            tendon_normal: None,
            tendon_point: None,
            tendon_half_width_mm: 0.0,
        };
        // nodes of one side of the straight box's mid-plane point to the other
        let wrong_side = |m: &BipennateField| {
            (0..r.mesh.node_count())
                .filter(|&n| {
                    let y0 = rest[n].unwrap()[1];
                    let fy = m.field.node_value(n, 1, ValueLabel::Value, 0).unwrap();
                    (y0 - 8.0).abs() >= 2.0 && fy * (y0 - 8.0) >= 0.0
                })
                .count()
        };
        let m = bipennate_field(&r.mesh, g, &opts).unwrap();
        assert!(m.tendon_normal[1].abs() > 0.99, "{:?}", m.tendon_normal);
        assert_eq!(wrong_side(&m), 0);
        // a flat plane through the nodes' mean cuts across the bow
        opts.tendon_point = Some(m.tendon_point);
        let flat = bipennate_field(&r.mesh, g, &opts).unwrap();
        assert!(wrong_side(&flat) > 0);
    }
}
