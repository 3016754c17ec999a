//! `pennate hostmesh fit`: deform a host mesh so that fibre landmarks digitised
//! at rest reach their targets at each stretch (`pennate_fit::host`), reading
//! the CSVs through `pennate-io` and writing every stage's host, the fibres and
//! `hostmesh.json` together, after the whole fit has succeeded.

use std::path::PathBuf;
use std::time::Instant;

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use pennate_fit::{
    FibreSpec, FitError, HostMeshFit, HostMeshOptions, HostStage, THESIS_SMOOTHING, box_host,
    fibre_geometries, fibre_polylines, padded_bounds,
};
use pennate_io::hostmesh_dir::{OutputFile, fibre_files, host_files};
use pennate_io::landmarks::{
    FibrePoints, FibreRows, Landmarks, check_matching, fibres, read_fibre_points, read_landmarks,
};
use pennate_mesh::generate::BoxBasis;
use pennate_mesh::locate::Location;
use pennate_mesh::{Field, Mesh};
use serde_json::{Value, json};

#[derive(Subcommand)]
pub enum HostmeshCommand {
    /// Fit a host mesh to fibre landmarks: embed the landmarks (origin and
    /// insertion of each fibre, mm) in the host at rest, then deform the host so
    /// that they reach the targets of each stretch, stage after stage.
    ///
    /// Landmarks and targets: CSV `id,fibre,end,x,y,z` (mm; `end` is origin /
    /// insertion or 0 / 1; optional `weight` in the landmark file); row i of a
    /// target file is the target of row i of the landmarks. Writes into --out:
    /// host.exf/.vtu (rest), stage-K.exf/.vtu (deformed host with
    /// reference_coordinates), fibres-rest.vtp, fibres-K.vtp and fibres-K.exdata,
    /// and hostmesh.json (RMS and largest landmark distance in mm, volume change,
    /// fibre lengths in mm and pennation in degrees per stage). See
    /// docs/hostmesh.md.
    Fit(FitArgs),
}

#[derive(Args, Clone, Debug)]
pub struct FitArgs {
    /// Landmarks at rest: CSV `id,fibre,end,x,y,z[,weight]` (mm).
    #[arg(long, value_name = "REST.csv")]
    pub landmarks: PathBuf,
    /// Targets of one stage, CSV `id,fibre,end,x,y,z` (mm), rows as in the
    /// landmarks; repeat for several stages, fitted in the order given.
    #[arg(long = "targets", value_name = "STAGE.csv", required = true)]
    pub targets: Vec<PathBuf>,
    /// Interior fibre points at rest, CSV `id,fibre,x,y,z` (mm), embedded and
    /// carried along with the host.
    #[arg(long, value_name = "POINTS.csv")]
    pub fibre_points: Option<PathBuf>,
    /// A host mesh (EX) instead of a generated box.
    #[arg(long, value_name = "HOST.exf", conflicts_with_all = ["host_box", "pad"])]
    pub host: Option<PathBuf>,
    /// The generated host box `x0,x1,y0,y1,z0,z1` (mm); default: the landmarks'
    /// bounding box grown by --pad.
    #[arg(long, value_name = "x0,x1,y0,y1,z0,z1", allow_hyphen_values = true)]
    pub host_box: Option<String>,
    /// Elements of the generated box along x, y, z (ξ1 along x).
    #[arg(long, default_value = "3,1,1", value_name = "NX,NY,NZ")]
    pub elements: String,
    /// Interpolation of the generated box: quadratic-lagrange, cubic-hermite (or
    /// linear-lagrange, cubic-lagrange).
    #[arg(long, default_value = "quadratic-lagrange", value_name = "BASIS")]
    pub basis: String,
    /// Margin of the generated box around the landmarks and fibre points, mm.
    #[arg(long, default_value_t = 3.0, value_name = "MM")]
    pub pad: f64,
    /// Sobolev weights on the host's deformation (dimensionless): `thesis` (arc
    /// 0.001 along ξ1, 0.01 across, volume 0.01), `curvature` (curvature 0.01,
    /// volume 0.01, no arc length: affine deformations unpenalised; use a
    /// cubic-hermite host), or `KEY=VALUE,…` over the thesis values with keys
    /// arc, arc1..3, curvature, curvature1..3, area, area12, area13, area23,
    /// volume.
    #[arg(
        long,
        default_value = "thesis",
        value_name = "thesis|curvature|KEY=VALUE,…"
    )]
    pub smoothing: String,
    /// Let the host's volume change (default: kept at the rest volume exactly).
    #[arg(long)]
    pub free_volume: bool,
    /// Instead of keeping the volume exactly, add the explicit penalty
    /// RHO (V/V_rest − 1)² to the fit (RHO > 0, in mm² like the landmark term).
    #[arg(long, value_name = "RHO", conflicts_with = "free_volume")]
    pub volume_penalty: Option<f64>,
    /// Output folder (created after the inputs are checked).
    #[arg(long, value_name = "DIR")]
    pub out: PathBuf,
    /// Sub-cells per ξ direction in the VTU files.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=64))]
    pub resolution: u32,
    /// Print nothing but errors.
    #[arg(long, short)]
    pub quiet: bool,
}

pub fn run(cmd: HostmeshCommand) -> Result<()> {
    match cmd {
        HostmeshCommand::Fit(a) => fit(a).map(|_| ()),
    }
}

/// The host mesh and how it was made.
struct Host {
    mesh: Mesh,
    geometry: Field,
    description: Value,
}

fn parse_numbers(text: &str, n: usize, option: &str) -> Result<Vec<f64>> {
    let v: Vec<f64> = text
        .split(',')
        .map(|p| {
            p.trim()
                .parse::<f64>()
                .map_err(|_| anyhow!("{option}: `{}` is not a number", p.trim()))
        })
        .collect::<Result<_>>()?;
    if v.len() != n || v.iter().any(|x| !x.is_finite()) {
        bail!("{option} needs {n} finite comma-separated numbers, got `{text}`");
    }
    Ok(v)
}

fn build_host(a: &FitArgs, points: &[[f64; 3]]) -> Result<Host> {
    if let Some(path) = &a.host {
        let (region, gi) = super::mesh::read_geometry(path, None)?;
        return Ok(Host {
            mesh: region.mesh.clone(),
            geometry: region.fields[gi].clone(),
            description: json!({ "file": path.display().to_string() }),
        });
    }
    let basis = BoxBasis::parse(&a.basis).ok_or_else(|| {
        anyhow!(
            "--basis `{}`: expected quadratic-lagrange, cubic-hermite, linear-lagrange or \
             cubic-lagrange",
            a.basis
        )
    })?;
    let counts = parse_numbers(&a.elements, 3, "--elements")?;
    if counts
        .iter()
        .any(|c| *c < 1.0 || c.fract() != 0.0 || *c > 64.0)
    {
        bail!(
            "--elements: three whole numbers from 1 to 64, got `{}`",
            a.elements
        );
    }
    let counts = [counts[0] as usize, counts[1] as usize, counts[2] as usize];
    let (lo, hi) = match &a.host_box {
        Some(b) => {
            let v = parse_numbers(b, 6, "--host-box")?;
            ([v[0], v[2], v[4]], [v[1], v[3], v[5]])
        }
        None => {
            if !(a.pad.is_finite() && a.pad > 0.0) {
                bail!("--pad must be a positive margin in mm, got {}", a.pad);
            }
            padded_bounds(points, a.pad)
        }
    };
    let g = box_host(lo, hi, counts, basis).map_err(|e| anyhow!("--host-box: {e}"))?;
    Ok(Host {
        mesh: g.mesh,
        geometry: g.coordinates,
        description: json!({
            "box_mm": [lo[0], hi[0], lo[1], hi[1], lo[2], hi[2]],
            "elements": counts,
            "basis": a.basis,
        }),
    })
}

fn options(a: &FitArgs) -> Result<HostMeshOptions> {
    let t = a.smoothing.trim();
    let mut o = match HostMeshOptions::preset(&t.to_ascii_lowercase()) {
        Some(preset) => preset,
        None => HostMeshOptions {
            smoothing: super::fit::volume_smoothing(t, "--smoothing", THESIS_SMOOTHING)?,
            ..HostMeshOptions::thesis()
        },
    };
    o.keep_volume = !a.free_volume && a.volume_penalty.is_none();
    if let Some(rho) = a.volume_penalty {
        if !(rho.is_finite() && rho > 0.0) {
            bail!("--volume-penalty {rho}: expected a positive weight (mm²)");
        }
        o.volume_penalty = Some(rho);
    }
    Ok(o)
}

/// A fit error with the row it concerns named by file, line and label (the
/// library's message counts rows from 0).
fn located_error(e: FitError, rows: &Landmarks, what: &str) -> anyhow::Error {
    let row = |index: usize| {
        let r = &rows.rows[index];
        format!(
            "{}:{}: {what} {} (fibre {} {}) at ({:.3}, {:.3}, {:.3}) mm",
            rows.file,
            r.line,
            r.id,
            r.fibre,
            r.end.name(),
            r.point[0],
            r.point[1],
            r.point[2]
        )
    };
    match e {
        FitError::OutsideHost { index, .. } if index < rows.rows.len() => anyhow!(
            "{} lies outside the host mesh: enlarge the host (--host-box, --pad) or check the \
             point's frame and units (mm)",
            row(index)
        ),
        e => anyhow!("{}: {e}", rows.file),
    }
}

/// Rest locations of every polyline point of each fibre.
fn polyline_locations(
    fit: &HostMeshFit,
    fibres: &[FibreRows],
    points: Option<&FibrePoints>,
) -> Result<Vec<Vec<Location>>> {
    let specs: Vec<FibreSpec> = fibres
        .iter()
        .map(|f| FibreSpec {
            origin: f.origin,
            insertion: f.insertion,
            interior: f.interior.clone(),
        })
        .collect();
    let pts: Vec<[f64; 3]> =
        points.map_or(Vec::new(), |p| p.rows.iter().map(|r| r.point).collect());
    fit.embed_fibres(&specs, &pts)
        .map_err(|e| match (e, points) {
            (e @ FitError::OutsideHost { index, .. }, Some(p)) => anyhow!(
                "{}:{}: fibre point {}: {e}",
                p.file,
                p.rows[index].line,
                p.rows[index].id
            ),
            (e, _) => anyhow!(
                "{}: {e}",
                points.map_or("fibre points", |p| p.file.as_str())
            ),
        })
}

/// Per fibre: label, length (mm) and pennation (degrees) in a host geometry.
fn fibre_json(mesh: &Mesh, g: &Field, fibres: &[FibreRows], locs: &[Vec<Location>]) -> Value {
    let list: Vec<Value> = fibres
        .iter()
        .zip(fibre_geometries(mesh, g, locs))
        .map(|(f, geo)| {
            json!({
                "fibre": f.label,
                "length_mm": geo.map(|g| g.length_mm),
                "pennation_deg": geo.map(|g| g.pennation_deg),
            })
        })
        .collect();
    Value::Array(list)
}

/// The inputs: landmarks, target files (checked row by row), fibre points.
fn read_inputs(a: &FitArgs) -> Result<(Landmarks, Vec<Landmarks>, Option<FibrePoints>)> {
    let landmarks = read_landmarks(&a.landmarks)?;
    let mut targets = Vec::new();
    for t in &a.targets {
        let rows = read_landmarks(t)?;
        check_matching(&landmarks, &rows)?;
        if rows.rows.iter().any(|r| r.weight.is_some()) {
            bail!(
                "{}: a target file has no `weight` column; give landmark weights in {}",
                t.display(),
                a.landmarks.display()
            );
        }
        targets.push(rows);
    }
    let points = a
        .fibre_points
        .as_deref()
        .map(read_fibre_points)
        .transpose()?;
    Ok((landmarks, targets, points))
}

/// The embedded landmarks and fibres and the fitted stages.
struct Fitted {
    fit: HostMeshFit,
    fibres: Vec<FibreRows>,
    locations: Vec<Vec<Location>>,
    stages: Vec<HostStage>,
}

/// Embeds the landmarks and fibres in `host` and fits the stages in order, each
/// warm-started from the one before.
fn fit_stages(
    a: &FitArgs,
    host: &Host,
    landmarks: &Landmarks,
    targets: &[Landmarks],
    points: Option<&FibrePoints>,
) -> Result<Fitted> {
    let fibres = fibres(landmarks, points)?;
    let rest_points: Vec<[f64; 3]> = landmarks.rows.iter().map(|r| r.point).collect();
    let weights: Option<Vec<f64>> = landmarks.rows.iter().any(|r| r.weight.is_some()).then(|| {
        landmarks
            .rows
            .iter()
            .map(|r| r.weight.unwrap_or(1.0))
            .collect()
    });
    let mut fit = HostMeshFit::new(
        &host.mesh,
        &host.geometry,
        &rest_points,
        weights.as_deref(),
        options(a)?,
    )
    .map_err(|e| located_error(e, landmarks, "landmark"))?;
    let locations = polyline_locations(&fit, &fibres, points)?;
    let mut stages: Vec<HostStage> = Vec::new();
    for (t, path) in targets.iter().zip(&a.targets) {
        let pts: Vec<[f64; 3]> = t.rows.iter().map(|r| r.point).collect();
        let start = stages.last().map(|s| s.geometry.clone());
        let s = fit.fit(&pts, start.as_ref()).map_err(|e| {
            anyhow!(
                "fitting {}: {}",
                path.display(),
                located_error(e, t, "target")
            )
        })?;
        if !a.quiet {
            println!(
                "{}: landmark RMS {:.3} mm, max {:.3} mm, volume change {:+.2e} ({} volume \
                 iterations, {:.1} ms)",
                path.display(),
                s.rms_mm,
                s.max_mm,
                s.volume_change,
                s.volume_iterations,
                1e3 * s.seconds
            );
        }
        stages.push(s);
    }
    Ok(Fitted {
        fit,
        fibres,
        locations,
        stages,
    })
}

/// Every file of the output folder but hostmesh.json.
fn stage_files(a: &FitArgs, host: &Host, f: &Fitted) -> Result<Vec<OutputFile>> {
    let dir = &a.out;
    let res = a.resolution as usize;
    let mut files = host_files(dir, "host", &host.mesh, &host.geometry, None, res)?;
    let rest_lines = fibre_polylines(&host.geometry, &f.locations);
    files.extend(fibre_files(dir, "fibres-rest", &rest_lines, false)?);
    for (k, s) in f.stages.iter().enumerate() {
        let name = format!("stage-{}", k + 1);
        let g = &s.geometry;
        files.extend(host_files(
            dir,
            &name,
            &host.mesh,
            g,
            Some(&host.geometry),
            res,
        )?);
        let lines = fibre_polylines(g, &f.locations);
        files.extend(fibre_files(
            dir,
            &format!("fibres-{}", k + 1),
            &lines,
            true,
        )?);
    }
    Ok(files)
}

/// hostmesh.json (`docs/hostmesh.md`).
fn report_json(a: &FitArgs, host: &Host, f: &Fitted, seconds: f64) -> Value {
    let stages: Vec<Value> = f
        .stages
        .iter()
        .zip(&a.targets)
        .enumerate()
        .map(|(k, (s, path))| {
            json!({
                "targets": path.display().to_string(),
                "host": format!("stage-{}.exf", k + 1),
                "rms_mm": s.rms_mm,
                "max_mm": s.max_mm,
                "volume_change": s.volume_change,
                "volume_mm3": s.volume_mm3,
                "volume_iterations": s.volume_iterations,
                "fibres": fibre_json(&host.mesh, &s.geometry, &f.fibres, &f.locations),
            })
        })
        .collect();
    let o = f.fit.options();
    let mut smoothing = json!({
        "alphas": o.smoothing.alphas(),
        "form": "deformation",
        "keep_volume": o.keep_volume,
    });
    if let Some(rho) = o.volume_penalty {
        smoothing["volume_penalty"] = json!(rho);
    }
    json!({
        "landmarks": a.landmarks.display().to_string(),
        "host": host.description,
        "rest_volume_mm3": f.fit.rest_volume(),
        "smoothing": smoothing,
        "rest": { "fibres": fibre_json(&host.mesh, &host.geometry, &f.fibres, &f.locations) },
        "stages": stages,
        "seconds": seconds,
    })
}

/// `pennate hostmesh fit`; returns the files written.
pub fn fit(a: FitArgs) -> Result<Vec<PathBuf>> {
    let t0 = Instant::now();
    options(&a)?;
    let (landmarks, targets, points) = read_inputs(&a)?;
    let mut all: Vec<[f64; 3]> = landmarks.rows.iter().map(|r| r.point).collect();
    if let Some(p) = &points {
        all.extend(p.rows.iter().map(|r| r.point));
    }
    let host = build_host(&a, &all)?;
    let fitted = fit_stages(&a, &host, &landmarks, &targets, points.as_ref())?;
    let mut files = stage_files(&a, &host, &fitted)?;
    let report = report_json(&a, &host, &fitted, t0.elapsed().as_secs_f64());
    let dir = &a.out;
    let mut text = serde_json::to_string_pretty(&report)?;
    text.push('\n');
    files.push((dir.join("hostmesh.json"), text.into_bytes()));
    let inputs: Vec<PathBuf> = std::iter::once(a.landmarks.clone())
        .chain(a.targets.iter().cloned())
        .chain(a.fibre_points.iter().cloned())
        .chain(a.host.iter().flat_map(|h| super::mesh::mesh_inputs(h)))
        .collect();
    let outputs: Vec<&PathBuf> = files.iter().map(|(p, _)| p).collect();
    pennate_io::paths::check_outputs(&inputs, &outputs)?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    // a rerun with fewer target files leaves no older stage-K files beside it
    pennate_io::result_set::write_all_or_none_replacing(&files, dir, "hostmesh-fit")?;
    let written: Vec<PathBuf> = files.into_iter().map(|(p, _)| p).collect();
    if !a.quiet {
        for p in &written {
            println!("wrote {}", p.display());
        }
    }
    Ok(written)
}
