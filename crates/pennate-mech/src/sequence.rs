//! Quasi-static sequences: the equilibrium states of a problem at a list of
//! levels (load fraction and activation, e.g. from an
//! [`crate::history::ActivationHistory`] at the solve times), each
//! warm-started from the one before.
//!
//! The first state is ramped from the reference configuration
//! ([`Solver::solve_to`], `load_steps` increments); every later one moves
//! linearly from the previous level ([`Solver::solve_next`], one increment,
//! halved on failure). Inertia is left out: each state is the static
//! equilibrium at its level. With the solve times given
//! ([`Sequence::with_times`]) a velocity-dependent active tension (Hill's
//! `max_velocity`) sees the backward-Euler fibre velocity between
//! consecutive states ([`Solver::solve_next_timed`]); the first state, ramped
//! from the reference configuration, is isometric (f_V = 1). Without times,
//! or for any other model, the states are those of the untimed sequence bit
//! for bit. Starting from a stored state (a restart) continues the series
//! with exactly the arithmetic of an unbroken run, so the states agree to the
//! last bit.
//!
//! ```no_run
//! # fn demo(mut solver: pennate_mech::Solver, levels: Vec<pennate_mech::Level>) -> Result<(), pennate_mech::MechError> {
//! let opts = pennate_mech::SolverOptions::default();
//! let mut seq = solver.sequence(levels, None, &opts);
//! while let Some(state) = seq.next() {
//!     let (k, sol) = state?;
//!     let volume = seq.solver().deformed_volume(&sol);
//!     println!("state {k}: activation {}, volume {volume} mm³", sol.level.activation);
//! }
//! # Ok(()) }
//! ```

use crate::error::MechError;
use crate::solver::{Level, Solution, Solver, SolverOptions};

/// An iterator over the states of a sequence: `(index, solution)`, stopping
/// after the first failure.
pub struct Sequence<'s> {
    solver: &'s mut Solver,
    levels: Vec<Level>,
    next: usize,
    last: Option<Solution>,
    options: SolverOptions,
    failed: bool,
    times: Option<Vec<f64>>,
}

impl Solver {
    /// The states at `levels`, in order. With `start = Some((k, state))` the
    /// sequence continues after state k (already solved, e.g. read back from
    /// a file) with state k + 1.
    pub fn sequence(
        &mut self,
        levels: Vec<Level>,
        start: Option<(usize, Solution)>,
        options: &SolverOptions,
    ) -> Sequence<'_> {
        let (next, last) = match start {
            Some((k, s)) => (k + 1, Some(s)),
            None => (0, None),
        };
        Sequence {
            solver: self,
            levels,
            next,
            last,
            options: options.clone(),
            failed: false,
            times: None,
        }
    }
}

impl Sequence<'_> {
    /// The solve time (s) of each level, for velocity-dependent tension: the
    /// time step of state k is `times[k] − times[k − 1]`. A sequence whose
    /// times are not one per level fails at its first timed state, naming
    /// the counts.
    pub fn with_times(mut self, times: Vec<f64>) -> Self {
        self.times = Some(times);
        self
    }

    /// The solver (between states: to post-process the last one).
    pub fn solver(&self) -> &Solver {
        self.solver
    }
}

impl Iterator for Sequence<'_> {
    type Item = Result<(usize, Solution), MechError>;

    fn next(&mut self) -> Option<Self::Item> {
        if self.failed || self.next >= self.levels.len() {
            return None;
        }
        let k = self.next;
        let target = self.levels[k];
        let solved = match (&self.last, &self.times) {
            (None, _) => self.solver.solve_to(target, &self.options),
            (Some(prev), None) => self.solver.solve_next(prev, target, &self.options),
            (Some(prev), Some(times)) if times.len() == self.levels.len() => {
                let dt = times[k] - times[k - 1];
                self.solver
                    .solve_next_timed(prev, target, dt, &self.options)
            }
            (Some(_), Some(times)) => Err(MechError::Setup(format!(
                "the sequence has {} levels but {} times",
                self.levels.len(),
                times.len()
            ))),
        };
        self.next += 1;
        match solved {
            Ok(sol) => {
                self.last = Some(sol.clone());
                Some(Ok((k, sol)))
            }
            Err(e) => {
                self.failed = true;
                Some(Err(e))
            }
        }
    }
}
