//! `pennate analyse rigor` and `pennate analyse tension-length`: the analyses
//! of pennate-analysis on a lab's CSV files (docs/analysis.md).
//!
//! Both read every input and run the whole analysis before anything is
//! written: the output folder is created, and every file written (each
//! atomically), only once all of them are rendered in memory.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use pennate_analysis::input::{
    LengthUnit, body_masses, in_vivo_forces, locate_rigor, locate_tension, rigor_samples,
    tension_samples,
};
use pennate_analysis::tension_length::Model;
use pennate_analysis::{
    RigorAnalysis, RigorOptions, TensionLengthAnalysis, TensionLengthOptions, analyse_rigor,
    analyse_tension_length,
};
use pennate_io::table::{Table, csv_text};

/// Analyses of muscle experiments whose results calibrate the models: passive
/// force through rigor mortis, passive tension–length curves.
///
/// Forces in N, times in h, lengths in m (or mm where stated), masses in kg.
/// The input tables and every output file: docs/analysis.md.
#[derive(Subcommand, Debug)]
pub enum AnalyseCommand {
    Rigor(RigorArgs),
    TensionLength(TensionLengthArgs),
}

/// The calibration force targets of `--targets`, as calibration-file text.
fn targets_toml(t: &TargetArgs, what: &str, forces: &[(String, f64)]) -> Result<Vec<u8>> {
    let direction = t.direction.as_deref().map(parse_direction).transpose()?;
    let text = pennate_project::calibration::force_targets_toml(
        what,
        forces,
        t.reaction.as_deref(),
        direction,
    )?;
    Ok(text.into_bytes())
}

/// Where `--targets` writes calibration force targets to.
#[derive(Args, Debug)]
pub struct TargetArgs {
    /// Also write the forces as calibration targets: [[position]] entries of
    /// the calibration file of `pennate calibrate`, with `target.force` (N),
    /// to paste into one and complete with each position's boundary
    /// conditions (docs/analysis.md).
    #[arg(long, requires = "reaction")]
    pub targets: bool,
    /// Face group the target forces are measured on (`target.reaction`);
    /// needed with --targets.
    #[arg(long, value_name = "FACE")]
    pub reaction: Option<String>,
    /// Direction the target forces are measured along (`target.direction`,
    /// three numbers; default the calibration's, z).
    #[arg(long, value_name = "X,Y,Z")]
    pub direction: Option<String>,
}

/// Stages of the passive force of a muscle through rigor mortis, per position.
///
/// Reads force readings `animal,position,time_h,repeat,force_N` (forces in N,
/// times in h since euthanasia); averages repeats (dropping gross errors), optionally normalises
/// by body mass, takes mean ± SD across animals per time, and finds the stages
/// EP, ROP, PR, RD, SS by a piecewise-linear least-squares fit; reports the rate
/// ROP → PR (N/h) with its standard error, the peak and steady-state forces (N)
/// and steady state / in vivo. Writes OUT/rigor.json, rigor.csv,
/// rigor_series.csv, rigor_details.json, rigor.png (and rigor_targets.toml with
/// --targets). Every input and output: docs/analysis.md.
#[derive(Args, Debug)]
pub struct RigorArgs {
    /// Force readings (CSV: animal,position,time_h,repeat,force_N).
    pub readings: PathBuf,
    /// Output folder (created once the inputs are read and analysed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Body masses (CSV: animal,mass_kg) to normalise each animal's forces to
    /// --reference-mass (force × reference / body mass).
    #[arg(long, value_name = "CSV", requires = "reference_mass")]
    pub body_mass: Option<PathBuf>,
    /// Reference body mass (kg) the forces are normalised to.
    #[arg(long, value_name = "KG", requires = "body_mass")]
    pub reference_mass: Option<f64>,
    /// In-vivo passive forces (CSV: position,force_N) for the ratio steady
    /// state / in vivo; positions without one get null.
    #[arg(long, value_name = "CSV")]
    pub in_vivo: Option<PathBuf>,
    /// A repeat this many robust SDs from its group's mean, or an animal's
    /// value this many from the other animals' median at that time, is
    /// dropped as a gross error.
    #[arg(long, value_name = "SD", default_value_t = 5.0)]
    pub outlier_sd: f64,
    /// Warn when the force still drifts after SS by more than this fraction of
    /// the steady-state force.
    #[arg(long, value_name = "FRACTION", default_value_t = 0.1)]
    pub steady_tolerance: f64,
    #[command(flatten)]
    pub targets: TargetArgs,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Passive tension–length curves with a slack length, per subject.
///
/// Reads pairs `subject,length_m,tension_N` (lengths in m, or mm in a column
/// `length_mm`, or a column `length` with --length-unit; tensions in N) and
/// fits the thesis's exponential T = A (exp(α (l − l_s)) − 1) above the slack
/// length l_s and/or the form of Hoang et al. 2005, T = k ln(1 + exp((l −
/// l0)/m)), by bounded least squares, with standard errors and correlations;
/// warns when the slack length is not identifiable from the data range.
/// Writes OUT/tension_length.json, tension_length.csv,
/// tension_length_targets.csv (forces at --stretches), tension_length_details.json,
/// tension_length.png (and tension_length_targets.toml with --targets). Every
/// input and output: docs/analysis.md.
#[derive(Args, Debug)]
pub struct TensionLengthArgs {
    /// Tension–length pairs (CSV: subject,length_m,tension_N).
    pub pairs: PathBuf,
    /// Output folder (created once the inputs are read and analysed).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Unit of a length column named plain `length`: m or mm (a column
    /// length_m or length_mm states its own; both must then agree).
    #[arg(long, value_name = "UNIT")]
    pub length_unit: Option<String>,
    /// Model(s) to fit: exponential, hoang or both.
    #[arg(long, default_value = "both")]
    pub model: String,
    /// Tension (N) that defines the slack length of Hoang's curve (it has no
    /// zero).
    #[arg(long, value_name = "N", default_value_t = 1.0)]
    pub slack_tension: f64,
    /// Stretches at which the fitted forces are reported (% of each subject's
    /// measured length range: 0 = shortest, 100 = longest).
    #[arg(
        long,
        value_name = "PERCENT,…",
        value_delimiter = ',',
        default_value = "25,50,75,100"
    )]
    pub stretches: Vec<f64>,
    /// A point whose residual is this many normalised MADs off is dropped as a
    /// gross error.
    #[arg(long, value_name = "SD", default_value_t = 5.0)]
    pub outlier_sd: f64,
    #[command(flatten)]
    pub targets: TargetArgs,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

impl TargetArgs {
    /// Refuses a malformed --direction before any input is read.
    fn check(&self) -> Result<()> {
        if let Some(d) = &self.direction {
            parse_direction(d)?;
        }
        Ok(())
    }
}

pub fn run(c: AnalyseCommand) -> Result<()> {
    match c {
        AnalyseCommand::Rigor(a) => run_rigor(a),
        AnalyseCommand::TensionLength(a) => run_tension_length(a),
    }
}

fn csv(columns: &[&str], rows: &[Vec<String>]) -> Result<Vec<u8>> {
    csv_text(columns, rows)
        .map(String::into_bytes)
        .map_err(|e| anyhow!("{e}; rename it without commas or quotes"))
}

fn json(v: &serde_json::Value) -> Result<Vec<u8>> {
    let mut s = serde_json::to_string_pretty(v)?;
    s.push('\n');
    Ok(s.into_bytes())
}

fn parse_direction(s: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|c| c.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| anyhow!("--direction {s}: expected three numbers X,Y,Z"))?;
    match v[..] {
        [x, y, z] if (x * x + y * y + z * z) > 0.0 && [x, y, z].iter().all(|c| c.is_finite()) => {
            Ok([x, y, z])
        }
        _ => bail!("--direction {s}: expected three numbers X,Y,Z, not all zero"),
    }
}

fn read_table(path: &Path) -> Result<Table> {
    Ok(Table::read(path)?)
}

fn print_paths(files: &[(PathBuf, Vec<u8>)]) {
    for (p, _) in files {
        eprintln!("  wrote {}", p.display());
    }
}

fn run_rigor(a: RigorArgs) -> Result<()> {
    a.targets.check()?;
    if !(a.outlier_sd > 0.0) {
        bail!("--outlier-sd {}: must be > 0", a.outlier_sd);
    }
    if !(a.steady_tolerance > 0.0) {
        bail!("--steady-tolerance {}: must be > 0", a.steady_tolerance);
    }
    if let Some(m) = a.reference_mass
        && !(m > 0.0 && m.is_finite())
    {
        bail!("--reference-mass {m}: a body mass in kg, > 0");
    }
    let readings = rigor_samples(&read_table(&a.readings)?)?;
    let masses = a
        .body_mass
        .as_deref()
        .map(|p| read_table(p).and_then(|t| Ok(body_masses(&t)?)))
        .transpose()?;
    let in_vivo = a
        .in_vivo
        .as_deref()
        .map(|p| read_table(p).and_then(|t| Ok(in_vivo_forces(&t)?)))
        .transpose()?;
    let mut inputs = vec![a.readings.clone()];
    inputs.extend(a.body_mass.iter().cloned());
    inputs.extend(a.in_vivo.iter().cloned());
    let out = |name: &str| a.out.join(name);
    let mut names = vec![
        "rigor.json",
        "rigor.csv",
        "rigor_series.csv",
        "rigor_details.json",
        "rigor.png",
    ];
    if a.targets.targets {
        names.push("rigor_targets.toml");
    }
    let outputs: Vec<PathBuf> = names.iter().map(|n| out(n)).collect();
    pennate_io::paths::check_outputs(&inputs, &outputs)?;
    let options = RigorOptions {
        reference_mass_kg: a.reference_mass,
        outlier_threshold: a.outlier_sd,
        steady_tolerance: a.steady_tolerance,
        ..Default::default()
    };
    let positions: std::collections::BTreeSet<&str> =
        readings.rows.iter().map(|r| r.position.as_str()).collect();
    if !a.quiet {
        eprintln!(
            "pennate analyse rigor: {} readings of {} position(s){}",
            readings.rows.len(),
            positions.len(),
            a.reference_mass
                .map(|m| format!(", normalised to {m} kg"))
                .unwrap_or_default()
        );
    }
    let analysis = analyse_rigor(
        &readings.rows,
        masses.as_ref().map(|m| m.rows.as_slice()).unwrap_or(&[]),
        in_vivo.as_ref().map(|v| v.rows.as_slice()).unwrap_or(&[]),
        &options,
    )
    .map_err(|e| locate_rigor(e, &readings, masses.as_ref(), in_vivo.as_ref()))?;
    let mut files = vec![
        (outputs[0].clone(), json(&analysis.to_json())?),
        (
            outputs[1].clone(),
            csv(&RigorAnalysis::CSV_COLUMNS, &analysis.to_csv_rows())?,
        ),
        (
            outputs[2].clone(),
            csv(&RigorAnalysis::SERIES_COLUMNS, &analysis.series_csv_rows())?,
        ),
        (
            outputs[3].clone(),
            json(&analysis.details_json(&readings.rows))?,
        ),
        (
            outputs[4].clone(),
            pennate_report::analysis::rigor_png(&analysis)?,
        ),
    ];
    if a.targets.targets {
        let forces: Vec<(String, f64)> = analysis
            .positions
            .iter()
            .map(|p| (p.position.clone(), p.peak_N))
            .collect();
        files.push((
            outputs[5].clone(),
            targets_toml(&a.targets, "Peak rigor forces per position", &forces)?,
        ));
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    pennate_io::result_set::write_all_or_none(&files)?;
    if !a.quiet {
        eprint!("{}", analysis.summary_table());
        for p in &analysis.positions {
            for w in &p.warnings {
                eprintln!("  warning: {w}");
            }
        }
        print_paths(&files);
    }
    Ok(())
}

fn run_tension_length(a: TensionLengthArgs) -> Result<()> {
    a.targets.check()?;
    let models = match a.model.as_str() {
        "both" => vec![Model::Exponential, Model::Hoang],
        m => vec![
            Model::from_name(m)
                .ok_or_else(|| anyhow!("--model {m}: expected exponential, hoang or both"))?,
        ],
    };
    let unit = a
        .length_unit
        .as_deref()
        .map(|u| {
            LengthUnit::from_name(u).ok_or_else(|| anyhow!("--length-unit {u}: expected m or mm"))
        })
        .transpose()?;
    if !(a.outlier_sd > 0.0) {
        bail!("--outlier-sd {}: must be > 0", a.outlier_sd);
    }
    if !(a.slack_tension > 0.0 && a.slack_tension.is_finite()) {
        bail!("--slack-tension {}: a tension in N, > 0", a.slack_tension);
    }
    if let Some(p) = a.stretches.iter().find(|p| !(0.0..=100.0).contains(*p)) {
        bail!("--stretches: {p} is not a percentage of the length range (0 … 100)");
    }
    let pairs = tension_samples(&read_table(&a.pairs)?, unit)?;
    let mut names = vec![
        "tension_length.json",
        "tension_length.csv",
        "tension_length_targets.csv",
        "tension_length_details.json",
        "tension_length.png",
    ];
    if a.targets.targets {
        names.push("tension_length_targets.toml");
    }
    let outputs: Vec<PathBuf> = names.iter().map(|n| a.out.join(n)).collect();
    pennate_io::paths::check_outputs(&[&a.pairs], &outputs)?;
    let options = TensionLengthOptions {
        models,
        slack_tension_N: a.slack_tension,
        stretches_percent: a.stretches.clone(),
        outlier_threshold: a.outlier_sd,
        ..Default::default()
    };
    if !a.quiet {
        eprintln!(
            "pennate analyse tension-length: {} pairs, model(s) {}",
            pairs.rows.len(),
            options
                .models
                .iter()
                .map(|m| m.name())
                .collect::<Vec<_>>()
                .join(", ")
        );
    }
    let analysis =
        analyse_tension_length(&pairs.rows, &options).map_err(|e| locate_tension(e, &pairs))?;
    let mut files = vec![
        (outputs[0].clone(), json(&analysis.to_json())?),
        (
            outputs[1].clone(),
            csv(&TensionLengthAnalysis::CSV_COLUMNS, &analysis.to_csv_rows())?,
        ),
        (
            outputs[2].clone(),
            csv(
                &TensionLengthAnalysis::TARGET_COLUMNS,
                &analysis.targets_csv_rows(),
            )?,
        ),
        (
            outputs[3].clone(),
            json(&analysis.details_json(&pairs.rows))?,
        ),
        (
            outputs[4].clone(),
            pennate_report::analysis::tension_length_png(&analysis, &pairs)?,
        ),
    ];
    if a.targets.targets {
        let forces: Vec<(String, f64)> = analysis
            .fits
            .iter()
            .flat_map(|f| {
                f.targets.iter().map(move |t| {
                    (
                        format!("{} {} {} %", f.subject, f.model.name(), t.stretch_percent),
                        t.tension_N,
                    )
                })
            })
            .collect();
        files.push((
            outputs[5].clone(),
            targets_toml(
                &a.targets,
                "Fitted passive tensions at the chosen stretches",
                &forces,
            )?,
        ));
    }
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create the output folder {}", a.out.display()))?;
    pennate_io::result_set::write_all_or_none(&files)?;
    if !a.quiet {
        eprint!("{}", analysis.summary_table());
        for f in &analysis.fits {
            for w in &f.warnings {
                eprintln!("  warning: {w}");
            }
        }
        print_paths(&files);
    }
    Ok(())
}
