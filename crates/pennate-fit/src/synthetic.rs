//! Synthetic data with known truth, for tests, benchmarks and demo data: points on
//! an analytic curved (bowed) ellipsoid, and fibre samples of a bipennate field.
//! The random numbers come from a fixed-seed generator so runs are repeatable.

use crate::fibre::FibreSample;
use pennate_math::vec3::{cross, norm};

/// A 64-bit linear congruential generator (Knuth's MMIX constants) with
/// Box–Muller normals: deterministic, dependency-free test data.
#[derive(Clone, Debug)]
pub struct Lcg(pub u64);

impl Lcg {
    /// Uniform in [0, 1).
    pub fn uniform(&mut self) -> f64 {
        self.0 = self
            .0
            .wrapping_mul(6364136223846793005)
            .wrapping_add(1442695040888963407);
        ((self.0 >> 11) as f64) / ((1u64 << 53) as f64)
    }
    /// Standard normal (Box–Muller).
    pub fn normal(&mut self) -> f64 {
        let u1 = self.uniform().max(1e-300);
        let u2 = self.uniform();
        (-2.0 * u1.ln()).sqrt() * (2.0 * std::f64::consts::PI * u2).cos()
    }
}

/// An ellipsoid of semi-axes (a, b, L/2) along z whose cross-sections (planes
/// z = const) are shifted to x = bow·sin(πz/L) — the shape
/// [`pennate_mesh::Belly`] discretises with `BellyProfile::Ellipsoid` — as an
/// analytic surface: p(u, θ) = (x_c(z) + s a cos θ, s b sin θ, z) with
/// z = L(1 − cos πu)/2 and s = sin πu.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct CurvedEllipsoid {
    /// Length along z, mm.
    pub length: f64,
    /// Semi-axes of the widest cross-section (x, y), mm.
    pub radii: [f64; 2],
    /// Sideways (x) offset of the centre line at mid-length, mm.
    pub bow: f64,
}

impl CurvedEllipsoid {
    /// Surface point and its partial derivatives ∂p/∂u, ∂p/∂θ.
    fn eval(&self, u: f64, theta: f64) -> ([f64; 3], [f64; 3], [f64; 3]) {
        let pi = std::f64::consts::PI;
        let (l, a, b) = (self.length, self.radii[0], self.radii[1]);
        let z = 0.5 * l * (1.0 - (pi * u).cos());
        let dz = 0.5 * l * pi * (pi * u).sin();
        let s = (pi * u).sin();
        let ds = pi * (pi * u).cos();
        let xc = self.bow * (pi * z / l).sin();
        let dxc = self.bow * (pi * z / l).cos() * pi / l * dz;
        let (ct, st) = (theta.cos(), theta.sin());
        (
            [xc + s * a * ct, s * b * st, z],
            [dxc + ds * a * ct, ds * b * st, dz],
            [-s * a * st, s * b * ct, 0.0],
        )
    }

    /// The surface point at u ∈ [0, 1] along the length and angle θ (radians), mm.
    pub fn point(&self, u: f64, theta: f64) -> [f64; 3] {
        self.eval(u, theta).0
    }

    /// Outward unit normal (undefined at the tips u = 0, 1).
    pub fn normal(&self, u: f64, theta: f64) -> [f64; 3] {
        let (_, pu, pt) = self.eval(u, theta);
        // p_θ × p_u points outward for this parametrisation
        let n = cross(pt, pu);
        let len = norm(n);
        [n[0] / len, n[1] / len, n[2] / len]
    }

    /// `n` points distributed uniformly by area (rejection sampling on the area
    /// element |p_u × p_θ|).
    pub fn sample(&self, n: usize, seed: u64) -> Vec<[f64; 3]> {
        self.sample_with_normals(n, seed).0
    }

    fn sample_with_normals(&self, n: usize, seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let two_pi = 2.0 * std::f64::consts::PI;
        let area = |u: f64, t: f64| {
            let (_, pu, pt) = self.eval(u, t);
            norm(cross(pu, pt))
        };
        let mut amax = 0.0f64;
        for i in 0..=200 {
            for j in 0..64 {
                amax = amax.max(area(i as f64 / 200.0, two_pi * j as f64 / 64.0));
            }
        }
        amax *= 1.1;
        let mut rng = Lcg(seed);
        let mut pts = Vec::with_capacity(n);
        let mut normals = Vec::with_capacity(n);
        while pts.len() < n {
            let u = rng.uniform();
            let t = two_pi * rng.uniform();
            if rng.uniform() * amax <= area(u, t) && u > 1e-9 && u < 1.0 - 1e-9 {
                pts.push(self.point(u, t));
                normals.push(self.normal(u, t));
            }
        }
        (pts, normals)
    }

    /// `n` area-uniform points plus isotropic Gaussian noise of standard deviation
    /// `sigma` (mm) per coordinate: (noisy points, the noise-free points).
    pub fn sample_noisy(&self, n: usize, sigma: f64, seed: u64) -> (Vec<[f64; 3]>, Vec<[f64; 3]>) {
        let clean = self.sample(n, seed);
        let mut rng = Lcg(seed ^ 0x9e37_79b9_7f4a_7c15);
        let noisy = clean
            .iter()
            .map(|p| {
                [
                    p[0] + sigma * rng.normal(),
                    p[1] + sigma * rng.normal(),
                    p[2] + sigma * rng.normal(),
                ]
            })
            .collect();
        (noisy, clean)
    }
}

/// A bipennate fibre field: two families at ±`angle` to the central plane
/// y = `plane_y`, converging onto it along +x: above the plane fibres run along
/// (cos a, −sin a, 0), below along (cos a, sin a, 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Bipennate {
    /// The central plane y = `plane_y`, mm.
    pub plane_y: f64,
    /// Pennation angle (degrees).
    pub angle_deg: f64,
}

impl Bipennate {
    /// The fibre direction at `p` (unit).
    pub fn direction(&self, p: &[f64; 3]) -> [f64; 3] {
        let a = self.angle_deg.to_radians();
        if p[1] >= self.plane_y {
            [a.cos(), -a.sin(), 0.0]
        } else {
            [a.cos(), a.sin(), 0.0]
        }
    }
}

/// Fibre samples on a regular grid of spacing `h` over the box [lo, hi] (cell
/// centres), with directions from `field`, angular noise of about `noise_deg`
/// (standard deviation of each transverse component) and random sign flips (DTI
/// eigenvectors have no sign).
pub fn grid_samples(
    lo: [f64; 3],
    hi: [f64; 3],
    h: f64,
    field: &dyn Fn(&[f64; 3]) -> [f64; 3],
    noise_deg: f64,
    seed: u64,
) -> Vec<FibreSample> {
    let n: [usize; 3] = std::array::from_fn(|i| ((hi[i] - lo[i]) / h).floor().max(1.0) as usize);
    let mut rng = Lcg(seed);
    let sigma = noise_deg.to_radians();
    let mut out = Vec::with_capacity(n[0] * n[1] * n[2]);
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let p = [
                    lo[0] + (i as f64 + 0.5) * (hi[0] - lo[0]) / n[0] as f64,
                    lo[1] + (j as f64 + 0.5) * (hi[1] - lo[1]) / n[1] as f64,
                    lo[2] + (k as f64 + 0.5) * (hi[2] - lo[2]) / n[2] as f64,
                ];
                let d = field(&p);
                let mut v = [
                    d[0] + sigma * rng.normal(),
                    d[1] + sigma * rng.normal(),
                    d[2] + sigma * rng.normal(),
                ];
                let len = norm(v);
                let sign = if rng.uniform() < 0.5 { -1.0 } else { 1.0 };
                for c in v.iter_mut() {
                    *c *= sign / len;
                }
                out.push(FibreSample::new(p, v));
            }
        }
    }
    out
}

/// A thesis-like ultrasound muscle primitive (thesis ch. 6): a bipennate block
/// along x with its central tendon on the line y = 0, fibres running from the
/// outer aponeuroses (|y| = `half_width`) to the tendon at `pennation_deg`, and a
/// known isochoric passive stretch — x' = λx, y' = (y + b f sin(πx/L))/√λ,
/// z' = (z + b f (x/L)²)/√λ with λ = 1 + `stretch`·f at stretch fraction f
/// (det = 1: the volume is kept exactly, as in incompressible muscle).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PennatePrimitive {
    /// Length along x, mm.
    pub length: f64,
    /// Distance of the outer aponeuroses from the tendon, mm.
    pub half_width: f64,
    /// Half the depth the fibres spread over in z, mm.
    pub half_depth: f64,
    /// Pennation angle at rest, degrees.
    pub pennation_deg: f64,
    /// Stretch λ − 1 at 100 %.
    pub stretch: f64,
    /// Bending amplitude b at 100 %, mm.
    pub bend: f64,
    /// Fibres digitised (alternating sides of the tendon).
    pub fibres: usize,
}

/// Landmarks, interior fibre points and targets of a [`PennatePrimitive`].
#[derive(Clone, Debug, PartialEq)]
pub struct PrimitiveCase {
    /// Fibre number (1-based) of each landmark.
    pub fibre: Vec<u32>,
    /// 0 for the origin, 1 for the insertion of each landmark.
    pub end: Vec<u8>,
    /// Landmarks at rest, mm.
    pub landmarks: Vec<[f64; 3]>,
    /// Interior fibre points at rest: (fibre, position mm), three per fibre.
    pub interior: Vec<(u32, [f64; 3])>,
    /// Stretch fractions of the stages.
    pub fractions: Vec<f64>,
    /// Noisy targets per stage, mm.
    pub targets: Vec<Vec<[f64; 3]>>,
    /// Noise-free targets per stage, mm.
    pub truth: Vec<Vec<[f64; 3]>>,
    /// Noise-free interior points per stage, mm.
    pub interior_truth: Vec<Vec<[f64; 3]>>,
}

impl PennatePrimitive {
    /// 60 mm long, aponeuroses 10 mm from the tendon, fibres over ±4 mm depth,
    /// 20° pennation, 8 % stretch and 1.5 mm bend at 100 %, 9 fibres.
    pub fn thesis_like() -> PennatePrimitive {
        PennatePrimitive {
            length: 60.0,
            half_width: 10.0,
            half_depth: 4.0,
            pennation_deg: 20.0,
            stretch: 0.08,
            bend: 1.5,
            fibres: 9,
        }
    }

    /// The deformed position of rest point `p` at stretch fraction `f`.
    pub fn deform(&self, f: f64, p: [f64; 3]) -> [f64; 3] {
        let l = self.length;
        let lambda = 1.0 + self.stretch * f;
        let s = lambda.sqrt();
        [
            lambda * p[0],
            (p[1] + self.bend * f * (std::f64::consts::PI * p[0] / l).sin()) / s,
            (p[2] + self.bend * f * (p[0] / l).powi(2)) / s,
        ]
    }

    /// Origin and insertion of fibre `i` (0-based), mm.
    fn fibre_ends(&self, i: usize) -> ([f64; 3], [f64; 3]) {
        let side = if i.is_multiple_of(2) { 1.0 } else { -1.0 };
        let t = self.pennation_deg.to_radians();
        let run = (self.half_width - 0.5) / t.tan();
        let n = self.fibres.max(2) as f64;
        let u = i as f64 / (n - 1.0);
        let x_ins = run + 0.05 * self.length + u * (0.9 * self.length - run);
        let z = self.half_depth * (2.0 * ((i * 7) % self.fibres.max(1)) as f64 / (n - 1.0) - 1.0);
        let insertion = [x_ins, side * 0.5, z];
        let origin = [x_ins - run, side * self.half_width, z];
        (origin, insertion)
    }

    /// Landmarks (origin and insertion of each fibre), three interior points
    /// per fibre, and targets at `fractions` with Gaussian noise of `sigma` mm
    /// per coordinate on the targets.
    pub fn case(&self, fractions: &[f64], sigma: f64, seed: u64) -> PrimitiveCase {
        let mut rng = Lcg(seed);
        let (mut fibre, mut end, mut landmarks, mut interior) =
            (Vec::new(), Vec::new(), Vec::new(), Vec::new());
        for i in 0..self.fibres {
            let (o, ins) = self.fibre_ends(i);
            for (k, p) in [o, ins].into_iter().enumerate() {
                fibre.push(i as u32 + 1);
                end.push(k as u8);
                landmarks.push(p);
            }
            for t in [0.25, 0.5, 0.75] {
                interior.push((
                    i as u32 + 1,
                    std::array::from_fn(|c| o[c] + t * (ins[c] - o[c])),
                ));
            }
        }
        let truth: Vec<Vec<[f64; 3]>> = fractions
            .iter()
            .map(|f| landmarks.iter().map(|p| self.deform(*f, *p)).collect())
            .collect();
        let targets = truth
            .iter()
            .map(|stage| {
                stage
                    .iter()
                    .map(|p| std::array::from_fn(|c| p[c] + sigma * rng.normal()))
                    .collect()
            })
            .collect();
        let interior_truth = fractions
            .iter()
            .map(|f| interior.iter().map(|(_, p)| self.deform(*f, *p)).collect())
            .collect();
        PrimitiveCase {
            fibre,
            end,
            landmarks,
            interior,
            fractions: fractions.to_vec(),
            targets,
            truth,
            interior_truth,
        }
    }
}
