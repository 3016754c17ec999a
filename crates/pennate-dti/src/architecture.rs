//! Muscle architecture from tracts: fascicle length, pennation angle against
//! an aponeurosis, curvature — the quantities the MuscleDTI_Toolbox (Damon
//! lab; Damon et al. 2012, *Magn. Reson. Med.* 67:1134; Sinha et al.) reports
//! per fibre tract.
//!
//! **Smoothing** (the toolbox's `fiber_smoother`): each coordinate of a tract
//! is fitted by least squares with a polynomial of order `p` in the tract's
//! arc length (`s` of the raw points, mapped onto `u ∈ [−1, 1]` for
//! conditioning); the smoothed tract is the polynomial curve `r(u)`.
//!
//! **Per tract**, on the smoothed curve:
//! - *origin*: the end nearer the aponeurosis (the tract is reversed when its
//!   last point is nearer); the *initial direction* `t₀ = r′/|r′|` there;
//! - *fascicle length* (mm): `∫ |r′(u)| du` over the tract (Gauss–Legendre,
//!   exact to rounding for these polynomials; the toolbox sums the distances of
//!   its smoothed points, which differs by `O(h²κ²)` relative);
//! - *pennation angle* (degrees): the angle between `t₀` and the aponeurosis
//!   tangent plane at the origin, `θ = asin |t₀ · n|`, `n` the plane's unit
//!   normal (0° = fibre in the plane, 90° = along the normal);
//! - *curvature* (1/m): `κ = |r′ × r″| / |r′|³` (Frenet–Serret, independent of
//!   the parametrisation), at every smoothed point, and its mean over arc
//!   length.
//!
//! **Rejection** (the toolbox's "fiber_goodness" idea, with the reason
//! counted): too few points for the polynomial, shorter than a minimum length,
//! mean curvature above a maximum, pennation above a maximum, or a fit whose
//! RMS distance from the raw points exceeds a maximum (the tract is not a
//! smooth curve).
//!
//! Written by hand: a 3-column polynomial least-squares fit and its derivatives
//! are a few lines on nalgebra's SVD; no crate computes fibre architecture.

use nalgebra::{DMatrix, DVector};
use pennate_math::vec3::{Vec3, cross, dot, norm, normalised, sub};

use crate::error::{DtiError, Result};

/// The aponeurosis a tract's pennation is measured against.
#[derive(Debug, Clone, PartialEq)]
pub enum Aponeurosis {
    /// One plane (a point on it and its normal, any length ≠ 0), world mm.
    Plane {
        /// A point of the plane, mm.
        point: Vec3,
        /// Its unit normal.
        normal: Vec3,
    },
    /// Points sampled on the aponeurosis surface (world mm); its tangent plane
    /// at a tract's origin is the least-squares plane (principal axes) of the
    /// `neighbours` points nearest the origin.
    Points {
        /// Surface points, mm.
        points: Vec<Vec3>,
        /// How many nearest points define the local plane (≥ 3).
        neighbours: usize,
    },
}

impl Aponeurosis {
    /// A plane through `point` with normal `normal` (normalised here).
    pub fn plane(point: Vec3, normal: Vec3) -> Result<Aponeurosis> {
        let normal = normalised(normal).ok_or_else(|| {
            DtiError::Input("the aponeurosis plane's normal is the zero vector".into())
        })?;
        if !point.iter().all(|x| x.is_finite()) {
            return Err(DtiError::Input(format!(
                "the aponeurosis plane's point {point:?} is not finite"
            )));
        }
        Ok(Aponeurosis::Plane { point, normal })
    }

    /// A surface given by points; its local planes use `neighbours` points.
    pub fn points(points: Vec<Vec3>, neighbours: usize) -> Result<Aponeurosis> {
        if neighbours < 3 || points.len() < neighbours {
            return Err(DtiError::Input(format!(
                "the aponeurosis needs at least {} points for local planes of {neighbours} neighbours (≥ 3); it has {}",
                neighbours.max(3),
                points.len()
            )));
        }
        if let Some(i) = points.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(DtiError::Input(format!(
                "aponeurosis point {i} is not finite: {:?}",
                points[i]
            )));
        }
        Ok(Aponeurosis::Points { points, neighbours })
    }

    /// Distance from `p` to the aponeurosis (mm): to the plane, or to the
    /// nearest surface point.
    pub fn distance(&self, p: Vec3) -> f64 {
        match self {
            Aponeurosis::Plane { point, normal } => dot(sub(p, *point), *normal).abs(),
            Aponeurosis::Points { points, .. } => points
                .iter()
                .map(|q| norm(sub(p, *q)))
                .fold(f64::INFINITY, f64::min),
        }
    }

    /// The unit normal of the tangent plane nearest `p`.
    pub fn normal_near(&self, p: Vec3) -> Vec3 {
        match self {
            Aponeurosis::Plane { normal, .. } => *normal,
            Aponeurosis::Points { points, neighbours } => local_normal(points, *neighbours, p),
        }
    }
}

/// The normal of the least-squares plane of the `k` points nearest `p`: the
/// eigenvector of their scatter matrix with the smallest eigenvalue. Where
/// those points lie on one line (the scatter's middle eigenvalue below 1e-12
/// of the largest: e.g. one row of a seed grid, for an origin beyond the
/// grid's edge) they span no plane, and `k` is doubled until they do (all
/// points at the most).
fn local_normal(points: &[Vec3], k: usize, p: Vec3) -> Vec3 {
    let mut by_distance: Vec<(f64, usize)> = points
        .iter()
        .enumerate()
        .map(|(i, q)| (norm(sub(*q, p)), i))
        .collect();
    let mut k = k.min(points.len());
    loop {
        by_distance.select_nth_unstable_by(k - 1, |a, b| a.0.total_cmp(&b.0));
        let e = scatter_eigen(points, &by_distance[..k]);
        if e.values[1] > 1e-12 * e.values[0] || k == points.len() {
            return e.vectors[2];
        }
        k = (2 * k).min(points.len());
    }
}

/// The eigen-decomposition of the scatter matrix of the points `near` names.
fn scatter_eigen(points: &[Vec3], near: &[(f64, usize)]) -> crate::eig3::Eigen3 {
    let k = near.len();
    let near: Vec<Vec3> = near.iter().map(|&(_, i)| points[i]).collect();
    let mut c = [0.0; 3];
    for q in &near {
        for a in 0..3 {
            c[a] += q[a] / k as f64;
        }
    }
    let mut s = [0.0; 6]; // lower triangle xx, xy, yy, xz, yz, zz
    for q in &near {
        let d = sub(*q, c);
        s[0] += d[0] * d[0];
        s[1] += d[0] * d[1];
        s[2] += d[1] * d[1];
        s[3] += d[0] * d[2];
        s[4] += d[1] * d[2];
        s[5] += d[2] * d[2];
    }
    crate::eig3::eig_sym3(&s)
}

/// Smoothing and plausibility settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ArchitectureOptions {
    /// Order of the polynomial per coordinate (the toolbox's `p`; 1..=8).
    pub polynomial_order: usize,
    /// Tracts shorter than this (mm, after smoothing) are rejected.
    pub min_length_mm: f64,
    /// Tracts whose mean curvature exceeds this (1/m) are rejected.
    pub max_mean_curvature_per_m: f64,
    /// Tracts whose pennation exceeds this (degrees) are rejected.
    pub max_pennation_deg: f64,
    /// Tracts whose raw points lie farther than this RMS (mm) from the
    /// polynomial are rejected.
    pub max_fit_rms_mm: f64,
}

impl Default for ArchitectureOptions {
    fn default() -> Self {
        ArchitectureOptions {
            polynomial_order: 3,
            min_length_mm: 10.0,
            max_mean_curvature_per_m: 50.0,
            max_pennation_deg: 60.0,
            max_fit_rms_mm: 1.0,
        }
    }
}

/// Why a tract was rejected.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Rejection {
    /// Fewer points than the polynomial has coefficients (or repeated points).
    TooFewPoints,
    /// Shorter than `min_length_mm`.
    TooShort,
    /// Mean curvature above `max_mean_curvature_per_m`.
    TooCurved,
    /// Pennation above `max_pennation_deg`.
    PennationTooLarge,
    /// Raw points farther than `max_fit_rms_mm` (RMS) from the polynomial.
    NotSmooth,
}

impl Rejection {
    /// Every reason, in report order.
    pub const ALL: [Rejection; 5] = [
        Rejection::TooFewPoints,
        Rejection::TooShort,
        Rejection::TooCurved,
        Rejection::PennationTooLarge,
        Rejection::NotSmooth,
    ];

    /// The reason's name in reports (`too_few_points`, …).
    pub fn name(self) -> &'static str {
        match self {
            Rejection::TooFewPoints => "too_few_points",
            Rejection::TooShort => "too_short",
            Rejection::TooCurved => "too_curved",
            Rejection::PennationTooLarge => "pennation_too_large",
            Rejection::NotSmooth => "not_smooth",
        }
    }
}

/// The architecture of one tract.
#[derive(Debug, Clone, PartialEq)]
pub struct TractArchitecture {
    /// The smoothed tract at the raw points' parameters, origin first, mm.
    pub points: Vec<Vec3>,
    /// `true` when the raw tract was reversed (its last point was nearer the
    /// aponeurosis).
    pub reversed: bool,
    /// Fascicle length, mm.
    pub length_mm: f64,
    /// Pennation angle, degrees (see the module documentation).
    pub pennation_deg: f64,
    /// Unit initial direction at the origin.
    pub initial_direction: Vec3,
    /// Unit aponeurosis normal used.
    pub aponeurosis_normal: Vec3,
    /// Curvature at each smoothed point, 1/m.
    pub curvature_per_m: Vec<f64>,
    /// Mean curvature over arc length, 1/m.
    pub mean_curvature_per_m: f64,
    /// RMS distance of the raw points from the polynomial, mm.
    pub fit_rms_mm: f64,
}

/// A polynomial curve `r(u) = Σ c_k u^k`, `u ∈ [−1, 1]`.
#[derive(Debug, Clone)]
struct Curve {
    coefficients: Vec<Vec3>,
}

impl Curve {
    /// `(r, r′, r″)` at `u`.
    fn eval(&self, u: f64) -> (Vec3, Vec3, Vec3) {
        let mut r = [0.0; 3];
        let mut d1 = [0.0; 3];
        let mut d2 = [0.0; 3];
        let (mut p, mut p1, mut p2) = (1.0, 0.0, 0.0); // u^k, k u^(k−1), k(k−1) u^(k−2)
        for (k, c) in self.coefficients.iter().enumerate() {
            for a in 0..3 {
                r[a] += c[a] * p;
                d1[a] += c[a] * p1;
                d2[a] += c[a] * p2;
            }
            let kf = (k + 1) as f64;
            p2 = kf * p1;
            p1 = kf * p;
            p *= u;
            // p1, p2 now hold (k+1) u^k and (k+1) k u^(k−1)
        }
        (r, d1, d2)
    }
}

/// Arc length of the raw points, mapped onto `[−1, 1]`; `None` when the
/// tract has no length.
fn parameters(raw: &[Vec3]) -> Option<Vec<f64>> {
    let mut s = vec![0.0; raw.len()];
    for i in 1..raw.len() {
        s[i] = s[i - 1] + norm(sub(raw[i], raw[i - 1]));
    }
    let total = *s.last()?;
    (total > 0.0 && total.is_finite()).then(|| s.iter().map(|x| 2.0 * x / total - 1.0).collect())
}

/// Least-squares polynomial of `order` through `raw` at parameters `u`.
fn fit_curve(raw: &[Vec3], u: &[f64], order: usize) -> Option<Curve> {
    let m = order + 1;
    let v = DMatrix::from_fn(raw.len(), m, |i, k| u[i].powi(k as i32));
    let svd = v.svd(true, true);
    let mut coefficients = vec![[0.0; 3]; m];
    for a in 0..3 {
        let b = DVector::from_iterator(raw.len(), raw.iter().map(|p| p[a]));
        let c = svd.solve(&b, 1e-12).ok()?;
        for k in 0..m {
            coefficients[k][a] = c[k];
        }
    }
    Some(Curve { coefficients })
}

/// Gauss–Legendre nodes and weights on [−1, 1], 5 points.
const GAUSS5: [(f64, f64); 5] = [
    (0.0, 0.568_888_888_888_888_9),
    (-0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (0.538_469_310_105_683_1, 0.478_628_670_499_366_5),
    (-0.906_179_845_938_664, 0.236_926_885_056_189_1),
    (0.906_179_845_938_664, 0.236_926_885_056_189_1),
];

/// `(∫|r′| du, ∫ κ |r′| du)` over [−1, 1] by 5-point Gauss–Legendre on 32
/// panels (the integrands are smooth: exact to ~1e-12 relative here).
fn length_and_curvature_integral(c: &Curve) -> (f64, f64) {
    const PANELS: usize = 32;
    let h = 2.0 / PANELS as f64;
    let (mut len, mut kint) = (0.0, 0.0);
    for p in 0..PANELS {
        let mid = -1.0 + (p as f64 + 0.5) * h;
        for (x, w) in GAUSS5 {
            let (_, d1, d2) = c.eval(mid + 0.5 * h * x);
            let speed = norm(d1);
            len += 0.5 * h * w * speed;
            kint += 0.5 * h * w * curvature(d1, d2) * speed;
        }
    }
    (len, kint)
}

/// `|r′ × r″| / |r′|³` (1/mm).
fn curvature(d1: Vec3, d2: Vec3) -> f64 {
    let s = norm(d1);
    if s == 0.0 {
        return 0.0;
    }
    norm(cross(d1, d2)) / (s * s * s)
}

/// The architecture of one tract (world mm), or why it is rejected.
pub fn tract_architecture(
    raw: &[Vec3],
    aponeurosis: &Aponeurosis,
    o: &ArchitectureOptions,
) -> std::result::Result<TractArchitecture, Rejection> {
    let order = o.polynomial_order;
    if raw.len() < order + 2 {
        return Err(Rejection::TooFewPoints);
    }
    let reversed = aponeurosis.distance(raw[raw.len() - 1]) < aponeurosis.distance(raw[0]);
    let raw: Vec<Vec3> = if reversed {
        raw.iter().rev().copied().collect()
    } else {
        raw.to_vec()
    };
    let u = parameters(&raw).ok_or(Rejection::TooFewPoints)?;
    let curve = fit_curve(&raw, &u, order).ok_or(Rejection::TooFewPoints)?;
    let mut points = Vec::with_capacity(raw.len());
    let mut curvature_per_m = Vec::with_capacity(raw.len());
    let mut sq = 0.0;
    for (p, &ui) in raw.iter().zip(&u) {
        let (r, d1, d2) = curve.eval(ui);
        let d = norm(sub(r, *p));
        sq += d * d;
        points.push(r);
        curvature_per_m.push(1000.0 * curvature(d1, d2));
    }
    let fit_rms_mm = (sq / raw.len() as f64).sqrt();
    let (length_mm, kint) = length_and_curvature_integral(&curve);
    let mean_curvature_per_m = 1000.0 * kint / length_mm;
    let (origin, d1, _) = curve.eval(-1.0);
    let initial_direction = normalised(d1).ok_or(Rejection::TooFewPoints)?;
    let aponeurosis_normal = aponeurosis.normal_near(origin);
    let pennation_deg = dot(initial_direction, aponeurosis_normal)
        .abs()
        .min(1.0)
        .asin()
        .to_degrees();
    let t = TractArchitecture {
        points,
        reversed,
        length_mm,
        pennation_deg,
        initial_direction,
        aponeurosis_normal,
        curvature_per_m,
        mean_curvature_per_m,
        fit_rms_mm,
    };
    if !(t.length_mm >= o.min_length_mm) {
        Err(Rejection::TooShort)
    } else if !(t.fit_rms_mm <= o.max_fit_rms_mm) {
        Err(Rejection::NotSmooth)
    } else if !(t.mean_curvature_per_m <= o.max_mean_curvature_per_m) {
        Err(Rejection::TooCurved)
    } else if !(t.pennation_deg <= o.max_pennation_deg) {
        Err(Rejection::PennationTooLarge)
    } else {
        Ok(t)
    }
}

/// The architecture of many tracts: the accepted ones (with their index in
/// `tracts`) and the count of each rejection reason (in [`Rejection::ALL`]
/// order).
#[derive(Debug, Clone)]
pub struct Architecture {
    /// `(index of the tract, its architecture)` for every accepted tract.
    pub accepted: Vec<(usize, TractArchitecture)>,
    /// `(reason, count)` for every reason in [`Rejection::ALL`].
    pub rejected: Vec<(Rejection, usize)>,
}

/// The accepted tracts' values on each of their points, tract by tract, in
/// the order of [`Architecture::accepted`]: what a VTP's point data or an
/// MRtrix `.tsf` holds.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct PointValues {
    /// Curvature at each point, 1/m.
    pub curvature_per_m: Vec<Vec<f64>>,
    /// The tract's fascicle length (mm), repeated on its points.
    pub length_mm: Vec<Vec<f64>>,
    /// The tract's pennation (degrees), repeated on its points.
    pub pennation_deg: Vec<Vec<f64>>,
    /// The tract's index among the input tracts, repeated on its points.
    pub tract: Vec<Vec<f64>>,
}

impl Architecture {
    /// The per-point values of every accepted tract.
    pub fn point_values(&self) -> PointValues {
        let mut v = PointValues::default();
        for (i, t) in &self.accepted {
            let n = t.points.len();
            v.curvature_per_m.push(t.curvature_per_m.clone());
            v.length_mm.push(vec![t.length_mm; n]);
            v.pennation_deg.push(vec![t.pennation_deg; n]);
            v.tract.push(vec![*i as f64; n]);
        }
        v
    }
}

/// [`tract_architecture`] of every tract; errors on options out of range.
pub fn architecture(
    tracts: &[Vec<Vec3>],
    aponeurosis: &Aponeurosis,
    o: &ArchitectureOptions,
) -> Result<Architecture> {
    use rayon::prelude::*;
    if !(1..=8).contains(&o.polynomial_order) {
        return Err(DtiError::Input(format!(
            "polynomial order {} is outside 1..=8",
            o.polynomial_order
        )));
    }
    let results: Vec<_> = tracts
        .par_iter()
        .map(|t| tract_architecture(t, aponeurosis, o))
        .collect();
    let mut accepted = Vec::new();
    let mut rejected: Vec<(Rejection, usize)> = Rejection::ALL.iter().map(|&r| (r, 0)).collect();
    for (i, r) in results.into_iter().enumerate() {
        match r {
            Ok(t) => accepted.push((i, t)),
            Err(why) => {
                if let Some(c) = rejected.iter_mut().find(|c| c.0 == why) {
                    c.1 += 1;
                }
            }
        }
    }
    Ok(Architecture { accepted, rejected })
}

/// Points on a regular grid over each triangle of a surface (world mm), the
/// seeds and local-plane points of an aponeurosis given as a triangle file:
/// every side cut into `per_side` equal parts gives `per_side²` similar
/// sub-triangles, and their centroids are the points — so, as on a mesh
/// face, no point lies on an edge or is shared by two triangles, and the
/// points of a planar patch lie exactly in its plane. Barycentric
/// coordinates of the centroid of sub-triangle (i, j) pointing up:
/// `((i + 1/3)/n, (j + 1/3)/n)`, pointing down: `((i + 2/3)/n, (j + 2/3)/n)`.
/// In triangle order; degenerate (zero-area) triangles give no points.
pub fn triangle_grid_points(triangles: &[[Vec3; 3]], per_side: usize) -> Vec<Vec3> {
    let n = per_side as f64;
    let mut points = Vec::with_capacity(triangles.len() * per_side * per_side);
    for t in triangles {
        let (e1, e2) = (sub(t[1], t[0]), sub(t[2], t[0]));
        if !(norm(cross(e1, e2)) > 0.0) {
            continue;
        }
        let at = |u: f64, v: f64| -> Vec3 {
            std::array::from_fn(|c| t[0][c] + (u / n) * e1[c] + (v / n) * e2[c])
        };
        for j in 0..per_side {
            for i in 0..per_side - j {
                let (fi, fj) = (i as f64, j as f64);
                points.push(at(fi + 1.0 / 3.0, fj + 1.0 / 3.0));
                if i + j + 1 < per_side {
                    points.push(at(fi + 2.0 / 3.0, fj + 2.0 / 3.0));
                }
            }
        }
    }
    points
}

/// The most seeds [`surface_grid_points`] lays (a guard against a spacing
/// typed in the wrong unit; 10⁷ tracts would take hours to track anyway).
pub const MAX_SURFACE_SEEDS: usize = 10_000_000;

/// Seeds on a regular square grid of `spacing_mm` over a triangle surface
/// (world mm), independent of its triangulation: the grid lies in the
/// surface's mean plane — normal `n` the area-weighted mean of the triangle
/// normals, in-plane axes `u` = the world axis most nearly in the plane
/// projected onto it (x before y before z on ties) and `v = n × u` — at
/// `(u_min + (i + ½)·s, v_min + (j + ½)·s)` over the surface's projected
/// bounding box, and each grid point is lifted along `n` onto every triangle
/// whose projection holds it (a point on a shared edge counted once). On a
/// flat patch the seeds are thus `s` apart on the surface and number its
/// area / s² (to within the boundary cells); on a curved one they are `s`
/// apart in projection — the spacing on the surface grows as 1/cos of its
/// slope to the mean plane. Order: row by row (j, then i), then along `n`.
/// Refused: a surface whose normals cancel (closed, or folded onto itself:
/// split it), a spacing that is not positive and finite, more than
/// [`MAX_SURFACE_SEEDS`] seeds.
pub fn surface_grid_points(triangles: &[[Vec3; 3]], spacing_mm: f64) -> Result<Vec<Vec3>> {
    if !(spacing_mm > 0.0 && spacing_mm.is_finite()) {
        return Err(DtiError::Input(format!(
            "seed spacing {spacing_mm} mm: expected a positive distance in mm"
        )));
    }
    let (n, u, v) = surface_frame(triangles)?;
    let proj = |p: Vec3| [dot(p, u), dot(p, v)];
    let (mut lo, mut hi) = ([f64::INFINITY; 2], [f64::NEG_INFINITY; 2]);
    for p in triangles.iter().flatten() {
        let q = proj(*p);
        for c in 0..2 {
            lo[c] = lo[c].min(q[c]);
            hi[c] = hi[c].max(q[c]);
        }
    }
    let cells = |c: usize| ((hi[c] - lo[c]) / spacing_mm).ceil().max(1.0);
    if cells(0) * cells(1) > MAX_SURFACE_SEEDS as f64 {
        return Err(DtiError::Input(format!(
            "seed spacing {spacing_mm} mm over a surface of {:.1} mm × {:.1} mm would give more than {MAX_SURFACE_SEEDS} seeds: give the spacing in mm (e.g. 1 to 5)",
            hi[0] - lo[0],
            hi[1] - lo[1]
        )));
    }
    let at = |k: f64, c: usize| lo[c] + (k + 0.5) * spacing_mm;
    // (j, i, height along n, point) of every hit
    let mut hits: Vec<(usize, usize, f64, Vec3)> = Vec::new();
    for t in triangles {
        let q = t.map(proj);
        let Some(bary) = Barycentric::new(q) else {
            continue;
        };
        let index_range = |c: usize| {
            let a = q.iter().map(|p| p[c]).fold(f64::INFINITY, f64::min);
            let b = q.iter().map(|p| p[c]).fold(f64::NEG_INFINITY, f64::max);
            let first = ((a - lo[c]) / spacing_mm - 0.5).floor().max(0.0) as usize;
            let last = ((b - lo[c]) / spacing_mm - 0.5).ceil().max(0.0) as usize;
            first..=last
        };
        for j in index_range(1) {
            for i in index_range(0) {
                let Some(w) = bary.weights([at(i as f64, 0), at(j as f64, 1)]) else {
                    continue;
                };
                let p: Vec3 =
                    std::array::from_fn(|c| w[0] * t[0][c] + w[1] * t[1][c] + w[2] * t[2][c]);
                hits.push((j, i, dot(p, n), p));
            }
        }
    }
    hits.sort_by(|a, b| (a.0, a.1).cmp(&(b.0, b.1)).then(a.2.total_cmp(&b.2)));
    // a grid point on an edge or vertex shared by several triangles: once
    let tol = 1e-9 * spacing_mm.max(1.0);
    hits.dedup_by(|b, a| a.0 == b.0 && a.1 == b.1 && norm(sub(a.3, b.3)) <= tol);
    Ok(hits.into_iter().map(|h| h.3).collect())
}

/// The mean plane's unit normal and in-plane axes of [`surface_grid_points`].
fn surface_frame(triangles: &[[Vec3; 3]]) -> Result<(Vec3, Vec3, Vec3)> {
    let mut sum = [0.0; 3];
    let mut area2 = 0.0;
    for t in triangles {
        let c = cross(sub(t[1], t[0]), sub(t[2], t[0]));
        area2 += norm(c);
        for k in 0..3 {
            sum[k] += c[k];
        }
    }
    // |Σ aᵢnᵢ| / Σ aᵢ: 1 for a flat patch, 0 for a closed surface
    let no_plane = || {
        DtiError::Input(
            "the surface has no mean plane (zero area, or its triangles face opposite ways: a closed or folded surface); give the aponeurosis alone, as an open sheet".into(),
        )
    };
    if !(area2 > 0.0 && norm(sum) > 1e-3 * area2) {
        return Err(no_plane());
    }
    let n = normalised(sum).ok_or_else(no_plane)?;
    let axis = (0..3)
        .min_by(|&a, &b| n[a].abs().total_cmp(&n[b].abs()))
        .unwrap_or(0);
    let mut e = [0.0; 3];
    e[axis] = 1.0;
    // |n[axis]| ≤ 1/√3, so e leaves a component in the plane of length ≥ √(2/3)
    let u = normalised(sub(e, n.map(|x| x * n[axis]))).ok_or_else(no_plane)?;
    Ok((n, u, cross(n, u)))
}

/// Barycentric coordinates in a 2-D triangle (the projection of a surface
/// triangle onto the grid plane).
struct Barycentric {
    origin: [f64; 2],
    inv: [[f64; 2]; 2],
}

impl Barycentric {
    /// `None` for a triangle of zero projected area.
    fn new(q: [[f64; 2]; 3]) -> Option<Barycentric> {
        let (a, b) = (
            [q[1][0] - q[0][0], q[1][1] - q[0][1]],
            [q[2][0] - q[0][0], q[2][1] - q[0][1]],
        );
        let det = a[0] * b[1] - a[1] * b[0];
        let scale = (a[0].hypot(a[1]) * b[0].hypot(b[1])).max(f64::MIN_POSITIVE);
        if !(det.abs() > 1e-12 * scale) {
            return None;
        }
        Some(Barycentric {
            origin: q[0],
            inv: [[b[1] / det, -b[0] / det], [-a[1] / det, a[0] / det]],
        })
    }

    /// The weights of the three vertices at `p`, or `None` outside (edges,
    /// within 1e-12 of the weight, inside).
    fn weights(&self, p: [f64; 2]) -> Option<[f64; 3]> {
        let d = [p[0] - self.origin[0], p[1] - self.origin[1]];
        let w1 = self.inv[0][0] * d[0] + self.inv[0][1] * d[1];
        let w2 = self.inv[1][0] * d[0] + self.inv[1][1] * d[1];
        let w0 = 1.0 - w1 - w2;
        const EDGE: f64 = -1e-12;
        (w0 >= EDGE && w1 >= EDGE && w2 >= EDGE).then_some([w0, w1, w2])
    }
}

/// Seeds on a regular grid over a rectangle of the plane through `origin`
/// spanned by the unit vectors `a` and `b` (world mm): `origin + i·spacing·a
/// + j·spacing·b` for `0 ≤ i·spacing ≤ extent_a`, `0 ≤ j·spacing ≤ extent_b`.
pub fn seeds_on_rectangle(
    origin: Vec3,
    a: Vec3,
    b: Vec3,
    extent_mm: [f64; 2],
    spacing_mm: f64,
) -> Vec<Vec3> {
    if !(spacing_mm > 0.0) {
        return Vec::new();
    }
    let na = (extent_mm[0] / spacing_mm + 1e-9).floor() as usize + 1;
    let nb = (extent_mm[1] / spacing_mm + 1e-9).floor() as usize + 1;
    let mut out = Vec::with_capacity(na * nb);
    for j in 0..nb {
        for i in 0..na {
            let (x, y) = (i as f64 * spacing_mm, j as f64 * spacing_mm);
            out.push(std::array::from_fn(|c| origin[c] + x * a[c] + y * b[c]));
        }
    }
    out
}

/// A label image (regions of a muscle: compartments, heads) on its own grid:
/// a tract belongs to the region of the voxel nearest its origin.
#[derive(Debug, Clone)]
pub struct RegionLabels {
    /// `[nx, ny, nz]`.
    pub dims: [usize; 3],
    /// Label per voxel (NIfTI order); 0 = no region.
    pub labels: Vec<i64>,
    /// World mm → voxel index.
    pub world_to_voxel: nalgebra::Matrix4<f64>,
}

impl RegionLabels {
    /// Labels from an image's samples (rounded to integers) and its affine
    /// (voxel → world mm); errors when the affine is singular, a sample is not
    /// an integer (to 1e-6) or the sizes disagree.
    pub fn new(dims: [usize; 3], samples: &[f64], affine: nalgebra::Matrix4<f64>) -> Result<Self> {
        let n: usize = dims.iter().product();
        if samples.len() < n {
            return Err(DtiError::Input(format!(
                "a label image of {dims:?} needs {n} samples, got {}",
                samples.len()
            )));
        }
        let world_to_voxel = affine
            .try_inverse()
            .ok_or_else(|| DtiError::Input("the label image's affine is singular".into()))?;
        let mut labels = Vec::with_capacity(n);
        for (v, &x) in samples[..n].iter().enumerate() {
            if !x.is_finite() || (x - x.round()).abs() > 1e-6 {
                return Err(DtiError::Input(format!(
                    "label image voxel {v} holds {x}, not an integer label"
                )));
            }
            labels.push(x.round() as i64);
        }
        Ok(RegionLabels {
            dims,
            labels,
            world_to_voxel,
        })
    }

    /// The label of the voxel nearest `p` (world mm); 0 outside the image.
    pub fn label_at(&self, p: Vec3) -> i64 {
        let q = self.world_to_voxel * nalgebra::Vector4::new(p[0], p[1], p[2], 1.0);
        let mut idx = [0usize; 3];
        for a in 0..3 {
            let r = q[a].round();
            if !(r >= 0.0 && r < self.dims[a] as f64) {
                return 0;
            }
            idx[a] = r as usize;
        }
        self.labels[idx[0] + self.dims[0] * (idx[1] + self.dims[1] * idx[2])]
    }
}

/// The accepted tracts of one region.
#[derive(Debug, Clone, PartialEq)]
pub struct RegionSummary {
    /// The label (0: origin outside every region).
    pub label: i64,
    /// Positions in [`Architecture::accepted`] of its tracts.
    pub tracts: Vec<usize>,
}

/// The accepted tracts grouped by the region of their origin, in increasing
/// label order.
pub fn group_by_region(arch: &Architecture, regions: &RegionLabels) -> Vec<RegionSummary> {
    let mut groups: std::collections::BTreeMap<i64, Vec<usize>> = Default::default();
    for (k, (_, t)) in arch.accepted.iter().enumerate() {
        groups
            .entry(regions.label_at(t.points[0]))
            .or_default()
            .push(k);
    }
    groups
        .into_iter()
        .map(|(label, tracts)| RegionSummary { label, tracts })
        .collect()
}
