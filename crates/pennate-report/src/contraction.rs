//! The report's contraction section: the run folder's `contraction/` stage
//! (`pennate solve` of the calibrated muscle with an activation history) as
//! a table and a plot of the reaction force over time, and a picture of the
//! deformed muscle at peak force coloured by its fibre strain.

use std::fmt::Write as _;
use std::path::Path;

use anyhow::{Context, Result};
use pennate_io::table::Table;

use crate::Report;
use crate::plots::{Series, line_chart};
use crate::render::surface_png;

/// One state of the contraction: time (s), activation, reaction force (N).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ForceSample {
    /// Time (s).
    pub time: f64,
    /// Activation level in [0, 1] (or the factor from calcium).
    pub activation: f64,
    /// Total reaction force on the reported face group (N).
    pub force: [f64; 3],
}

impl ForceSample {
    /// |F| (N).
    pub fn magnitude(&self) -> f64 {
        self.force.iter().map(|f| f * f).sum::<f64>().sqrt()
    }
}

/// The force history of a contraction's `probes.csv` (its first reaction
/// probe, columns `probeN_fx_N` … `probeN_fz_N`).
pub fn read_forces(path: &Path) -> Result<Vec<ForceSample>> {
    let t = Table::read(path)?;
    let fx = t
        .columns
        .iter()
        .position(|h| h.starts_with("probe") && h.ends_with("_fx_N"))
        .with_context(|| format!("{}: no reaction probe column", path.display()))?;
    let [time, act] = [t.require(&["time_s"])?[0], t.require(&["activation"])?[0]];
    t.rows
        .iter()
        .map(|r| {
            Ok(ForceSample {
                time: t.number(r, time)?,
                activation: t.number(r, act)?,
                force: [t.number(r, fx)?, t.number(r, fx + 1)?, t.number(r, fx + 2)?],
            })
        })
        .collect()
}

/// Adds the contraction section and its two PNGs when the run has a
/// `contraction/` stage.
pub(crate) fn section(out: &Path, rep: &mut Report) -> Result<()> {
    let dir = out.join("contraction");
    let probes = dir.join("probes.csv");
    if !probes.exists() {
        // a run folder reused after `[contraction]` was removed from the
        // subject file: the pictures of the earlier contraction go too
        for png in ["contraction_force.png", "contraction_fibre_strain.png"] {
            let p = out.join("report").join(png);
            match std::fs::remove_file(&p) {
                Ok(()) => {}
                Err(e) if e.kind() == std::io::ErrorKind::NotFound => {}
                Err(e) => return Err(e).with_context(|| format!("cannot remove {}", p.display())),
            }
        }
        return Ok(());
    }
    let samples = read_forces(&probes)?;
    let Some((peak, _)) = samples
        .iter()
        .enumerate()
        .max_by(|a, b| a.1.magnitude().total_cmp(&b.1.magnitude()))
    else {
        return Ok(());
    };
    let mut s = String::from(
        "The fitted, calibrated muscle held at both ends (isometric) and activated over time (`contraction/problem.toml`, solved by `pennate solve`): total reaction force on the insertion at each time.\n\n| time (s) | activation | Fx (N) | Fy (N) | Fz (N) | abs F (N) |\n|---|---|---|---|---|---|\n",
    );
    for f in &samples {
        let _ = writeln!(
            s,
            "| {:.4} | {:.4} | {:.5} | {:.5} | {:.5} | {:.5} |",
            f.time,
            f.activation,
            f.force[0],
            f.force[1],
            f.force[2],
            f.magnitude()
        );
    }
    let p = &samples[peak];
    let _ = writeln!(
        s,
        "\nPeak force {:.5} N at t = {:.4} s (state {peak}).",
        p.magnitude(),
        p.time
    );
    let img = out.join("report");
    let force_png = img.join("contraction_force.png");
    let series = [Series {
        name: "|F| on the insertion",
        points: samples.iter().map(|f| (f.time, f.magnitude())).collect(),
    }];
    line_chart(
        &rep.plot_path(&force_png)?,
        "Isometric contraction: force over time",
        "time (s)",
        "reaction force |F| (N)",
        &series,
        false,
    )?;
    rep.images
        .push(("Contraction: force over time".into(), force_png));
    let state = dir.join(format!("state_{peak:04}.exf"));
    let region = pennate_io::ex::read_mesh(&state)?;
    let strain_png = img.join("contraction_fibre_strain.png");
    let range = surface_png(
        &rep.plot_path(&strain_png)?,
        &format!("Deformed muscle at peak force (t = {:.3} s)", p.time),
        &region,
        "fibre_strain",
        0,
        "fibre strain E_ff",
    )?;
    let _ = writeln!(
        s,
        "\nThe picture shows the deformed muscle at peak force coloured by the fibre Green strain E_ff (colour range ±{range:.4}; blue = shortening), side view along its two longest extents."
    );
    rep.images
        .push(("Contraction: fibre strain at peak force".into(), strain_png));
    rep.links.push((
        "contraction series (ParaView)".into(),
        dir.join("series.pvd"),
    ));
    rep.links
        .push(("contraction problem file".into(), dir.join("problem.toml")));
    rep.sections.push(("Active contraction".into(), s));
    Ok(())
}
