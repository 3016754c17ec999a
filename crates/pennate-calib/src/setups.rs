//! One solver set-up per mesh and boundary-condition layout (issue 17): the
//! positions of a calibration share the mesh, the fibres and usually the
//! clamps, so their element geometry, tangent pattern and symbolic LDLᵀ
//! analysis are built once ([`pennate_mech::SolverSetup`]) and every
//! position's solver is made on them; positions with another layout (a
//! prescribed stretch where the others carry a force) get a set-up of their
//! own. The numbers are those of separate solvers bit for bit: the shared
//! parts are built from the same inputs by the same deterministic code.

use pennate_mech::{MechError, Problem, Solver, SolverSetup};

use crate::objective::Position;

/// The set-ups made so far, in the order the positions were built.
#[derive(Clone, Default)]
pub struct Setups {
    setups: Vec<SolverSetup>,
}

impl Setups {
    /// No set-up yet.
    pub fn new() -> Setups {
        Setups::default()
    }

    /// A solver of `problem` on the first set-up it fits, or a new one whose
    /// set-up later problems may share (a solver whose set-up cannot be
    /// shared, one with contact pairs, is only returned).
    pub fn solver(&mut self, problem: Problem) -> Result<Solver, MechError> {
        if let Some(s) = self.setups.iter().find(|s| s.fits(&problem).is_ok()) {
            return Solver::with_setup(problem, s);
        }
        let solver = Solver::new(problem)?;
        if let Ok(s) = solver.setup() {
            self.setups.push(s);
        }
        Ok(solver)
    }

    /// The set-ups (one per mesh and boundary-condition layout).
    pub fn setups(&self) -> &[SolverSetup] {
        &self.setups
    }
}

/// The distinct set-ups the positions' solvers use, in position order
/// (for counts: each has had [`SolverSetup::symbolic_analyses`] analyses).
pub fn distinct_setups(positions: &[Position]) -> Vec<SolverSetup> {
    let mut out: Vec<SolverSetup> = Vec::new();
    for s in positions.iter().filter_map(|p| p.solver.setup().ok()) {
        if !out.iter().any(|o| o.same(&s)) {
            out.push(s);
        }
    }
    out
}
