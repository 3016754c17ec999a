//! `pennate dti architecture`: fascicle length, pennation and curvature of
//! tracts against an aponeurosis (computed by `pennate_dti::architecture`;
//! files by `pennate_io`). Documented in `docs/dti-architecture.md`.

use std::path::{Path, PathBuf};
use std::time::Instant;

use anyhow::{Context, Result, bail};
use clap::{Args, ValueEnum};
use serde_json::{Value, json};

use pennate_dti::architecture::{
    Aponeurosis, Architecture, ArchitectureOptions, RegionLabels, TractArchitecture, architecture,
    group_by_region, surface_grid_points, triangle_grid_points,
};
use pennate_dti::track::{TensorField, TrackOptions};
use pennate_dti::world::Frame;
use pennate_io::dti_fit_dir::read_fit_dir;
use pennate_io::tracts_csv::{TractRow, write_tracts_csv};
use pennate_io::vtk_poly::{PointArray, PolyData, write_vtp_encoded};
use pennate_math::Summary;

/// Arguments of `pennate dti architecture` (see docs/dti-architecture.md).
#[derive(Args)]
pub struct ArchitectureArgs {
    /// Tracts to measure (.tck in scanner mm, as `pennate dti track` writes).
    #[arg(long, required_unless_present_any = ["fit", "fibre_mesh"], conflicts_with_all = ["fit", "fibre_mesh"])]
    pub tracks: Option<PathBuf>,
    /// Or: a `pennate dti fit` folder to track through, seeded at every
    /// --aponeurosis-points point, or on a regular grid over the
    /// --aponeurosis-mesh faces or the --aponeurosis-surface triangles.
    #[arg(long, conflicts_with = "fibre_mesh")]
    pub fit: Option<PathBuf>,
    /// Or: a mesh with a fitted fibre field (EX, scanner mm; `pennate fit
    /// fibres` writes one) to trace the tracts through — streamlines of the
    /// finite-element field (thesis Fig. 3-6) instead of the tensors — seeded
    /// like --fit; they end where they leave the mesh.
    #[arg(long, value_name = "MESH.exf")]
    pub fibre_mesh: Option<PathBuf>,
    /// The fibre field's name in --fibre-mesh.
    #[arg(long, default_value = "fibre_direction")]
    pub fibre_field: String,
    /// The aponeurosis as a plane `px,py,pz,nx,ny,nz` (a point on it and its
    /// normal, scanner mm).
    #[arg(
        long,
        required_unless_present_any = ["aponeurosis_points", "aponeurosis_mesh", "aponeurosis_surface"],
        conflicts_with_all = ["aponeurosis_points", "aponeurosis_mesh", "aponeurosis_surface"],
        allow_hyphen_values = true
    )]
    pub aponeurosis_plane: Option<String>,
    /// The aponeurosis as surface points (CSV `x,y,z` or EX data points, scanner
    /// mm); its tangent plane at a tract's origin is the least-squares plane of
    /// the --neighbours nearest points.
    #[arg(long, conflicts_with_all = ["aponeurosis_mesh", "aponeurosis_surface"])]
    pub aponeurosis_points: Option<PathBuf>,
    /// The aponeurosis as a face group of a mesh (EX, scanner mm; e.g. the
    /// fitted muscle's), sampled on a regular grid of --seeds-per-face² points
    /// per face (the seeds with --fit, and the points of its local planes).
    #[arg(long, requires = "aponeurosis_faces", value_name = "MESH.exf")]
    pub aponeurosis_mesh: Option<PathBuf>,
    /// The aponeurosis as a triangle surface (STL, ASCII or binary, or VTK XML
    /// PolyData .vtp, ASCII, binary or appended, uncompressed; scanner mm;
    /// as 3D Slicer, ITK-SNAP or ParaView export a segmentation), sampled on a regular grid of --seed-spacing mm
    /// over the surface, or of --seeds-per-face² points per triangle (the
    /// centroids of its sub-triangles): the seeds with --fit, and the points
    /// of its local planes.
    #[arg(
        long,
        value_name = "SURFACE.stl|SURFACE.vtp",
        conflicts_with = "aponeurosis_mesh"
    )]
    pub aponeurosis_surface: Option<PathBuf>,
    /// Seed spacing on --aponeurosis-surface (mm): a square grid in the
    /// surface's mean plane lifted onto the surface, whatever its
    /// triangulation (instead of --seeds-per-face per triangle).
    #[arg(
        long,
        value_name = "MM",
        requires = "aponeurosis_surface",
        conflicts_with = "seeds_per_face"
    )]
    pub seed_spacing: Option<f64>,
    /// The face group(s) of --aponeurosis-mesh, comma-separated.
    #[arg(long, requires = "aponeurosis_mesh", value_name = "GROUP[,GROUP]")]
    pub aponeurosis_faces: Option<String>,
    /// Grid points per face side on --aponeurosis-mesh (n × n per face), or
    /// parts per triangle side on --aponeurosis-surface (n² per triangle).
    #[arg(long, default_value_t = 3)]
    pub seeds_per_face: usize,
    /// Label image (NIfTI, integer labels, 0 = none; any grid with its
    /// affine): summaries per region, a tract's region being the label at its
    /// origin.
    #[arg(long)]
    pub regions: Option<PathBuf>,
    /// Points per local tangent plane of --aponeurosis-points.
    #[arg(long, default_value_t = 12)]
    pub neighbours: usize,
    /// Order of the smoothing polynomial per coordinate against arc length
    /// (MuscleDTI_Toolbox's fiber_smoother), 1..=8.
    #[arg(long, default_value_t = 3)]
    pub order: usize,
    /// Reject tracts shorter than this (mm).
    #[arg(long, default_value_t = 10.0)]
    pub min_length: f64,
    /// Reject tracts whose mean curvature exceeds this (1/m).
    #[arg(long, default_value_t = 50.0)]
    pub max_curvature: f64,
    /// Reject tracts whose pennation exceeds this (degrees).
    #[arg(long, default_value_t = 60.0)]
    pub max_pennation: f64,
    /// Reject tracts farther than this (RMS, mm) from their polynomial.
    #[arg(long, default_value_t = 1.0)]
    pub max_fit_rms: f64,
    /// With --fit: RK4 step (mm).
    #[arg(long, default_value_t = 0.5)]
    pub step: f64,
    /// With --fit: stop where FA falls below this.
    #[arg(long, default_value_t = 0.2)]
    pub fa_stop: f64,
    /// With --fit: stop where FA rises above this (e.g. 0.5 in muscle: higher
    /// FA marks aponeurosis, tendon or noise); 1 = no upper stop.
    #[arg(long, default_value_t = 1.0)]
    pub fa_max: f64,
    /// With --fit: stop on a turn sharper than this per step (degrees).
    #[arg(long, default_value_t = 45.0)]
    pub max_angle: f64,
    /// Output folder (created): tracts.csv, architecture.json, tracts.vtp,
    /// length.png, pennation.png, curvature.png, tracts.tck and its track
    /// scalar files length_mm.tsf, pennation_deg.tsf, curvature_per_m.tsf.
    #[arg(long)]
    pub out: PathBuf,
    /// How tracts.vtp stores its arrays: base64 (appended binary, VTK's
    /// writer default), raw (appended bytes) or ascii (numbers as text).
    #[arg(long, value_enum, default_value = "base64")]
    pub vtp_format: VtpFormatArg,
}

/// Runs `pennate dti architecture`.
pub fn run(a: ArchitectureArgs) -> Result<()> {
    let t0 = Instant::now();
    let (apo, mut inputs) = aponeurosis(&a)?;
    let options = ArchitectureOptions {
        polynomial_order: a.order,
        min_length_mm: a.min_length,
        max_mean_curvature_per_m: a.max_curvature,
        max_pennation_deg: a.max_pennation,
        max_fit_rms_mm: a.max_fit_rms,
    };
    let tracts = match (&a.tracks, &a.fit) {
        (Some(p), _) => {
            inputs.push(p.clone());
            pennate_io::tck::read_tck(p)?.streamlines
        }
        (None, Some(dir)) => track_from_aponeurosis(&a, dir, &apo, &mut inputs)?,
        (None, None) => match &a.fibre_mesh {
            Some(m) => {
                inputs.push(m.clone());
                trace_fibre_field(&a, m, &apo)?
            }
            None => bail!("give --tracks FILE.tck, --fit DIR or --fibre-mesh MESH.exf"),
        },
    };
    let regions = match &a.regions {
        Some(p) => {
            inputs.push(p.clone());
            let v = pennate_io::nifti::read_volume(p)?;
            let dims = [v.dims[0], v.dims[1], v.dims[2]];
            Some(
                RegionLabels::new(dims, &v.data, v.affine)
                    .with_context(|| format!("--regions {}", p.display()))?,
            )
        }
        None => None,
    };
    let arch = architecture(&tracts, &apo, &options)?;
    let names = [
        "tracts.csv",
        "architecture.json",
        "tracts.vtp",
        "length.png",
        "pennation.png",
        "curvature.png",
        "tracts.tck",
        "length_mm.tsf",
        "pennation_deg.tsf",
        "curvature_per_m.tsf",
    ];
    let paths: Vec<PathBuf> = names.iter().map(|n| a.out.join(n)).collect();
    pennate_io::paths::check_outputs(&inputs, &paths)?;
    // the ten files replace an earlier run's together, or not at all
    let mut set = pennate_io::result_set::ResultSet::in_folder(&a.out)?;
    let staged = paths
        .iter()
        .map(|p| set.stage(p))
        .collect::<pennate_io::Result<Vec<_>>>()?;
    write_outputs(&a, &arch, regions.as_ref(), tracts.len(), &staged)?;
    set.commit()?;
    let rejected: usize = arch.rejected.iter().map(|r| r.1).sum();
    eprintln!(
        "{} of {} tracts measured ({rejected} rejected) in {:.2} s",
        arch.accepted.len(),
        tracts.len(),
        t0.elapsed().as_secs_f64()
    );
    let shown: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    eprintln!("wrote {}", shown.join(", "));
    Ok(())
}

/// The aponeurosis of the arguments, and the files it read.
fn aponeurosis(a: &ArchitectureArgs) -> Result<(Aponeurosis, Vec<PathBuf>)> {
    if let (Some(m), Some(groups)) = (&a.aponeurosis_mesh, &a.aponeurosis_faces) {
        let pts = face_group_points(m, groups, a.seeds_per_face)?;
        let apo = Aponeurosis::points(pts, a.neighbours)
            .with_context(|| format!("--aponeurosis-mesh {}", m.display()))?;
        return Ok((apo, vec![m.clone()]));
    }
    if let Some(p) = &a.aponeurosis_surface {
        if !(1..=100).contains(&a.seeds_per_face) {
            bail!(
                "--seeds-per-face {}: expected 1 to 100 parts per triangle side",
                a.seeds_per_face
            );
        }
        let triangles = pennate_io::vtp_surface::read_triangle_surface(p)?;
        let (pts, finer) = match a.seed_spacing {
            Some(mm) => {
                let pts = surface_grid_points(&triangles, mm).with_context(|| {
                    format!("--aponeurosis-surface {} --seed-spacing {mm}", p.display())
                })?;
                (pts, "a smaller --seed-spacing")
            }
            None => (
                triangle_grid_points(&triangles, a.seeds_per_face),
                "a finer --seeds-per-face",
            ),
        };
        let apo = Aponeurosis::points(pts, a.neighbours).with_context(|| {
            format!(
                "--aponeurosis-surface {} ({} triangles, zero-area ones unseeded; {finer} gives more points)",
                p.display(),
                triangles.len()
            )
        })?;
        return Ok((apo, vec![p.clone()]));
    }
    if let Some(p) = &a.aponeurosis_points {
        let pts = pennate_io::points::read_surface_points(p)?;
        let apo = Aponeurosis::points(pts.points, a.neighbours)
            .with_context(|| format!("--aponeurosis-points {}", p.display()))?;
        return Ok((apo, vec![p.clone()]));
    }
    let Some(s) = &a.aponeurosis_plane else {
        bail!("give --aponeurosis-plane px,py,pz,nx,ny,nz or --aponeurosis-points FILE");
    };
    let v: Vec<f64> = s
        .split(',')
        .map(|x| x.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .with_context(|| format!("--aponeurosis-plane {s}: six numbers px,py,pz,nx,ny,nz (mm)"))?;
    if v.len() != 6 {
        bail!(
            "--aponeurosis-plane {s}: six numbers px,py,pz,nx,ny,nz (mm), got {}",
            v.len()
        );
    }
    let apo = Aponeurosis::plane([v[0], v[1], v[2]], [v[3], v[4], v[5]])
        .with_context(|| format!("--aponeurosis-plane {s}"))?;
    Ok((apo, Vec::new()))
}

/// Grid points on the named face groups of a mesh file (world mm).
fn face_group_points(mesh: &Path, groups: &str, per_face: usize) -> Result<Vec<[f64; 3]>> {
    if !(1..=100).contains(&per_face) {
        bail!("--seeds-per-face {per_face}: expected 1 to 100 points per face side");
    }
    let region = pennate_io::ex::read_files(&[mesh.to_path_buf()])?;
    let geometry = region
        .coordinates()
        .with_context(|| format!("{}: the mesh has no coordinate field", mesh.display()))?;
    let key = format!("--aponeurosis-faces {groups}");
    let faces = pennate_project::problem::face_group(&region.mesh, groups, &key)
        .with_context(|| format!("--aponeurosis-mesh {}", mesh.display()))?;
    Ok(pennate_mesh::face_grid_points(geometry, &faces, per_face))
}

/// Streamlines of the fitted fibre field of `mesh` from every aponeurosis
/// point (world mm).
fn trace_fibre_field(
    a: &ArchitectureArgs,
    mesh: &Path,
    apo: &Aponeurosis,
) -> Result<Vec<Vec<[f64; 3]>>> {
    let Aponeurosis::Points { points, .. } = apo else {
        bail!(
            "--fibre-mesh seeds on --aponeurosis-points, --aponeurosis-mesh or --aponeurosis-surface; a plane has no seed grid"
        );
    };
    let region = pennate_io::ex::read_files(&[mesh.to_path_buf()])?;
    let geometry = region
        .coordinates()
        .with_context(|| format!("{}: the mesh has no coordinate field", mesh.display()))?;
    let Some(fibres) = region
        .field(&a.fibre_field)
        .filter(|f| f.component_count() == 3)
    else {
        let names: Vec<&str> = region.fields.iter().map(|f| f.name.as_str()).collect();
        bail!(
            "--fibre-field {}: {} has no 3-component field of that name (its fields: {})",
            a.fibre_field,
            mesh.display(),
            names.join(", ")
        );
    };
    let o = pennate_mesh::StreamlineOptions {
        step_mm: a.step,
        max_angle_deg: a.max_angle,
        ..Default::default()
    };
    let valid = o.step_mm.is_finite()
        && o.step_mm > 0.0
        && o.max_angle_deg > 0.0
        && o.max_angle_deg <= 180.0;
    if !valid {
        bail!("--step must be a positive length (mm) and --max-angle in (0, 180] degrees");
    }
    let traced = pennate_mesh::FieldStreamlines::new(&region.mesh, geometry, fibres);
    Ok(points.iter().filter_map(|p| traced.trace(*p, &o)).collect())
}

/// Tracks through the fit's tensor field from every aponeurosis point (world
/// mm), returning world-mm tracts.
fn track_from_aponeurosis(
    a: &ArchitectureArgs,
    dir: &Path,
    apo: &Aponeurosis,
    inputs: &mut Vec<PathBuf>,
) -> Result<Vec<Vec<[f64; 3]>>> {
    let Aponeurosis::Points { points, .. } = apo else {
        bail!(
            "--fit seeds on --aponeurosis-points, --aponeurosis-mesh or --aponeurosis-surface; a plane has no seed grid"
        );
    };
    if !(a.step > 0.0) {
        bail!("--step must be positive (mm)");
    }
    let mut f = read_fit_dir(dir)?;
    inputs.extend(f.files.iter().cloned());
    let planes = f.read_tensor()?;
    let frame = Frame::new(f.affine, f.convention);
    let field = TensorField::from_planes(&planes, f.tensor_order, f.dims, &frame, f.mask.clone())?;
    let seeds: Vec<[f64; 3]> = points
        .iter()
        .map(|p| frame.point_voxel(*p))
        .collect::<Option<_>>()
        .with_context(|| format!("{}: the fit's affine is singular", dir.display()))?;
    let opts = TrackOptions {
        step_mm: a.step,
        fa_stop: a.fa_stop,
        fa_max: a.fa_max,
        max_angle_deg: a.max_angle,
        min_length_mm: 0.0,
        ..Default::default()
    };
    opts.check()?;
    Ok(field
        .track(&seeds, &opts)
        .iter()
        .map(|l| l.iter().map(|p| frame.point_world(*p)).collect())
        .collect())
}

fn row(index: usize, t: &TractArchitecture) -> TractRow {
    TractRow {
        tract: index,
        length_mm: t.length_mm,
        pennation_deg: t.pennation_deg,
        mean_curvature_per_m: t.mean_curvature_per_m,
        max_curvature_per_m: t.curvature_per_m.iter().copied().fold(0.0, f64::max),
        fit_rms_mm: t.fit_rms_mm,
        reversed: t.reversed,
        origin: t.points[0],
        direction: t.initial_direction,
    }
}

/// The smoothed tracts with curvature per point and the tract's length and
/// pennation on each of its points.
fn poly_data(arch: &Architecture) -> PolyData {
    let mut pd = PolyData {
        comment: "pennate dti architecture: smoothed tracts (mm), origin first".into(),
        ..Default::default()
    };
    for (_, t) in &arch.accepted {
        let start = pd.points.len();
        pd.points.extend_from_slice(&t.points);
        pd.lines.push((start..pd.points.len()).collect());
    }
    let v = arch.point_values();
    pd.point_data = [
        ("curvature_per_m", v.curvature_per_m),
        ("length_mm", v.length_mm),
        ("pennation_deg", v.pennation_deg),
        ("tract", v.tract),
    ]
    .into_iter()
    .map(|(name, values)| PointArray {
        name: name.into(),
        components: 1,
        values: values.concat(),
    })
    .collect();
    pd
}

fn summary_json(values: &[f64]) -> Value {
    match Summary::of(values) {
        Some(s) => {
            json!({"count": s.count, "mean": s.mean, "median": s.median, "p95": s.p95, "max": s.max})
        }
        None => json!({"count": 0}),
    }
}

/// Writes every output (paths in the order of `run`'s names).
fn write_outputs(
    a: &ArchitectureArgs,
    arch: &Architecture,
    regions: Option<&RegionLabels>,
    n: usize,
    paths: &[PathBuf],
) -> Result<()> {
    let rows: Vec<TractRow> = arch.accepted.iter().map(|(i, t)| row(*i, t)).collect();
    write_tracts_csv(&paths[0], &rows)?;
    let pick = |f: fn(&TractRow) -> f64| rows.iter().map(f).collect::<Vec<f64>>();
    let (len, pen, kap) = (
        pick(|r| r.length_mm),
        pick(|r| r.pennation_deg),
        pick(|r| r.mean_curvature_per_m),
    );
    let mut summary = json!({
        "software": format!("pennate {}", env!("CARGO_PKG_VERSION")),
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "tracts": n,
        "accepted": rows.len(),
        "rejected": arch.rejected.iter().map(|(r, c)| (r.name().to_string(), json!(c))).collect::<serde_json::Map<_, _>>(),
        "length_mm": summary_json(&len),
        "pennation_deg": summary_json(&pen),
        "mean_curvature_per_m": summary_json(&kap),
        "options": {"polynomial_order": a.order, "min_length_mm": a.min_length, "max_mean_curvature_per_m": a.max_curvature,
                    "max_pennation_deg": a.max_pennation, "max_fit_rms_mm": a.max_fit_rms},
        "definitions": {
            "length_mm": "integral of |r'(u)| over the smoothed tract",
            "pennation_deg": "asin(|t0 . n|): angle between the initial direction t0 at the end nearer the aponeurosis and the aponeurosis tangent plane (normal n)",
            "curvature_per_m": "|r' x r''| / |r'|^3 of the smoothing polynomial, times 1000; mean over arc length",
        },
    });
    if let Some(r) = regions {
        summary["regions"] = regions_json(&rows, &group_by_region(arch, r));
    }
    let text = serde_json::to_string_pretty(&summary)? + "\n";
    pennate_io::atomic::write_atomic_bytes(&paths[1], text.as_bytes())
        .with_context(|| format!("cannot write {}", paths[1].display()))?;
    write_vtp_encoded(&paths[2], &poly_data(arch), a.vtp_format.encoding())?;
    use pennate_report::plots::histogram;
    histogram(&paths[3], "Fascicle length", "length (mm)", &len, 30)?;
    histogram(
        &paths[4],
        "Pennation angle",
        "pennation (degrees)",
        &pen,
        30,
    )?;
    histogram(&paths[5], "Mean curvature", "curvature (1/m)", &kap, 30)?;
    write_mrtrix(arch, &paths[6..10])
}

/// The smoothed tracts as MRtrix `.tck` with their values as track scalar
/// files beside it (per point: curvature; per tract, repeated on its points:
/// length and pennation), for `mrview` / `tcksample` users.
fn write_mrtrix(arch: &Architecture, paths: &[PathBuf]) -> Result<()> {
    let props = vec![
        (
            "pennate".to_string(),
            format!("dti architecture {}", env!("CARGO_PKG_VERSION")),
        ),
        (
            "frame".to_string(),
            "scanner mm; smoothed tracts, origin first".to_string(),
        ),
    ];
    pennate_io::tck::write_tck(
        &paths[0],
        &pennate_io::tck::Tracks {
            streamlines: arch
                .accepted
                .iter()
                .map(|(_, t)| t.points.clone())
                .collect(),
            properties: props.clone(),
        },
    )?;
    let v = arch.point_values();
    for (path, values) in [
        (&paths[1], v.length_mm),
        (&paths[2], v.pennation_deg),
        (&paths[3], v.curvature_per_m),
    ] {
        pennate_io::tck::write_tsf(path, &values, &props)?;
    }
    Ok(())
}

/// Per region (label 0: origins outside every region): the tracts and the
/// summaries of their length, pennation and mean curvature.
fn regions_json(rows: &[TractRow], groups: &[pennate_dti::architecture::RegionSummary]) -> Value {
    let per = |g: &pennate_dti::architecture::RegionSummary, f: fn(&TractRow) -> f64| {
        summary_json(&g.tracts.iter().map(|&k| f(&rows[k])).collect::<Vec<_>>())
    };
    groups
        .iter()
        .map(|g| {
            json!({
                "label": g.label,
                "tracts": g.tracts.len(),
                "length_mm": per(g, |r| r.length_mm),
                "pennation_deg": per(g, |r| r.pennation_deg),
                "mean_curvature_per_m": per(g, |r| r.mean_curvature_per_m),
            })
        })
        .collect()
}

/// `--vtp-format` of the tract outputs (`pennate_io::vtk_poly::VtpEncoding`).
#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum VtpFormatArg {
    /// Appended binary data, base64-encoded (valid XML; VTK's default).
    Base64,
    /// Appended binary data, raw bytes (smallest; not plain XML).
    Raw,
    /// Numbers as text, in each data array.
    Ascii,
}

impl VtpFormatArg {
    /// The library's encoding.
    pub fn encoding(self) -> pennate_io::vtk_poly::VtpEncoding {
        use pennate_io::vtk_poly::VtpEncoding;
        match self {
            VtpFormatArg::Base64 => VtpEncoding::Base64,
            VtpFormatArg::Raw => VtpEncoding::Raw,
            VtpFormatArg::Ascii => VtpEncoding::Ascii,
        }
    }
}
