//! Angle error of fibre directions against a gold standard (a direction field or
//! a single known direction, as for the thesis's celery phantom):
//! `θ = acos(|v_g · v| / (|v_g| |v|))` per voxel, in degrees, sign-free.

use crate::metrics::percentiles;

/// Angle between two directions up to sign, degrees; `None` when either is zero
/// or not finite.
pub fn angle_deg(g: [f64; 3], v: [f64; 3]) -> Option<f64> {
    let ng = (g[0] * g[0] + g[1] * g[1] + g[2] * g[2]).sqrt();
    let nv = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if ng.is_nan() || nv.is_nan() || ng <= 0.0 || nv <= 0.0 || !ng.is_finite() || !nv.is_finite() {
        return None;
    }
    let c = ((g[0] * v[0] + g[1] * v[1] + g[2] * v[2]) / (ng * nv))
        .abs()
        .min(1.0);
    Some(c.acos().to_degrees())
}

/// Summary statistics of angle errors, degrees.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct AngleStats {
    pub n: usize,
    pub mean: f64,
    pub median: f64,
    pub p95: f64,
    pub max: f64,
}

/// Statistics of a set of angles; `None` for an empty set.
pub fn angle_stats(angles: &[f64]) -> Option<AngleStats> {
    let p = percentiles(angles, &[50.0, 95.0, 100.0])?;
    let finite: Vec<f64> = angles.iter().copied().filter(|a| a.is_finite()).collect();
    Some(AngleStats {
        n: finite.len(),
        mean: finite.iter().sum::<f64>() / finite.len() as f64,
        median: p[0],
        p95: p[1],
        max: p[2],
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn angles_are_sign_free_and_exact() {
        assert!(angle_deg([1.0, 0.0, 0.0], [-2.0, 0.0, 0.0]).unwrap().abs() < 1e-12);
        assert!((angle_deg([1.0, 0.0, 0.0], [0.0, 3.0, 0.0]).unwrap() - 90.0).abs() < 1e-12);
        assert!((angle_deg([1.0, 0.0, 0.0], [1.0, 1.0, 0.0]).unwrap() - 45.0).abs() < 1e-12);
        assert_eq!(angle_deg([0.0; 3], [1.0, 0.0, 0.0]), None);
        let s = angle_stats(&[1.0, 2.0, 3.0, 10.0]).unwrap();
        assert_eq!(s.n, 4);
        assert_eq!(s.mean, 4.0);
        assert_eq!(s.median, 2.5);
        assert_eq!(s.max, 10.0);
    }
}
