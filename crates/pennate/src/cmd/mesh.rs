//! `pennate mesh …`: inspect, convert and generate finite element meshes.
//!
//! Formats by file extension: Zinc/CMGUI EX (`.exf`, `.ex`, `.ex2`, `.exfile`;
//! legacy `.exnode` + `.exelem`; data points `.exdata`), ParaView `.vtu`, CSV point
//! clouds `.csv` (`x,y,z[,weight]`). All lengths are in mm, volumes in mm³.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand};
use pennate_fit::FaceSelection;
use pennate_io::csv_points::{CsvPoints, read_csv_points, write_csv_points};
use pennate_io::ex;
use pennate_io::machine::memory_budget_bytes;
use pennate_io::vtu::{self, VtuOptions};
use pennate_mesh::generate::{
    Belly, BellyProfile, BoxBasis, Generated, check_box_edges, generate_box, grid_size,
};
use pennate_mesh::geometry::{mesh_volume, nonpositive_jacobians};
use pennate_mesh::{PointSet, Region};
use serde_json::json;

#[derive(Subcommand)]
pub enum MeshCommand {
    /// Print node/element counts, fields with their bases, groups, the volume (mm³,
    /// 4×4×4 Gauss points per element) and the bounding box (mm) of a model.
    ///
    /// Several files are read into one region, e.g. `pennate mesh info cube.exnode
    /// cube.exelem`.
    Info {
        /// EX files (.exf, .ex, .exnode, .exelem, .exdata) read into one model.
        #[arg(required = true)]
        files: Vec<PathBuf>,
        /// Also evaluate the coordinates (mm) at the element + ξ locations of a CSV
        /// file of rows `element_id,xi1,xi2,xi3` (a header line is allowed), as
        /// peers/zinc_check.py does.
        #[arg(long, value_name = "POINTS.csv")]
        xi: Option<PathBuf>,
    },
    /// Convert between formats, chosen by extension: IN… (EX files read into one
    /// model, or CSV points) → OUT (.exf EX, .exdata data points, .vtu ParaView,
    /// .csv points). Lengths stay in mm.
    ///
    /// Writing is atomic (no partial file on error) and never replaces an input.
    Convert {
        /// Input files followed by the output file (its folder is created).
        #[arg(required = true, num_args = 2.., value_name = "IN… OUT")]
        paths: Vec<PathBuf>,
        /// Sub-cells per ξ direction when sampling curved (Hermite, quadratic,
        /// cubic) elements into VTU hexahedra; linear elements are written exactly.
        #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=64))]
        resolution: u32,
    },
    /// RMS, mean and maximum distance (mm) of points to the faces of a mesh
    /// (orthogonal projection onto the closest face).
    ///
    /// With --json prints exactly `{"rms": …, "mean": …, "max": …, "points": n}`
    /// (distances in mm).
    Distance {
        /// Mesh (EX .exf/.ex; a legacy pair as `a.exnode,a.exelem`), lengths in mm.
        #[arg(long, value_name = "M.exf")]
        mesh: PathBuf,
        /// Points (mm): .csv (`x,y,z[,weight]`; weights are ignored) or EX data
        /// points (.exdata, .exf).
        #[arg(long, value_name = "P.csv")]
        points: PathBuf,
        /// Face group to measure to (e.g. `surface`); default: every external face.
        #[arg(long, value_name = "GROUP")]
        faces: Option<String>,
        /// Geometric field (default: `coordinates`, else the first coordinate field).
        #[arg(long, value_name = "NAME")]
        field: Option<String>,
        /// Print one JSON object instead of text.
        #[arg(long)]
        json: bool,
    },
    /// Generate a mesh (box or muscle spindle) and write it (.exf or .vtu).
    #[command(subcommand)]
    Generate(GenerateCommand),
}

#[derive(Subcommand)]
pub enum GenerateCommand {
    /// A box [0,X]×[0,Y]×[0,Z] mm with groups x0, x1, y0, y1, z0, z1 of its faces.
    Box {
        /// Edge lengths X,Y,Z in mm.
        #[arg(long, value_name = "X,Y,Z")]
        size: String,
        /// Elements along x, y, z.
        #[arg(long, value_name = "I,J,K")]
        elements: String,
        /// Interpolation: linear-lagrange, quadratic-lagrange, cubic-lagrange or
        /// cubic-hermite.
        #[arg(long, default_value = "cubic-hermite")]
        basis: String,
        #[command(flatten)]
        out: OutArgs,
    },
    /// A spindle-shaped muscle belly along z in tricubic Hermite: length L mm,
    /// widest cross-section semi-axes A,B mm, centre line bowed sideways by W mm,
    /// with groups surface, origin and insertion.
    Spindle {
        /// Length along z in mm.
        #[arg(long, value_name = "L")]
        length: f64,
        /// Semi-axes of the widest cross-section in x and y, in mm.
        #[arg(long, value_name = "A,B")]
        radii: String,
        /// Largest sideways (x) offset of the centre line, at mid-length, in mm.
        #[arg(long, value_name = "W", default_value_t = 0.0)]
        bow: f64,
        /// Elements along the muscle, from the axis to the surface, and around
        /// (around ≥ 3).
        #[arg(long, value_name = "ALONG,RADIAL,AROUND")]
        elements: String,
        /// End shape: `collapsed` (tendon tips), `flat:FRACTION` (flat end faces of
        /// FRACTION times the belly radii, 0 < FRACTION < 1) or `ellipsoid`.
        #[arg(long, default_value = "collapsed")]
        ends: String,
        #[command(flatten)]
        out: OutArgs,
    },
}

#[derive(Args)]
pub struct OutArgs {
    /// Output file: .exf (EX) or .vtu (ParaView); its folder is created.
    #[arg(long, value_name = "FILE")]
    out: PathBuf,
    /// Sub-cells per ξ direction for .vtu output of curved elements.
    #[arg(long, default_value_t = 4, value_parser = clap::value_parser!(u32).range(1..=64))]
    resolution: u32,
}

pub fn run(cmd: MeshCommand) -> Result<()> {
    match cmd {
        MeshCommand::Info { files, xi } => info(&files, xi.as_deref()),
        MeshCommand::Convert { paths, resolution } => {
            let (out, inputs) = paths.split_last().expect("clap requires two paths");
            convert(inputs, out, resolution as usize)
        }
        MeshCommand::Distance {
            mesh,
            points,
            faces,
            field,
            json,
        } => distance(&mesh, field.as_deref(), &points, faces.as_deref(), json),
        MeshCommand::Generate(g) => generate(g),
    }
}

use pennate_io::points::{extension as ext, is_ex};

fn read_model(files: &[PathBuf]) -> Result<Region> {
    if let Some(bad) = files.iter().find(|p| !is_ex(p)) {
        bail!(
            "{}: not an EX file (expected .exf, .ex, .exnode, .exelem or .exdata)",
            bad.display()
        );
    }
    Ok(ex::read_files(files)?)
}

fn model_name(files: &[PathBuf]) -> String {
    files
        .iter()
        .map(|p| p.display().to_string())
        .collect::<Vec<_>>()
        .join(" + ")
}

fn info(files: &[PathBuf], xi_points: Option<&Path>) -> Result<()> {
    let region = read_model(files)?;
    println!("model: {}", model_name(files));
    print_counts(&region);
    print_fields(&region);
    print_groups(&region.mesh);
    let Some(geometry) = region.coordinates() else {
        println!("volume: no coordinate field");
        return Ok(());
    };
    print_volume(&region.mesh, geometry);
    print_bounding_box(&region.mesh, geometry);
    if let Some(p) = xi_points {
        print_evaluations(&region.mesh, geometry, p)?;
    }
    Ok(())
}

fn print_counts(region: &Region) {
    let mesh = &region.mesh;
    println!("region: {}", region.path);
    println!("nodes: {}", mesh.node_count());
    let mut counts = vec![format!("{} ({}-D)", mesh.element_count(), mesh.dimension())];
    for l in &mesh.lower {
        counts.push(format!("{} ({}-D)", l.elements.len(), l.dimension));
    }
    println!("elements: {}", counts.join(", "));
    let ndata = region.datapoints.as_ref().map_or(0, PointSet::len);
    println!("data points: {ndata}");
}

/// The bases of a field, each with the number of elements it is used on.
fn field_bases(mesh: &pennate_mesh::Mesh, f: &pennate_mesh::Field) -> String {
    let mut bases: Vec<(String, usize)> = Vec::new();
    for e in 0..mesh.element_count() {
        if let Some(def) = f.element_def(e) {
            let mut names: Vec<String> = def.templates.iter().map(|t| t.basis.ex_name()).collect();
            names.dedup();
            let key = names.join(" | ");
            match bases.iter_mut().find(|(k, _)| *k == key) {
                Some(b) => b.1 += 1,
                None => bases.push((key, 1)),
            }
        }
    }
    if bases.is_empty() {
        return "nodes only".to_string();
    }
    bases
        .iter()
        .map(|(b, n)| format!("{b} on {n} elements"))
        .collect::<Vec<_>>()
        .join("; ")
}

fn print_fields(region: &Region) {
    println!("fields: {}", region.fields.len());
    for f in &region.fields {
        let kind = match f.kind {
            pennate_mesh::FieldKind::Coordinate => "coordinate",
            pennate_mesh::FieldKind::Anatomical => "anatomical",
            pennate_mesh::FieldKind::General => "field",
        };
        println!(
            "  {}: {kind}, {} components ({}); {}",
            f.name,
            f.component_count(),
            f.component_names().join(", "),
            field_bases(&region.mesh, f)
        );
    }
    for f in region.datapoints.iter().flat_map(|dp| &dp.fields) {
        println!(
            "  {} (data points): {} components ({})",
            f.name,
            f.component_count(),
            f.component_names.join(", ")
        );
    }
}

fn print_groups(mesh: &pennate_mesh::Mesh) {
    if mesh.groups.is_empty() {
        return;
    }
    println!("groups: {}", mesh.groups.len());
    for g in &mesh.groups {
        let lower: usize = g.lower_ids.iter().map(|(_, v)| v.len()).sum();
        println!(
            "  {}: {} nodes, {} elements, {} faces, {} face/line elements",
            g.name,
            g.nodes.len(),
            g.elements.len(),
            g.faces.len(),
            lower
        );
    }
}

fn print_volume(mesh: &pennate_mesh::Mesh, geometry: &pennate_mesh::Field) {
    let dim = mesh.dimension();
    let defined = (0..mesh.element_count())
        .filter(|&e| geometry.is_defined_on_element(e))
        .count();
    if !(dim == 3 && geometry.component_count() == 3 && defined > 0) {
        println!("volume: not computed ({dim}-D mesh or no 3-component geometry on elements)");
        return;
    }
    let v = mesh_volume(mesh, geometry, 4);
    println!(
        "volume: {v:.10} mm³ (field {}, 4×4×4 Gauss points per element)",
        geometry.name
    );
    let bad = nonpositive_jacobians(mesh, geometry, 3);
    if bad.is_empty() {
        println!("det J > 0 at all 3×3×3 Gauss points of every element");
    } else {
        let ids: Vec<String> = bad
            .iter()
            .take(10)
            .map(|(e, d)| format!("{} ({d:.3e})", mesh.element(*e).id))
            .collect();
        println!(
            "warning: {} elements have det J ≤ 0 at a Gauss point: {}",
            bad.len(),
            ids.join(", ")
        );
    }
}

/// Bounding box of the geometry at 5 points per ξ direction of every element
/// and at the nodes.
fn print_bounding_box(mesh: &pennate_mesh::Mesh, geometry: &pennate_mesh::Field) {
    let (lo, hi) = pennate_mesh::geometry::sampled_bounding_box(mesh, geometry, 5);
    let nc = geometry.component_count().min(3);
    if lo[0].is_finite() {
        let axes = ["x", "y", "z"];
        let parts: Vec<String> = (0..nc)
            .map(|c| format!("{} [{:.6}, {:.6}]", axes[c], lo[c], hi[c]))
            .collect();
        println!("bounding box (mm): {}", parts.join(", "));
    }
}

/// The geometry at the element + ξ locations of a CSV file (--xi).
fn print_evaluations(
    mesh: &pennate_mesh::Mesh,
    geometry: &pennate_mesh::Field,
    path: &Path,
) -> Result<()> {
    let dim = mesh.dimension();
    let points = pennate_io::xi_locations::read_xi_locations(path)?;
    println!("evaluations: element xi -> {} (mm)", geometry.name);
    for loc in points {
        let (id, xi) = (loc.element, loc.xi);
        let Some(e) = mesh.element_index(id) else {
            bail!(
                "{}:{}: element {id} is not in the mesh (its elements: {})",
                path.display(),
                loc.line,
                element_range(mesh)
            );
        };
        if xi.len() != dim {
            bail!(
                "{}:{}: element {id} needs {dim} ξ values, got {}",
                path.display(),
                loc.line,
                xi.len()
            );
        }
        let xs: Vec<String> = xi.iter().map(|v| format!("{v}")).collect();
        match geometry.evaluate(e, &xi, 0) {
            Some(ev) => {
                let vs: Vec<String> = ev.value.iter().map(|v| format!("{v:.17e}")).collect();
                println!("  {id} {} -> {}", xs.join(" "), vs.join(" "));
            }
            None => println!("  {id} {} -> undefined", xs.join(" ")),
        }
    }
    Ok(())
}

/// The mesh's element identifiers as `first–last (n elements)`, for messages.
fn element_range(mesh: &pennate_mesh::Mesh) -> String {
    let ids: Vec<u32> = mesh.elements().iter().map(|e| e.id).collect();
    match (ids.iter().min(), ids.iter().max()) {
        (Some(a), Some(b)) => format!("{a}–{b}, {} in all", ids.len()),
        _ => "none".into(),
    }
}

/// Refuses an output path that is one of the inputs (`pennate_io::paths`).
fn check_not_input(out: &Path, inputs: &[PathBuf]) -> Result<()> {
    Ok(pennate_io::paths::check_outputs(inputs, &[out])?)
}

/// Creates the folder `out` goes into (call once every input is read).
fn create_parent(out: &Path) -> Result<()> {
    if let Some(dir) = out.parent().filter(|d| !d.as_os_str().is_empty()) {
        std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    }
    Ok(())
}

fn points_of(region: &Region, out: &Path) -> Result<PointSet> {
    match &region.datapoints {
        Some(p) if !p.is_empty() => Ok(p.clone()),
        _ => bail!(
            "{}: the input has no data points to write as points",
            out.display()
        ),
    }
}

/// What `mesh convert` writes, decided (and checked) before anything is.
enum Converted {
    /// A model as EX.
    Ex(Region),
    /// Data points as EX.
    ExData(PointSet),
    /// A mesh as VTU.
    MeshVtu(Region),
    /// Points as VTU.
    PointsVtu(PointSet),
    /// Points as CSV.
    Csv(CsvPoints),
}

/// Reads the inputs: a model (EX files) or CSV points, and their data points.
fn read_convert_inputs(inputs: &[PathBuf]) -> Result<(Option<Region>, PointSet)> {
    let all_csv = inputs.iter().all(|p| ext(p) == "csv");
    if inputs.iter().any(|p| ext(p) == "csv") && !all_csv {
        bail!("cannot mix CSV point files with EX files in one conversion");
    }
    if all_csv {
        if inputs.len() != 1 {
            bail!("convert one CSV point file at a time");
        }
        let points = read_csv_points(&inputs[0])?;
        if points.is_empty() {
            bail!(
                "{}: no points (only a header?): nothing to convert",
                inputs[0].display()
            );
        }
        return Ok((None, points.to_point_set()));
    }
    let r = read_model(inputs)?;
    let p = r.datapoints.clone().unwrap_or_default();
    if r.mesh.node_count() == 0 && r.mesh.element_count() == 0 && p.is_empty() {
        bail!(
            "{}: no nodes, elements or data points: nothing to convert",
            model_name(inputs)
        );
    }
    Ok((Some(r), p))
}

/// The conversion for the extension of `out`.
fn plan_convert(region: Option<Region>, points: PointSet, out: &Path) -> Result<Converted> {
    let points_or = |r: &Option<Region>, p: PointSet| match r {
        Some(r) => points_of(r, out),
        None => Ok(p),
    };
    Ok(match ext(out).as_str() {
        "exf" | "ex" | "ex2" | "ex3" | "exfile" => match region {
            Some(r) => Converted::Ex(r),
            None => Converted::ExData(points),
        },
        "exdata" => Converted::ExData(points_or(&region, points)?),
        "vtu" => match region {
            Some(r) if r.mesh.element_count() > 0 => Converted::MeshVtu(r),
            r => Converted::PointsVtu(points_or(&r, points)?),
        },
        "csv" => {
            let p = points_or(&region, points)?;
            let xyz = p
                .coordinates()
                .ok_or_else(|| anyhow!("{}: the data points have no coordinates", out.display()))?;
            let weights = p
                .field("weight")
                .filter(|f| f.component_count() == 1)
                .map(|f| f.values.clone());
            Converted::Csv(CsvPoints {
                points: xyz,
                weights,
            })
        }
        other => bail!(
            "{}: unknown output format `.{other}` (use .exf, .exdata, .vtu or .csv)",
            out.display()
        ),
    })
}

fn convert(inputs: &[PathBuf], out: &Path, resolution: usize) -> Result<()> {
    check_not_input(out, inputs)?;
    let (region, points) = read_convert_inputs(inputs)?;
    let c = plan_convert(region, points, out)?;
    create_parent(out)?;
    match c {
        Converted::Ex(r) => {
            ex::write_region(out, &r)?;
            println!(
                "wrote {}: {} nodes, {} elements, {} fields",
                out.display(),
                r.mesh.node_count(),
                r.mesh.element_count(),
                r.fields.len()
            );
        }
        Converted::ExData(p) => {
            ex::write_datapoints(out, &p)?;
            println!("wrote {}: {} data points", out.display(), p.len());
        }
        Converted::MeshVtu(r) => {
            let s = vtu::write_mesh_vtu(out, &r, &VtuOptions { resolution })?;
            println!(
                "wrote {}: {} points, {} cells",
                out.display(),
                s.points,
                s.cells
            );
        }
        Converted::PointsVtu(p) => {
            let s = vtu::write_points_vtu(out, &p)?;
            println!(
                "wrote {}: {} points, {} cells",
                out.display(),
                s.points,
                s.cells
            );
        }
        Converted::Csv(c) => {
            write_csv_points(out, &c)?;
            println!("wrote {}: {} points", out.display(), c.len());
        }
    }
    Ok(())
}

// -------------------------------------------------------------- distance

/// The files of a `--mesh` argument (a legacy pair is `a.exnode,a.exelem`).
pub(crate) fn mesh_inputs(mesh: &Path) -> Vec<PathBuf> {
    mesh.to_string_lossy()
        .split(',')
        .map(|q| PathBuf::from(q.trim()))
        .collect()
}

/// Reads a mesh (EX; a legacy pair as `a.exnode,a.exelem`) and picks its
/// geometric field: `field` by name, else the coordinate field. It must be a
/// 3-component field on a 3-D mesh.
pub(crate) fn read_geometry(mesh: &Path, field: Option<&str>) -> Result<(Region, usize)> {
    let region = pennate_io::ex::read_mesh(mesh)?;
    let name = match field {
        Some(name) => name.to_string(),
        None => region
            .coordinates()
            .ok_or_else(|| {
                anyhow!(
                    "{}: the mesh has no coordinate field; name the geometric field with --field",
                    mesh.display()
                )
            })?
            .name
            .clone(),
    };
    let index = region
        .fields
        .iter()
        .position(|f| f.name == name)
        .ok_or_else(|| {
            let names: Vec<&str> = region.fields.iter().map(|f| f.name.as_str()).collect();
            let names = if names.is_empty() {
                "(none)".to_string()
            } else {
                names.join(", ")
            };
            anyhow!(
                "{}: no field `{name}` (--field); the fields are: {names}",
                mesh.display()
            )
        })?;
    let g = &region.fields[index];
    if region.mesh.dimension() != 3 || g.component_count() != 3 {
        bail!(
            "{}: fitting needs a 3-D mesh with a 3-component geometric field; `{}` has {} \
             components on a {}-D mesh",
            mesh.display(),
            g.name,
            g.component_count(),
            region.mesh.dimension()
        );
    }
    Ok((region, index))
}

/// `--faces GROUP`, or every external face.
pub(crate) fn faces_of(faces: Option<&str>) -> FaceSelection {
    match faces {
        None => FaceSelection::External,
        Some(g) => FaceSelection::Group(g.to_string()),
    }
}

/// `pennate mesh distance`: RMS, mean and maximum distance (mm) of points to the
/// faces of a mesh. Writes no file.
fn distance(
    mesh: &Path,
    field: Option<&str>,
    points: &Path,
    faces: Option<&str>,
    as_json: bool,
) -> Result<()> {
    let (region, gi) = read_geometry(mesh, field)?;
    let p = pennate_io::points::read_surface_points(points)?;
    let s = pennate_fit::distance(
        &region.mesh,
        &region.fields[gi],
        &faces_of(faces),
        &p.points,
    )
    .map_err(|e| {
        anyhow!(
            "{} with {}: {e}{}",
            mesh.display(),
            points.display(),
            if faces.is_some() { " (--faces)" } else { "" }
        )
    })?;
    if as_json {
        // exactly `{"rms": …, "mean": …, "max": …, "points": n}` (serde_json's
        // shortest round-trip numbers)
        println!(
            "{{\"rms\": {}, \"mean\": {}, \"max\": {}, \"points\": {}}}",
            json!(s.rms),
            json!(s.mean),
            json!(s.max),
            s.points
        );
    } else {
        println!(
            "{} points to {} of {}: RMS {:.6} mm, mean {:.6} mm, max {:.6} mm (point {})",
            s.points,
            faces.map_or("the external faces".to_string(), |g| format!("group `{g}`")),
            mesh.display(),
            s.rms,
            s.mean,
            s.max,
            s.max_index + 1
        );
    }
    Ok(())
}

// -------------------------------------------------------------- generate

fn parse_list<T: std::str::FromStr, const N: usize>(s: &str, what: &str) -> Result<[T; N]> {
    let parts: Vec<&str> = s.split(',').map(str::trim).collect();
    if parts.len() != N {
        bail!("--{what} needs {N} comma-separated values, got `{s}`");
    }
    let mut out = Vec::with_capacity(N);
    for p in parts {
        out.push(
            p.parse::<T>()
                .map_err(|_| anyhow!("--{what}: `{p}` is not a valid number"))?,
        );
    }
    out.try_into()
        .map_err(|_| anyhow!("--{what}: wrong number of values"))
}

fn write_generated(g: Generated, out: &OutArgs, what: &str) -> Result<()> {
    let format = ext(&out.out);
    if !matches!(
        format.as_str(),
        "exf" | "ex" | "ex2" | "ex3" | "exfile" | "vtu"
    ) {
        bail!(
            "{}: unknown output format `.{format}` (use .exf or .vtu)",
            out.out.display()
        );
    }
    let region = Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    };
    let v = mesh_volume(&region.mesh, &region.fields[0], 4);
    create_parent(&out.out)?;
    if format == "vtu" {
        let o = VtuOptions {
            resolution: out.resolution as usize,
        };
        vtu::write_mesh_vtu(&out.out, &region, &o)?;
    } else {
        ex::write_region(&out.out, &region)?;
    }
    println!(
        "wrote {}: {what}, {} nodes, {} elements, volume {v:.6} mm³",
        out.out.display(),
        region.mesh.node_count(),
        region.mesh.element_count()
    );
    Ok(())
}

fn generate(cmd: GenerateCommand) -> Result<()> {
    match cmd {
        GenerateCommand::Box {
            size,
            elements,
            basis,
            out,
        } => generate_box_mesh(&size, &elements, &basis, &out),
        GenerateCommand::Spindle {
            length,
            radii,
            bow,
            elements,
            ends,
            out,
        } => {
            let belly = spindle(length, &radii, bow, &elements, &ends)?;
            belly
                .size()
                .and_then(|s| s.check_fits(memory_budget_bytes()))
                .map_err(|e| anyhow!("--elements: {e}"))?;
            let what = format!(
                "spindle L={length} mm, radii {}×{} mm, {ends} ends (analytic volume {:.6} mm³)",
                belly.radii[0],
                belly.radii[1],
                belly.analytic_volume()
            );
            write_generated(belly.generate(), &out, &what)
        }
    }
}

fn generate_box_mesh(size: &str, elements: &str, basis: &str, out: &OutArgs) -> Result<()> {
    let size: [f64; 3] = parse_list(size, "size")?;
    let counts: [usize; 3] = parse_list(elements, "elements")?;
    check_box_edges(size, counts).map_err(|e| anyhow!("--size: {e}"))?;
    if counts.iter().any(|&c| c == 0 || c > 1000) {
        bail!("--elements: counts must be 1–1000, got {counts:?}");
    }
    let b = BoxBasis::parse(basis).ok_or_else(|| {
        anyhow!(
            "--basis `{basis}`: use linear-lagrange, quadratic-lagrange, cubic-lagrange \
             or cubic-hermite"
        )
    })?;
    grid_size("box", counts, b)
        .and_then(|s| s.check_fits(memory_budget_bytes()))
        .map_err(|e| anyhow!("--elements: {e}"))?;
    let what = format!("{}×{}×{} mm box, {basis}", size[0], size[1], size[2]);
    write_generated(generate_box(size, counts, b), out, &what)
}

/// The spindle of the command line, checked.
fn spindle(length: f64, radii: &str, bow: f64, elements: &str, ends: &str) -> Result<Belly> {
    let radii: [f64; 2] = parse_list(radii, "radii")?;
    let counts: [usize; 3] = parse_list(elements, "elements")?;
    if !(length.is_finite() && length > 0.0) {
        bail!("--length must be positive mm, got {length}");
    }
    if radii.iter().any(|r| !(r.is_finite() && *r > 0.0)) {
        bail!("--radii must be positive mm, got {radii:?}");
    }
    if !bow.is_finite() {
        bail!("--bow must be finite mm, got {bow}");
    }
    if counts[0] == 0 || counts[1] == 0 || counts[2] < 3 || counts.iter().any(|&c| c > 500) {
        bail!(
            "--elements ALONG,RADIAL,AROUND: need ALONG ≥ 1, RADIAL ≥ 1, AROUND ≥ 3 \
             (each ≤ 500), got {counts:?}"
        );
    }
    let profile = match ends {
        "collapsed" => BellyProfile::Spindle { end_fraction: 0.0 },
        "ellipsoid" => BellyProfile::Ellipsoid,
        s => match s.strip_prefix("flat:").map(str::parse::<f64>) {
            Some(Ok(f)) if f > 0.0 && f < 1.0 => BellyProfile::Spindle { end_fraction: f },
            _ => bail!(
                "--ends `{ends}`: use collapsed, ellipsoid or flat:FRACTION with 0 < \
                 FRACTION < 1"
            ),
        },
    };
    Ok(Belly {
        length,
        radii,
        bow,
        elements: counts,
        profile,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lists_parse_and_report_errors() {
        let v: [f64; 3] = parse_list("1, 2.5,3", "size").unwrap();
        assert_eq!(v, [1.0, 2.5, 3.0]);
        assert!(parse_list::<f64, 3>("1,2", "size").is_err());
        let e = parse_list::<usize, 3>("1,x,3", "elements").unwrap_err();
        assert!(e.to_string().contains("`x`"));
    }
}
