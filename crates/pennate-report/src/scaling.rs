//! How the cost of mechanics grows with the problem (issue 17 §3): the rows
//! `benches/mech/run.sh` writes (one whole process per family, mesh and tool,
//! with pennate's stage sums), the power-law exponent of each stage against
//! the unknowns, pennate's ratios to the peer per mesh, and a log–log PNG of
//! the times.

use std::path::Path;

use anyhow::Result;
use pennate_io::table::Table;

use crate::plots::{Series, line_chart};

/// A power law `y = prefactor · x^exponent` fitted by least squares to
/// (log x, log y) — the cost exponent of a stage against the problem size.
/// (Written here: a straight line through a handful of log–log points needs
/// no statistics crate.)
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PowerLaw {
    /// The slope of log y against log x.
    pub exponent: f64,
    /// y at x = 1 (exp of the intercept), in y's unit.
    pub prefactor: f64,
}

/// The least-squares line through (ln x, ln y) of the points with x, y > 0
/// and finite (numpy's `polyfit(log x, log y, 1)`); `None` with fewer than two
/// such points or a single x.
pub fn power_law_fit(points: &[(f64, f64)]) -> Option<PowerLaw> {
    let logs: Vec<(f64, f64)> = points
        .iter()
        .filter(|(x, y)| *x > 0.0 && *y > 0.0 && x.is_finite() && y.is_finite())
        .map(|(x, y)| (x.ln(), y.ln()))
        .collect();
    if logs.len() < 2 {
        return None;
    }
    let n = logs.len() as f64;
    let mx = logs.iter().map(|p| p.0).sum::<f64>() / n;
    let my = logs.iter().map(|p| p.1).sum::<f64>() / n;
    let sxx: f64 = logs.iter().map(|p| (p.0 - mx).powi(2)).sum();
    let sxy: f64 = logs.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    if sxx <= 0.0 {
        return None;
    }
    let exponent = sxy / sxx;
    Some(PowerLaw {
        exponent,
        prefactor: (my - exponent * mx).exp(),
    })
}

/// pennate's stage columns of the CSV and their names in tables and plots.
pub const STAGES: [(&str, &str); 4] = [
    ("assembly_s", "assembly"),
    ("factorisation_s", "factorisation"),
    ("linear_solves_s", "linear solves"),
    ("newton_iterations", "Newton iterations"),
];

/// One whole-process run.
#[derive(Clone, Debug, PartialEq)]
pub struct ScalingRow {
    /// Problem family (`bipennate`, `ellipsoid`).
    pub family: String,
    /// Mesh triple as written (`16x4x4`).
    pub mesh: String,
    /// `pennate` or the peer's name.
    pub tool: String,
    /// Unknowns as the tool counts them.
    pub unknowns: f64,
    /// Wall-clock seconds of the whole process.
    pub wall_s: f64,
    /// CPU seconds (user + system) of the whole process.
    pub cpu_s: f64,
    /// Peak resident set (MB).
    pub peak_rss_mb: f64,
    /// pennate's stage values in [`STAGES`] order (s, or a count for the
    /// Newton iterations); empty for a peer.
    pub stages: Vec<f64>,
}

/// Reads the CSV `benches/mech/run.sh` writes; errors name the file, line and
/// column.
pub fn read_rows(path: &Path) -> Result<Vec<ScalingRow>> {
    let t = Table::read(path)?;
    let cols = t.require(&[
        "family",
        "mesh",
        "tool",
        "unknowns",
        "wall_s",
        "cpu_s",
        "peak_rss_mb",
    ])?;
    let stage_cols = t.require(&STAGES.map(|s| s.0))?;
    let mut rows = Vec::new();
    for r in &t.rows {
        let stages = if r.cells[stage_cols[0]].is_empty() {
            Vec::new()
        } else {
            stage_cols
                .iter()
                .map(|&c| t.non_negative(r, c))
                .collect::<std::result::Result<_, _>>()?
        };
        rows.push(ScalingRow {
            family: t.text(r, cols[0])?.to_string(),
            mesh: t.text(r, cols[1])?.to_string(),
            tool: t.text(r, cols[2])?.to_string(),
            unknowns: t.number(r, cols[3])?,
            wall_s: t.number(r, cols[4])?,
            cpu_s: t.number(r, cols[5])?,
            peak_rss_mb: t.number(r, cols[6])?,
            stages,
        });
    }
    Ok(rows)
}

/// A fitted exponent: family, tool, quantity (`wall`, `CPU`, `peak RSS` or a
/// stage name), the points it was fitted to and the fit.
#[derive(Clone, Debug)]
pub struct Exponent {
    /// Problem family.
    pub family: String,
    /// Tool.
    pub tool: String,
    /// What grows: `wall`, `CPU`, `peak RSS` or one of [`STAGES`]' names.
    pub quantity: String,
    /// (unknowns, value) pairs.
    pub points: Vec<(f64, f64)>,
    /// The least-squares power law; `None` with fewer than two sizes.
    pub fit: Option<PowerLaw>,
}

/// Every series' exponent against the unknowns, per family and tool: wall
/// and CPU time and peak RSS for each tool, and pennate's stages.
pub fn exponents(rows: &[ScalingRow]) -> Vec<Exponent> {
    let mut keys: Vec<(String, String)> = Vec::new();
    for r in rows {
        let k = (r.family.clone(), r.tool.clone());
        if !keys.contains(&k) {
            keys.push(k);
        }
    }
    let mut out = Vec::new();
    for (family, tool) in keys {
        let mine: Vec<&ScalingRow> = rows
            .iter()
            .filter(|r| r.family == family && r.tool == tool)
            .collect();
        let mut series: Vec<(String, Vec<(f64, f64)>)> = vec![
            (
                "wall".into(),
                mine.iter().map(|r| (r.unknowns, r.wall_s)).collect(),
            ),
            (
                "CPU".into(),
                mine.iter().map(|r| (r.unknowns, r.cpu_s)).collect(),
            ),
            (
                "peak RSS".into(),
                mine.iter().map(|r| (r.unknowns, r.peak_rss_mb)).collect(),
            ),
        ];
        if mine.iter().all(|r| r.stages.len() == STAGES.len()) {
            for (i, (_, name)) in STAGES.iter().enumerate() {
                let pts = mine.iter().map(|r| (r.unknowns, r.stages[i])).collect();
                series.push((name.to_string(), pts));
            }
        }
        for (quantity, points) in series {
            out.push(Exponent {
                family: family.clone(),
                tool: tool.clone(),
                quantity,
                fit: power_law_fit(&points),
                points,
            });
        }
    }
    out
}

/// pennate's wall time, CPU time and peak RSS over the peer's, per family and
/// mesh, for every mesh both ran: (family, mesh, peer, [wall, CPU, memory]
/// ratios); a ratio below 1 is pennate's lead.
pub fn ratios(rows: &[ScalingRow]) -> Vec<(String, String, String, [f64; 3])> {
    let mut out = Vec::new();
    for p in rows.iter().filter(|r| r.tool == "pennate") {
        for q in rows
            .iter()
            .filter(|q| q.tool != "pennate" && q.family == p.family && q.mesh == p.mesh)
        {
            out.push((
                p.family.clone(),
                p.mesh.clone(),
                q.tool.clone(),
                [
                    p.wall_s / q.wall_s,
                    p.cpu_s / q.cpu_s,
                    p.peak_rss_mb / q.peak_rss_mb,
                ],
            ));
        }
    }
    out
}

/// What the plot shows: CPU time (wall time says little on a shared
/// machine) and pennate's linear solves (the stage that grows fastest; the
/// others are in the exponent table) — six series for two families, as many
/// as the plots' palette tells apart.
fn plotted(quantity: &str) -> bool {
    matches!(quantity, "CPU" | "linear solves")
}

/// The log–log plot of time against unknowns: each tool's whole-process CPU
/// time per family and pennate's linear-solve time.
pub fn scaling_png(path: &Path, rows: &[ScalingRow]) -> Result<()> {
    let names: Vec<String> = exponents(rows)
        .iter()
        .filter(|e| plotted(&e.quantity))
        .map(|e| {
            let k = e
                .fit
                .map(|f| format!(" (n^{:.2})", f.exponent))
                .unwrap_or_default();
            format!("{} {} {}{k}", e.family, e.tool, e.quantity)
        })
        .collect();
    let series: Vec<Series> = exponents(rows)
        .iter()
        .filter(|e| plotted(&e.quantity))
        .zip(&names)
        .map(|(e, name)| Series {
            name,
            points: e
                .points
                .iter()
                .filter(|p| p.0 > 0.0 && p.1 > 0.0)
                .map(|&(n, t)| (n.log10(), t))
                .collect(),
        })
        .collect();
    line_chart(
        path,
        "Mechanics: whole-process CPU time and pennate's linear solves (wall) against unknowns",
        "log10 unknowns",
        "time (s)",
        &series,
        true,
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    const NUMPY_SLOPE: f64 = 1.170374941913323;
    const NUMPY_INTERCEPT: f64 = -9.229146604175238;

    #[test]
    fn power_law_fit_matches_numpy_polyfit() {
        // exact: y = 3 x^1.5
        let exact: Vec<(f64, f64)> = [1e3f64, 2e4, 1e5]
            .iter()
            .map(|&x| (x, 3.0 * x.powf(1.5)))
            .collect();
        let f = power_law_fit(&exact).unwrap();
        assert!((f.exponent - 1.5).abs() < 1e-12 && (f.prefactor - 3.0).abs() < 1e-9);
        // numpy.polyfit(np.log([3000, 20000, 60000, 100000]),
        //               np.log([1.2, 9.5, 41.0, 70.0]), 1)
        // = [1.170374941913323, -9.229146604175238]; the negative y is left out
        let pts = [
            (3e3, 1.2),
            (2e4, 9.5),
            (6e4, 41.0),
            (1e5, 70.0),
            (5e4, -1.0),
        ];
        let f = power_law_fit(&pts).unwrap();
        assert!((f.exponent - NUMPY_SLOPE).abs() < 1e-10, "{}", f.exponent);
        assert!((f.prefactor.ln() - NUMPY_INTERCEPT).abs() < 1e-9);
        assert_eq!(power_law_fit(&[(1.0, 2.0)]), None);
        assert_eq!(power_law_fit(&[(2.0, 2.0), (2.0, 3.0)]), None);
    }

    const CSV: &str = "family,mesh,tool,unknowns,wall_s,cpu_s,peak_rss_mb,assembly_s,factorisation_s,symbolic_s,linear_solves_s,newton_iterations
b,1x1x1,pennate,1000,2,3,100,1,0.5,0.1,0.8,10
b,1x1x1,dolfinx,1100,8,8,150,,,,,
b,2x2x2,pennate,8000,16,24,800,8,16,0.8,20,12
b,2x2x2,dolfinx,8800,32,32,600,,,,,
";

    #[test]
    fn exponents_and_ratios_of_a_small_table() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        std::fs::write(&path, CSV).unwrap();
        let rows = read_rows(&path).unwrap();
        assert_eq!(rows.len(), 4);
        let e = exponents(&rows);
        let get = |tool: &str, q: &str| {
            e.iter()
                .find(|x| x.tool == tool && x.quantity == q)
                .unwrap()
                .fit
                .unwrap()
                .exponent
        };
        // 8× the unknowns: time 8× (n^1), factorisation 32× (n^(5/3))
        assert!((get("pennate", "wall") - 1.0).abs() < 1e-12);
        assert!((get("pennate", "factorisation") - 5.0 / 3.0).abs() < 1e-12);
        // the peer's unknowns also grew 8×: time 4× (n^(2/3))
        assert!((get("dolfinx", "wall") - 2.0 / 3.0).abs() < 1e-12);
        let r = ratios(&rows);
        assert_eq!(r.len(), 2);
        assert_eq!(r[0].3, [0.25, 3.0 / 8.0, 100.0 / 150.0]);
        assert_eq!(r[1].3, [0.5, 0.75, 800.0 / 600.0]);
        let png = dir.path().join("scaling.png");
        scaling_png(&png, &rows).unwrap();
        assert!(std::fs::metadata(&png).unwrap().len() > 1000);
    }

    #[test]
    fn a_bad_cell_names_the_file_line_and_column() {
        let dir = tempfile::tempdir().unwrap();
        let path = dir.path().join("rows.csv");
        std::fs::write(&path, CSV.replace("16,24,800", "x,24,800")).unwrap();
        let e = read_rows(&path).unwrap_err().to_string();
        assert!(e.contains("rows.csv:4") && e.contains("wall_s"), "{e}");
    }
}
