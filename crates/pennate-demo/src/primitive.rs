//! Synthetic ultrasound primitive subjects with known truth (thesis ch. 6):
//! fibre landmarks at rest and at four stretch stages made from a known host
//! deformation ([`pennate_fit::synthetic::PennatePrimitive`]) plus noise, as the
//! CSV files `pennate hostmesh fit` reads.

use pennate_fit::synthetic::PrimitiveCase;
use pennate_io::landmarks::{
    FibreEnd, FibrePointRow, LandmarkRow, fibre_points_csv, landmarks_csv,
};

/// Stretch fractions of the four stages (25, 50, 75, 100 %).
pub const STAGES: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

fn rows(c: &PrimitiveCase, pts: &[[f64; 3]]) -> Vec<LandmarkRow> {
    pts.iter()
        .enumerate()
        .map(|(i, p)| LandmarkRow {
            line: 0,
            id: (i + 1).to_string(),
            fibre: c.fibre[i].to_string(),
            end: if c.end[i] == 0 {
                FibreEnd::Origin
            } else {
                FibreEnd::Insertion
            },
            point: *p,
            weight: None,
        })
        .collect()
}

/// The name of the target file of stage `k` (0-based): `stretch25.csv` … for
/// the fractions of `c`.
pub fn target_name(c: &PrimitiveCase, k: usize) -> String {
    format!("stretch{}.csv", (100.0 * c.fractions[k]).round() as i64)
}

/// The CSV files of a case: `rest.csv` (landmarks), one target file per stage
/// ([`target_name`]), `points.csv` (interior fibre points), as (name, text).
pub fn case_files(c: &PrimitiveCase) -> Vec<(String, String)> {
    let csv = |r: Vec<LandmarkRow>| landmarks_csv(&r).expect("labels hold no commas");
    let mut out = vec![("rest.csv".to_string(), csv(rows(c, &c.landmarks)))];
    for (k, t) in c.targets.iter().enumerate() {
        out.push((target_name(c, k), csv(rows(c, t))));
    }
    let pts: Vec<FibrePointRow> = c
        .interior
        .iter()
        .enumerate()
        .map(|(i, (f, p))| FibrePointRow {
            line: 0,
            id: (i + 1).to_string(),
            fibre: f.to_string(),
            point: *p,
        })
        .collect();
    out.push((
        "points.csv".to_string(),
        fibre_points_csv(&pts).expect("labels hold no commas"),
    ));
    out
}
