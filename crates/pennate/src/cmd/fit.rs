//! `pennate fit …`: fit a mesh's geometry to surface points and a fibre field to
//! DTI fibre samples (`pennate-fit`), reading and writing through `pennate-io`.
//!
//! Every output is rendered in memory first and only then written, each file
//! atomically, so a failed fit or a bad option leaves no output behind; an output
//! path that is one of the inputs is refused before anything is computed.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use pennate_fit::{
    FaceSmoothing, FibreBasis, FibreFit, FibreFitOptions, FibreFitReport, FibreSample, FitReport,
    GroupWeights, IterationStats, SmoothingForm, StopReason, SurfaceFit, SurfaceFitOptions,
    VolumeSmoothing, WeightedPoints,
};
use pennate_io::fibre_samples::{FibreSampleSet, read_fibre_samples};
use pennate_io::vtu::{VtuOptions, mesh_vtu_string};
use pennate_mesh::{Field, Region};
use serde_json::{Value, json};

#[derive(Subcommand)]
pub enum FitCommand {
    /// Fit the geometry of a mesh to surface points (mm): project the points onto
    /// the faces, solve the smoothed least-squares problem for the nodal
    /// parameters, repeat.
    ///
    /// Points: CSV `x,y,z[,weight]` (mm; weights ≥ 0, dimensionless) or EX data
    /// points (.exdata/.exf with a `coordinates` and optional `weight` field).
    /// Writes OUT.exf (the mesh with the fitted geometry), OUT.vtu beside it
    /// (ParaView) unless --no-vtu, and with --report a JSON report: RMS, mean and
    /// maximum point-to-surface distance (mm) per iteration, volumes (mm³),
    /// times (s). The smoothing weights are dimensionless (see docs/notes/fit.md).
    Surface(SurfaceArgs),
    /// Fit a continuous fibre field to DTI fibre samples (positions in mm, unit
    /// directions) inside a mesh.
    ///
    /// Samples: CSV with the header `x,y,z,vx,vy,vz` and optional columns `fa`,
    /// `md` (mm²/s), `weight` — as `pennate dti fibres` writes it; `#` comment lines
    /// (the frame note) are skipped — or EX data points with a 3-component `fibre`
    /// field. Samples outside the mesh are dropped and counted. Writes OUT.exf (mesh,
    /// geometry and the fitted field(s): `fibre_direction`, Cartesian components,
    /// and/or `fibres`, fibre/imbrication/sheet angles in radians), OUT.vtu unless
    /// --no-vtu, and with --report a JSON report (used/dropped counts, angle errors
    /// in degrees: mean, median, p95, max).
    Fibres(FibresArgs),
}

/// Input mesh, output files: shared by both fits.
#[derive(Args, Clone, Debug, PartialEq)]
pub struct MeshOut {
    /// Input mesh (EX .exf/.ex; a legacy pair as `a.exnode,a.exelem`), lengths in mm.
    #[arg(long, value_name = "IN.exf")]
    pub mesh: PathBuf,
    /// Geometric field to use (default: `coordinates`, else the first coordinate
    /// field).
    #[arg(long, value_name = "NAME")]
    pub field: Option<String>,
    /// Output EX file (.exf or .ex); OUT.vtu is written beside it.
    #[arg(long, value_name = "OUT.exf")]
    pub out: PathBuf,
    /// JSON report file.
    #[arg(long, value_name = "REPORT.json")]
    pub report: Option<PathBuf>,
    /// Do not write OUT.vtu.
    #[arg(long)]
    pub no_vtu: bool,
    /// Sub-cells per ξ direction when sampling curved elements into the VTU.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub resolution: u32,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum Mode {
    /// Penalise the derivatives of the fitted field itself (CMISS); shrinks
    /// directions the data do not constrain.
    Absolute,
    /// Penalise the change from the initial mesh (default): unconstrained
    /// directions keep their initial shape.
    Deformation,
}

impl Mode {
    fn form(self) -> SmoothingForm {
        match self {
            Mode::Absolute => SmoothingForm::Absolute,
            Mode::Deformation => SmoothingForm::Deformation,
        }
    }
}

#[derive(Args, Clone, Debug, PartialEq)]
pub struct SurfaceArgs {
    #[command(flatten)]
    pub io: MeshOut,
    /// Surface points (mm): .csv (`x,y,z[,weight]`) or EX data points (.exdata, .exf).
    #[arg(long, value_name = "P.csv")]
    pub points: PathBuf,
    /// Face group to fit (e.g. `surface`, `shell`); default: every external face.
    #[arg(long, value_name = "GROUP")]
    pub faces: Option<String>,
    /// Projection + solve iterations at most.
    #[arg(long, default_value_t = 8, value_name = "N")]
    pub iterations: usize,
    /// Stop when the RMS distance improves by less than this fraction.
    #[arg(long, default_value_t = 1e-3, value_name = "FRACTION")]
    pub min_improvement: f64,
    /// Face smoothing weights (dimensionless), `KEY=VALUE,…` with keys arc, arc1,
    /// arc2 (|∂u/∂s|², |∂u/∂t|²), curvature, curvature1, curvature2 (second
    /// derivatives), area (|∂²u/∂s∂t|²); unnamed keys keep their defaults
    /// (arc 1e-4, curvature 1e-3, area 1e-3). `none`: no face smoothing.
    #[arg(long, value_name = "arc=…,curvature=…,area=…")]
    pub smoothing: Option<String>,
    /// Volume smoothing weights (dimensionless), `KEY=VALUE,…` with keys arc,
    /// curvature, area, volume (or arc1..3, curvature1..3, area12, area13, area23);
    /// unnamed keys keep their default 1e-3. `none`: no volume smoothing (interior
    /// nodes then keep their positions).
    #[arg(long, value_name = "arc=…,curvature=…,area=…,volume=…")]
    pub volume_smoothing: Option<String>,
    /// Smoothing form for face and volume smoothing.
    #[arg(long, value_enum, default_value = "deformation")]
    pub mode: Mode,
    /// Points farther than this from the initial faces are an error (mm; default:
    /// the diagonal of the mesh's bounding box).
    #[arg(long, value_name = "MM")]
    pub max_distance: Option<f64>,
    /// Weight of the tangential part of each point's residual relative to the
    /// normal part, 0–1 (1: point-to-point; lower lets the surface slide under the
    /// points and converge in fewer iterations). Default: the library's.
    #[arg(long, value_name = "S")]
    pub sliding: Option<f64>,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum BasisArg {
    /// Trilinear on each element's corner nodes (the thesis's choice).
    Linear,
    /// The geometry's own interpolation (e.g. tricubic Hermite).
    Geometry,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum FormArg {
    /// `fibre_direction`: Cartesian components of the fibre direction.
    Vector,
    /// `fibres`: fibre, imbrication and sheet angles (radians) to the ξ frame.
    Angles,
    /// Both fields.
    Both,
}

#[derive(Clone, Copy, Debug, PartialEq, Eq, ValueEnum)]
pub enum WeightArg {
    /// Every sample counts the same.
    None,
    /// Weight each sample by its fractional anisotropy (column `fa`).
    Fa,
    /// Use the column `weight`.
    Column,
}

#[derive(Args, Clone, Debug, PartialEq)]
pub struct FibresArgs {
    #[command(flatten)]
    pub io: MeshOut,
    /// Fibre samples: .csv (`x,y,z,vx,vy,vz[,fa,md]`, mm) or EX data points with a
    /// `fibre` field (.exdata).
    #[arg(long, value_name = "S.csv")]
    pub samples: PathBuf,
    /// Interpolation of the fibre field.
    #[arg(long, value_enum, default_value = "linear")]
    pub basis: BasisArg,
    /// Which fitted field(s) to write.
    #[arg(long, value_enum, default_value = "both")]
    pub form: FormArg,
    /// Volume smoothing weights of the fibre fields (dimensionless, absolute form),
    /// `KEY=VALUE,…` with keys arc, curvature, area, volume (or arc1..3,
    /// curvature1..3, area12, area13, area23); unnamed keys keep their defaults
    /// (arc 1e-3, the others 1e-4). `none`: no smoothing.
    #[arg(long, value_name = "arc=…,curvature=…,area=…,volume=…")]
    pub smoothing: Option<String>,
    /// Sample weights.
    #[arg(long, value_enum, default_value = "none")]
    pub weight: WeightArg,
    /// Neighbour radius (mm) for aligning eigenvector signs; default twice the mean
    /// sample spacing.
    #[arg(long, value_name = "MM")]
    pub neighbour_radius: Option<f64>,
}

impl MeshOut {
    /// `--mesh MESH --out OUT` with every other option at its default.
    pub fn new(mesh: PathBuf, out: PathBuf) -> MeshOut {
        MeshOut {
            mesh,
            field: None,
            out,
            report: None,
            no_vtu: false,
            resolution: 4,
            quiet: false,
        }
    }
}

impl SurfaceArgs {
    /// What `pennate fit surface --mesh MESH --points POINTS --out OUT` gets
    /// (defaults held to clap's by a test).
    pub fn new(mesh: PathBuf, points: PathBuf, out: PathBuf) -> SurfaceArgs {
        SurfaceArgs {
            io: MeshOut::new(mesh, out),
            points,
            faces: None,
            iterations: 8,
            min_improvement: 1e-3,
            smoothing: None,
            volume_smoothing: None,
            mode: Mode::Deformation,
            max_distance: None,
            sliding: None,
        }
    }
}

impl FibresArgs {
    /// What `pennate fit fibres --mesh MESH --samples SAMPLES --out OUT` gets
    /// (defaults held to clap's by a test).
    pub fn new(mesh: PathBuf, samples: PathBuf, out: PathBuf) -> FibresArgs {
        FibresArgs {
            io: MeshOut::new(mesh, out),
            samples,
            basis: BasisArg::Linear,
            form: FormArg::Both,
            smoothing: None,
            weight: WeightArg::None,
            neighbour_radius: None,
        }
    }
}

pub fn run(cmd: FitCommand) -> Result<()> {
    match cmd {
        FitCommand::Surface(a) => surface(a),
        FitCommand::Fibres(a) => fibres(a),
    }
}

// ------------------------------------------------------------------ shared

use pennate_io::points::extension as ext;

use super::mesh::{faces_of, mesh_inputs, read_geometry};

/// The output files of a fit: EX, optional VTU and report, checked against the
/// inputs and each other before anything is computed.
struct Outputs {
    ex: PathBuf,
    vtu: Option<PathBuf>,
    report: Option<PathBuf>,
}

impl Outputs {
    fn plan(io: &MeshOut, inputs: &[&Path]) -> Result<Outputs> {
        if !matches!(ext(&io.out).as_str(), "exf" | "ex") {
            bail!(
                "--out {}: the output must be an EX file ending in .exf or .ex (OUT.vtu is \
                 written beside it)",
                io.out.display()
            );
        }
        if let Some(r) = &io.report
            && ext(r) != "json"
        {
            bail!(
                "--report {}: the report is JSON; name it REPORT.json",
                r.display()
            );
        }
        let out = Outputs {
            ex: io.out.clone(),
            vtu: (!io.no_vtu).then(|| io.out.with_extension("vtu")),
            report: io.report.clone(),
        };
        let inputs: Vec<PathBuf> = inputs.iter().flat_map(|p| mesh_inputs(p)).collect();
        pennate_io::paths::check_outputs(&inputs, &out.all())?;
        Ok(out)
    }

    fn all(&self) -> Vec<&PathBuf> {
        std::iter::once(&self.ex)
            .chain(self.vtu.as_ref())
            .chain(self.report.as_ref())
            .collect()
    }
}

/// Parses `KEY=VALUE,…` (or `none`) into values for the given keys; each key maps
/// to the indices of the weights it sets.
fn parse_weights(
    text: &str,
    option: &str,
    keys: &[(&str, &[usize])],
    weights: &mut [f64],
) -> Result<()> {
    let t = text.trim();
    if t.eq_ignore_ascii_case("none") {
        weights.iter_mut().for_each(|w| *w = 0.0);
        return Ok(());
    }
    let names: Vec<&str> = keys.iter().map(|k| k.0).collect();
    for item in t.split(',').map(str::trim).filter(|s| !s.is_empty()) {
        let (k, v) = item.split_once('=').ok_or_else(|| {
            anyhow!(
                "{option}: `{item}` is not KEY=VALUE (keys: {}; or `none`)",
                names.join(", ")
            )
        })?;
        let k = k.trim().to_ascii_lowercase();
        let idx = keys
            .iter()
            .find(|(name, _)| *name == k)
            .map(|(_, i)| *i)
            .ok_or_else(|| {
                anyhow!(
                    "{option}: unknown key `{k}`; use {} (or `none`)",
                    names.join(", ")
                )
            })?;
        let x: f64 = v
            .trim()
            .parse()
            .map_err(|_| anyhow!("{option}: {k}=`{}` is not a number", v.trim()))?;
        if !(x.is_finite() && x >= 0.0) {
            bail!("{option}: {k}={x}; smoothing weights must be finite and ≥ 0");
        }
        for &i in idx {
            weights[i] = x;
        }
    }
    Ok(())
}

fn face_smoothing(text: Option<&str>, default: FaceSmoothing) -> Result<FaceSmoothing> {
    let mut a = default.alphas();
    if let Some(t) = text {
        parse_weights(
            t,
            "--smoothing",
            &[
                ("arc", &[0, 1]),
                ("arc1", &[0]),
                ("arc2", &[1]),
                ("curvature", &[2, 3]),
                ("curvature1", &[2]),
                ("curvature2", &[3]),
                ("area", &[4]),
            ],
            &mut a,
        )?;
    }
    Ok(FaceSmoothing::from_alphas(a))
}

pub(crate) fn volume_smoothing(
    text: &str,
    option: &str,
    default: VolumeSmoothing,
) -> Result<VolumeSmoothing> {
    let mut a = default.alphas();
    parse_weights(
        text,
        option,
        &[
            ("arc", &[0, 1, 2]),
            ("arc1", &[0]),
            ("arc2", &[1]),
            ("arc3", &[2]),
            ("curvature", &[3, 4, 5]),
            ("curvature1", &[3]),
            ("curvature2", &[4]),
            ("curvature3", &[5]),
            ("area", &[6, 7, 8]),
            ("area12", &[6]),
            ("area13", &[7]),
            ("area23", &[8]),
            ("volume", &[9]),
        ],
        &mut a,
    )?;
    Ok(VolumeSmoothing::from_alphas(a))
}

fn stats_json(s: &pennate_math::Summary) -> Value {
    json!({
        "samples": s.count,
        "mean_deg": s.mean,
        "median_deg": s.median,
        "p95_deg": s.p95,
        "max_deg": s.max,
    })
}

/// The region to write: the input mesh with the given fields.
fn output_region(region: &Region, fields: Vec<Field>) -> Region {
    Region {
        path: region.path.clone(),
        mesh: region.mesh.clone(),
        fields,
        datapoints: None,
    }
}

/// EX (and VTU) bytes of a region.
fn render(region: &Region, out: &Outputs, resolution: u32) -> Result<Vec<(PathBuf, Vec<u8>)>> {
    let text = pennate_io::ex::region_to_string(region)
        .with_context(|| format!("cannot write {}", out.ex.display()))?;
    let mut files = vec![(out.ex.clone(), text.into_bytes())];
    if let Some(v) = &out.vtu {
        let (xml, _) = mesh_vtu_string(
            region,
            &VtuOptions {
                resolution: resolution as usize,
            },
        )
        .with_context(|| format!("cannot write {}", v.display()))?;
        files.push((v.clone(), xml.into_bytes()));
    }
    Ok(files)
}

/// Adds the report (with the total time), creates the output folders (the fit
/// has succeeded: nothing is left behind on a bad input) and writes all files
/// or none.
fn finish(
    mut files: Vec<(PathBuf, Vec<u8>)>,
    out: &Outputs,
    mut report: Value,
    t0: Instant,
) -> Result<Vec<PathBuf>> {
    if let Some(r) = &out.report {
        report["seconds_total"] = json!(t0.elapsed().as_secs_f64());
        let mut text = serde_json::to_string_pretty(&report)?;
        text.push('\n');
        files.push((r.clone(), text.into_bytes()));
    }
    for (p, _) in &files {
        if let Some(dir) = p.parent().filter(|d| !d.as_os_str().is_empty()) {
            std::fs::create_dir_all(dir)
                .with_context(|| format!("cannot create {}", dir.display()))?;
        }
    }
    pennate_io::result_set::write_all_or_none(&files)?;
    Ok(files.into_iter().map(|(p, _)| p).collect())
}

fn names(paths: &[PathBuf]) -> String {
    paths
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(", ")
}

// ----------------------------------------------------------------- surface

/// Surface points (mm) with optional weights, from CSV or EX data points.
fn read_points(path: &Path) -> Result<WeightedPoints> {
    let c = pennate_io::points::read_surface_points(path)?;
    Ok(WeightedPoints {
        points: c.points,
        weights: c.weights,
    })
}

/// The surface-fit options of the command line, checked; the library's
/// defaults where an option is not given.
fn surface_options(a: &SurfaceArgs) -> Result<SurfaceFitOptions> {
    if a.iterations == 0 {
        bail!("--iterations must be at least 1");
    }
    if !(a.min_improvement.is_finite() && a.min_improvement >= 0.0) {
        bail!("--min-improvement must be a finite fraction ≥ 0");
    }
    if let Some(d) = a.max_distance
        && !(d.is_finite() && d > 0.0)
    {
        bail!("--max-distance must be a positive length in mm, got {d}");
    }
    let defaults = SurfaceFitOptions::default();
    let sliding = a.sliding.unwrap_or(defaults.sliding);
    if !(0.0..=1.0).contains(&sliding) {
        bail!("--sliding must be between 0 and 1, got {sliding}");
    }
    let face = face_smoothing(a.smoothing.as_deref(), defaults.face_smoothing.global)?;
    let volume = match a.volume_smoothing.as_deref() {
        Some(t) if t.trim().eq_ignore_ascii_case("none") => None,
        Some(t) => Some(volume_smoothing(
            t,
            "--volume-smoothing",
            VolumeSmoothing::uniform(1e-3, 1e-3, 1e-3, 1e-3),
        )?),
        None => defaults.volume_smoothing.as_ref().map(|g| g.global),
    };
    Ok(SurfaceFitOptions {
        max_iterations: a.iterations,
        min_improvement: a.min_improvement,
        face_smoothing: GroupWeights::global(face),
        face_form: a.mode.form(),
        volume_smoothing: volume.map(GroupWeights::global),
        volume_form: a.mode.form(),
        max_distance: a.max_distance,
        sliding,
        ..defaults
    })
}

/// Seconds of the phases of `fit surface`.
struct SurfaceTimes {
    read_mesh: f64,
    read: f64,
    read_and_fit: f64,
}

/// `pennate fit surface`.
pub fn surface(a: SurfaceArgs) -> Result<()> {
    let t0 = Instant::now();
    let out = Outputs::plan(&a.io, &[&a.io.mesh, &a.points])?;
    let options = surface_options(&a)?;
    let (region, gi) = read_geometry(&a.io.mesh, a.io.field.as_deref())?;
    let read_mesh = t0.elapsed().as_secs_f64();
    let points = read_points(&a.points)?;
    let read = t0.elapsed().as_secs_f64();
    let geometry = &region.fields[gi];
    let selection = faces_of(a.faces.as_deref());
    let on_faces = if a.faces.is_some() { " (--faces)" } else { "" };
    let fit = SurfaceFit::new(&region.mesh, geometry, &selection, options.clone())
        .map_err(|e| anyhow!("{}: {e}{on_faces}", a.io.mesh.display()))?;
    let r = fit
        .fit(&points.points, points.weights.as_deref())
        .map_err(|e| {
            anyhow!(
                "fitting {} to {}: {e}",
                a.io.mesh.display(),
                a.points.display()
            )
        })?;
    let times = SurfaceTimes {
        read_mesh,
        read,
        read_and_fit: t0.elapsed().as_secs_f64(),
    };
    let mut fields = region.fields.clone();
    fields[gi] = r.geometry.clone();
    let files = render(&output_region(&region, fields), &out, a.io.resolution)?;
    let report = surface_report(
        &a,
        &options,
        &geometry.name,
        &points,
        &r.report,
        &out,
        &times,
    );
    let written = finish(files, &out, report, t0)?;
    if !a.io.quiet {
        print_surface_summary(&r.report);
        println!("wrote {}", names(&written));
    }
    Ok(())
}

fn stop_name(stop: StopReason) -> &'static str {
    match stop {
        StopReason::MaxIterations => "max_iterations",
        StopReason::Converged => "converged",
        StopReason::RmsIncreased => "rms_increased",
    }
}

fn iteration_json(i: &IterationStats) -> Value {
    json!({
        "iteration": i.iteration,
        "rms_mm": i.rms,
        "mean_mm": i.mean,
        "max_mm": i.max,
        "data_term_mm2": i.data_term,
        "smoothing_term_mm2": i.smoothing_term,
        "objective_mm2": i.objective,
        "free_parameters": i.free_parameters,
        "accepted": i.accepted,
        "seconds": i.seconds,
    })
}

/// The options of a surface fit as its report gives them.
fn surface_options_json(a: &SurfaceArgs, o: &SurfaceFitOptions) -> Value {
    let face = o.face_smoothing.global;
    let volume = o.volume_smoothing.as_ref().map(|g| g.global);
    json!({
        "iterations": a.iterations,
        "min_improvement": a.min_improvement,
        "sliding": o.sliding,
        "mode": match a.mode { Mode::Absolute => "absolute", Mode::Deformation => "deformation" },
        "face_smoothing": {
            "arc": face.arc_length, "curvature": face.curvature, "area": face.area,
        },
        "volume_smoothing": volume.map(|v| json!({
            "arc": v.arc_length, "curvature": v.curvature, "area": v.area, "volume": v.volume,
        })),
    })
}

/// The JSON report of `fit surface`.
fn surface_report(
    a: &SurfaceArgs,
    options: &SurfaceFitOptions,
    geometry: &str,
    points: &WeightedPoints,
    rep: &FitReport,
    out: &Outputs,
    t: &SurfaceTimes,
) -> Value {
    json!({
        "command": "fit surface",
        "units": {"length": "mm", "volume": "mm^3", "time": "s", "smoothing weights": "dimensionless"},
        "mesh": a.io.mesh.display().to_string(),
        "geometry_field": geometry,
        "points_file": a.points.display().to_string(),
        "points": rep.points,
        "weighted": points.weights.is_some(),
        "faces": {
            "selection": a.faces.clone().unwrap_or_else(|| "external".into()),
            "count": rep.faces,
        },
        "options": surface_options_json(a, options),
        "initial": {"rms_mm": rep.initial.rms, "mean_mm": rep.initial.mean, "max_mm": rep.initial.max},
        "iterations": rep.iterations.iter().map(iteration_json).collect::<Vec<_>>(),
        "final": {
            "rms_mm": rep.final_stats.rms,
            "mean_mm": rep.final_stats.mean,
            "max_mm": rep.final_stats.max,
            "farthest_point": rep.final_stats.max_index + 1,
        },
        "stop": stop_name(rep.stop),
        "initial_volume_mm3": rep.initial_volume,
        "final_volume_mm3": rep.final_volume,
        "seconds": {
            "read": t.read,
            "read_mesh": t.read_mesh,
            "fit": rep.seconds,
            "read_and_fit": t.read_and_fit,
        },
        "outputs": out.all().iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
    })
}

fn print_surface_summary(rep: &FitReport) {
    let per: Vec<String> = rep
        .iterations
        .iter()
        .map(|i| format!("{:.4}", i.rms))
        .collect();
    println!(
        "fitted {} points to {} faces: RMS {:.4} → {:.4} mm (iterations: {}), max {:.4} mm; \
         volume {:.1} → {:.1} mm³; stop: {}; fit {:.3} s",
        rep.points,
        rep.faces,
        rep.initial.rms,
        rep.final_stats.rms,
        per.join(", "),
        rep.final_stats.max,
        rep.initial_volume,
        rep.final_volume,
        stop_name(rep.stop),
        rep.seconds
    );
}

// ------------------------------------------------------------------ fibres

/// The samples of a file as the fit takes them, weighted as --weight says.
fn fibre_samples(a: &FibresArgs, file: &FibreSampleSet) -> Result<Vec<FibreSample>> {
    let missing =
        |what: &str| anyhow!("{}: --weight {what} column (or field)", a.samples.display());
    let weights: Option<Vec<f64>> = match a.weight {
        WeightArg::None => None,
        WeightArg::Fa => {
            let fa = file
                .fa
                .as_ref()
                .ok_or_else(|| missing("fa needs an `fa`"))?;
            Some(fa.iter().map(|w| w.clamp(0.0, 1.0)).collect())
        }
        WeightArg::Column => {
            let w = file.weight.as_ref();
            Some(w.ok_or_else(|| missing("column needs a `weight`"))?.clone())
        }
    };
    let mut samples: Vec<FibreSample> = file
        .points
        .iter()
        .zip(&file.directions)
        .map(|(p, d)| FibreSample::new(*p, *d))
        .collect();
    if let Some(w) = weights {
        for (s, w) in samples.iter_mut().zip(w) {
            s.weight = w;
        }
    }
    Ok(samples)
}

/// The fibre-fit options of the command line, checked.
fn fibre_options(a: &FibresArgs) -> Result<FibreFitOptions> {
    if let Some(r) = a.neighbour_radius
        && !(r.is_finite() && r > 0.0)
    {
        bail!("--neighbour-radius must be a positive length in mm, got {r}");
    }
    let defaults = FibreFitOptions::default();
    let smoothing = match a.smoothing.as_deref() {
        Some(t) => volume_smoothing(t, "--smoothing", defaults.smoothing.global)?,
        None => defaults.smoothing.global,
    };
    Ok(FibreFitOptions {
        basis: match a.basis {
            BasisArg::Linear => FibreBasis::Trilinear,
            BasisArg::Geometry => FibreBasis::Geometry,
        },
        smoothing: GroupWeights::global(smoothing),
        neighbour_radius: a.neighbour_radius,
        ..defaults
    })
}

/// `pennate fit fibres`.
pub fn fibres(a: FibresArgs) -> Result<()> {
    let t0 = Instant::now();
    let out = Outputs::plan(&a.io, &[&a.io.mesh, &a.samples])?;
    let options = fibre_options(&a)?;
    let (region, gi) = read_geometry(&a.io.mesh, a.io.field.as_deref())?;
    let file = read_fibre_samples(&a.samples)?;
    let samples = fibre_samples(&a, &file)?;
    let t_read = t0.elapsed().as_secs_f64();
    let geometry = &region.fields[gi];
    let smoothing = options.smoothing.global;
    let fit = FibreFit::new(&region.mesh, geometry, options)
        .map_err(|e| anyhow!("{}: {e}", a.io.mesh.display()))?;
    let r = fit.fit(&samples).map_err(|e| {
        anyhow!(
            "fitting fibres in {} to {}: {e}",
            a.io.mesh.display(),
            a.samples.display()
        )
    })?;
    let mut fields = region.fields.clone();
    fields
        .retain(|f| f.name == geometry.name || (f.name != "fibre_direction" && f.name != "fibres"));
    if matches!(a.form, FormArg::Vector | FormArg::Both) {
        fields.push(r.vector_field.clone());
    }
    if matches!(a.form, FormArg::Angles | FormArg::Both) {
        fields.push(r.angle_field.clone());
    }
    let files = render(&output_region(&region, fields), &out, a.io.resolution)?;
    let report = fibre_report(
        &a,
        &geometry.name,
        &file,
        &smoothing,
        &r.report,
        &out,
        t_read,
    );
    let written = finish(files, &out, report, t0)?;
    if !a.io.quiet {
        print_fibre_summary(&r.report);
        println!("wrote {}", names(&written));
    }
    Ok(())
}

/// The JSON report of `fit fibres`.
fn fibre_report(
    a: &FibresArgs,
    geometry: &str,
    file: &FibreSampleSet,
    smoothing: &VolumeSmoothing,
    rep: &FibreFitReport,
    out: &Outputs,
    t_read: f64,
) -> Value {
    json!({
        "command": "fit fibres",
        "units": {"length": "mm", "angles": "degrees (report), radians (field `fibres`)", "time": "s"},
        "mesh": a.io.mesh.display().to_string(),
        "geometry_field": geometry,
        "samples_file": a.samples.display().to_string(),
        "samples_frame": file.comments,
        "samples": rep.samples,
        "used": rep.inside,
        "dropped": rep.dropped,
        "options": {
            "basis": match a.basis { BasisArg::Linear => "linear", BasisArg::Geometry => "geometry" },
            "form": match a.form { FormArg::Vector => "vector", FormArg::Angles => "angles", FormArg::Both => "both" },
            "weight": match a.weight { WeightArg::None => "none", WeightArg::Fa => "fa", WeightArg::Column => "column" },
            "smoothing": {
                "arc": smoothing.arc_length, "curvature": smoothing.curvature,
                "area": smoothing.area, "volume": smoothing.volume,
            },
        },
        "vector_error": stats_json(&rep.vector_error),
        "angle_error": stats_json(&rep.angle_error),
        "vector_angle_agreement": stats_json(&rep.agreement),
        "realigned": rep.realigned,
        "vector_fits": rep.vector_fits,
        "seconds": {"read": t_read, "fit": rep.seconds},
        "outputs": out.all().iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
    })
}

fn print_fibre_summary(rep: &FibreFitReport) {
    println!(
        "fitted {} of {} samples ({} outside the mesh, dropped): axial angle error vector form \
         median {:.2}° (mean {:.2}°, p95 {:.2}°, max {:.2}°), angle form median {:.2}° (p95 \
         {:.2}°); fit {:.3} s",
        rep.inside,
        rep.samples,
        rep.dropped,
        rep.vector_error.median,
        rep.vector_error.mean,
        rep.vector_error.p95,
        rep.vector_error.max,
        rep.angle_error.median,
        rep.angle_error.p95,
        rep.seconds
    );
}

#[cfg(test)]
mod tests {
    use crate::cmd::parse_args as parse;

    #[test]
    fn typed_stage_arguments_have_the_command_line_defaults() {
        let a: SurfaceArgs = parse(&["t", "--mesh", "m", "--points", "p", "--out", "o.exf"]);
        assert_eq!(a, SurfaceArgs::new("m".into(), "p".into(), "o.exf".into()));
        let a: FibresArgs = parse(&["t", "--mesh", "m", "--samples", "s", "--out", "o.exf"]);
        assert_eq!(a, FibresArgs::new("m".into(), "s".into(), "o.exf".into()));
    }

    use super::*;

    #[test]
    fn smoothing_keys_override_defaults_and_errors_name_the_key() {
        let d = FaceSmoothing::uniform(1e-4, 1e-3, 1e-3);
        let f = face_smoothing(Some("arc=0.5, curvature2=2"), d).unwrap();
        assert_eq!(f.alphas(), [0.5, 0.5, 1e-3, 2.0, 1e-3]);
        assert!(face_smoothing(Some("none"), d).unwrap().is_zero());
        let e = face_smoothing(Some("bend=1"), d).unwrap_err().to_string();
        assert!(e.contains("`bend`") && e.contains("arc"), "{e}");
        let e = face_smoothing(Some("arc=x"), d).unwrap_err().to_string();
        assert!(e.contains("arc=`x`"), "{e}");
        let e = face_smoothing(Some("area=-1"), d).unwrap_err().to_string();
        assert!(e.contains("≥ 0"), "{e}");
        let v = volume_smoothing("volume=3,area13=2", "--s", VolumeSmoothing::NONE).unwrap();
        assert_eq!(
            v.alphas(),
            [0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 2.0, 0.0, 3.0]
        );
    }
}
