//! `tracts.csv` of `pennate dti architecture`: one row per accepted tract.
//!
//! | column | meaning | unit |
//! |---|---|---|
//! | `tract` | index of the tract in the input `.tck` (0-based) | — |
//! | `length_mm` | fascicle length along the smoothed tract | mm |
//! | `pennation_deg` | angle between the initial direction and the aponeurosis tangent plane | degrees |
//! | `mean_curvature_per_m` | curvature averaged over arc length | 1/m |
//! | `max_curvature_per_m` | largest curvature at a smoothed point | 1/m |
//! | `fit_rms_mm` | RMS distance of the raw points from the smoothing polynomial | mm |
//! | `reversed` | 1 when the tract was read from its far end (its last point is nearer the aponeurosis) | — |
//! | `origin_x,origin_y,origin_z` | the smoothed tract's end on the aponeurosis side | mm (the tracts' frame) |
//! | `direction_x,direction_y,direction_z` | unit initial direction there | — |
//!
//! Numbers are C's `%.9g` ([`crate::g9`]). For example:
//!
//! ```text
//! tract,length_mm,pennation_deg,mean_curvature_per_m,max_curvature_per_m,fit_rms_mm,reversed,origin_x,origin_y,origin_z,direction_x,direction_y,direction_z
//! 0,39.75,30.0000001,0.000104,0.000311,1.2e-05,0,2,3,-0.375,0.866025404,0,0.5
//! ```
//!
//! The values come from the caller (`pennate-dti` computes them); this
//! module only lays them out.

use std::path::Path;

use crate::atomic::write_atomic_bytes;
use crate::g9::{push_g9, push_uint};
use crate::{FormatError, Result};

/// The header line of `tracts.csv`.
pub const TRACTS_CSV_HEADER: &str = "tract,length_mm,pennation_deg,mean_curvature_per_m,max_curvature_per_m,fit_rms_mm,reversed,origin_x,origin_y,origin_z,direction_x,direction_y,direction_z";

/// One row of `tracts.csv`.
#[derive(Debug, Clone, Copy, Default, PartialEq)]
pub struct TractRow {
    /// Index of the tract in the input.
    pub tract: usize,
    /// Fascicle length, mm.
    pub length_mm: f64,
    /// Pennation angle, degrees.
    pub pennation_deg: f64,
    /// Mean curvature, 1/m.
    pub mean_curvature_per_m: f64,
    /// Largest pointwise curvature, 1/m.
    pub max_curvature_per_m: f64,
    /// RMS distance of the raw points from the polynomial, mm.
    pub fit_rms_mm: f64,
    /// Read from its far end.
    pub reversed: bool,
    /// Origin, mm.
    pub origin: [f64; 3],
    /// Unit initial direction.
    pub direction: [f64; 3],
}

/// The text of `tracts.csv`.
pub fn tracts_csv(rows: &[TractRow]) -> Vec<u8> {
    let mut b = Vec::with_capacity(160 * (rows.len() + 1));
    b.extend_from_slice(TRACTS_CSV_HEADER.as_bytes());
    b.push(b'\n');
    for r in rows {
        push_uint(&mut b, r.tract as u64);
        for x in [
            r.length_mm,
            r.pennation_deg,
            r.mean_curvature_per_m,
            r.max_curvature_per_m,
            r.fit_rms_mm,
        ] {
            b.push(b',');
            push_g9(&mut b, x);
        }
        b.extend_from_slice(if r.reversed { b",1" } else { b",0" });
        for x in r.origin.iter().chain(&r.direction) {
            b.push(b',');
            push_g9(&mut b, *x);
        }
        b.push(b'\n');
    }
    b
}

/// Writes `tracts.csv` (atomically).
pub fn write_tracts_csv(path: &Path, rows: &[TractRow]) -> Result<()> {
    write_atomic_bytes(path, &tracts_csv(rows)).map_err(|e| FormatError::os(path, e))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn layout_matches_the_documented_example() {
        let r = TractRow {
            tract: 0,
            length_mm: 39.75,
            pennation_deg: 30.0000001,
            mean_curvature_per_m: 0.000104,
            max_curvature_per_m: 0.000311,
            fit_rms_mm: 1.2e-5,
            reversed: false,
            origin: [2.0, 3.0, -0.375],
            direction: [0.8660254037844386, 0.0, 0.5],
        };
        let text = String::from_utf8(tracts_csv(&[r])).unwrap();
        let mut lines = text.lines();
        assert_eq!(lines.next().unwrap(), TRACTS_CSV_HEADER);
        assert_eq!(
            lines.next().unwrap(),
            "0,39.75,30.0000001,0.000104,0.000311,1.2e-05,0,2,3,-0.375,0.866025404,0,0.5"
        );
        assert!(lines.next().is_none());
    }
}
