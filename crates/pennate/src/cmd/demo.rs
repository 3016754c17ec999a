//! `pennate demo`: the whole chain on a built-in synthetic subject with known truth.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result};
use clap::Args;
use serde_json::json;

use pennate_demo::write_subject;

/// Run pennate end to end on a built-in synthetic muscle (no external data).
///
/// Generates a curved bipennate muscle belly with known pole-zero parameters, a
/// DWI volume of it (thesis gradient table, b = 500 s/mm², Rician noise),
/// digitised surface points of the rest shape and of four positions under known
/// tendon forces (noise added); then runs DTI → fibre samples → surface fit →
/// fibre-field fit → calibration → sensitivity → an isometric twitch of the
/// calibrated muscle (force over time, fibre strain at peak force) and reports
/// the recovered parameters against the truth in OUT/report.html and
/// OUT/summary.json (docs/subject-file.md describes the subject file it writes).
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "pennate-demo")]
    pub out: PathBuf,
    /// Redo every stage even if its inputs have not changed.
    #[arg(long)]
    pub force: bool,
}

pub fn run(args: DemoArgs) -> Result<()> {
    let t0 = Instant::now();
    let subject = args.out.join("subject");
    eprintln!("== synthetic subject → {}", subject.display());
    let truth = write_subject(&subject)?;
    let gen_s = t0.elapsed().as_secs_f64();
    let r = crate::cmd::run::run_and_report(
        &subject.join("subject.toml"),
        &args.out,
        args.force,
        vec![("synthetic subject".into(), gen_s, false)],
    )?;
    let (outcome, stages) = (&r.outcome, &r.stages);
    let fibre_truth = r
        .truth
        .as_ref()
        .and_then(|t| t.fibre_angles)
        .map(|st| {
            json!({"points": st.count, "mean": st.mean, "median": st.median, "p95": st.p95, "max": st.max})
        });

    let mut params = serde_json::Map::new();
    let fitted = |name: &str| outcome.calibration["parameters"][name]["fitted"].as_f64();
    let worst = pennate_demo::largest_relative_error(&truth, fitted);
    for (name, t) in &truth {
        let rec = fitted(name);
        params.insert(name.clone(), json!({"truth": t, "recovered": rec, "start": outcome.calibration["parameters"][name]["start"]}));
    }
    let mut st = serde_json::Map::new();
    for (n, s, _) in stages {
        st.insert(n.clone(), json!(s));
    }
    let summary = json!({
        "parameters": params,
        "stages": st,
        "largest_relative_error": worst,
        "fibre_angle_to_truth_deg": fibre_truth,
        "surface_rms_mm": outcome.calibration["evaluation"]["surface_rms_mm"],
        "total_seconds": t0.elapsed().as_secs_f64(),
    });
    let summary_path = outcome.out.join("summary.json");
    pennate_io::atomic::write_atomic_bytes(
        &summary_path,
        serde_json::to_string_pretty(&summary)?.as_bytes(),
    )
    .with_context(|| format!("cannot write {}", summary_path.display()))?;
    println!(
        "\n{:<8} {:>10} {:>10} {:>8}",
        "param", "truth", "recovered", "error"
    );
    for (name, t) in &truth {
        if let Some(r) = outcome.calibration["parameters"][name]["fitted"].as_f64() {
            println!(
                "{name:<8} {t:>10.5} {r:>10.5} {:>7.2}%",
                100.0 * (r - t) / t
            );
        }
    }
    println!(
        "\npennate demo finished in {:.1} s: {}, {}",
        t0.elapsed().as_secs_f64(),
        outcome.out.join("report.html").display(),
        outcome.out.join("summary.json").display()
    );
    Ok(())
}
