//! # pennate-demo
//!
//! The built-in synthetic subject of `pennate demo`, with known truth: a curved
//! bipennate muscle belly, a DWI volume of it (thesis gradient table,
//! b = 500 s/mm², Rician noise), digitised surface points of the rest shape, and
//! the surface points of four positions produced by forward simulation with known
//! pole-zero parameters and tendon forces (noise added), with the subject file
//! that runs the whole chain on them (`docs/subject-file.md`).
//!
//! It writes the files a lab would have for a real subject and nothing else: it
//! runs no stage of the chain on them and prints nothing. [`primitive`] holds
//! the ultrasound primitive's files (fibre landmarks at rest and through a
//! stretch made from a known deformation, with noise).

#![warn(missing_docs)]

pub mod primitive;

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use nalgebra::Matrix4;
use pennate_dti::synth::{Rng, THESIS_B, tensor_from_axes, thesis_table};
use pennate_io::csv_points::{CsvPoints, write_csv_points};
use pennate_io::nifti::{Samples, WriteOptions, write_volume};
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Load, PoleZero, PoleZeroForm, Problem, Solver,
    SolverOptions, Target,
};
use pennate_mesh::generate::{Belly, BellyProfile, Generated};
use pennate_mesh::{ElementLocator, FaceRef, Field, Region, ValueLabel};

/// Pennation angle of the two fibre families (degrees from the central plane y = 0).
pub const PENNATION_DEG: f64 = 20.0;
/// Tendon forces of the four positions (N).
pub const FORCES: [f64; 4] = [1.5, 3.0, 4.5, 6.0];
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
pub fn truth_material() -> PoleZero {
    PoleZero {
        k: [0.05, 0.1, 0.1, 0.1, 0.1, 0.1],
        a: [0.25, 0.5, 0.5, 0.8, 0.8, 0.8],
        b: [1.0; 6],
        form: PoleZeroForm::Standard,
    }
}

/// The parameters the demo estimates, with their true values.
pub fn truth_parameters() -> Vec<(String, f64)> {
    vec![("k11".into(), 0.05), ("a11".into(), 0.25)]
}

/// The largest |recovered − true| / |true| over the parameters that were
/// recovered (`recovered` gives `None` for one the calibration did not report);
/// 0 when none was.
pub fn largest_relative_error(
    truth: &[(String, f64)],
    recovered: impl Fn(&str) -> Option<f64>,
) -> f64 {
    truth
        .iter()
        .filter_map(|(name, t)| recovered(name).map(|r| ((r - t) / t).abs()))
        .fold(0.0, f64::max)
}

/// The bipennate fibre direction at a reference point: the centre line's tangent
/// tilted by ±20° towards ±y on either side of the central plane y = 0 (in the
/// plane itself, along the tangent); the sheet is the in-plane normal x.
pub fn bipennate(belly: &Belly, x: [f64; 3]) -> ([f64; 3], [f64; 3]) {
    let (l, bow) = (belly.length, belly.bow);
    let pi = std::f64::consts::PI;
    let t = {
        let dx = bow * pi / l * (pi * x[2] / l).cos();
        let n = (dx * dx + 1.0).sqrt();
        [dx / n, 0.0, 1.0 / n]
    };
    let side = if x[1] > 1e-9 {
        1.0
    } else if x[1] < -1e-9 {
        -1.0
    } else {
        0.0
    };
    let a = PENNATION_DEG.to_radians();
    let f = [a.cos() * t[0], side * a.sin(), a.cos() * t[2]];
    (f, [1.0, 0.0, 0.0])
}

/// The subject's true fibre field: a trilinear vector field on the corner nodes of
/// the true mesh holding the bipennate directions there (so the two families meet
/// smoothly across the central plane, as a field on a mesh can), normalised where
/// evaluated — what the DWI is made from and what the forward simulation uses.
pub fn truth_fibre_field(belly: &Belly, truth: &Generated) -> Result<Field> {
    let mut f = pennate_mech::space::corner_trilinear_field(
        &truth.mesh,
        &truth.coordinates,
        "fibre_direction",
        &["x", "y", "z"],
    )?;
    for n in 0..truth.mesh.node_count() {
        if !f.is_defined_at_node(n) {
            continue;
        }
        let x: Vec<f64> = (0..3)
            .map(|c| {
                truth
                    .coordinates
                    .node_value(n, c, ValueLabel::Value, 0)
                    .unwrap_or(0.0)
            })
            .collect();
        let (d, _) = bipennate(belly, [x[0], x[1], x[2]]);
        for (c, v) in d.iter().enumerate() {
            f.set_node_value(n, c, ValueLabel::Value, 0, *v);
        }
    }
    Ok(f)
}

/// The normalised true fibre direction at (element, ξ).
pub fn fibre_at(field: &Field, element: usize, xi: &[f64; 3]) -> Option<[f64; 3]> {
    let v = field.evaluate(element, xi, 0)?.value;
    let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    (n > 0.0).then(|| [v[0] / n, v[1] / n, v[2] / n])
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

/// Jittered m×m samples per face, plus isotropic Gaussian noise σ (mm).
fn sample_faces(
    geometry: &Field,
    faces: &[FaceRef],
    m: usize,
    sigma: f64,
    rng: &mut Rng,
) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    let mf = m as f64;
    for f in faces {
        for j in 0..m {
            for i in 0..m {
                let st = [
                    (i as f64 + 0.2 + 0.6 * rng.uniform()) / mf,
                    (j as f64 + 0.2 + 0.6 * rng.uniform()) / mf,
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

    // digitised rest shape: σ = 0.2 mm; and noise-free points of the true surface
    // (to measure the fitted surface against; never fitted to)
    let all = faces_of(&truth, &["surface", "origin", "insertion"]);
    write_points(
        &dir.join("surface_points.csv"),
        sample_faces(&truth.coordinates, &all, 8, 0.2, &mut rng),
    )?;
    let mut clean_rng = Rng::new(7);
    write_points(
        &dir.join("truth_surface_points.csv"),
        sample_faces(&truth.coordinates, &all, 6, 0.0, &mut clean_rng),
    )?;

    // positions: forward simulation with the true law and fibres; σ = 0.1 mm
    let fibres = truth_fibre_field(&belly, &truth)?;
    let measured = faces_of(&truth, &["surface", "insertion"]);
    for (k, f) in FORCES.iter().enumerate() {
        let mut s = Solver::new(Problem {
            mesh: truth.mesh.clone(),
            reference: truth.coordinates.clone(),
            law: std::sync::Arc::new(truth_material()),
            fibres: FibreSource::VectorField {
                field: Box::new(fibres.clone()),
                sheet: [1.0, 0.0, 0.0],
            },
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
            volumetric_stabilisation: None,
        })?;
        let sol = s.solve(&SolverOptions {
            load_steps: 2,
            ..Default::default()
        })?;
        let deformed = s.deformed_field(&sol);
        write_points(
            &dir.join(format!("position{}.csv", k + 1)),
            sample_faces(&deformed, &measured, 4, 0.1, &mut rng),
        )?;
    }

    write_dwi(dir, &truth, &fibres, &mut rng)?;
    // the truth, to compare with in ParaView or CMGUI (not read by the pipeline)
    let truth_region = Region {
        path: "/".into(),
        mesh: truth.mesh.clone(),
        fields: vec![truth.coordinates.clone(), fibres.clone()],
        datapoints: None,
    };
    pennate_io::ex::write_region(&dir.join("truth_muscle.exf"), &truth_region)?;
    pennate_io::atomic::write_atomic_bytes(&dir.join("subject.toml"), subject_toml().as_bytes())
        .with_context(|| format!("cannot write {}", dir.join("subject.toml").display()))?;
    let truth_json = serde_json::json!({
        "parameters": truth_parameters().into_iter().collect::<std::collections::BTreeMap<_, _>>(),
        "pennation_deg": PENNATION_DEG,
        "forces_N": FORCES,
        "belly": {"length_mm": belly.length, "radii_mm": belly.radii, "bow_mm": belly.bow},
        "eigenvalues_mm2_per_s": EIGENVALUES,
    });
    pennate_io::atomic::write_atomic_bytes(
        &dir.join("truth.json"),
        serde_json::to_string_pretty(&truth_json)?.as_bytes(),
    )
    .with_context(|| format!("cannot write {}", dir.join("truth.json").display()))?;
    Ok(truth_parameters())
}

/// DWI of the muscle on a 2 mm grid (radiological storage, det(affine) < 0, so
/// FSL-convention vectors need no x-flip): S = S0 exp(−b gᵀDg) with muscle
/// tensors along the true fibres inside, a weak isotropic background outside,
/// Rician noise.
fn write_dwi(dir: &Path, truth: &Generated, fibres: &Field, rng: &mut Rng) -> Result<()> {
    let (bvals, bvecs) = thesis_table();
    debug_assert!(bvals.contains(&THESIS_B));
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
                let fibre = locator
                    .locate(x)
                    .and_then(|l| fibre_at(fibres, l.element, &l.xi));
                let (s0, d) = if let Some(f) = fibre {
                    let q = pennate_mech::fibres::orthonormal_frame(f, [1.0, 0.0, 0.0])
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
orient = "0,0,1"

[surface]
mesh = "initial_mesh.exf"
points = "surface_points.csv"
iterations = 4

[fibres]
basis = "linear"
form = "vector"
# light smoothing: the default (arc 1e-3) flattens the ±20° pennation enough to
# bias the calibrated k11 by about 10 % (docs/notes/calib.md)
smoothing = "arc=1e-4,curvature=1e-5,area=1e-5,volume=1e-5"

[mechanics]
sheet = [1.0, 0.0, 0.0]
[mechanics.material]
law = "pole-zero"
k = [0.075, 0.1, 0.1, 0.1, 0.1, 0.1]
a = [0.375, 0.5, 0.5, 0.8, 0.8, 0.8]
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
    // start 50 % off the truth (k11 0.05 → 0.075, a11 0.25 → 0.375)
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
start = 0.375

[optimizer]
max_iterations = 30

[sensitivity]
delta = 0.1

# the calibrated muscle held at both ends and activated by a twitch: the
# report plots the isometric force over time and the fibre strain at its peak
[contraction]
hold = ["insertion"]
force = "insertion"
[contraction.active]
model = "hill"
sigma_max = 0.05                  # MPa
[contraction.activation]
waveform = "twitch"
peak_time = 0.05                  # s
duration = 0.15                   # s
steps = 6

# known truth of this synthetic subject: the report compares with it
[truth]
parameters = "truth.json"
fibres = "truth_muscle.exf"
"#,
    );
    s
}

#[cfg(test)]
mod error_tests {
    use super::largest_relative_error;

    #[test]
    fn the_largest_relative_error_skips_unreported_parameters() {
        let truth = vec![("k11".to_string(), 0.05), ("a11".to_string(), 0.25)];
        let e = largest_relative_error(&truth, |n| (n == "k11").then_some(0.055));
        assert!((e - 0.1).abs() < 1e-12);
        let e = largest_relative_error(&truth, |n| Some(if n == "k11" { 0.05 } else { 0.2 }));
        assert!((e - 0.2).abs() < 1e-12);
        assert_eq!(largest_relative_error(&truth, |_| None), 0.0);
    }
}
