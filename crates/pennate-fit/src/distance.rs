//! Distances from points to a mesh's faces (orthogonal projection), for fit reports
//! and `pennate mesh distance`, and between two surfaces of the same mesh (two
//! deformed shapes: `pennate compare-fibres`).

use pennate_mesh::faces::FaceRef;
use pennate_mesh::field::Field;
use pennate_mesh::locate::{FaceProjector, Projection};
use pennate_mesh::mesh::Mesh;
use rayon::prelude::*;

use crate::error::FitError;
use crate::input::{FaceSelection, check_points};

/// Summary of point-to-surface distances (mm).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct DistanceStats {
    /// Number of distances summarised.
    pub points: usize,
    /// √(mean d²).
    pub rms: f64,
    /// Mean distance.
    pub mean: f64,
    /// Largest distance.
    pub max: f64,
    /// Index of the point farthest away.
    pub max_index: usize,
}

impl DistanceStats {
    /// The summary of a set of distances (mm); all zero for an empty set.
    pub fn from_distances(d: &[f64]) -> DistanceStats {
        if d.is_empty() {
            return DistanceStats::default();
        }
        let n = d.len() as f64;
        let (mut s, mut s2, mut max, mut imax) = (0.0, 0.0, f64::NEG_INFINITY, 0);
        for (i, v) in d.iter().enumerate() {
            s += v;
            s2 += v * v;
            if *v > max {
                max = *v;
                imax = i;
            }
        }
        DistanceStats {
            points: d.len(),
            rms: (s2 / n).sqrt(),
            mean: s / n,
            max,
            max_index: imax,
        }
    }
}

/// Projects every point onto the closest face, in parallel.
pub(crate) fn project_points(projector: &FaceProjector, points: &[[f64; 3]]) -> Vec<Projection> {
    points
        .par_iter()
        .map(|p| {
            projector
                .project(p)
                .expect("projector has at least one face")
        })
        .collect()
}

/// Distances from `points` to the closest of the selected faces of the geometry.
pub fn distance(
    mesh: &Mesh,
    geometry: &Field,
    faces: &FaceSelection,
    points: &[[f64; 3]],
) -> Result<DistanceStats, FitError> {
    check_points(points, None)?;
    let faces = faces.resolve(mesh, geometry)?;
    let projector = FaceProjector::new(geometry, &faces);
    let d: Vec<f64> = project_points(&projector, points)
        .iter()
        .map(|p| p.distance)
        .collect();
    Ok(DistanceStats::from_distances(&d))
}

/// Points on `faces` of a geometry: a 5 × 5 grid per face at face coordinates
/// 0.1, 0.3, …, 0.9 (away from edges, where neighbouring faces would be sampled
/// twice).
pub fn surface_samples(geometry: &Field, faces: &[FaceRef]) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    for f in faces {
        for j in 0..5 {
            for i in 0..5 {
                let st = [0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64];
                if let Some(v) = geometry.evaluate(f.element, &f.xi(3, &st), 0) {
                    pts.push([v.value[0], v.value[1], v.value[2]]);
                }
            }
        }
    }
    pts
}

/// Distances (mm) from the [`surface_samples`] of geometry `a` on `faces` to the
/// same faces of geometry `b` (two shapes of one mesh, e.g. two deformed states).
/// Not symmetric in `a` and `b`: it measures how far `a`'s surface lies from `b`'s.
pub fn surface_difference(a: &Field, b: &Field, faces: &[FaceRef]) -> DistanceStats {
    if faces.is_empty() {
        return DistanceStats::default();
    }
    let projector = FaceProjector::new(b, faces);
    let d: Vec<f64> = surface_samples(a, faces)
        .par_iter()
        .filter_map(|p| projector.project(p).map(|r| r.distance))
        .collect();
    DistanceStats::from_distances(&d)
}
