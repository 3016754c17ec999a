//! `pennate primitive`: the ultrasound muscle primitive's force calibration
//! per subject (issue 13 §3; the file form in `pennate_project::primitive`,
//! the numbers in `pennate_calib::primitive`, the plots in
//! `pennate_report::primitive`) and the synthetic four-subject demo with known
//! truth (§5; its data from `pennate_demo::primitive`); the whole muscle
//! built from the primitive (§4): its bipennate fibres laid into a mesh
//! (`pennate_fit::bipennate`) and pictures of a contracted muscle's principal
//! strains (`pennate_report::primitive::principal_strain_pngs`).

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result};
use clap::{Args, Subcommand};
use pennate_calib::primitive::summarise;
use pennate_fit::{BipennateOptions, MuscleAxis, bipennate_field};
use pennate_io::result_set::ResultSet;
use pennate_project::PrimitiveFile;
use pennate_report::primitive::{
    FittedSubject, PRIMITIVE_FILES, PRINCIPAL_STRAIN_FILES, principal_strain_pngs,
    write_primitive_report,
};
use serde_json::{Value, json};

#[derive(Subcommand)]
pub enum PrimitiveCommand {
    Calibrate(CalibrateArgs),
    Demo(DemoArgs),
    Map(MapArgs),
    Strains(StrainsArgs),
}

/// Lay the primitive's bipennate fibres into a whole-muscle mesh.
///
/// At every node of MESH the fibre is at the pennation angle to the line of
/// action (--axis), turned towards a central tendon (along
/// the muscle's centre line, or a plane through --tendon-point; normal
/// --tendon-normal): f = cos θ a − sign(s) sin θ n, s the signed distance to
/// the tendon (f = a on it). Writes OUT/fibres.exf
/// (MESH with the field `fibres`, for a problem file's `[fibres] field =
/// "OUT/fibres.exf"`), OUT/fibres.vtu and OUT/map.json. See
/// docs/primitive-map.md.
#[derive(Args, Debug)]
pub struct MapArgs {
    /// The whole-muscle mesh (EX; e.g. a `pennate fit surface` result or a
    /// `pennate mesh generate box`).
    #[arg(long, value_name = "FILE")]
    pub mesh: PathBuf,
    /// The geometric field (default: the mesh's coordinate field).
    #[arg(long, value_name = "NAME")]
    pub field: Option<String>,
    /// The line of action: x, y, z, a vector X,Y,Z, or xi1 / xi2 / xi3 (element
    /// by element: the elements' ξ direction, averaged at the nodes).
    #[arg(long, default_value = "x", value_name = "AXIS")]
    pub axis: String,
    /// The primitive's pennation angle, degrees (0 ≤ θ < 90; default 20, the
    /// synthetic primitive's).
    #[arg(long, value_name = "DEG", conflicts_with = "from_hostmesh")]
    pub pennation: Option<f64>,
    /// Take the pennation from a `pennate hostmesh fit` folder instead: the
    /// mean |pennation_deg| of its rest fibres (hostmesh.json).
    #[arg(long, value_name = "DIR")]
    pub from_hostmesh: Option<PathBuf>,
    /// Normal of the tendon plane X,Y,Z (default: the direction across the
    /// axis in which the mesh is widest).
    #[arg(long, value_name = "X,Y,Z")]
    pub tendon_normal: Option<String>,
    /// A point of a flat tendon plane X,Y,Z in mm (default: the tendon
    /// follows the muscle's centre line, the nodes' mean along the axis).
    #[arg(long, value_name = "X,Y,Z")]
    pub tendon_point: Option<String>,
    /// Nodes within this distance of the tendon count as on it (fibre along
    /// the axis), mm; for a fitted mesh whose centre nodes lie on the centre
    /// line only to the fit's accuracy (0: within round-off).
    #[arg(long, default_value_t = 0.0, value_name = "MM")]
    pub tendon_half_width: f64,
    /// Output folder (created after the inputs are checked).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// VTU subdivisions per element edge.
    #[arg(long, default_value_t = 4, value_name = "N")]
    pub resolution: usize,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Pictures of the principal strains of a solved (contracted) muscle.
///
/// SOLVED is a `pennate solve` result (deformed.exf, with its
/// `principal_strain` field). Writes OUT/principal_tensile_strain.png and
/// OUT/principal_compressive_strain.png (the largest and smallest principal
/// Green strain on the deformed surface, side view). The EX/VTU fields
/// themselves are `principal_strain` and `principal_direction_1..3` in
/// deformed.exf / deformed.vtu. See docs/primitive-map.md.
#[derive(Args, Debug)]
pub struct StrainsArgs {
    /// The solved mesh (deformed.exf of `pennate solve`).
    pub solved: PathBuf,
    /// Output folder (created after the input is checked).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Fit the primitive's fibre pole (a11) per subject to the muscle force
/// measured at each host-mesh stage.
///
/// FILE is a primitive calibration file (docs/calibration-file.md, "Primitive
/// calibration"): the primitive's problem file and, per subject, a `pennate
/// hostmesh fit` folder whose stage-K.exf move the driven faces, and the force
/// (N) measured at each stage. Writes into the output folder primitive.json
/// (fitted value, standard error, force per stage and its error in %),
/// report.md, strain_energy.png (W11 and W22/W33 against strain for every
/// subject, thesis Fig. 6-6) and forces.png (computed against measured).
#[derive(Args, Debug)]
pub struct CalibrateArgs {
    /// The primitive calibration file (TOML).
    pub file: PathBuf,
    /// Output folder (overrides [output].dir; default `primitive` beside FILE).
    #[arg(long, value_name = "DIR")]
    pub out: Option<PathBuf>,
    /// Print nothing but errors and warnings.
    #[arg(long, short)]
    pub quiet: bool,
}

/// Run a synthetic primitive set with known a11 end to end.
///
/// Four subjects' landmarks made from a known deformation plus noise (0.2 mm)
/// and forces made with a known a11 each; `pennate hostmesh fit` per subject,
/// then `pennate primitive calibrate`. OUT/primitive/report.md shows
/// recovered against true a11.
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder (inputs in OUT/sK and OUT/primitive.toml, results in
    /// OUT/primitive).
    #[arg(long, default_value = "pennate-primitive-demo", value_name = "DIR")]
    pub out: PathBuf,
    /// How many of the four subjects (1–4).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub subjects: u32,
    /// How many of the stretch stages 25, 50, 75, 100 % (1–4; fewer for a
    /// quick run).
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=4))]
    pub stages: u32,
    /// Noise of the digitised targets, mm per coordinate (Gaussian; 0 for a
    /// noise-free check of the pipeline).
    #[arg(long, default_value_t = 0.2, value_name = "MM")]
    pub noise: f64,
    /// Interpolation of each subject's 3×1×1 host (as `hostmesh fit --basis`).
    #[arg(long, default_value = "cubic-hermite", value_name = "BASIS")]
    pub host_basis: String,
    /// The hosts' Sobolev weights (as `hostmesh fit --smoothing`): the default
    /// `curvature` leaves affine motion unpenalised; `thesis` with
    /// `--host-basis quadratic-lagrange` is the thesis's host, which biases
    /// a11 by about −5 % on noise-free subjects (docs/primitive-map.md).
    #[arg(
        long,
        default_value = "curvature",
        value_name = "thesis|curvature|KEY=VALUE,…"
    )]
    pub host_smoothing: String,
    /// Print nothing but errors and warnings.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(cmd: PrimitiveCommand) -> Result<()> {
    match cmd {
        PrimitiveCommand::Calibrate(a) => calibrate(&a.file, a.out.as_deref(), a.quiet).map(|_| ()),
        PrimitiveCommand::Demo(a) => demo(&a),
        PrimitiveCommand::Map(a) => map(&a),
        PrimitiveCommand::Strains(a) => strains(&a),
    }
}

/// `pennate primitive calibrate`; returns the output folder and primitive.json.
pub fn calibrate(file: &Path, over: Option<&Path>, quiet: bool) -> Result<(PathBuf, Value)> {
    let t0 = Instant::now();
    let pf = PrimitiveFile::read(file)?;
    let mut cals = Vec::new();
    for i in 0..pf.subject.len() {
        cals.push(pf.build(i, file)?);
    }
    let out = pf.output_dir(file, over);
    let outputs: Vec<PathBuf> = PRIMITIVE_FILES.iter().map(|n| out.join(n)).collect();
    pennate_io::paths::check_outputs(&pf.input_files(file)?, &outputs)?;
    let mut set = ResultSet::in_folder(&out)?;
    let mut fits = Vec::new();
    for (i, (cf, cal)) in cals.iter_mut().enumerate() {
        let s = &pf.subject[i];
        if !quiet {
            eprintln!(
                "subject {}/{} `{}`: fitting {} to {} stage forces …",
                i + 1,
                pf.subject.len(),
                s.name,
                pf.parameter().name,
                s.forces.len()
            );
        }
        let res = cal.run(&cf.options()?)?;
        for w in &res.warnings {
            eprintln!("warning: subject `{}`: {w}", s.name);
        }
        fits.push(FittedSubject {
            name: s.name.clone(),
            parameter: pf.parameter().name,
            value: res.values[0],
            true_value: s.true_value,
            summary: summarise(cal, &res)?,
            stage_files: pf.stage_files(i, file)?,
            evaluations: res.evaluations,
            converged: res.converged,
            reason: res.reason.clone(),
            seconds: res.seconds,
        });
    }
    let staged = set.folder(&out)?;
    let report = write_primitive_report(&staged, &fits, t0.elapsed().as_secs_f64())?;
    set.commit()?;
    if !quiet {
        print_table(&fits);
        for p in &outputs {
            println!("wrote {}", p.display());
        }
    }
    Ok((out, report))
}

fn print_table(fits: &[FittedSubject]) {
    for f in fits {
        let se = f.summary.standard_errors.as_ref().map(|s| s[0]);
        let se = se.map(|v| format!(" ± {v:.5}")).unwrap_or_default();
        let truth = f
            .true_value
            .map(|t| format!(" (true {t})"))
            .unwrap_or_default();
        let rms = f
            .summary
            .rms_error_percent
            .map(|r| format!("{r:.3}"))
            .unwrap_or("—".into());
        println!(
            "{}: {} = {:.5}{se}{truth}; force error RMS {rms} % over {} stages",
            f.name,
            f.parameter,
            f.value,
            f.summary.stages.len()
        );
    }
}

/// `pennate primitive demo`.
fn demo(a: &DemoArgs) -> Result<()> {
    let t0 = Instant::now();
    if !a.quiet {
        eprintln!("== synthetic primitive subjects → {}", a.out.display());
    }
    if !(a.noise.is_finite() && a.noise >= 0.0) {
        anyhow::bail!("--noise {}: expected a noise level ≥ 0 in mm", a.noise);
    }
    let subjects = pennate_demo::primitive::write_primitive_demo(
        &a.out,
        a.subjects as usize,
        a.stages as usize,
        Some(a.noise),
    )?;
    if !a.quiet {
        println!("wrote {}", a.out.join("primitive.toml").display());
        println!("wrote {}", a.out.join("primitive-problem.toml").display());
        for s in &subjects {
            println!(
                "wrote {} (landmarks, targets, fibre points)",
                s.dir.display()
            );
        }
    }
    for s in &subjects {
        if !a.quiet {
            eprintln!("== hostmesh fit: {}", s.name);
        }
        let written = super::hostmesh::fit(super::hostmesh::FitArgs {
            landmarks: s.rest.clone(),
            targets: s.targets.clone(),
            fibre_points: Some(s.points.clone()),
            host: None,
            host_box: None,
            elements: "3,1,1".into(),
            basis: a.host_basis.clone(),
            pad: 3.0,
            smoothing: a.host_smoothing.clone(),
            free_volume: false,
            volume_penalty: None,
            out: s.dir.join("hostmesh"),
            resolution: 4,
            quiet: true,
        })?;
        if !a.quiet {
            println!(
                "wrote {} files in {}",
                written.len(),
                s.dir.join("hostmesh").display()
            );
        }
    }
    if !a.quiet {
        eprintln!("== primitive calibrate");
    }
    let (out, _) = calibrate(&a.out.join("primitive.toml"), None, a.quiet)?;
    if !a.quiet {
        println!(
            "demo done in {:.1} s; recovered against true a11 in {}",
            t0.elapsed().as_secs_f64(),
            out.join("report.md").display()
        );
    }
    Ok(())
}

/// `x,y,z` as three finite numbers.
fn triple(s: &str, what: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = (s.split(',').map(|t| t.trim().parse::<f64>()))
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| anyhow::anyhow!("{what} '{s}': expected three numbers x,y,z"))?;
    match v[..] {
        [x, y, z] if v.iter().all(|c| c.is_finite()) => Ok([x, y, z]),
        _ => anyhow::bail!("{what} '{s}': expected three finite numbers x,y,z"),
    }
}

/// `--axis`: x, y, z, a vector, or xi1..xi3.
fn muscle_axis(s: &str) -> Result<MuscleAxis> {
    Ok(match s.trim() {
        "x" => MuscleAxis::Global([1.0, 0.0, 0.0]),
        "y" => MuscleAxis::Global([0.0, 1.0, 0.0]),
        "z" => MuscleAxis::Global([0.0, 0.0, 1.0]),
        "xi1" => MuscleAxis::Xi(0),
        "xi2" => MuscleAxis::Xi(1),
        "xi3" => MuscleAxis::Xi(2),
        v if v.contains(',') => MuscleAxis::Global(triple(v, "--axis")?),
        v => anyhow::bail!("--axis '{v}': expected x, y, z, a vector X,Y,Z, or xi1, xi2, xi3"),
    })
}

/// `pennate primitive map`.
fn map(a: &MapArgs) -> Result<()> {
    let t0 = Instant::now();
    let pennation = match &a.from_hostmesh {
        Some(dir) => pennate_io::hostmesh_dir::mean_rest_pennation_deg(dir)?,
        None => a.pennation.unwrap_or(20.0),
    };
    let options = BipennateOptions {
        axis: muscle_axis(&a.axis)?,
        pennation_deg: pennation,
        tendon_normal: (a.tendon_normal.as_deref())
            .map(|s| triple(s, "--tendon-normal"))
            .transpose()?,
        tendon_point: (a.tendon_point.as_deref())
            .map(|s| triple(s, "--tendon-point"))
            .transpose()?,
        tendon_half_width_mm: a.tendon_half_width,
    };
    let (region, gi) = super::mesh::read_geometry(&a.mesh, a.field.as_deref())?;
    let mapped = bipennate_field(&region.mesh, &region.fields[gi], &options)
        .map_err(|e| anyhow::anyhow!("{}: {e}", a.mesh.display()))?;
    let mut out_region = region.clone();
    out_region.fields.retain(|f| f.name != "fibres");
    out_region.fields.push(mapped.field.clone());
    let ex = pennate_io::ex::region_to_string(&out_region)?;
    let opts = pennate_io::vtu::VtuOptions {
        resolution: a.resolution.max(1),
    };
    let (vtu, _) = pennate_io::vtu::mesh_vtu_string(&out_region, &opts)?;
    let names = ["fibres.exf", "fibres.vtu", "map.json"];
    let paths: Vec<PathBuf> = names.iter().map(|n| a.out.join(n)).collect();
    let [pos, neg, on] = mapped.nodes_per_side;
    let report = json!({
        "command": "primitive map",
        "mesh": a.mesh.display().to_string(),
        "geometry_field": region.fields[gi].name,
        "field": "fibres",
        "axis": a.axis,
        "mean_axis": mapped.axis,
        "pennation_deg": pennation,
        "pennation_from": a.from_hostmesh.as_ref().map(|p| p.display().to_string()),
        "tendon_normal": mapped.tendon_normal,
        "tendon_point_mm": mapped.tendon_point,
        "tendon_half_width_mm": a.tendon_half_width,
        "nodes": {"positive_side": pos, "negative_side": neg, "on_tendon": on},
        "files": paths.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "seconds": t0.elapsed().as_secs_f64(),
    });
    let mut text = serde_json::to_string_pretty(&report)?;
    text.push('\n');
    let files = vec![
        (paths[0].clone(), ex.into_bytes()),
        (paths[1].clone(), vtu.into_bytes()),
        (paths[2].clone(), text.into_bytes()),
    ];
    let mut inputs = super::mesh::mesh_inputs(&a.mesh);
    inputs.extend(a.from_hostmesh.iter().map(|d| d.join("hostmesh.json")));
    pennate_io::paths::check_outputs(&inputs, &paths)?;
    std::fs::create_dir_all(&a.out)
        .with_context(|| format!("cannot create {}", a.out.display()))?;
    pennate_io::result_set::write_all_or_none(&files)?;
    if !a.quiet {
        eprintln!(
            "fibres at {pennation}° to the line of action on {pos} + {neg} nodes, {on} on the tendon"
        );
        for p in &paths {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}

/// `pennate primitive strains`.
fn strains(a: &StrainsArgs) -> Result<()> {
    let region = pennate_io::ex::read_mesh(&a.solved)?;
    let paths: Vec<PathBuf> = PRINCIPAL_STRAIN_FILES
        .iter()
        .map(|n| a.out.join(n))
        .collect();
    pennate_io::paths::check_outputs(&super::mesh::mesh_inputs(&a.solved), &paths)?;
    if region.field("principal_strain").is_none() {
        anyhow::bail!(
            "{}: no `principal_strain` field; give the deformed.exf that `pennate solve` writes",
            a.solved.display()
        );
    }
    let mut set = ResultSet::in_folder(&a.out)?;
    let staged = set.folder(&a.out)?;
    let [t, c] = principal_strain_pngs(&region, &staged)
        .with_context(|| format!("drawing the strains of {}", a.solved.display()))?;
    set.commit()?;
    if !a.quiet {
        eprintln!("colour ranges: tensile ±{t:.4}, compressive ±{c:.4} (Green strain)");
        for p in &paths {
            println!("wrote {}", p.display());
        }
    }
    Ok(())
}
