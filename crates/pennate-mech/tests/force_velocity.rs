//! Force–velocity of the Hill-type muscle over timed quasi-static sequences.
//!
//! The block is the homogeneous uniaxial one of tests/active.rs and
//! tests/sequence.rs: a 2 × 1 × 1 mm block, fibres along x, symmetry planes
//! x0 (x), y0 (y), z0 (z), neo-Hookean `W = 2c₁ tr E`. With the end x1 at
//! stretch λ and free lateral faces, `F = diag(λ, λ^-½, λ^-½)`,
//! `p = 2c₁/λ` and the nominal stress (the end force per reference area) is
//!
//! ```text
//! P(λ) = λ (2c₁ (1 − λ⁻³) + σ_max a f_L(λ) f_V(v̂)),
//! ```
//!
//! with the backward-Euler velocity v̂ = (λ_k − λ_{k−1}) / (Δt λ_opt v_max).
//! The checks write Hill's (1938) equation in its own form,
//! `(F + a)(v + b) = (F₀ + a) b` with a/F₀ = b/v_max = k, not through the
//! library's f_V:
//!
//! - isovelocity (the end moved at a constant rate, shortening then
//!   lengthening): the end reaction at every state is P(λ_k)·A₀;
//! - isotonic quick release (Hill's own experiment): held isometric at the
//!   force F₀, the load drops to a fraction of it; the fibre then shortens at
//!   the speed Hill's equation gives for the force it carries,
//!   `v = b (F₀ − F)/(F + a)` (the inverse hyperbola).

mod common;
use common::{incompressibility_for, law, reaction};

use pennate_mech::{
    ActiveModel, Constraint, FibreSource, HillMuscle, Level, Load, NeoHookean, Problem, Solution,
    Solver, SolverOptions, Target,
};
use pennate_mesh::ValueLabel;
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};

const C1: f64 = 0.01;
const LENGTH: f64 = 2.0;

/// Hill's muscle with a force–velocity factor: σ_max 0.2 MPa, λ_opt 1,
/// v_max 10 optimal lengths per s.
fn muscle() -> HillMuscle {
    HillMuscle {
        sigma_max: 0.2,
        max_velocity: Some(10.0),
        ..Default::default()
    }
}

/// The block with the symmetry planes; `end` prescribes the end x1's x
/// displacement at full load (mm), `force` pulls x1 with a dead force (N).
fn block(act: HillMuscle, end: Option<f64>, force: Option<f64>) -> (Generated, Solver) {
    let g = generate_box([LENGTH, 1.0, 1.0], [2, 1, 1], BoxBasis::QuadraticLagrange);
    let faces = |n: &str| g.mesh.group(n).unwrap().faces.clone();
    let fix = |n: &str, c: usize, v: f64| {
        let mut d = [None; 3];
        d[c] = Some(v);
        Constraint {
            target: Target::Faces(faces(n)),
            displacement: d,
        }
    };
    let mut constraints = vec![fix("x0", 0, 0.0), fix("y0", 1, 0.0), fix("z0", 2, 0.0)];
    if let Some(u) = end {
        constraints.push(fix("x1", 0, u));
    }
    let loads = force
        .map(|f| Load::FaceForce {
            faces: faces("x1"),
            force: [f, 0.0, 0.0],
        })
        .into_iter()
        .collect();
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: C1 }),
        fibres: FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        active: Some(ActiveModel::from(act)),
        incompressibility: incompressibility_for(BoxBasis::QuadraticLagrange),
        constraints,
        loads,
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    (g.clone(), Solver::new(problem).unwrap())
}

fn opts() -> SolverOptions {
    SolverOptions {
        load_steps: 2,
        ..Default::default()
    }
}

fn run(s: &mut Solver, levels: Vec<Level>, times: Option<Vec<f64>>) -> Vec<Solution> {
    let opts = opts();
    let seq = s.sequence(levels, None, &opts);
    let seq = match times {
        Some(t) => seq.with_times(t),
        None => seq,
    };
    seq.map(|r| r.unwrap().1).collect()
}

fn end_stretch(g: &Generated, sol: &Solution) -> f64 {
    let n = g.mesh.group("x1").unwrap().nodes[0];
    sol.x[g.coordinates.dof(n, 0, ValueLabel::Value, 0).unwrap()] / LENGTH
}

/// Thelen's Gaussian force–length curve, written out (λ_opt = 1, γ = 0.45).
fn force_length(l: f64) -> f64 {
    (-(l - 1.0).powi(2) / 0.45).exp()
}

/// The force ratio F/F₀ at shortening speed `u` (in v_max) from Hill's
/// equation (F + a)(v + b) = (F₀ + a) b, a = k F₀, b = k v_max.
fn hill_force(u: f64, k: f64) -> f64 {
    (1.0 + k) * k / (u + k) - k
}

#[test]
fn an_isovelocity_block_pulls_by_hills_hyperbola_shortening_and_lengthening() {
    let m = muscle();
    let (k, fe) = (m.curvature, m.eccentric_force);
    // end displacement −0.4 mm at load 1: λ = 1 − 0.2 · load; states every
    // 10 ms, shortening by 0.05 per step (5 /s = 0.5 v_max), then lengthening
    let loads = [0.0, 0.25, 0.5, 0.75, 1.0, 0.75, 0.5, 0.25];
    let dt = 0.01;
    let times: Vec<f64> = (0..loads.len()).map(|i| dt * i as f64).collect();
    let levels: Vec<Level> = loads
        .iter()
        .map(|&load| Level {
            load,
            activation: 1.0,
        })
        .collect();
    let (g, mut s) = block(m, Some(-0.4), None);
    let states = run(&mut s, levels, Some(times));
    assert_eq!(states.len(), loads.len());
    let mut seen = (false, false);
    for (i, sol) in states.iter().enumerate() {
        let l = end_stretch(&g, sol);
        assert!((l - (1.0 - 0.2 * loads[i])).abs() < 1e-12);
        // the first state is ramped from rest: isometric
        let v = if i == 0 {
            0.0
        } else {
            (l - end_stretch(&g, &states[i - 1])) / dt / 10.0
        };
        let fv = if v <= 0.0 {
            hill_force(-v, k)
        } else {
            // the eccentric branch: the plateau fe, reached as a hyperbola
            // whose slope at 0 continues the concentric one, 1 + 1/k
            let s = (1.0 + 1.0 / k) / (fe - 1.0);
            fe - (fe - 1.0) / (1.0 + s * v)
        };
        seen.0 |= v < -0.4;
        seen.1 |= v > 0.4;
        let p = l * (2.0 * C1 * (1.0 - l.powi(-3)) + m.sigma_max * force_length(l) * fv);
        let f = reaction(&g, sol, "x1", 0);
        assert!(
            (f - p).abs() < 1e-9 * m.sigma_max,
            "state {i}: λ {l}, v̂ {v}: reaction {f} vs closed form {p}"
        );
    }
    assert!(seen.0 && seen.1, "both branches exercised");
    // shortening at half v_max carries 1/6 of the isometric force (k = 0.25)
    assert!((hill_force(0.5, 0.25) - 1.0 / 6.0).abs() < 1e-15);
}

#[test]
fn a_quick_release_shortens_at_the_speed_of_the_inverse_hyperbola() {
    let m = muscle();
    let f0 = m.sigma_max; // N on the 1 mm² end: the isometric force at λ = 1
    let (g, mut s) = block(m, None, Some(f0));
    // held at F₀ (λ = 1 exactly: f_L(1) = 1, no passive stress), then the
    // load drops to 0.3 F₀ for six 4 ms steps
    let mut levels = vec![Level {
        load: 1.0,
        activation: 1.0,
    }];
    levels.extend((0..6).map(|_| Level {
        load: 0.3,
        activation: 1.0,
    }));
    let dt = 0.004;
    let times: Vec<f64> = (0..levels.len()).map(|i| dt * i as f64).collect();
    let states = run(&mut s, levels, Some(times));
    let l: Vec<f64> = states.iter().map(|st| end_stretch(&g, st)).collect();
    assert!((l[0] - 1.0).abs() < 1e-10, "isometric at F₀: λ {}", l[0]);
    for i in 1..l.len() {
        // the active force ratio the fibre carries at state i
        let p = 0.3 * f0;
        let active = p / l[i] - 2.0 * C1 * (1.0 - l[i].powi(-3));
        let f = active / (m.sigma_max * force_length(l[i]));
        // Hill: v = b (F₀ − F)/(F + a), in v_max: k (1 − f)/(f + k)
        let speed = m.curvature * (1.0 - f) / (f + m.curvature);
        let simulated = (l[i - 1] - l[i]) / dt / 10.0;
        assert!(
            (simulated - speed).abs() < 1e-8,
            "state {i}: shortening {simulated} v_max vs Hill's {speed} at F/F₀ {f}"
        );
        assert!(speed > 0.2 && f < 0.6, "a real shortening: {speed} at {f}");
    }
    // without the force–velocity factor the release is instantaneous: the
    // first released state is already the static equilibrium, shorter still
    let isometric = HillMuscle {
        max_velocity: None,
        ..m
    };
    let (g2, mut s2) = block(isometric, None, Some(f0));
    let levels = vec![
        Level {
            load: 1.0,
            activation: 1.0,
        },
        Level {
            load: 0.3,
            activation: 1.0,
        },
    ];
    let fast = run(&mut s2, levels, Some(vec![0.0, dt]));
    assert!(end_stretch(&g2, &fast[1]) < l[1] - 0.02);
}

#[test]
fn without_max_velocity_a_timed_sequence_is_the_untimed_one_bit_for_bit() {
    // the free block under a small end force and a rising and falling
    // activation
    let hill = HillMuscle {
        sigma_max: 0.02,
        ..Default::default()
    };
    let levels: Vec<Level> = [0.0, 0.4, 1.0, 0.7, 0.2]
        .iter()
        .map(|&a| Level {
            load: 1.0,
            activation: a,
        })
        .collect();
    let times = vec![0.0, 0.01, 0.02, 0.05, 0.08];
    let (g, _) = block(hill, None, Some(0.001));
    let states = |timed: bool| {
        let (_, mut s) = block(hill, None, Some(0.001));
        run(&mut s, levels.clone(), timed.then(|| times.clone()))
    };
    let (a, b) = (states(false), states(true));
    assert_eq!(a.len(), b.len());
    for (x, y) in a.iter().zip(&b) {
        let bits = |v: &[f64]| v.iter().map(|f| f.to_bits()).collect::<Vec<_>>();
        assert_eq!(bits(&x.x), bits(&y.x));
        assert_eq!(bits(&x.p), bits(&y.p));
        assert_eq!(bits(&x.internal_force), bits(&y.internal_force));
        assert!(y.rate.is_none());
    }
    // and the force–velocity factor changes the states once it is on
    let (_, mut s) = block(
        HillMuscle {
            max_velocity: Some(2.0),
            ..hill
        },
        None,
        Some(0.001),
    );
    let slow = run(&mut s, levels.clone(), Some(times.clone()));
    assert!(slow[2].rate.is_some() && slow[0].rate.is_none());
    // rising activation: the slowed fibre has not shortened as far yet
    assert!(end_stretch(&g, &slow[2]) > end_stretch(&g, &a[2]) + 1e-3);
}

#[test]
fn a_sequence_whose_times_do_not_increase_is_refused() {
    let (_, mut s) = block(muscle(), Some(-0.2), None);
    let levels = vec![
        Level {
            load: 0.0,
            activation: 1.0,
        },
        Level {
            load: 1.0,
            activation: 1.0,
        },
    ];
    let opts = opts();
    let mut seq = s
        .sequence(levels.clone(), None, &opts)
        .with_times(vec![0.0, 0.0]);
    assert!(seq.next().unwrap().is_ok());
    let e = seq.next().unwrap().unwrap_err().to_string();
    assert!(e.contains("positive time step"), "{e}");
    let mut seq = s.sequence(levels, None, &opts).with_times(vec![0.0]);
    seq.next();
    let e = seq.next().unwrap().unwrap_err().to_string();
    assert!(e.contains("2 levels but 1 times"), "{e}");
}
