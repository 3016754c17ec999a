//! Quasi-static sequences under an activation history.
//!
//! - A twitch on a free fibre block: at every time the block is in the
//!   homogeneous uniaxial state of tests/active.rs, so with a neo-Hookean law
//!   and a λ-independent Hunter tension T = T_ref a(t) the fibre stretch is
//!   `λ(t) = (2c₁ / (2c₁ + T_ref a(t)))^(1/3)`; with the Hill model it is the
//!   root of `2c₁(1 − λ⁻³) + σ_max a(t) f_L(λ) = 0`.
//! - An isometric block (both ends clamped): the reference state is in
//!   equilibrium at every activation (uniform S = T e₁⊗e₁, p = 0, free
//!   lateral faces carry no traction), so the end reaction is T(t)·A exactly,
//!   with T = σ_max a(t) f_L(1).
//! - A restart from a stored state continues the series bit for bit.

mod common;
use common::{incompressibility_for, law, reaction};

use pennate_mech::history::{ActivationHistory, Signal, TimeSignal, Waveform};
use pennate_mech::{
    ActiveModel, ActiveTension, Constraint, FibreSource, HillMuscle, Level, NeoHookean, Problem,
    Solution, Solver, SolverOptions, Target,
};
use pennate_mesh::ValueLabel;
use pennate_mesh::generate::{BoxBasis, Generated, generate_box};

fn twitch() -> ActivationHistory {
    ActivationHistory {
        signal: Signal::Activation,
        activation: TimeSignal::Waveform(Waveform::Twitch {
            peak_time: 0.05,
            peak: 1.0,
        }),
        load: None,
    }
}

fn times(n: usize, end: f64) -> Vec<f64> {
    (0..=n).map(|k| end * k as f64 / n as f64).collect()
}

/// A 2 × 1 × 1 mm block, fibres along x; `clamp` lists the constraints as
/// (face, components).
fn block(
    basis: BoxBasis,
    act: ActiveModel,
    clamp: &[(&str, [bool; 3])],
    fibre: [f64; 3],
) -> (Generated, Solver) {
    let g = generate_box([2.0, 1.0, 1.0], [2, 1, 1], basis);
    let constraints = clamp
        .iter()
        .map(|(f, c)| Constraint {
            target: Target::Faces(g.mesh.group(f).unwrap().faces.clone()),
            displacement: c.map(|on| on.then_some(0.0)),
        })
        .collect();
    let problem = Problem {
        mesh: g.mesh.clone(),
        reference: g.coordinates.clone(),
        law: law(NeoHookean { c1: 0.01 }),
        fibres: FibreSource::Uniform {
            fibre,
            sheet: [0.0, 1.0, 0.0],
        },
        active: Some(act),
        incompressibility: incompressibility_for(basis),
        constraints,
        loads: vec![],
        quadrature: None,
        pressure_datum: None,
        volumetric_stabilisation: None,
    };
    let s = Solver::new(problem).unwrap();
    (g, s)
}

const SYMMETRY: [(&str, [bool; 3]); 3] = [
    ("x0", [true, false, false]),
    ("y0", [false, true, false]),
    ("z0", [false, false, true]),
];

fn run(s: &mut Solver, levels: Vec<Level>, start: Option<(usize, Solution)>) -> Vec<Solution> {
    let opts = SolverOptions {
        load_steps: 4,
        ..Default::default()
    };
    s.sequence(levels, start, &opts)
        .map(|r| r.unwrap().1)
        .collect()
}

fn end_stretch(g: &Generated, sol: &Solution) -> f64 {
    let n = g.mesh.group("x1").unwrap().nodes[0];
    sol.x[g.coordinates.dof(n, 0, ValueLabel::Value, 0).unwrap()] / 2.0
}

#[test]
fn a_twitch_on_a_free_fibre_block_follows_the_closed_form_history() {
    let c1 = 0.01;
    let hunter = ActiveModel::from(ActiveTension {
        t_ref: 0.03,
        ..ActiveTension::constant(0.03)
    });
    let hill = ActiveModel::from(HillMuscle {
        sigma_max: 0.03,
        optimal_stretch: 0.95,
        ..Default::default()
    });
    let ts = times(12, 0.25);
    for model in [hunter, hill] {
        let levels = twitch().levels(&model, &ts).unwrap();
        let (g, mut s) = block(
            BoxBasis::QuadraticLagrange,
            model,
            &SYMMETRY,
            [1.0, 0.0, 0.0],
        );
        let states = run(&mut s, levels.clone(), None);
        assert_eq!(states.len(), ts.len());
        for (k, sol) in states.iter().enumerate() {
            let a = levels[k].activation;
            let exact = match model {
                ActiveModel::Hunter(h) => (2.0 * c1 / (2.0 * c1 + h.t_ref * a)).cbrt(),
                ActiveModel::Hill(h) => {
                    let g = |l: f64| 2.0 * c1 * (1.0 - l.powi(-3)) + h.tension(l, a).0;
                    let (mut lo, mut hi) = (0.3, 1.0 + 1e-12);
                    for _ in 0..200 {
                        let m = 0.5 * (lo + hi);
                        if g(m) < 0.0 { lo = m } else { hi = m }
                    }
                    0.5 * (lo + hi)
                }
            };
            let l = end_stretch(&g, sol);
            assert!(
                (l - exact).abs() < 1e-9 * exact,
                "{} t = {}: λ {l} vs {exact}",
                model.name(),
                ts[k]
            );
            assert_eq!(sol.level, levels[k]);
        }
        // the twitch shortens the block, most where the activation peaks
        let l: Vec<f64> = states.iter().map(|s| end_stretch(&g, s)).collect();
        let shortest = (0..l.len()).min_by(|a, b| l[*a].total_cmp(&l[*b])).unwrap();
        let strongest = (0..l.len())
            .max_by(|a, b| levels[*a].activation.total_cmp(&levels[*b].activation))
            .unwrap();
        assert_eq!(shortest, strongest);
        assert!(l[shortest] < 0.8, "a real contraction: {}", l[shortest]);
        assert_eq!(l[0], 1.0);
    }
}

#[test]
fn an_isometric_block_pulls_on_its_ends_with_t_times_area() {
    let hill = HillMuscle {
        sigma_max: 0.25,
        optimal_stretch: 1.1,
        ..Default::default()
    };
    let history = ActivationHistory {
        signal: Signal::Activation,
        activation: TimeSignal::Waveform(Waveform::Tetanus {
            rise: 0.1,
            hold: 0.1,
            fall: 0.1,
            peak: 0.9,
        }),
        load: None,
    };
    let ts = times(9, 0.3);
    let levels = history.levels(&hill.into(), &ts).unwrap();
    let clamped = [("x0", [true; 3]), ("x1", [true; 3])];
    for basis in [BoxBasis::QuadraticLagrange, BoxBasis::CubicHermite] {
        let (g, mut s) = block(basis, hill.into(), &clamped, [1.0, 0.0, 0.0]);
        let states = run(&mut s, levels.clone(), None);
        for (k, sol) in states.iter().enumerate() {
            let t_a = hill.sigma_max * levels[k].activation * hill.force_length(1.0).0;
            let f = reaction(&g, sol, "x1", 0);
            let area = 1.0;
            assert!(
                (f - t_a * area).abs() <= 1e-12 * (1.0 + t_a),
                "{basis:?} t = {}: reaction {f} vs T·A {}",
                ts[k],
                t_a * area
            );
            assert!(reaction(&g, sol, "x1", 1).abs() < 1e-13);
        }
    }
}

#[test]
fn a_restart_from_a_stored_state_continues_the_series_bit_for_bit() {
    // a cantilever with oblique fibres: an inhomogeneous, bending contraction
    let hill = HillMuscle {
        sigma_max: 0.02,
        ..Default::default()
    };
    let ts = times(8, 0.2);
    let levels = twitch().levels(&hill.into(), &ts).unwrap();
    let fixed = [("x0", [true; 3])];
    let (_, mut s) = block(
        BoxBasis::QuadraticLagrange,
        hill.into(),
        &fixed,
        [1.0, 0.0, 0.4],
    );
    let full = run(&mut s, levels.clone(), None);
    let k = 3;
    // the state as a file stores it: its unknowns and level
    let stored = s
        .state_at(full[k].x.clone(), full[k].p.clone(), full[k].level)
        .unwrap();
    let (_, mut fresh) = block(
        BoxBasis::QuadraticLagrange,
        hill.into(),
        &fixed,
        [1.0, 0.0, 0.4],
    );
    let rest = run(&mut fresh, levels, Some((k, stored)));
    assert_eq!(rest.len(), full.len() - k - 1);
    for (j, sol) in rest.iter().enumerate() {
        let orig = &full[k + 1 + j];
        assert!(
            sol.x
                .iter()
                .zip(&orig.x)
                .all(|(a, b)| a.to_bits() == b.to_bits())
                && sol
                    .p
                    .iter()
                    .zip(&orig.p)
                    .all(|(a, b)| a.to_bits() == b.to_bits()),
            "state {} differs after the restart",
            k + 1 + j
        );
        assert_eq!(sol.history.len(), orig.history.len());
    }
    // and the contraction is not trivial: the tip moved
    let moved = full[2]
        .x
        .iter()
        .zip(s.reference().values())
        .fold(0.0f64, |m, (a, b)| m.max((a - b).abs()));
    assert!(moved > 1e-2, "tip moved {moved} mm");
}
