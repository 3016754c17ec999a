//! Calibration recovers the parameters used to make synthetic measurements, from
//! a start 50 % off, for shape targets and for force targets; a start where no
//! position can be solved is rescued by the multi-start option.

use pennate_calib::objective::Weights;
use pennate_calib::{
    Calibration, CalibrationOptions, GlobalStrategy, Parameter, Position, Target, sensitivity,
};
use pennate_mech::{
    Constraint, FibreSource, Incompressibility, Load, Material, PoleZero, Problem, Solver,
    SolverOptions, Target as Where,
};
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};
use pennate_mesh::{FaceRef, Field};

fn truth() -> Material {
    let mut pz = PoleZero::human(1);
    pz.a[0] = 0.3;
    Material::PoleZero(pz)
}

fn mesh() -> Generated {
    generate_box([10.0, 4.0, 4.0], [3, 1, 1], BoxBasis::QuadraticLagrange)
}

enum End {
    Force(f64),
    Stretch(f64),
}

fn solver(g: &Generated, m: &Material, end: &End) -> Solver {
    let f = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let mut constraints = vec![Constraint {
        target: Where::Faces(f("x0")),
        displacement: [Some(0.0); 3],
    }];
    let mut loads = vec![];
    match end {
        // the tendon pulls along the fibres and a little sideways (bending)
        End::Force(n) => loads.push(Load::FaceForce {
            faces: f("x1"),
            force: [*n, 0.0, 0.05 * n],
        }),
        End::Stretch(l) => constraints.push(Constraint {
            target: Where::Faces(f("x1")),
            displacement: [Some((l - 1.0) * 10.0), Some(0.0), Some(0.0)],
        }),
    }
    Solver::new(Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        material: m.clone(),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: None,
        incompressibility: Incompressibility::TrilinearPressure,
        constraints,
        loads,
        quadrature: None,
        pressure_datum: None,
    })
    .unwrap()
}

fn surface_faces(g: &Generated) -> Vec<FaceRef> {
    ["y0", "y1", "z0", "z1", "x1"]
        .iter()
        .flat_map(|n| g.mesh.group(n).unwrap().faces.clone())
        .collect()
}

/// Points on the deformed surface: a 5×5 grid on every surface face.
fn sample_surface(deformed: &Field, faces: &[FaceRef]) -> Vec<[f64; 3]> {
    let mut pts = Vec::new();
    for f in faces {
        for j in 0..5 {
            for i in 0..5 {
                let st = [0.1 + 0.2 * i as f64, 0.1 + 0.2 * j as f64];
                let v = deformed
                    .evaluate(f.element, &f.xi(3, &st), 0)
                    .unwrap()
                    .value;
                pts.push([v[0], v[1], v[2]]);
            }
        }
    }
    pts
}

fn opts() -> SolverOptions {
    SolverOptions {
        load_steps: 2,
        ..Default::default()
    }
}

fn shape_calibration(start: Material, params: Vec<Parameter>) -> Calibration {
    let g = mesh();
    let faces = surface_faces(&g);
    let positions = [1.0, 2.0, 3.5, 5.0]
        .iter()
        .map(|&n| {
            let mut s = solver(&g, &truth(), &End::Force(n));
            let sol = s.solve(&opts()).unwrap();
            let points = sample_surface(&s.deformed_field(&sol), &faces);
            Position {
                name: format!("force {n} N"),
                solver: solver(&g, &start, &End::Force(n)),
                targets: vec![Target::Surface {
                    points,
                    faces: faces.clone(),
                }],
                options: opts(),
                last: None,
            }
        })
        .collect();
    Calibration {
        base_material: start,
        parameters: params,
        positions,
        on_iteration: None,
    }
}

fn start_material() -> Material {
    let mut m = truth();
    m.set_parameter("k11", 0.15); // truth 0.1
    m.set_parameter("a11", 0.45); // truth 0.3
    m
}

fn params() -> Vec<Parameter> {
    vec![
        Parameter::new("k11", 0.01, 1.0, 0.15),
        Parameter::new("a11", 0.05, 1.5, 0.45),
    ]
}

#[test]
fn shape_targets_recover_the_parameters_to_one_percent() {
    let mut cal = shape_calibration(start_material(), params());
    let res = cal.run(&CalibrationOptions::default()).unwrap();
    eprintln!(
        "shape: {:?} after {} evaluations, {:.1} s, rms {:?}",
        res.values,
        res.evaluations,
        res.seconds,
        res.evaluation.surface_rms()
    );
    assert!(
        ((res.values[0] - 0.1) / 0.1).abs() < 0.01,
        "k11 = {}",
        res.values[0]
    );
    assert!(
        ((res.values[1] - 0.3) / 0.3).abs() < 0.01,
        "a11 = {}",
        res.values[1]
    );
    assert!(res.evaluation.surface_rms().unwrap() < 1e-4);
    // sensitivity: at the optimum, ±10 % moves the objective up
    let rows = sensitivity(&mut cal, &res.values, 0.1, &Weights::default());
    for r in &rows {
        assert!(r.minus > r.base && r.plus > r.base, "{r:?}");
    }
}

#[test]
fn force_targets_recover_the_parameters_to_one_percent() {
    let g = mesh();
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let positions = [1.04, 1.08, 1.12, 1.16]
        .iter()
        .map(|&l| {
            let mut s = solver(&g, &truth(), &End::Stretch(l));
            let sol = s.solve(&opts()).unwrap();
            let measured = s.reaction(&sol, &x1)[0];
            Position {
                name: format!("stretch {l}"),
                solver: solver(&g, &start_material(), &End::Stretch(l)),
                targets: vec![Target::Force {
                    faces: x1.clone(),
                    direction: [1.0, 0.0, 0.0],
                    measured,
                }],
                options: opts(),
                last: None,
            }
        })
        .collect();
    let mut cal = Calibration {
        base_material: start_material(),
        parameters: params(),
        positions,
        on_iteration: None,
    };
    let res = cal.run(&CalibrationOptions::default()).unwrap();
    eprintln!(
        "force: {:?} after {} evaluations, {:.1} s",
        res.values, res.evaluations, res.seconds
    );
    assert!(
        ((res.values[0] - 0.1) / 0.1).abs() < 0.01,
        "k11 = {}",
        res.values[0]
    );
    assert!(
        ((res.values[1] - 0.3) / 0.3).abs() < 0.01,
        "a11 = {}",
        res.values[1]
    );
    for p in &res.evaluation.positions {
        let e =
            (p.force_simulated.unwrap() - p.force_measured.unwrap()) / p.force_measured.unwrap();
        assert!(e.abs() < 1e-3, "{}: force error {e}", p.name);
    }
}

/// A fibre pole a11 below the fibre strain every position imposes (stretch
/// 1.10 already gives E11 = 0.105 > 0.08) makes all positions unsolvable by
/// physics, not by luck: the pole-zero energy is unbounded there. (Local
/// descent survives starts where only some positions fail — those are
/// penalised — but with none solved it cannot begin.) The multi-start screen
/// discards such points and recovers the truth.
#[test]
fn a_start_where_positions_pass_the_pole_is_rescued_by_multistart() {
    let g = mesh();
    let x1 = g.mesh.group("x1").unwrap().faces.clone();
    let mut start = truth();
    start.set_parameter("k11", 0.05);
    start.set_parameter("a11", 0.08);
    let params = vec![
        Parameter::new("k11", 0.01, 1.0, 0.05),
        Parameter::new("a11", 0.05, 1.5, 0.08),
    ];
    let make = || -> Calibration {
        let positions = [1.10, 1.12, 1.14, 1.16]
            .iter()
            .map(|&l| {
                let mut s = solver(&g, &truth(), &End::Stretch(l));
                let sol = s.solve(&opts()).unwrap();
                let measured = s.reaction(&sol, &x1)[0];
                Position {
                    name: format!("stretch {l}"),
                    solver: solver(&g, &start, &End::Stretch(l)),
                    targets: vec![Target::Force {
                        faces: x1.clone(),
                        direction: [1.0, 0.0, 0.0],
                        measured,
                    }],
                    options: opts(),
                    last: None,
                }
            })
            .collect();
        Calibration {
            base_material: start.clone(),
            parameters: params.clone(),
            positions,
            on_iteration: None,
        }
    };
    let local = make().run(&CalibrationOptions::default());
    assert!(
        local.is_err(),
        "local descent from a start past the pole must fail: {:?}",
        local.map(|r| r.values)
    );
    let res = make()
        .run(&CalibrationOptions {
            global: GlobalStrategy::MultiStart {
                starts: 8,
                keep: 2,
                seed: 7,
            },
            ..Default::default()
        })
        .unwrap();
    assert!(
        ((res.values[0] - 0.1) / 0.1).abs() < 0.01,
        "k11 {:?}",
        res.values
    );
    assert!(
        ((res.values[1] - 0.3) / 0.3).abs() < 0.01,
        "a11 {:?}",
        res.values
    );
}
