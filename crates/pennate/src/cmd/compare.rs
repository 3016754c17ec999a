//! `pennate compare-fibres`: the same loads with the problem's fibre field and with
//! parallel fibres, and the difference between the two deformed surfaces.

use std::path::PathBuf;

use anyhow::{Context, Result, bail};
use clap::Args;
use pennate_fit::distance::surface_difference;
use pennate_mech::{FibreSource, Solver};
use pennate_mesh::external_faces;
use serde_json::json;

use crate::io_bridge::{region_and_body_files, write_region_and_bodies};
use pennate_project::ProblemFile;

/// Solve a problem twice — with its fibre field and with parallel fibres — and
/// report how far apart the deformed surfaces are (max and RMS, mm).
///
/// The problem file is that of `pennate solve` (docs/problem-file.md). Writes
/// OUT/compare.json (the parallel direction and the surface difference) and both
/// deformed meshes (with_fibre_field and parallel_fibres, EX and VTU; with
/// [[body]] tables also each body alone, STEM.BODY.exf/.vtu, as `solve`); OUT is
/// --out, else the problem file's [output].dir, else `compare-fibres` beside the
/// problem file.
#[derive(Args, Debug)]
#[command(
    after_help = "The problem file is that of `pennate solve`: docs/problem-file.md. Writes OUT/compare.json and the two deformed meshes (with_fibre_field, parallel_fibres; EX and VTU; with [[body]] tables also each body alone, OUT/with_fibre_field.BODY.exf/.vtu and OUT/parallel_fibres.BODY.exf/.vtu); OUT is --out, else [output].dir, else `compare-fibres` beside the problem file."
)]
pub struct CompareFibresArgs {
    /// Problem file whose [fibres] gives a field (or any fibres).
    pub problem: PathBuf,
    /// Direction of the parallel fibres (default: the problem's mean fibre direction).
    #[arg(long, value_delimiter = ',', value_name = "X,Y,Z")]
    pub parallel: Option<Vec<f64>>,
    /// Output folder (overrides [output].dir; default `compare-fibres` beside the problem file).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// The stems of the two solutions' files.
const STEMS: [&str; 2] = ["with_fibre_field", "parallel_fibres"];

pub fn run(args: CompareFibresArgs) -> Result<()> {
    let file = ProblemFile::read(&args.problem)?;
    let base = args
        .problem
        .parent()
        .map(|p| p.to_path_buf())
        .unwrap_or_default();
    let out = file.output_dir(&args.problem, args.out.as_deref(), "compare-fibres");
    // no output may be an input (issue 16 §1): the problem file, its mesh
    // and fibre field against the meshes (and each body's) and compare.json
    let bodies = file.deformable_body_names();
    let outputs: Vec<PathBuf> = STEMS
        .iter()
        .flat_map(|stem| region_and_body_files(&out, stem, &bodies))
        .chain([out.join("compare.json")])
        .collect();
    pennate_io::paths::check_outputs(&file.input_files(&args.problem), &outputs)?;
    let (built, mb) = file.build(&base)?;
    built.refuse_contact("compare-fibres")?;
    let mut with_field =
        Solver::new(built.problem.clone()).context("setting up the problem with its fibres")?;
    let dir = match args.parallel.as_deref() {
        Some([x, y, z]) => [*x, *y, *z],
        Some(v) => bail!("--parallel needs three numbers X,Y,Z, got {}", v.len()),
        None => with_field.mean_fibre_direction(),
    };
    let mut p2 = built.problem.clone();
    p2.fibres =
        FibreSource::uniform_along(dir).context("--parallel must be a finite, non-zero vector")?;
    // the direction as used (unit length), for compare.json
    let dir = match &p2.fibres {
        FibreSource::Uniform { fibre, .. } => *fibre,
        _ => dir,
    };
    let mut parallel = Solver::new(p2).context("setting up the problem with parallel fibres")?;
    if let Some(laws) = &built.body_laws {
        laws.apply(&mut with_field)
            .context("the bodies' materials")?;
        laws.apply(&mut parallel).context("the bodies' materials")?;
    }
    // both factors are held at once: each gets half of what the machine has
    let half = pennate_io::machine::memory_budget_bytes() / 2;
    with_field.set_memory_budget(Some(half));
    parallel.set_memory_budget(Some(half));
    let sa = with_field
        .solve(&built.options)
        .context("solving with the fibre field")?;
    let sb = parallel
        .solve(&built.options)
        .context("solving with parallel fibres")?;
    let faces = external_faces(&mb.mesh, &mb.geometry);
    let (da, db) = (with_field.deformed_field(&sa), parallel.deformed_field(&sb));
    let d = surface_difference(&da, &db, &faces);
    let (rms, max) = (d.rms, d.max);
    // the meshes and compare.json replace an earlier run's together
    let mut set = pennate_io::result_set::ResultSet::in_folder(&out)?;
    // an earlier run's files this one does not write (a body since renamed
    // or removed) go too, as for `solve`
    set.replaces_previous(&out, "compare-fibres")?;
    let staged = set.folder(&out)?;
    let mut files = Vec::new();
    for (stem, solver, sol) in [(STEMS[0], &with_field, &sa), (STEMS[1], &parallel, &sb)] {
        let region = solver.solution_region(sol)?;
        write_region_and_bodies(&region, &staged, stem, 3, &built.body_ranges)?;
        // the names the files will have once committed
        let listed = region_and_body_files(&out, stem, &bodies);
        files.extend(listed.iter().map(|p| p.display().to_string()));
    }
    let v = json!({"parallel_direction": dir, "surface_difference_mm": {"rms": rms, "max": max}, "files": files});
    let json_path = out.join("compare.json");
    set.write(&json_path, serde_json::to_string_pretty(&v)?.as_bytes())?;
    set.commit()?;
    println!(
        "surface difference between fibre field and parallel fibres ({:.3}, {:.3}, {:.3}): RMS {rms:.3} mm, max {max:.3} mm",
        dir[0], dir[1], dir[2]
    );
    for f in files.iter().chain([&json_path.display().to_string()]) {
        println!("wrote {f}");
    }
    Ok(())
}
