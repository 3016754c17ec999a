//! A law defined outside the crate, as a user would write one: only W(E) and
//! its parameters; the derivatives come from automatic differentiation. A
//! uniaxial stretch of a block made of it matches the law's closed form.
//!
//! The law is Yeoh's two-term form `W = c1 (I1 − 3) + c2 (I1 − 3)²` with
//! `I1 − 3 = 2 tr E`. For F = diag(λ, λ^-½, λ^-½) with free sides the nominal
//! stress is `P11 = 2 (λ − λ⁻²) (c1 + 2 c2 (I1 − 3))`, `I1 = λ² + 2/λ`
//! (Yeoh 1993, Rubber Chem. Technol. 66:754).

mod common;

use common::*;
use pennate_mech::law::{DualNum, ParameterError, derivatives_by_ad};
use pennate_mech::{Law, ParameterId, StrainEnergy};
use pennate_mesh::generate::BoxBasis;

#[derive(Clone, Debug)]
struct Yeoh {
    c1: f64,
    c2: f64,
}

impl StrainEnergy for Yeoh {
    fn energy<D: DualNum<Primitive = f64> + Copy>(&self, e: &[D; 6]) -> D {
        let i1m3 = (e[0] + e[1] + e[2]) * 2.0;
        i1m3 * self.c1 + i1m3 * i1m3 * self.c2
    }
}

impl Law for Yeoh {
    fn name(&self) -> &str {
        "yeoh"
    }
    fn parameter_names(&self) -> &[&'static str] {
        &["c1", "c2"]
    }
    fn parameter(&self, id: ParameterId) -> f64 {
        [self.c1, self.c2][id.index()]
    }
    fn set_parameter(&mut self, id: ParameterId, value: f64) {
        *[&mut self.c1, &mut self.c2][id.index()] = value;
    }
    fn validate(&self) -> Result<(), ParameterError> {
        if !(self.c1 > 0.0) {
            return Err(ParameterError::new(
                "yeoh",
                "c1",
                self.c1,
                "must be positive",
            ));
        }
        Ok(())
    }
}

fn closed_form(c1: f64, c2: f64, lambda: f64) -> f64 {
    let i1m3 = lambda * lambda + 2.0 / lambda - 3.0;
    2.0 * (lambda - 1.0 / (lambda * lambda)) * (c1 + 2.0 * c2 * i1m3)
}

#[test]
fn a_user_law_solves_uniaxial_stretch_to_its_closed_form() {
    let (c1, c2) = (0.01, 0.02);
    let size = [2.0, 1.0, 1.5];
    for lambda in [1.2, 0.85] {
        let (g, problem) = uniaxial_problem(
            BoxBasis::QuadraticLagrange,
            [1, 1, 1],
            size,
            law(Yeoh { c1, c2 }),
            lambda,
        );
        let (solver, sol) = solve(problem, 2);
        assert_eq!(solver.law().name(), "yeoh");
        let nominal = reaction(&g, &sol, "x1", 0) / (size[1] * size[2]);
        let exact = closed_form(c1, c2, lambda);
        let rel = ((nominal - exact) / exact).abs();
        assert!(
            rel < 1e-8,
            "λ = {lambda}: P11 {nominal:.10e} vs {exact:.10e}"
        );
    }
}

#[test]
fn a_user_law_has_parameters_by_name_and_its_rules_are_enforced() {
    let mut y = Yeoh { c1: 0.01, c2: 0.0 };
    let id = y.parameter_id("c2").unwrap();
    y.set_parameter(id, 0.3);
    assert_eq!(y.parameter_by_name("c2"), Some(0.3));
    assert_eq!(y.parameters(), vec![("c1", 0.01), ("c2", 0.3)]);
    // the default derivatives are the automatic ones
    let e = [0.1, -0.04, -0.05, 0.01, 0.0, 0.02];
    assert_eq!(y.derivatives(&e).unwrap(), derivatives_by_ad(&y, &e));
    // Solver::new calls validate
    y.set_parameter_by_name("c1", -1.0);
    let (_, problem) = uniaxial_problem(BoxBasis::LinearLagrange, [1, 1, 1], [1.0; 3], law(y), 1.1);
    let msg = pennate_mech::Solver::new(problem)
        .err()
        .unwrap()
        .to_string();
    assert!(msg.contains("`c1`") && msg.contains("positive"), "{msg}");
}

#[test]
fn per_element_laws_are_checked_and_looked_up() {
    let (_, problem) = uniaxial_problem(
        BoxBasis::LinearLagrange,
        [2, 1, 1],
        [2.0, 1.0, 1.0],
        law(Yeoh { c1: 0.01, c2: 0.0 }),
        1.1,
    );
    let mut s = pennate_mech::Solver::new(problem).unwrap();
    let soft: std::sync::Arc<dyn Law> = law(Yeoh { c1: 0.01, c2: 0.0 });
    let stiff: std::sync::Arc<dyn Law> = law(Yeoh { c1: 1.0, c2: 0.5 });
    let e = s
        .set_element_laws(vec![soft.clone()], vec![0])
        .unwrap_err()
        .to_string();
    assert!(e.contains("1 law indices for 2 elements"), "{e}");
    let e = s
        .set_element_laws(vec![soft.clone()], vec![0, 1])
        .unwrap_err()
        .to_string();
    assert!(
        e.contains("element 2 has law index 1, but only 1 laws are given"),
        "{e}"
    );
    let bad: std::sync::Arc<dyn Law> = law(Yeoh { c1: -1.0, c2: 0.0 });
    let e = s
        .set_element_laws(vec![soft.clone(), bad], vec![0, 1])
        .unwrap_err()
        .to_string();
    assert!(e.contains("c1") && e.contains("must be positive"), "{e}");
    s.set_element_laws(vec![soft, stiff], vec![0, 1]).unwrap();
    assert_eq!(s.element_law(1).parameter(ParameterId::new(1)), 0.5);
    assert_eq!(s.element_law(0).parameter(ParameterId::new(0)), 0.01);
    // set_law goes back to one law for every element
    s.set_law(law(Yeoh { c1: 0.3, c2: 0.0 })).unwrap();
    assert_eq!(s.element_law(1).parameter(ParameterId::new(0)), 0.3);
}
