//! The files `pennate hostmesh fit` writes into its `--out` folder, rendered in
//! memory so that the command writes them all together
//! ([`crate::result_set::write_all_or_none`]):
//!
//! - `NAME.exf` / `NAME.vtu`: a host geometry (`coordinates`, mm) and, for a
//!   deformed stage, the rest host beside it as `reference_coordinates` (so that
//!   Zinc and ParaView can show the displacement);
//! - `NAME.vtp`: fibres as polylines (one line per fibre, point-data array
//!   `fibre` = 1-based fibre number), mm;
//! - `NAME.exdata`: the same points as EX data points with the fields
//!   `coordinates` and `fibre`.
//!
//! The values arrive computed (positions of the embedded fibre points in each
//! host); this module only lays them out. [`rest_pennation_deg`] reads back
//! the rest fibres' pennation angles of a folder's `hostmesh.json`.

use std::path::{Path, PathBuf};

use pennate_mesh::{Field, FieldKind, Mesh, PointField, PointSet, Region};

use crate::vtk_poly::{PointArray, PolyData, vtp_bytes};
use crate::vtu::{VtuOptions, mesh_vtu_named};
use crate::{FormatError, Result};

/// A file to write: its path and bytes.
pub type OutputFile = (PathBuf, Vec<u8>);

/// `DIR/NAME.exf` and `DIR/NAME.vtu` of the host geometry `geometry` on `mesh`
/// (written as `coordinates`), with `rest` as `reference_coordinates` when
/// given; `resolution` sub-cells per ξ direction in the VTU.
pub fn host_files(
    dir: &Path,
    name: &str,
    mesh: &Mesh,
    geometry: &Field,
    rest: Option<&Field>,
    resolution: usize,
) -> Result<Vec<OutputFile>> {
    let mut fields = vec![geometry.clone()];
    fields[0].name = "coordinates".into();
    if let Some(r) = rest {
        let mut r = r.clone();
        r.name = "reference_coordinates".into();
        fields.push(r);
    }
    let region = Region {
        path: "/".into(),
        mesh: mesh.clone(),
        fields,
        datapoints: None,
    };
    let ex = dir.join(format!("{name}.exf"));
    let vtu = dir.join(format!("{name}.vtu"));
    let text = crate::ex::region_text(&region, &ex.display().to_string())?;
    let (xml, _) = mesh_vtu_named(
        &region,
        &VtuOptions { resolution },
        &vtu.display().to_string(),
    )?;
    Ok(vec![(ex, text.into_bytes()), (vtu, xml.into_bytes())])
}

/// `DIR/NAME.vtp` of the fibre polylines (mm), and `DIR/NAME.exdata` with the
/// same points when `exdata` is set.
pub fn fibre_files(
    dir: &Path,
    name: &str,
    polylines: &[Vec<[f64; 3]>],
    exdata: bool,
) -> Result<Vec<OutputFile>> {
    let mut pd = PolyData {
        comment: "pennate hostmesh fit: fibres, mm".into(),
        ..Default::default()
    };
    let mut number = Vec::new();
    for (k, line) in polylines.iter().enumerate() {
        let start = pd.points.len();
        pd.points.extend(line.iter().copied());
        pd.lines.push((start..pd.points.len()).collect());
        number.extend(std::iter::repeat_n((k + 1) as f64, line.len()));
    }
    if let Some(p) = pd.points.iter().find(|p| p.iter().any(|v| !v.is_finite())) {
        return Err(FormatError::content(
            &dir.join(format!("{name}.vtp")),
            None,
            format!("a fibre point is not finite ({p:?})"),
        ));
    }
    pd.point_data.push(PointArray {
        name: "fibre".into(),
        components: 1,
        values: number.clone(),
    });
    let vtp = dir.join(format!("{name}.vtp"));
    let mut files = vec![(vtp.clone(), vtp_bytes(&vtp, &pd)?)];
    if exdata {
        let set = PointSet {
            ids: (1..=pd.points.len() as u32).collect(),
            fields: vec![
                PointField {
                    name: "coordinates".into(),
                    kind: FieldKind::Coordinate,
                    component_names: vec!["x".into(), "y".into(), "z".into()],
                    values: pd.points.iter().flatten().copied().collect(),
                },
                PointField {
                    name: "fibre".into(),
                    kind: FieldKind::General,
                    component_names: vec!["1".into()],
                    values: number,
                },
            ],
        };
        let ex = dir.join(format!("{name}.exdata"));
        let text = crate::ex::datapoints_text(&set, &ex.display().to_string())?;
        files.push((ex, text.into_bytes()));
    }
    Ok(files)
}

/// The mean magnitude of the rest fibres' pennation angles (degrees) of a
/// `hostmesh fit` folder ([`rest_pennation_deg`]): the one angle a bipennate
/// map takes from a primitive whose two sides lean by ± the same angle.
pub fn mean_rest_pennation_deg(path: &Path) -> Result<f64> {
    let angles = rest_pennation_deg(path)?;
    Ok(angles.iter().map(|v| v.abs()).sum::<f64>() / angles.len() as f64)
}

/// The rest fibres' pennation angles (degrees, `rest.fibres[].pennation_deg`)
/// of a `hostmesh fit` folder's `hostmesh.json` (`path` is the folder or the
/// file); errors name the file and the key.
pub fn rest_pennation_deg(path: &Path) -> Result<Vec<f64>> {
    let file = if path.is_dir() {
        path.join("hostmesh.json")
    } else {
        path.to_path_buf()
    };
    let name = file.display().to_string();
    let text = std::fs::read_to_string(&file).map_err(|e| FormatError::io(&file, e))?;
    let j: serde_json::Value = serde_json::from_str(&text)
        .map_err(|e| FormatError::syntax(&name, e.line(), e.to_string()))?;
    let fibres = j["rest"]["fibres"].as_array().ok_or_else(|| {
        FormatError::invalid(
            &name,
            "no rest.fibres: not a `pennate hostmesh fit` hostmesh.json",
        )
    })?;
    let angles = (fibres.iter().enumerate())
        .map(|(i, f)| {
            f["pennation_deg"]
                .as_f64()
                .filter(|a| a.is_finite())
                .ok_or_else(|| {
                    FormatError::invalid(
                        &name,
                        format!("rest.fibres[{i}].pennation_deg is not a number"),
                    )
                })
        })
        .collect::<Result<Vec<f64>>>()?;
    if angles.is_empty() {
        return Err(FormatError::invalid(&name, "rest.fibres is empty"));
    }
    Ok(angles)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn fibres_become_one_polyline_each_and_data_points() {
        let d = Path::new("out");
        let lines = vec![
            vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [2.0, 0.5, 0.0]],
            vec![[0.0, 1.0, 0.0], [2.0, 1.0, 0.0]],
        ];
        let f = fibre_files(d, "fibres-1", &lines, true).unwrap();
        assert_eq!(f[0].0, d.join("fibres-1.vtp"));
        let vtp = String::from_utf8(f[0].1.clone()).unwrap();
        assert!(vtp.contains("NumberOfLines=\"2\""), "{vtp}");
        assert!(vtp.contains("NumberOfPoints=\"5\""), "{vtp}");
        let ex = String::from_utf8(f[1].1.clone()).unwrap();
        assert!(ex.contains("!#nodeset datapoints"), "{ex}");
        assert_eq!(
            fibre_files(d, "fibres-rest", &lines, false).unwrap().len(),
            1
        );
        let bad = vec![vec![[f64::NAN, 0.0, 0.0], [1.0, 0.0, 0.0]]];
        let e = fibre_files(d, "x", &bad, false).unwrap_err().to_string();
        assert!(e.contains("x.vtp") && e.contains("not finite"), "{e}");
    }

    #[test]
    fn rest_pennation_is_read_back_and_bad_files_are_refused() {
        let d = tempfile::tempdir().unwrap();
        let p = d.path().join("hostmesh.json");
        std::fs::write(&p, r#"{"rest": {"fibres": [{"fibre": "1", "pennation_deg": 19.5}, {"fibre": "2", "pennation_deg": -20.5}]}}"#).unwrap();
        assert_eq!(rest_pennation_deg(d.path()).unwrap(), vec![19.5, -20.5]);
        std::fs::write(
            &p,
            r#"{"rest": {"fibres": [{"fibre": "1", "pennation_deg": null}]}}"#,
        )
        .unwrap();
        let e = rest_pennation_deg(&p).unwrap_err().to_string();
        assert!(
            e.contains("hostmesh.json") && e.contains("rest.fibres[0].pennation_deg"),
            "{e}"
        );
        std::fs::write(&p, "{}").unwrap();
        let e = rest_pennation_deg(&p).unwrap_err().to_string();
        assert!(e.contains("no rest.fibres"), "{e}");
    }
}
