//! Diagnostics for tests and solver experiments: the assembled tangent at the
//! reference state, and its finite-difference check at any state.

use faer::sparse::SymbolicSparseColMat;

use crate::assembly::CONSTRAINED;
use crate::solver::{Solver, pressure_flags};

impl Solver {
    /// The free–free tangent at the reference state (load 1), for solver
    /// experiments and diagnostics: (pattern, values, unknown is pressure).
    /// The pattern is a usize copy of the solver's u32 one.
    pub fn reference_tangent(&self) -> (SymbolicSparseColMat<usize>, Vec<f64>, Vec<bool>) {
        let x = self.reference.values().to_vec();
        let p = vec![0.0; self.spaces.n_p];
        let a = self
            .assemble(&x, &p, self.ramp_level(1.0), true, true, None)
            .expect("admissible reference");
        let is_p = pressure_flags(&self.pattern, self.spaces.n_u);
        let s = &self.pattern.symbolic;
        let widen = |v: &[crate::linear::FactorIndex]| v.iter().map(|&k| k as usize).collect();
        let pattern = SymbolicSparseColMat::new_checked(
            s.nrows(),
            s.ncols(),
            widen(s.col_ptr()),
            None,
            widen(s.row_idx()),
        );
        (pattern, a.values, is_p)
    }

    /// Finite-difference check of the assembled tangent at state (x, p, load):
    /// the largest |K_fd − K| over the free columns given, relative to the largest
    /// |K| entry of those columns (central differences of step `h`).
    pub fn tangent_error(&self, x: &[f64], p: &[f64], load: f64, columns: &[usize], h: f64) -> f64 {
        let a = self
            .assemble(x, p, self.ramp_level(load), true, true, None)
            .expect("admissible state");
        let mut worst: f64 = 0.0;
        let mut scale: f64 = 0.0;
        for &col in columns {
            let fd = self.fd_column(x, p, load, col, h);
            let mut k = vec![0.0; self.pattern.n_free];
            for q in self.pattern.column_range(col) {
                k[self.pattern.row_of(q)] = a.values[q];
            }
            for i in 0..k.len() {
                worst = worst.max((fd[i] - k[i]).abs());
                scale = scale.max(k[i].abs());
            }
        }
        worst / scale.max(1e-300)
    }

    /// [`Solver::tangent_error`] for a timed state whose previous state had
    /// the geometry `previous_x`, `time_step` (s) before: a velocity-dependent
    /// active tension sees the backward-Euler fibre velocity, as in
    /// [`Solver::solve_next_timed`].
    #[allow(clippy::too_many_arguments)]
    pub fn tangent_error_timed(
        &mut self,
        previous_x: Vec<f64>,
        time_step: f64,
        x: &[f64],
        p: &[f64],
        load: f64,
        columns: &[usize],
        h: f64,
    ) -> f64 {
        self.rate = Some(std::sync::Arc::new(crate::solver::RateOrigin {
            x: previous_x,
            time_step,
        }));
        let err = self.tangent_error(x, p, load, columns, h);
        self.rate = None;
        err
    }

    /// Central-difference derivative of the free residual with respect to the
    /// unknown of free column `col`.
    fn fd_column(&self, x: &[f64], p: &[f64], load: f64, col: usize, h: f64) -> Vec<f64> {
        let n_u = self.spaces.n_u;
        let u = self.pattern.free.iter().position(|&f| f == col).unwrap();
        let perturb = |sign: f64| {
            let (mut xx, mut pp) = (x.to_vec(), p.to_vec());
            if u < n_u {
                xx[u] += sign * h;
            } else {
                pp[u - n_u] += sign * h;
            }
            self.assemble(&xx, &pp, self.ramp_level(load), false, true, None)
                .expect("admissible")
                .residual
        };
        let (rp, rm) = (perturb(1.0), perturb(-1.0));
        let mut fd = vec![0.0; self.pattern.n_free];
        for (uu, &f) in self.pattern.free.iter().enumerate() {
            if f != CONSTRAINED {
                fd[f] = (rp[uu] - rm[uu]) / (2.0 * h);
            }
        }
        fd
    }
}
