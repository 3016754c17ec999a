//! Synthetic ultrasound primitive subjects with known truth (thesis ch. 6):
//! fibre landmarks at rest and at four stretch stages made from a known host
//! deformation ([`pennate_fit::synthetic::PennatePrimitive`]) plus noise, as the
//! CSV files `pennate hostmesh fit` reads.

use anyhow::{Result, anyhow};
use pennate_fit::synthetic::{PennatePrimitive, PrimitiveCase};
use pennate_io::landmarks::{
    FibreEnd, FibrePointRow, LandmarkRow, fibre_points_csv, landmarks_csv,
};
use pennate_mech::Solver;
use pennate_mech::bc::{face_nodes, field_displacement, node_positions};

/// Stretch fractions of the four stages (25, 50, 75, 100 %).
pub const STAGES: [f64; 4] = [0.25, 0.5, 0.75, 1.0];

fn rows(c: &PrimitiveCase, pts: &[[f64; 3]]) -> Vec<LandmarkRow> {
    pts.iter()
        .enumerate()
        .map(|(i, p)| LandmarkRow {
            line: 0,
            id: (i + 1).to_string(),
            fibre: c.fibre[i].to_string(),
            end: if c.end[i] == 0 {
                FibreEnd::Origin
            } else {
                FibreEnd::Insertion
            },
            point: *p,
            weight: None,
        })
        .collect()
}

/// The name of the target file of stage `k` (0-based): `stretch25.csv` … for
/// the fractions of `c`.
pub fn target_name(c: &PrimitiveCase, k: usize) -> String {
    format!("stretch{}.csv", (100.0 * c.fractions[k]).round() as i64)
}

/// The CSV files of a case: `rest.csv` (landmarks), one target file per stage
/// ([`target_name`]), `points.csv` (interior fibre points), as (name, text).
pub fn case_files(c: &PrimitiveCase) -> Vec<(String, String)> {
    let csv = |r: Vec<LandmarkRow>| landmarks_csv(&r).expect("labels hold no commas");
    let mut out = vec![("rest.csv".to_string(), csv(rows(c, &c.landmarks)))];
    for (k, t) in c.targets.iter().enumerate() {
        out.push((target_name(c, k), csv(rows(c, t))));
    }
    let pts: Vec<FibrePointRow> = c
        .interior
        .iter()
        .enumerate()
        .map(|(i, (f, p))| FibrePointRow {
            line: 0,
            id: (i + 1).to_string(),
            fibre: f.to_string(),
            point: *p,
        })
        .collect();
    out.push((
        "points.csv".to_string(),
        fibre_points_csv(&pts).expect("labels hold no commas"),
    ));
    out
}

/// Where the phantom's frame sits in the demo's: the phantom (tendon on
/// y = 0, fibres over ±4 mm in z) moved by this offset puts the primitive block
/// \[6, 54\] × \[−8, 8\] × \[−4, 4\] of the phantom at [0, 48] × [0, 16] × [0, 8],
/// where a problem file's generated box lies.
pub const OFFSET: [f64; 3] = [-6.0, 8.0, 4.0];

/// The primitive's problem file (docs/problem-file.md): a Q2/Q1 3×2×1 block
/// 48 × 16 × 8 mm, pole-zero `human1` with k11 = 0.1 MPa, b11 = 1 and the
/// fibre pole `a11`, and the phantom's bipennate fibres — ±`pennation_deg`
/// about z, turning towards the central tendon (Y = 8 mm, the element
/// boundary between the block's two element rows), as the landmarks' fibres
/// run. The ends are moved by the host stages of the calibration file.
pub fn problem_toml(a11: f64, pennation_deg: f64) -> String {
    format!(
        r#"# The ultrasound primitive (thesis ch. 6): the block inside the host,
# fibres from the outer aponeuroses (Y = 0, 16 mm) to the central tendon (Y = 8 mm).
[mesh]
generator = "box"
size = [48.0, 16.0, 8.0]          # mm
elements = [3, 2, 1]
basis = "quadratic-lagrange"

[material]
law = "pole-zero"
preset = "human1"                 # k = 0.1 MPa and b = 1 for every term (thesis)
a = [{a11}, 0.8, 0.8, 0.8, 0.8, 0.8]

[fibres]
angle = "-{pennation_deg} * signum(Y - 8)"   # degrees about z: towards the tendon
axis = "z"

[solver]
load_steps = 2
"#
    )
}

/// `p` moved into the demo's frame.
pub fn to_demo_frame(p: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|c| p[c] + OFFSET[c])
}

/// A case with every point moved into the demo's frame ([`OFFSET`]).
pub fn in_demo_frame(c: &PrimitiveCase) -> PrimitiveCase {
    let mv = |v: &[[f64; 3]]| v.iter().map(|p| to_demo_frame(*p)).collect::<Vec<_>>();
    PrimitiveCase {
        landmarks: mv(&c.landmarks),
        interior: c
            .interior
            .iter()
            .map(|(f, p)| (*f, to_demo_frame(*p)))
            .collect(),
        targets: c.targets.iter().map(|t| mv(t)).collect(),
        truth: c.truth.iter().map(|t| mv(t)).collect(),
        interior_truth: c.interior_truth.iter().map(|t| mv(t)).collect(),
        ..c.clone()
    }
}

/// One synthetic subject of the demo set: its phantom, noise and true a11.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct DemoSubject {
    /// The phantom (its stretch differs from subject to subject).
    pub phantom: PennatePrimitive,
    /// The fibre pole the forces are made with.
    pub true_a11: f64,
    /// Noise of the digitised targets, mm per coordinate.
    pub sigma_mm: f64,
    /// Seed of that noise.
    pub seed: u64,
}

/// The four demo subjects: a11 = 0.12755, 0.656, 0.3047, 0.494 (the thesis's
/// fitted human subjects 1–4, `PoleZero::human`) with stretches of 7, 8, 9 and
/// 10 % at 100 %, noise 0.2 mm (thesis-like).
pub fn demo_subjects() -> Vec<DemoSubject> {
    [
        (0.12755, 0.07),
        (0.656, 0.08),
        (0.3047, 0.09),
        (0.494, 0.10),
    ]
    .iter()
    .enumerate()
    .map(|(i, &(a11, stretch))| DemoSubject {
        phantom: PennatePrimitive {
            stretch,
            ..PennatePrimitive::thesis_like()
        },
        true_a11: a11,
        sigma_mm: 0.2,
        seed: 11 + i as u64,
    })
    .collect()
}

/// The muscle force (N, reaction on x1 along x) of the primitive of
/// [`problem_toml`] at each stretch fraction, its ends x0 and x1 moved by the
/// phantom's *known* deformation (not a fitted host), made with `a11`: the
/// demo's "measured" forces.
pub fn true_forces(phantom: &PennatePrimitive, a11: f64, fractions: &[f64]) -> Result<Vec<f64>> {
    let pf = pennate_project::ProblemFile::parse(&problem_toml(a11, phantom.pennation_deg))?;
    let (built, mb) = pf.build(std::path::Path::new("."))?;
    let group = |name: &str| {
        mb.mesh
            .group(name)
            .map(|g| g.faces.clone())
            .ok_or_else(|| anyhow!("the primitive has no face group {name}"))
    };
    let x1 = group("x1")?;
    let mut ends = group("x0")?;
    ends.extend(x1.iter().cloned());
    let nodes = face_nodes(&mb.mesh, &mb.geometry, &ends);
    let rest = node_positions(&mb.mesh, &mb.geometry, &nodes)?;
    let mut forces = Vec::new();
    for &f in fractions {
        let u: Vec<[f64; 3]> = rest
            .iter()
            .map(|x| {
                let p: [f64; 3] = std::array::from_fn(|c| x[c] - OFFSET[c]);
                let y = phantom.deform(f, p);
                std::array::from_fn(|c| y[c] - p[c])
            })
            .collect();
        let mut problem = built.problem.clone();
        problem
            .constraints
            .extend(field_displacement(&mb.mesh, &nodes, &u)?);
        let mut solver = Solver::new(problem)?;
        let sol = solver.solve(&built.options)?;
        forces.push(solver.reaction(&sol, &x1)[0]);
    }
    Ok(forces)
}

/// The files of one demo subject, as written.
#[derive(Clone, Debug, PartialEq)]
pub struct DemoSubjectFiles {
    /// `subject K`.
    pub name: String,
    /// Its folder (`sK`).
    pub dir: std::path::PathBuf,
    /// Landmarks at rest.
    pub rest: std::path::PathBuf,
    /// One target file per stage, in stage order.
    pub targets: Vec<std::path::PathBuf>,
    /// Interior fibre points.
    pub points: std::path::PathBuf,
    /// The fibre pole the forces were made with.
    pub true_a11: f64,
    /// The forces made with it (N), one per stage.
    pub forces: Vec<f64>,
}

/// Writes the synthetic primitive set into `dir` (issue 13 §5): per subject
/// `sK/` with its landmark, target and fibre-point CSVs (in the demo's frame,
/// [`OFFSET`]), the shared problem file `primitive-problem.toml`
/// ([`problem_toml`], with a11 = 1 — the calibration sets it) and the primitive
/// calibration file `primitive.toml` naming each subject's `sK/hostmesh`
/// folder (which `pennate hostmesh fit` is to fill), its forces and its true
/// a11. `subjects` takes the first of [`demo_subjects`]; `stages` the first
/// stretch fractions of [`STAGES`] (fewer for a short run); `noise_mm`
/// replaces the subjects' target noise (0 for a noise-free check).
pub fn write_primitive_demo(
    dir: &std::path::Path,
    subjects: usize,
    stages: usize,
    noise_mm: Option<f64>,
) -> Result<Vec<DemoSubjectFiles>> {
    let fractions = &STAGES[..stages.clamp(1, STAGES.len())];
    let mut files: Vec<(std::path::PathBuf, Vec<u8>)> = Vec::new();
    let mut out = Vec::new();
    let mut toml = String::from(
        "# The synthetic primitive set of `pennate primitive demo` (docs/calibration-file.md,\n\
         # \"Primitive calibration\"): forces made with each subject's true a11 through the\n\
         # phantom's known deformation; hostmesh folders fitted to its noisy landmarks.\n\
         problem = \"primitive-problem.toml\"\ndriven = \"x0,x1\"\nreaction = \"x1\"\n\
         direction = [1.0, 0.0, 0.0]\n\n[parameter]\nname = \"a11\"\nlower = 0.01\nupper = 5.0\nstart = 1.0\n",
    );
    for (i, s) in demo_subjects()
        .into_iter()
        .take(subjects.clamp(1, 4))
        .enumerate()
    {
        let sigma = noise_mm.unwrap_or(s.sigma_mm);
        let c = in_demo_frame(&s.phantom.case(fractions, sigma, s.seed));
        let sub = dir.join(format!("s{}", i + 1));
        for (name, text) in case_files(&c) {
            files.push((sub.join(name), text.into_bytes()));
        }
        let forces = true_forces(&s.phantom, s.true_a11, fractions)?;
        let list: Vec<String> = forces.iter().map(|f| format!("{f:.6}")).collect();
        toml.push_str(&format!(
            "\n[[subject]]\nname = \"subject {}\"\nhostmesh = \"s{}/hostmesh\"\nforces = [{}]   # N\ntrue_value = {}\n",
            i + 1,
            i + 1,
            list.join(", "),
            s.true_a11
        ));
        out.push(DemoSubjectFiles {
            name: format!("subject {}", i + 1),
            rest: sub.join("rest.csv"),
            targets: (0..fractions.len())
                .map(|k| sub.join(target_name(&c, k)))
                .collect(),
            points: sub.join("points.csv"),
            dir: sub,
            true_a11: s.true_a11,
            forces,
        });
    }
    toml.push_str("\n[output]\ndir = \"primitive\"\n");
    files.push((dir.join("primitive.toml"), toml.into_bytes()));
    files.push((
        dir.join("primitive-problem.toml"),
        problem_toml(1.0, PennatePrimitive::thesis_like().pennation_deg).into_bytes(),
    ));
    pennate_io::result_set::write_all_or_none(&files)?;
    Ok(out)
}
