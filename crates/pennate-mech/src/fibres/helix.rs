//! The transmural helix rule on a truncated prolate ellipsoid: the fibre field
//! of Land et al. 2015, problem 3.
//!
//! Land et al. 2015 (*Verification of cardiac mechanics software*, Proc. R.
//! Soc. A 471:20150641, §2, problems 2 and 3) define the wall by
//! `x = r_s sin u cos v`, `y = r_s sin u sin v`, `z = r_l cos u` with the radii
//! interpolated linearly across the wall, `r_s = 7 + 3t`, `r_l = 17 + 3t` mm
//! (t = 0 endocardium, t = 1 epicardium), `u ∈ [−π, −arccos(5/r_l)]`, base
//! plane z = 5 mm. The fibre angle α varies linearly through the wall from
//! +90° at the endocardium to −90° at the epicardium and is measured in the
//! wall's tangent plane from the circumferential direction towards the
//! longitudinal (meridian) direction, which points from the apex to the base.
//!
//! Here the frame is computed from the point itself, not from (u, v): with
//! u ∈ [−π, 0] the paper's sin u is negative, so the point of parameters (u, v)
//! lies at azimuth v + π, and a derivative ∂X/∂u taken at the point's own
//! azimuth atan2(y, x) is the tangent of the opposite point — not tangent to
//! the wall there (that was the defect of issue 11, which put the apex of
//! problem 3 8 mm too low). With ρ = √(x² + y²) and the outward radial and
//! circumferential unit vectors `e_ρ = (x, y, 0)/ρ`, `e_c = (−y, x, 0)/ρ`,
//! the meridian of the surface of constant t through the point,
//! `ρ = r_s sin φ`, `z = −r_l cos φ` (φ = u + π from the apex), has the
//! apex-to-base tangent
//! `e_l ∝ r_s cos φ e_ρ + r_l sin φ e_z = −(r_s z / r_l) e_ρ + (r_l ρ / r_s) e_z`,
//! and the wall normal (the gradient of ρ²/r_s² + z²/r_l² at fixed t) is
//! `n ∝ (ρ / r_s²) e_ρ + (z / r_l²) e_z`, so `e_l · n = 0` exactly and the
//! fibre `f = cos α e_c + sin α e_l` lies in the wall. The sheet is n.
//!
//! The mirror convention `f = cos α e_c − sin α e_l` (the benchmark code of
//! S. Pezzuto, `finsberg/mechbench`, rotates the frame the other way) is the
//! image of this field in a plane through the axis; the apex displacement is
//! the same for both.

use std::sync::Arc;

use super::FibreSource;

/// A truncated prolate ellipsoidal wall whose radii vary linearly with the
/// transmural coordinate t ∈ [0, 1] (0 endocardium, 1 epicardium); the long
/// axis is z, the apex at negative z.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TruncatedEllipsoid {
    /// Short semi-axes r_s at the endocardium and epicardium (mm).
    pub short_radii: [f64; 2],
    /// Long semi-axes r_l at the endocardium and epicardium (mm).
    pub long_radii: [f64; 2],
}

/// The local wall frame at a point, unit vectors.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct WallFrame {
    /// Transmural coordinate t (0 endocardium, 1 epicardium; outside [0, 1] for
    /// points off the wall, e.g. quadrature points of an element whose faces
    /// approximate the surfaces).
    pub t: f64,
    /// Circumferential direction e_c (anticlockwise about +z).
    pub circumferential: [f64; 3],
    /// Longitudinal (meridian) direction e_l, apex → base.
    pub longitudinal: [f64; 3],
    /// Outward wall normal n (normal to the surface of constant t).
    pub normal: [f64; 3],
}

impl TruncatedEllipsoid {
    /// The ventricle of Land et al. 2015 (r_s 7 → 10 mm, r_l 17 → 20 mm; the
    /// base plane z = 5 mm is the mesh's, not the rule's).
    pub fn land_2015() -> TruncatedEllipsoid {
        TruncatedEllipsoid {
            short_radii: [7.0, 10.0],
            long_radii: [17.0, 20.0],
        }
    }

    /// The radii (r_s, r_l) at transmural coordinate `t`.
    pub fn radii(&self, t: f64) -> (f64, f64) {
        let [s0, s1] = self.short_radii;
        let [l0, l1] = self.long_radii;
        (s0 + t * (s1 - s0), l0 + t * (l1 - l0))
    }

    /// The transmural coordinate of `x`: the root of ρ²/r_s(t)² + z²/r_l(t)² = 1,
    /// by bisection on [−½, 3/2] (the left side decreases with t while both radii
    /// grow); clamped to that bracket for points far off the wall.
    pub fn transmural(&self, x: [f64; 3]) -> f64 {
        let rho2 = x[0] * x[0] + x[1] * x[1];
        let g = |t: f64| {
            let (rs, rl) = self.radii(t);
            rho2 / (rs * rs) + x[2] * x[2] / (rl * rl) - 1.0
        };
        let (mut lo, mut hi) = (-0.5f64, 1.5f64);
        // 60 halvings of a bracket of width 2 reach 2e-18, below round-off
        for _ in 0..60 {
            let mid = 0.5 * (lo + hi);
            if g(mid) > 0.0 {
                lo = mid;
            } else {
                hi = mid;
            }
        }
        0.5 * (lo + hi)
    }

    /// The wall frame at `x` (see the module documentation). On the axis
    /// (ρ ≈ 0, the apex) e_c and e_l are undefined; any orthonormal pair
    /// tangent to the wall there is returned (x and y).
    pub fn frame(&self, x: [f64; 3]) -> WallFrame {
        let t = self.transmural(x);
        let (rs, rl) = self.radii(t);
        let rho = (x[0] * x[0] + x[1] * x[1]).sqrt();
        if rho <= 1e-12 * rl {
            let up = if x[2] <= 0.0 { -1.0 } else { 1.0 };
            return WallFrame {
                t,
                circumferential: [0.0, 1.0, 0.0],
                longitudinal: [-up, 0.0, 0.0],
                normal: [0.0, 0.0, up],
            };
        }
        let e_rho = [x[0] / rho, x[1] / rho, 0.0];
        let e_c = [-x[1] / rho, x[0] / rho, 0.0];
        let (a, b) = (-rs * x[2] / rl, rl * rho / rs);
        let (na, nb) = (rho / (rs * rs), x[2] / (rl * rl));
        WallFrame {
            t,
            circumferential: e_c,
            longitudinal: unit([a * e_rho[0], a * e_rho[1], b]),
            normal: unit([na * e_rho[0], na * e_rho[1], nb]),
        }
    }

    /// Fibre and sheet at `x` for a helix angle varying linearly from
    /// `alpha_endo` (t = 0) to `alpha_epi` (t = 1), in degrees, with t clamped
    /// to [0, 1]: `f = cos α e_c + sin α e_l`, sheet = the wall normal.
    pub fn helix(&self, x: [f64; 3], alpha_endo: f64, alpha_epi: f64) -> ([f64; 3], [f64; 3]) {
        let w = self.frame(x);
        let tc = w.t.clamp(0.0, 1.0);
        let alpha = (alpha_endo + tc * (alpha_epi - alpha_endo)).to_radians();
        let (s, c) = alpha.sin_cos();
        let f = std::array::from_fn(|i| c * w.circumferential[i] + s * w.longitudinal[i]);
        (f, w.normal)
    }

    /// The helix rule as a fibre source (evaluated at every quadrature point).
    pub fn helix_fibres(self, alpha_endo: f64, alpha_epi: f64) -> FibreSource {
        FibreSource::Function(Arc::new(move |x| self.helix(x, alpha_endo, alpha_epi)))
    }
}

/// Land et al. 2015 problem 3's fibres: +90° at the endocardium to −90° at the
/// epicardium on [`TruncatedEllipsoid::land_2015`].
pub fn land_helix() -> FibreSource {
    TruncatedEllipsoid::land_2015().helix_fibres(90.0, -90.0)
}

fn unit(v: [f64; 3]) -> [f64; 3] {
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    [v[0] / n, v[1] / n, v[2] / n]
}

#[cfg(test)]
mod tests {
    use super::*;

    fn dot(a: [f64; 3], b: [f64; 3]) -> f64 {
        a[0] * b[0] + a[1] * b[1] + a[2] * b[2]
    }

    /// A point of the wall from the paper's parametrisation with sin u > 0
    /// taken from the apex: φ ∈ [0, φ_base], azimuth θ.
    fn wall_point(e: &TruncatedEllipsoid, t: f64, phi: f64, theta: f64) -> [f64; 3] {
        let (rs, rl) = e.radii(t);
        [
            rs * phi.sin() * theta.cos(),
            rs * phi.sin() * theta.sin(),
            -rl * phi.cos(),
        ]
    }

    #[test]
    fn fibres_lie_in_the_wall_and_turn_from_plus_to_minus_90_degrees() {
        let e = TruncatedEllipsoid::land_2015();
        let mut worst = 0.0f64;
        for it in 0..=10 {
            let t = it as f64 / 10.0;
            let (_, rl) = e.radii(t);
            let phi_base = std::f64::consts::PI - (5.0 / rl).acos();
            for ip in 1..=12 {
                let phi = phi_base * ip as f64 / 12.0;
                for ith in 0..16 {
                    let theta = -3.0 + 6.2 * ith as f64 / 15.0;
                    let x = wall_point(&e, t, phi, theta);
                    let w = e.frame(x);
                    assert!((w.t - t).abs() < 1e-12, "t {} vs {t}", w.t);
                    let (f, s) = e.helix(x, 90.0, -90.0);
                    // numerical wall normal: gradient of the implicit surface
                    let (rs, rl) = e.radii(w.t);
                    let g = unit([x[0] / (rs * rs), x[1] / (rs * rs), x[2] / (rl * rl)]);
                    worst = worst.max(dot(f, g).abs()).max(dot(f, w.normal).abs());
                    assert!((dot(f, f) - 1.0).abs() < 1e-14);
                    assert!((dot(s, g) - 1.0).abs() < 1e-14, "sheet = normal");
                    // the meridian tangent by a finite difference along φ
                    let h = 1e-6;
                    let (xp, xm) = (
                        wall_point(&e, t, phi + h, theta),
                        wall_point(&e, t, phi - h, theta),
                    );
                    let d = unit(std::array::from_fn(|i| xp[i] - xm[i]));
                    assert!(dot(d, w.longitudinal) > 1.0 - 1e-9, "apex → base");
                    assert!(w.longitudinal[2] > -1e-12, "rises from the apex");
                    // angle from the circumferential direction
                    let alpha = dot(f, w.longitudinal).atan2(dot(f, w.circumferential));
                    let expect = (90.0 - 180.0 * t).to_radians();
                    assert!(
                        (alpha - expect).abs() < 1e-9,
                        "t {t}: α {alpha} vs {expect}"
                    );
                }
            }
        }
        assert!(worst < 1e-15, "|f·n| up to {worst}");
    }

    #[test]
    fn endocardium_mid_wall_and_epicardium() {
        let e = TruncatedEllipsoid::land_2015();
        // on the equator-ish meridian point φ = π/2 at θ = 0: e_c = y, e_l = z
        for (t, f_expect) in [
            (0.0, [0.0, 0.0, 1.0]),
            (0.5, [0.0, 1.0, 0.0]),
            (1.0, [0.0, 0.0, -1.0]),
        ] {
            let x = wall_point(&e, t, std::f64::consts::FRAC_PI_2, 0.0);
            let (f, s) = e.helix(x, 90.0, -90.0);
            for i in 0..3 {
                assert!((f[i] - f_expect[i]).abs() < 1e-12, "t {t}: f {f:?}");
            }
            assert!((s[0] - 1.0).abs() < 1e-12, "sheet radial there: {s:?}");
        }
        // the defect of issue 11: the old rule's meridian direction at t = 0,
        // ν = −2 leaned about 21° out of the wall; the rule's stays in it
        let x = wall_point(&e, 0.0, std::f64::consts::PI - 2.0, 0.0);
        let w = e.frame(x);
        assert!(dot(w.longitudinal, w.normal).abs() < 1e-15);
        let (rs, rl) = e.radii(0.0);
        let nu = -2.0f64;
        let old = unit([rs * nu.cos(), 0.0, -rl * nu.sin()]);
        let lean = dot(old, w.normal).asin().to_degrees().abs();
        assert!((lean - 21.0).abs() < 1.0, "old rule leaned {lean}°");
    }

    #[test]
    fn the_apex_gets_a_tangent_frame() {
        let e = TruncatedEllipsoid::land_2015();
        let w = e.frame([0.0, 0.0, -17.0]);
        assert!(w.t.abs() < 1e-12);
        assert!(dot(w.circumferential, w.normal).abs() < 1e-15);
        assert!(dot(w.longitudinal, w.normal).abs() < 1e-15);
        let (f, _) = e.helix([0.0, 0.0, -18.5], 90.0, -90.0);
        assert!(f.iter().all(|v| v.is_finite()) && f[2].abs() < 1e-15);
    }
}
