//! The discretised problem: [`Solver::new`] turns a [`Problem`] into function
//! spaces, prescribed unknowns, the sparsity pattern and the sorted loads, once;
//! the solve itself is in [`crate::newton`] (Newton with a line search and load
//! stepping), the linear systems in [`crate::linear`] (LDLᵀ-preconditioned GMRES,
//! sparse LU fallback), post-processing in [`crate::post`].

use std::sync::{Arc, Mutex};
use std::time::Instant;

use pennate_mesh::{Field, Mesh};

use crate::active::ActiveModel;
use crate::assembly::global::{Assembled, Forms};
use crate::assembly::{CONSTRAINED, Constitutive, Pattern, PreviousState};
use crate::bc::{Prescribed, prescribed_dofs};
use crate::error::{GaussPointError, MechError, Rejection};
use crate::fibres::FibreSource;
use crate::law::{Law, ParameterError};
use crate::linear::{LinearSolver, LinearStrategy};
use crate::loads::ElementLoads;
use crate::problem::{Incompressibility, Problem};
use crate::setup::SolverSetup;
use crate::space::Spaces;

/// Newton and load-stepping controls.
#[derive(Clone, Debug)]
pub struct SolverOptions {
    /// Equal load increments to start with.
    pub load_steps: usize,
    /// Newton iterations allowed per increment.
    pub max_iterations: usize,
    /// Relative residual tolerance (force residual relative to the largest of the
    /// external forces and reactions; volume residual relative to the volume).
    pub tolerance: f64,
    /// Smallest load increment before giving up.
    pub min_step: f64,
    /// Halvings tried by the line search.
    pub line_search_steps: usize,
}

impl Default for SolverOptions {
    fn default() -> Self {
        SolverOptions {
            load_steps: 1,
            max_iterations: 25,
            tolerance: 1e-10,
            min_step: 1e-4,
            line_search_steps: 8,
        }
    }
}

/// One Newton iteration, for the convergence report.
#[derive(Clone, Debug, PartialEq)]
pub struct NewtonRecord {
    /// Load increment number (1-based, counting retries).
    pub increment: usize,
    /// Load parameter being solved for.
    pub load: f64,
    /// Iteration number within the increment (1-based).
    pub iteration: usize,
    /// Force residual norm (N) after the iteration.
    pub residual_force: f64,
    /// Volume residual norm (mm³) after the iteration.
    pub residual_volume: f64,
    /// Update norm (mm).
    pub update: f64,
    /// Accepted line-search factor.
    pub step_length: f64,
    /// Trial states the line search rejected before accepting this one, and
    /// why (pole reached, element inverted, non-finite values).
    pub rejected: Vec<Rejection>,
}

/// Where a state is solved: the fraction of the boundary loads and prescribed
/// displacements, and the activation factor of the active model (0 without one).
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Level {
    /// Load fraction (1 = the problem's loads and displacements in full).
    pub load: f64,
    /// Activation factor (Hunter Ca^h/(Ca^h + C50^h), Hill a), in [0, 1].
    pub activation: f64,
}

/// A progress callback, called after every Newton iteration.
pub type ProgressFn = Box<dyn FnMut(&NewtonRecord) + Send + Sync>;

/// The converged state.
#[derive(Clone, Debug)]
pub struct Solution {
    /// Current nodal parameters of the geometry (x = X + u).
    pub x: Vec<f64>,
    /// Pressure unknowns (MPa).
    pub p: Vec<f64>,
    /// Internal force at every displacement dof (N): reactions at constrained ones.
    pub internal_force: Vec<f64>,
    /// Every Newton iteration, in order.
    pub history: Vec<NewtonRecord>,
    /// Load increments that failed and were halved.
    pub cuts: usize,
    /// Why each of those increments failed, in order.
    pub cut_reasons: Vec<Rejection>,
    /// Wall time of the solve (s).
    pub seconds: f64,
    /// The load fraction and activation the state was solved at.
    pub level: Level,
    /// The previous state and time step of a timed state whose active
    /// tension depends on the fibre velocity ([`Solver::solve_next_timed`]);
    /// `None` for every other state.
    pub rate: Option<Arc<RateOrigin>>,
}

/// The state a timed state was solved from: the backward-Euler fibre
/// velocity at a point is `(λ − λ_prev)/Δt`, λ_prev evaluated from `x`.
#[derive(Clone, Debug, PartialEq)]
pub struct RateOrigin {
    /// Nodal parameters of the previous geometry.
    pub x: Vec<f64>,
    /// Time from the previous state (s, > 0).
    pub time_step: f64,
}

/// A discretised problem ready to solve repeatedly (the structures are reused when
/// the law or the initial guess changes).
pub struct Solver {
    pub(crate) mesh: Mesh,
    pub(crate) reference: Field,
    pub(crate) law: Arc<dyn Law>,
    /// Per-element laws ([`Solver::set_element_laws`]); `None`: every
    /// element uses `law`.
    pub(crate) element_laws: Option<ElementLaws>,
    pub(crate) active: Option<ActiveModel>,
    /// Element geometry, shared with the solvers of a [`SolverSetup`].
    pub(crate) spaces: Arc<Spaces>,
    pub(crate) prescribed: Vec<Prescribed>,
    /// Unknown numbering and tangent pattern, shared as `spaces` is.
    pub(crate) pattern: Arc<Pattern>,
    pub(crate) linear: LinearSolver,
    pub(crate) loads: ElementLoads,
    pub(crate) penalty: Option<f64>,
    /// Bulk modulus κ_s (MPa) of a volumetric penalty added beside the
    /// pressure unknowns ([`Solver::set_volumetric_stabilisation`]); 0 = none.
    pub(crate) stabilisation: f64,
    pub(crate) reference_volume: f64,
    pub(crate) length_scale: f64,
    pub(crate) pressure_datum: Option<f64>,
    pub(crate) progress: Option<ProgressFn>,
    /// Contact pairs ([`Solver::add_contact`]); empty by default.
    pub(crate) contact: crate::contact::ContactSet,
    /// The previous state while a timed state is being solved
    /// ([`Solver::solve_next_timed`]); `None` otherwise.
    pub(crate) rate: Option<Arc<RateOrigin>>,
    /// While a solve from the reference state runs: Newton's linear solves
    /// stop at their forcing term (`newton::forcing_term`) instead of 1e-12.
    pub(crate) inexact_newton: bool,
    /// Recycled CSC value buffers.
    buffers: Mutex<Vec<Vec<f64>>>,
    /// The fibres and quadrature the spaces were built from (kept to check
    /// a shared set-up against: [`Solver::setup`]).
    pub(crate) fibres: FibreSource,
    pub(crate) quadrature: Option<usize>,
}

impl Solver {
    /// Discretises `problem`: checks the law's parameters and the boundary
    /// conditions (no free rigid motion), builds the spaces, the pattern and
    /// the loads.
    pub fn new(problem: Problem) -> Result<Solver, MechError> {
        Solver::build(problem, None)
    }

    /// [`Solver::new`], on `shared`'s spaces, pattern and symbolic
    /// structure where given (its geometry checked by
    /// [`Solver::with_setup`]; the constrained unknowns here).
    pub(crate) fn build(
        problem: Problem,
        shared: Option<&SolverSetup>,
    ) -> Result<Solver, MechError> {
        let Problem {
            mesh,
            reference,
            law,
            fibres,
            active,
            incompressibility,
            constraints,
            loads,
            quadrature,
            pressure_datum,
            volumetric_stabilisation,
        } = problem;
        law.validate()?;
        if let Some(a) = &active {
            a.validate()?;
        }
        let t0 = Instant::now();
        let spaces = match shared {
            Some(s) => s.spaces.clone(),
            None => Arc::new(Spaces::new(
                &mesh,
                &reference,
                &fibres,
                incompressibility,
                quadrature,
            )?),
        };
        tracing::debug!(
            ms = t0.elapsed().as_secs_f64() * 1e3,
            shared = shared.is_some(),
            "spaces built"
        );
        let prescribed = prescribed_dofs(&mesh, &reference, &constraints)?;
        let constrained =
            constrained_unknowns(&mesh, &reference, &spaces, &prescribed, pressure_datum)?;
        let (pattern, mut linear) = match shared {
            Some(s) => shared_pattern(s, &constrained)?,
            None => own_pattern(&spaces, &constrained)?,
        };
        if linear.ordering().uses_nested_dissection(pattern.n_free) {
            // nested dissection cuts by the unknowns' positions (linear/ordering.rs)
            let at = crate::assembly::global::parameter_positions(&reference, mesh.node_count());
            let x = pattern.unknown_positions(&spaces.elements, &at);
            linear.set_positions(Some(Arc::new(x)));
        }
        tracing::debug!(
            nonzeros = pattern.nnz(),
            ms = t0.elapsed().as_secs_f64() * 1e3,
            shared = shared.is_some(),
            "pattern built"
        );
        let loads = ElementLoads::new(&reference, &spaces, &loads)?;
        let reference_volume: f64 = spaces
            .elements
            .iter()
            .flat_map(|e| e.gauss.iter().map(|g| g.weight))
            .sum();
        let penalty = match incompressibility {
            Incompressibility::Penalty { bulk_modulus } => Some(bulk_modulus),
            _ => None,
        };
        Ok(Solver {
            mesh,
            reference,
            law,
            element_laws: None,
            active,
            spaces,
            prescribed,
            linear,
            pattern,
            loads,
            penalty,
            stabilisation: volumetric_stabilisation.unwrap_or(0.0),
            reference_volume,
            length_scale: reference_volume.cbrt(),
            pressure_datum,
            progress: None,
            contact: Default::default(),
            rate: None,
            inexact_newton: false,
            buffers: Mutex::new(Vec::new()),
            fibres,
            quadrature,
        })
    }

    /// The mesh.
    pub fn mesh(&self) -> &Mesh {
        &self.mesh
    }

    /// The reference geometry (mm).
    pub fn reference(&self) -> &Field {
        &self.reference
    }

    /// The strain-energy law.
    pub fn law(&self) -> &dyn Law {
        self.law.as_ref()
    }

    /// Replaces the law (a calibration's trial parameters), after checking its
    /// parameters ([`Law::validate`]); the discretisation is kept. Per-element
    /// laws set before ([`Solver::set_element_laws`]) are dropped: every
    /// element then uses `law`.
    pub fn set_law(&mut self, law: Arc<dyn Law>) -> Result<(), ParameterError> {
        law.validate()?;
        self.law = law;
        self.element_laws = None;
        Ok(())
    }

    /// Gives each element its own law (several bodies of different
    /// materials, e.g. a stiff bone beside a soft muscle): element `e` uses
    /// `laws[law_of_element[e]]`. Every law is checked ([`Law::validate`]);
    /// `law_of_element` needs one index below `laws.len()` per element. The
    /// problem's law ([`Solver::law`]) stays what result files report as the
    /// default. Without this call every element uses the problem's law, by
    /// the same code path as before (bit for bit).
    pub fn set_element_laws(
        &mut self,
        laws: Vec<Arc<dyn Law>>,
        law_of_element: Vec<usize>,
    ) -> Result<(), MechError> {
        for law in &laws {
            law.validate()?;
        }
        let n = self.spaces.elements.len();
        if law_of_element.len() != n {
            return Err(MechError::Setup(format!(
                "per-element laws: {} law indices for {n} elements",
                law_of_element.len()
            )));
        }
        if let Some((e, &i)) = (law_of_element.iter().enumerate()).find(|(_, i)| **i >= laws.len())
        {
            return Err(MechError::Setup(format!(
                "per-element laws: element {} has law index {i}, but only {} laws are given",
                self.mesh.element(e).id,
                laws.len()
            )));
        }
        self.element_laws = Some(ElementLaws {
            laws,
            law_of_element,
        });
        Ok(())
    }

    /// The law of element `e` (index into the mesh's elements).
    pub fn element_law(&self, e: usize) -> &dyn Law {
        match &self.element_laws {
            Some(el) => el.laws[el.law_of_element[e]].as_ref(),
            None => self.law.as_ref(),
        }
    }

    /// The active tension model, if any.
    pub fn active(&self) -> Option<&ActiveModel> {
        self.active.as_ref()
    }

    /// Replaces the active model's parameters (a calibration's trial values),
    /// after checking them ([`ActiveModel::validate`]); the discretisation is
    /// kept. A problem without an active model cannot be given one here.
    pub fn set_active(&mut self, active: ActiveModel) -> Result<(), ParameterError> {
        active.validate()?;
        if self.active.is_none() {
            return Err(ParameterError::new(
                active.name(),
                "model",
                f64::NAN,
                "the problem has no active model to replace",
            ));
        }
        self.active = Some(active);
        Ok(())
    }

    /// The level of a static ramp at load fraction `load`: the loads at
    /// `load`, the activation the model reaches there
    /// ([`ActiveModel::static_activation`]).
    pub fn ramp_level(&self, load: f64) -> Level {
        Level {
            load,
            activation: self
                .active
                .as_ref()
                .map_or(0.0, |a| a.static_activation(load)),
        }
    }

    /// The function spaces and their Gauss-point data.
    pub fn spaces(&self) -> &Spaces {
        &self.spaces
    }

    /// Free unknowns of the linear systems.
    pub fn unknowns(&self) -> usize {
        self.pattern.n_free
    }

    /// Calls `f` after every Newton iteration (progress display).
    pub fn set_progress(&mut self, f: ProgressFn) {
        self.progress = Some(f);
    }

    /// Adds a volumetric penalty `κ_s (J − 1)²/2` per unit reference volume
    /// beside the pressure of the mixed form (an experiment for the Land
    /// ellipsoid's four-layer apex, docs/notes/active.md): the stress's
    /// pressure becomes `p − κ_s (J − 1)` pointwise, so J is held at Gauss
    /// points the continuous pressure alone constrains weakly; the discrete
    /// solution changes by O(h) terms, the continuous problem not at all
    /// (J = 1 there). 0 (the default) is the plain mixed form, bit for bit.
    /// Ignored in the penalty form.
    pub fn set_volumetric_stabilisation(&mut self, bulk_modulus: f64) {
        self.stabilisation = bulk_modulus;
    }

    /// Chooses the linear solver strategy (default: LDLᵀ + GMRES with LU fallback).
    pub fn set_linear_strategy(&mut self, s: LinearStrategy) {
        self.linear.strategy = s;
    }

    /// The direct path's fill-reducing ordering ([`crate::linear::Ordering`];
    /// default `Auto`: AMD for small tangents, nested dissection for large
    /// ones). Set it before the first solve; contact pairs that rebuild the
    /// linear solver keep it.
    pub fn set_linear_ordering(&mut self, ordering: crate::linear::Ordering) {
        self.linear.set_ordering(ordering);
        if ordering.uses_nested_dissection(self.pattern.n_free) && self.linear.positions().is_none()
        {
            let at = crate::assembly::global::parameter_positions(
                &self.reference,
                self.mesh.node_count(),
            );
            let x = self.pattern.unknown_positions(&self.spaces.elements, &at);
            self.linear.set_positions(Some(Arc::new(x)));
        }
    }

    /// Solves the Newton systems with FGMRES and a block preconditioner
    /// (smoothed-aggregation AMG for the displacements, a Schur diagonal for
    /// the pressures: [`crate::linear::iterative`]) with `options`; `None`
    /// (the default) keeps the direct LDLᵀ path. Contact pairs added later
    /// rebuild the linear solver, which then takes the direct path.
    pub fn set_iterative_linear_solver(
        &mut self,
        options: Option<crate::linear::iterative::IterativeOptions>,
    ) {
        use crate::linear::iterative::{DofGeometry, IterativeSolver};
        let solver = options.map(|o| {
            let geometry = DofGeometry::new(
                &self.spaces.elements,
                &self.pattern.free,
                self.pattern.n_free,
                self.reference.values(),
            );
            IterativeSolver::new(o, geometry)
        });
        self.linear.set_iterative(solver);
    }

    /// Stored entries of the free–free tangent.
    pub fn nonzeros(&self) -> usize {
        self.pattern.nnz()
    }

    /// Limits the memory of the tangent's factorisation to `bytes` (e.g. what
    /// the machine has available): a solve whose factor would need more is
    /// refused after the symbolic analysis, before the numeric factorisation,
    /// saying how much it needed (issue 16 §3).
    pub fn set_memory_budget(&mut self, bytes: Option<u64>) {
        self.linear.set_memory_budget(bytes);
    }

    /// Reference volume (mm³) by quadrature.
    pub fn reference_volume(&self) -> f64 {
        self.reference_volume
    }

    /// Prescribed values of the constrained unknowns at `load`.
    pub(crate) fn prescribed_values(&self, load: f64) -> Vec<(usize, f64)> {
        self.prescribed
            .iter()
            .map(|p| {
                (
                    p.dof,
                    self.reference.values()[p.dof] + load * p.displacement,
                )
            })
            .collect()
    }

    /// The law and active tension at `level`.
    pub(crate) fn constitutive(&self, level: Level) -> Constitutive<'_> {
        Constitutive {
            law: self.law.as_ref(),
            active: self.active.as_ref().map(|a| (a, level.activation)),
            penalty: self.penalty,
            stabilisation: self.stabilisation,
            rate: self.rate.as_deref().map(|r| PreviousState {
                x: &r.x,
                time_step: r.time_step,
            }),
        }
    }

    /// Assembles the residual (and tangent) at (x, p) and `level`; see
    /// [`Forms::assemble`].
    pub(crate) fn assemble(
        &self,
        x: &[f64],
        p: &[f64],
        level: Level,
        tangent: bool,
        external: bool,
        increment: Option<&[f64]>,
    ) -> Result<Assembled, GaussPointError> {
        let t0 = Instant::now();
        let forms = Forms {
            mesh: &self.mesh,
            spaces: &self.spaces,
            pattern: &self.pattern,
            loads: &self.loads,
            contact: &self.contact,
            constitutive: self.constitutive(level),
            element_laws: self.element_laws.as_ref(),
            load: level.load,
        };
        // reuse a recycled buffer: allocating (and page-faulting) tens of MB
        // per assembly cost a third of the run time on large meshes
        let buffer = if tangent {
            self.buffers
                .lock()
                .map(|mut b| b.pop())
                .ok()
                .flatten()
                .unwrap_or_default()
        } else {
            Vec::new()
        };
        let r = forms.assemble(x, p, tangent, external, increment, buffer);
        tracing::debug!(tangent, ms = t0.elapsed().as_secs_f64() * 1e3, "assembled");
        r
    }

    /// Returns an assembled system's value buffer for reuse.
    pub(crate) fn recycle(&self, a: Assembled) {
        if !a.values.is_empty()
            && let Ok(mut b) = self.buffers.lock()
            && b.len() < 3
        {
            b.push(a.values);
        }
    }

    /// Norm of the external load vector at `load` (N).
    pub(crate) fn external_force_norm(&self, x: &[f64], load: f64) -> f64 {
        self.loads.external_force_norm(&self.spaces, x, load)
    }
}

/// A pattern and linear solver of their own for `spaces` and `constrained`
/// (the solver shares the pattern's indices).
fn own_pattern(
    spaces: &Spaces,
    constrained: &[usize],
) -> Result<(Arc<Pattern>, LinearSolver), MechError> {
    let pattern = Pattern::new(&spaces.elements, spaces.n_u, spaces.n_p, constrained)?;
    let linear = LinearSolver::with_shared_pattern(
        pattern.symbolic.clone(),
        pressure_flags(&pattern, spaces.n_u),
        LinearStrategy::LdltGmres,
    );
    Ok((Arc::new(pattern), linear))
}

/// `setup`'s pattern and a linear solver on its symbolic structure, when
/// `constrained` are the unknowns its pattern leaves out.
fn shared_pattern(
    setup: &SolverSetup,
    constrained: &[usize],
) -> Result<(Arc<Pattern>, LinearSolver), MechError> {
    let pattern = setup.pattern.clone();
    if !crate::setup::leaves_out(&pattern, constrained) {
        return Err(crate::setup::refused(
            "other constrained unknowns (a different boundary-condition layout needs its own set-up)",
        ));
    }
    let mut linear = LinearSolver::with_shared_pattern(
        pattern.symbolic.clone(),
        pressure_flags(&pattern, setup.spaces.n_u),
        LinearStrategy::LdltGmres,
    );
    linear.set_structure(setup.structure.clone());
    Ok((pattern, linear))
}

/// Per-element laws: element `e` uses `laws[law_of_element[e]]`.
pub(crate) struct ElementLaws {
    pub laws: Vec<Arc<dyn Law>>,
    pub law_of_element: Vec<usize>,
}

/// The constrained unknowns: prescribed displacement parameters and, with a
/// pressure datum, the first pressure. Refuses boundary conditions that leave a
/// rigid motion free (the static problem would be singular).
pub(crate) fn constrained_unknowns(
    mesh: &Mesh,
    reference: &Field,
    spaces: &Spaces,
    prescribed: &[Prescribed],
    pressure_datum: Option<f64>,
) -> Result<Vec<usize>, MechError> {
    let mut constrained: Vec<usize> = prescribed.iter().map(|p| p.dof).collect();
    let free_modes = crate::bc::free_rigid_motions(mesh, reference, &constrained);
    if !free_modes.is_empty() {
        return Err(MechError::Setup(format!(
            "the boundary conditions leave rigid-body motions free ({}): fix more displacement components",
            free_modes.join(", ")
        )));
    }
    if pressure_datum.is_some() {
        if spaces.n_p == 0 {
            return Err(MechError::Setup(
                "a pressure datum needs a mixed (pressure) formulation".into(),
            ));
        }
        constrained.push(spaces.n_u);
    }
    Ok(constrained)
}

/// For each free unknown, whether it is a pressure (the LDLᵀ's pivot signs).
pub(crate) fn pressure_flags(pattern: &Pattern, n_u: usize) -> Vec<bool> {
    let mut is_pressure = vec![false; pattern.n_free];
    for (u, &f) in pattern.free.iter().enumerate() {
        if f != CONSTRAINED {
            is_pressure[f] = u >= n_u;
        }
    }
    is_pressure
}
