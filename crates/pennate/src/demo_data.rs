//! The demo's synthetic subject, with known truth: a curved bipennate muscle belly,
//! a DWI volume of it (thesis gradient table, b = 500 s/mm², Rician noise),
//! digitised surface points of the rest shape, and the surface points of four
//! positions produced by forward simulation with known pole-zero parameters and
//! tendon forces (noise added).

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, anyhow};
use nalgebra::Matrix4;
use pennate_dti::synth::{Rng, THESIS_B, tensor_from_axes, thesis_table};
use pennate_io::csv_points::{CsvPoints, write_csv_points};
use pennate_io::nifti::{Samples, WriteOptions, write_volume};
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Load, Material, PoleZero, PoleZeroForm, Problem,
    Solver, SolverOptions, Target,
};
use pennate_mesh::generate::{Belly, BellyProfile, Generated};
use pennate_mesh::{ElementLocator, FaceRef, Field, Region};

/// Pennation angle of the two fibre families (degrees from the central plane y = 0).
pub const PENNATION_DEG: f64 = 20.0;
/// Tendon forces of the four positions (N).
pub const FORCES: [f64; 4] = [0.5, 1.0, 1.5, 2.0];
/// Eigenvalues of muscle tissue (mm²/s): FA ≈ 0.37.
pub const EIGENVALUES: [f64; 3] = [2.1e-3, 1.3e-3, 1.0e-3];

/// The true muscle belly (60 mm long, semi-axes 10 × 7 mm, bowed 4 mm).
pub fn truth_belly() -> Belly {
    Belly {
        length: 60.0,
        radii: [10.0, 7.0],
        bow: 4.0,
        elements: [6, 1, 8],
        profile: BellyProfile::Spindle { end_fraction: 0.35 },
    }
}

/// The generic starting mesh of the surface fit: straight, circular, same topology.
pub fn initial_belly() -> Belly {
    Belly {
        radii: [8.5, 8.5],
        bow: 0.0,
        ..truth_belly()
    }
}

/// The true pole-zero parameters (k in MPa).
pub fn truth_material() -> Material {
    Material::PoleZero(PoleZero {
        k: [0.05, 0.1, 0.1, 0.1, 0.1, 0.1],
        a: [0.35, 0.5, 0.5, 0.8, 0.8, 0.8],
        b: [1.0; 6],
        form: PoleZeroForm::Standard,
    })
}

/// The parameters the demo estimates, with their true values.
pub fn truth_parameters() -> Vec<(String, f64)> {
    vec![("k11".into(), 0.05), ("a11".into(), 0.35)]
}

/// The true bipennate fibre direction at a reference point: the centre line's
/// tangent tilted by ±20° towards ±y on either side of the plane y = 0; the sheet is
/// the in-plane normal x.
pub fn bipennate(belly: &Belly, x: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (l, bow) = (belly.length, belly.bow);
    let pi = std::f64::consts::PI;
    let t = {
        let dx = bow * pi / l * (pi * x[2] / l).cos();
        let n = (dx * dx + 1.0).sqrt();
        [dx / n, 0.0, 1.0 / n]
    };
    let side = if x[1] >= 0.0 { 1.0 } else { -1.0 };
    let a = PENNATION_DEG.to_radians();
    let f = [a.cos() * t[0], side * a.sin(), a.cos() * t[2]];
    (f, [1.0, 0.0, 0.0])
}

fn faces_of(g: &Generated, groups: &[&str]) -> Vec<FaceRef> {
    groups
        .iter()
        .flat_map(|n| {
            g.mesh
                .group(n)
                .map(|gr| gr.faces.clone())
                .unwrap_or_default()
        })
        .collect()
}

/// Jittered 4×4 samples per face, plus isotropic Gaussian noise σ (mm).
fn sample_faces(geometry: &Field, faces: &[FaceRef], sigma: f64, rng: &mut Rng) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    for f in faces {
        for j in 0..4 {
            for i in 0..4 {
                let st = [
                    (i as f64 + 0.2 + 0.6 * rng.uniform()) / 4.0,
                    (j as f64 + 0.2 + 0.6 * rng.uniform()) / 4.0,
                ];
                if let Some(v) = geometry.evaluate(f.element, &f.xi(3, &st), 0) {
                    pts.push([
                        v.value[0] + sigma * rng.normal(),
                        v.value[1] + sigma * rng.normal(),
                        v.value[2] + sigma * rng.normal(),
                    ]);
                }
            }
        }
    }
    pts
}

fn write_points(path: &Path, points: Vec<[f64; 3]>) -> Result<()> {
    write_csv_points(
        path,
        &CsvPoints {
            points,
            weights: None,
        },
    )
    .with_context(|| format!("writing {}", path.display()))
}

/// Writes the synthetic subject into `dir` (DWI, gradient table, meshes, points,
/// subject.toml) and returns the true parameter values.
pub fn write_subject(dir: &Path) -> Result<Vec<(String, f64)>> {
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let belly = truth_belly();
    let truth = belly.generate();
    let mut rng = Rng::new(20261213);

    // initial mesh of the surface fit
    let init = initial_belly().generate();
    let region = Region {
        path: "/".into(),
        mesh: init.mesh,
        fields: vec![init.coordinates],
        datapoints: None,
    };
    pennate_io::ex::write_region(&dir.join("initial_mesh.exf"), &region)?;

    // digitised rest shape: σ = 0.2 mm
    let all = faces_of(&truth, &["surface", "origin", "insertion"]);
    write_points(
        &dir.join("surface_points.csv"),
        sample_faces(&truth.coordinates, &all, 0.2, &mut rng),
    )?;

    // positions: forward simulation with the true law and fibres; σ = 0.1 mm
    let fibre = {
        let b = belly;
        Arc::new(move |x: [f64; 3]| bipennate(&b, x))
    };
    let measured = faces_of(&truth, &["surface", "insertion"]);
    for (k, f) in FORCES.iter().enumerate() {
        let mut s = Solver::new(Problem {
            mesh: truth.mesh.clone(),
            reference: truth.coordinates.clone(),
            material: truth_material(),
            fibres: FibreSource::Function(fibre.clone()),
            active: None,
            incompressibility: Incompressibility::TrilinearPressure,
            constraints: vec![Constraint {
                target: Target::Faces(faces_of(&truth, &["origin"])),
                displacement: [Some(0.0); 3],
            }],
            loads: vec![Load::FaceForce {
                faces: faces_of(&truth, &["insertion"]),
                force: [0.0, 0.0, *f],
            }],
            quadrature: None,
            pressure_datum: None,
        })?;
        let sol = s.solve(&SolverOptions {
            load_steps: 2,
            ..Default::default()
        })?;
        let deformed = s.deformed_field(&sol);
        write_points(
            &dir.join(format!("position{}.csv", k + 1)),
            sample_faces(&deformed, &measured, 0.1, &mut rng),
        )?;
    }

    write_dwi(dir, &belly, &truth, &mut rng)?;
    std::fs::write(dir.join("subject.toml"), subject_toml()).context("writing subject.toml")?;
    let truth_json = serde_json::json!({
        "parameters": truth_parameters().into_iter().collect::<std::collections::BTreeMap<_, _>>(),
        "pennation_deg": PENNATION_DEG,
        "forces_N": FORCES,
        "belly": {"length_mm": belly.length, "radii_mm": belly.radii, "bow_mm": belly.bow},
        "eigenvalues_mm2_per_s": EIGENVALUES,
    });
    std::fs::write(
        dir.join("truth.json"),
        serde_json::to_string_pretty(&truth_json)?,
    )?;
    Ok(truth_parameters())
}

/// DWI of the muscle on a 2 mm grid (radiological storage, det(affine) < 0, so
/// FSL-convention vectors need no x-flip): S = S0 exp(−b gᵀDg) with muscle
/// tensors along the true fibres inside, a weak isotropic background outside,
/// Rician noise.
fn write_dwi(dir: &Path, belly: &Belly, truth: &Generated, rng: &mut Rng) -> Result<()> {
    let (bvals, bvecs) = thesis_table();
    debug_assert!(bvals.iter().any(|b| *b == THESIS_B));
    let (lo, hi) = pennate_mesh::geometry::bounding_box(&truth.mesh, &truth.coordinates);
    let h = 2.0;
    let margin = 4.0;
    let n: [usize; 3] =
        std::array::from_fn(|c| ((hi[c] - lo[c] + 2.0 * margin) / h).ceil() as usize + 1);
    // world x = x0 − h i, y = y0 + h j, z = z0 + h k
    let x0 = hi[0] + margin;
    let origin = [x0, lo[1] - margin, lo[2] - margin];
    let affine = Matrix4::new(
        -h, 0.0, 0.0, origin[0], //
        0.0, h, 0.0, origin[1], //
        0.0, 0.0, h, origin[2], //
        0.0, 0.0, 0.0, 1.0,
    );
    let locator = ElementLocator::new(&truth.mesh, &truth.coordinates);
    let nv = n[0] * n[1] * n[2];
    let nt = bvals.len();
    let mut data = vec![0f32; nv * nt];
    let sigma = 10.0;
    for k in 0..n[2] {
        for j in 0..n[1] {
            for i in 0..n[0] {
                let x = [
                    origin[0] - h * i as f64,
                    origin[1] + h * j as f64,
                    origin[2] + h * k as f64,
                ];
                let inside = locator.locate(x).is_some();
                let (s0, d) = if inside {
                    let (f, sh) = bipennate(belly, x);
                    let q = pennate_mech::fibres::orthonormal_frame(f, sh)
                        .ok_or_else(|| anyhow!("degenerate fibre"))?;
                    // the tensor in the voxel frame: x is flipped by the affine
                    let v = |c: usize| [-q[(0, c)], q[(1, c)], q[(2, c)]];
                    (500.0, tensor_from_axes(EIGENVALUES, [v(0), v(1), v(2)]))
                } else {
                    (
                        20.0,
                        tensor_from_axes(
                            [3e-3; 3],
                            [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]],
                        ),
                    )
                };
                let sig = pennate_dti::synth::signal(&d, s0, &bvals, &bvecs);
                let idx = i + n[0] * (j + n[1] * k);
                for (t, s) in sig.iter().enumerate() {
                    let re = s + sigma * rng.normal();
                    let im = sigma * rng.normal();
                    data[t * nv + idx] = (re * re + im * im).sqrt() as f32;
                }
            }
        }
    }
    let mut opt = WriteOptions::new(affine);
    opt.description = "pennate demo: synthetic bipennate muscle, b=500".into();
    write_volume(
        &dir.join("dwi.nii.gz"),
        [n[0], n[1], n[2], nt],
        Samples::F32(&data),
        &opt,
    )?;
    pennate_io::gradients::write_fsl(&dir.join("dwi.bval"), &dir.join("dwi.bvec"), &bvals, &bvecs)?;
    Ok(())
}

fn subject_toml() -> String {
    let mut s = String::from(
        r#"# pennate run: the demo's synthetic subject
[dti]
dwi = "dwi.nii.gz"
bval = "dwi.bval"
bvec = "dwi.bvec"
method = "ols"
fa_threshold = 0.25
s0_threshold_frac = 0.3
average = "cube:1"
orient = "0,0,1"

[surface]
mesh = "initial_mesh.exf"
points = "surface_points.csv"
faces = "surface,origin,insertion"
iterations = 4

[fibres]
basis = "linear"
form = "vector"

[mechanics]
sheet = [1.0, 0.0, 0.0]
[mechanics.material]
law = "pole-zero"
k = [0.075, 0.1, 0.1, 0.1, 0.1, 0.1]
a = [0.525, 0.5, 0.5, 0.8, 0.8, 0.8]
b = [1.0, 1.0, 1.0, 1.0, 1.0, 1.0]
[mechanics.solver]
load_steps = 2
[[mechanics.boundary]]
face = "origin"
fix = ["x", "y", "z"]
"#,
    );
    for (k, f) in FORCES.iter().enumerate() {
        s.push_str(&format!(
            "\n[[position]]\nname = \"{f} N\"\n[[position.boundary]]\nface = \"insertion\"\nforce = [0.0, 0.0, {f}]\n[position.target]\npoints = \"position{}.csv\"\nfaces = \"surface,insertion\"\n",
            k + 1
        ));
    }
    // start 50 % off the truth (k11 0.05 → 0.075, a11 0.35 → 0.525)
    s.push_str(
        r#"
[[parameter]]
name = "k11"
lower = 0.005
upper = 0.5
start = 0.075

[[parameter]]
name = "a11"
lower = 0.15
upper = 1.5
start = 0.525

[optimizer]
max_iterations = 30

[sensitivity]
delta = 0.1
"#,
    );
    s
}
