//! The Land et al. 2015 truncated ellipsoid with a non-collapsed apex: an
//! O-grid ("butterfly") cap of regular hexahedra in place of the ring of
//! elements collapsed onto the axis.
//!
//! Why: in the collapsed mesh ([`super::land_ellipsoid`]) the apex elements
//! have a face squeezed onto the axis, so their Jacobian vanishes there and
//! the Gauss points next to the axis carry weights ∝ their distance to it.
//! The trilinear pressure barely constrains J at those points, and with four
//! elements through the wall problem 3's active tension flattens them until
//! one inverts at a third of the load (docs/notes/active.md). The O-grid used
//! for spheres and cylinders in hexahedral meshing has no degenerate element
//! at the pole (as the tetrahedral apex of mechbench and FEniCSx has none);
//! it takes that four-layer problem to 43 % of the load, where regular cap
//! elements next to the axis flatten in turn (the helix field's singularity
//! at the pole, not the element shape, is then what fails; see the notes).
//! Here the first row of elements from the apex
//! (normalised meridian coordinate u ∈ [0, 1/n₂]) is replaced by a square
//! block of (n₁/4)² elements and one transition ring of n₁ elements; every
//! other element, its numbering and its face groups are those of the
//! collapsed mesh.
//!
//! The cap is laid out in the azimuthal-equidistant chart of the apex,
//! P = u (cos ψ, sin ψ) with u the normalised angle from the apex, and placed
//! on the wall by `x = r_s sin(u φ_b) P/u`, `z = −r_l cos(u φ_b)`, a smooth map
//! of P (φ_b = π − arccos(5/r_l) is the base angle of the layer), so the cap
//! elements are as regular in 3-D as in the chart.

use std::f64::consts::{FRAC_PI_4, PI, SQRT_2};

use super::{Generated, nodes_of_faces};
use crate::basis::Basis1D;
use crate::error::MeshError;
use crate::faces::FaceRef;
use crate::generate::BoxBasis;
use crate::labels::ValueLabel;

/// Half-width of the cap's square in units of the cap radius u_c (its corners
/// lie at √2·0.5 = 0.71 u_c), and how far its sides bulge towards the circle
/// (0 straight, 1 on the circle): the sides' middles lie at 0.6 u_c, so the
/// transition ring is 0.29–0.4 u_c thick and no element angle approaches 180°.
const HALF_WIDTH: f64 = 0.5;
const BULGE: f64 = 0.5;

/// The Land ellipsoid of [`super::land_ellipsoid`] (same radii, base plane,
/// ξ directions, element numbering of the `counts` grid and groups
/// `endocardium`, `epicardium`, `base`, `apex_endocardium`, `apex_epicardium`)
/// with the collapsed first row of apex elements replaced by an O-grid cap:
/// elements `n₁n₂n₃ + 1 …` are a square block of (n₁/4) × (n₁/4) × n₃
/// regular elements about the axis, and the first row of the grid is a
/// transition ring from the square to the circle u = 1/n₂. Lagrange bases
/// only; n₁ must be a multiple of 4 (and n₁/4 × the basis order even, so that
/// the square's nodes meet the ring's).
pub fn land_ellipsoid_capped(counts: [usize; 3], basis: BoxBasis) -> Result<Generated, MeshError> {
    let [n1, n2, n3] = counts;
    let b1 = basis.lagrange_1d().ok_or_else(|| {
        MeshError::Invalid(
            "mesh.apex = \"capped\" is built for Lagrange bases: use basis = \"quadratic-lagrange\" \
             (or apex = \"collapsed\" for cubic Hermite)"
                .into(),
        )
    })?;
    let order = b1.node_count() - 1;
    if n1 < 4 || n1 % 4 != 0 || (n1 / 4 * order) % 2 != 0 {
        return Err(MeshError::Invalid(format!(
            "mesh.elements[0] = {n1}: a capped apex needs a multiple of 4 elements around \
             (and elements/4 × basis order even), e.g. 8, 12, 16"
        )));
    }
    if n2 < 2 || n3 < 1 {
        return Err(MeshError::Invalid(format!(
            "mesh.elements = {counts:?}: a capped apex needs at least 2 elements from apex to base"
        )));
    }
    let m = n1 / 4;
    let u_cap = 1.0 / n2 as f64;
    let ring = move |p: [f64; 3]| {
        // ξ1 = θ around, ξ2 = u apex → base, ξ3 = t; the chart angle ψ = θ + π
        // reproduces the collapsed mesh's x = r_s sin ν cos θ with ν = uφ_b − π
        let (psi, v, t) = (2.0 * PI * p[0] + PI, p[1], p[2]);
        let dir = [psi.cos(), psi.sin()];
        let chart = if v >= u_cap {
            [v * dir[0], v * dir[1]]
        } else {
            let s = v / u_cap;
            let b = cap_boundary(psi, u_cap);
            [
                (1.0 - s) * b[0] + s * u_cap * dir[0],
                (1.0 - s) * b[1] + s * u_cap * dir[1],
            ]
        };
        place(chart, t)
    };
    // ξ1 → b, ξ2 → a keeps the ring's orientation (ψ, u) in the chart
    let square = move |p: [f64; 3]| place(coons(2.0 * p[1] - 1.0, 2.0 * p[0] - 1.0, u_cap), p[2]);
    let mut g = lagrange_blocks(&[(counts, &ring), ([m, m, n3], &square)], b1);
    add_groups(&mut g, counts, m);
    Ok(g)
}

/// The cap's boundary in the chart at chart angle ψ: the square of half-width
/// `HALF_WIDTH·u_cap`, its perimeter parametrised uniformly in ψ (each side
/// spans 90°), bulged by `BULGE` towards the circle through its corners.
fn cap_boundary(psi: f64, u_cap: f64) -> [f64; 2] {
    let q = square_point(psi);
    let h = HALF_WIDTH * u_cap;
    [
        h * ((1.0 - BULGE) * q[0] + BULGE * SQRT_2 * psi.cos()),
        h * ((1.0 - BULGE) * q[1] + BULGE * SQRT_2 * psi.sin()),
    ]
}

/// The point (a, b) of the square's boundary |a|, |b| ≤ 1 at perimeter
/// angle ψ: side a = 1 spans ψ ∈ [−45°, 45°] with b = ψ/45°, and so on
/// anticlockwise.
fn square_point(psi: f64) -> [f64; 2] {
    let w = (psi + FRAC_PI_4).rem_euclid(2.0 * PI) - FRAC_PI_4; // in [−π/4, 7π/4)
    let side = ((w + FRAC_PI_4) / (PI / 2.0)).floor().clamp(0.0, 3.0) as usize;
    let s = (w - side as f64 * PI / 2.0) / FRAC_PI_4; // in [−1, 1]
    match side {
        0 => [1.0, s],
        1 => [-s, 1.0],
        2 => [-1.0, -s],
        _ => [s, -1.0],
    }
}

/// The perimeter angle of a point (a, b) on the square's boundary (inverse of
/// [`square_point`]).
fn boundary_angle(a: f64, b: f64) -> f64 {
    if a == 1.0 {
        FRAC_PI_4 * b
    } else if b == 1.0 {
        PI / 2.0 - FRAC_PI_4 * a
    } else if a == -1.0 {
        PI - FRAC_PI_4 * b
    } else {
        1.5 * PI + FRAC_PI_4 * a
    }
}

/// The square block's interior: the transfinite (Coons) interpolation of its
/// four boundary curves, at (a, b) ∈ [−1, 1]².
fn coons(a: f64, b: f64, u_cap: f64) -> [f64; 2] {
    let edge = |a: f64, b: f64| cap_boundary(boundary_angle(a, b), u_cap);
    let (s, r) = (0.5 * (a + 1.0), 0.5 * (b + 1.0));
    let (l, rr, bot, top) = (edge(-1.0, b), edge(1.0, b), edge(a, -1.0), edge(a, 1.0));
    let (p00, p10, p01, p11) = (
        edge(-1.0, -1.0),
        edge(1.0, -1.0),
        edge(-1.0, 1.0),
        edge(1.0, 1.0),
    );
    std::array::from_fn(|c| {
        (1.0 - s) * l[c] + s * rr[c] + (1.0 - r) * bot[c] + r * top[c]
            - ((1.0 - s) * (1.0 - r) * p00[c]
                + s * (1.0 - r) * p10[c]
                + (1.0 - s) * r * p01[c]
                + s * r * p11[c])
    })
}

/// The wall point of chart point `p` at transmural coordinate `t`:
/// `x, y = r_s sin(u φ_b) p/u`, `z = −r_l cos(u φ_b)` with u = |p|.
fn place(p: [f64; 2], t: f64) -> [f64; 3] {
    let r_s = 7.0 + 3.0 * t;
    let r_l = 17.0 + 3.0 * t;
    let phi_b = PI - (5.0 / r_l).acos();
    let u = p[0].hypot(p[1]);
    let phi = u * phi_b;
    let sin_over_u = if u > 1e-300 { phi.sin() / u } else { phi_b };
    [
        r_s * sin_over_u * p[0],
        r_s * sin_over_u * p[1],
        -r_l * phi.cos(),
    ]
}

/// The map of one block's unit parameter box to space.
type BlockMap<'a> = &'a dyn Fn([f64; 3]) -> [f64; 3];

/// A Lagrange mesh (`b1` in every direction) of several blocks, each `counts`
/// elements over the unit parameter box placed by its map; nodes at coincident
/// positions (within and across blocks) are merged. Elements are numbered
/// block by block, each block's as [`super::lagrange_from_map`] numbers them.
fn lagrange_blocks(blocks: &[([usize; 3], BlockMap)], b1: Basis1D) -> Generated {
    let order = b1.node_count() - 1;
    let p = order + 1;
    let mut pos = Vec::new();
    let mut element_points = Vec::new();
    for (counts, map) in blocks {
        let ng = counts.map(|c| c * order + 1);
        let first = pos.len();
        for k in 0..ng[2] {
            for j in 0..ng[1] {
                for i in 0..ng[0] {
                    let q = [i, j, k];
                    pos.push(map(std::array::from_fn(|d| {
                        q[d] as f64 / (ng[d] - 1) as f64
                    })));
                }
            }
        }
        let gidx = |i: usize, j: usize, k: usize| first + i + ng[0] * (j + ng[1] * k);
        for ek in 0..counts[2] {
            for ej in 0..counts[1] {
                for ei in 0..counts[0] {
                    let mut pts = Vec::with_capacity(p * p * p);
                    for c in 0..p {
                        for b in 0..p {
                            for a in 0..p {
                                pts.push(gidx(ei * order + a, ej * order + b, ek * order + c));
                            }
                        }
                    }
                    element_points.push(pts);
                }
            }
        }
    }
    super::lagrange_generated(b1, &pos, &element_points)
}

/// The face groups of the collapsed mesh plus the cap's faces on the two
/// surfaces, and the apex node of each surface (found by position).
fn add_groups(g: &mut Generated, counts: [usize; 3], m: usize) {
    let [n1, n2, n3] = counts;
    let eidx = |i: usize, j: usize, k: usize| i + n1 * (j + n2 * k);
    let cap = |i: usize, j: usize, k: usize| n1 * n2 * n3 + i + m * (j + m * k);
    let surface = |k: usize, side: usize| -> Vec<FaceRef> {
        let ring =
            (0..n2).flat_map(move |j| (0..n1).map(move |i| FaceRef::new(eidx(i, j, k), 2, side)));
        let square =
            (0..m).flat_map(move |j| (0..m).map(move |i| FaceRef::new(cap(i, j, k), 2, side)));
        ring.chain(square).collect()
    };
    let base: Vec<FaceRef> = (0..n3)
        .flat_map(|k| (0..n1).map(move |i| FaceRef::new(eidx(i, n2 - 1, k), 1, 1)))
        .collect();
    for (name, faces) in [
        ("endocardium", surface(0, 0)),
        ("epicardium", surface(n3 - 1, 1)),
        ("base", base),
    ] {
        let nodes = nodes_of_faces(&g.mesh, &g.coordinates, &faces);
        let grp = g.mesh.group_mut(name);
        grp.faces = faces;
        grp.nodes = nodes;
    }
    for (name, z) in [("apex_endocardium", -17.0), ("apex_epicardium", -20.0)] {
        let n = (0..g.mesh.node_count()).find(|&n| {
            let v = |c| {
                g.coordinates
                    .node_value(n, c, ValueLabel::Value, 0)
                    .unwrap_or(f64::NAN)
            };
            v(0).abs() < 1e-9 && v(1).abs() < 1e-9 && (v(2) - z).abs() < 1e-9
        });
        if let Some(n) = n {
            g.mesh.group_mut(name).nodes = vec![n];
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_square_boundary_is_parametrised_by_its_perimeter_angle() {
        for k in 0..64 {
            let psi = -FRAC_PI_4 + 2.0 * PI * k as f64 / 64.0;
            let [a, b] = square_point(psi);
            assert!(
                (a.abs().max(b.abs()) - 1.0).abs() < 1e-15,
                "{psi}: {a}, {b}"
            );
            let back = boundary_angle(a, b);
            let d = (back - psi).rem_euclid(2.0 * PI);
            assert!(
                d < 1e-12 || 2.0 * PI - d < 1e-12,
                "{psi} → ({a}, {b}) → {back}"
            );
        }
    }
}
