//! The solver's side of contact: adding pairs (with their checks), the Uzawa
//! loop around a load increment, and the contact summary of a solution.

use std::collections::HashSet;

use pennate_mesh::faces::external_faces;

use pennate_mesh::FaceRef;

use super::coupled::CoupledForms;
use super::relax::Aitken;
use super::{BodyPair, ContactMethod, ContactPair, ContactRelaxation, ContactReport, MeshSurface};
use crate::assembly::{CONSTRAINED, Pattern};
use crate::error::{MechError, Rejection};
use crate::linear::LinearSolver;
use crate::newton::{Attempt, Pass, at_path_end};
use crate::solver::{Level, Solution, Solver, SolverOptions, pressure_flags};

/// A pair's penalty (MPa/mm) and tolerance (mm): finite and > 0; quadrature ≥ 1.
fn check_scalars(penalty: f64, tolerance: f64, quadrature: Option<usize>) -> Result<(), String> {
    if !(penalty.is_finite() && penalty > 0.0) {
        return Err(format!(
            "penalty = {penalty} must be finite and > 0 (MPa/mm)"
        ));
    }
    if !(tolerance.is_finite() && tolerance > 0.0) {
        return Err(format!(
            "tolerance = {tolerance} must be finite and > 0 (mm)"
        ));
    }
    if quadrature == Some(0) {
        return Err("quadrature must be ≥ 1 point per direction".into());
    }
    Ok(())
}

/// Relative residual at which Newton stops between two Uzawa updates
/// ([`Solver::contact_increment`]). The next update moves the multipliers by
/// ε g, which shifts the equilibrium by far more than a state this close to
/// it is off, so the last quadratic iterations of a pass before an update
/// are wasted (inexact Uzawa: the inner solves need only be accurate
/// relative to the outer step, the inexact method of multipliers of
/// Rockafellar 1976, "Augmented Lagrangians and applications of the
/// proximal point algorithm in convex programming", Math. Oper. Res. 1,
/// 97–116). What the reported result meets
/// does not depend on this value: at the end of the path a pass after which
/// the gaps are within tolerance is followed by one at the full tolerance,
/// whose gaps are checked again, and past half the updates allowed every
/// pass is a full one (so a loop that a loose pass would mislead falls back
/// to the exact one). 1e-2 (was 1e-4, fifth session): a pass after an update
/// starts at 1e-5 … 1e-3 relative on the muscle-on-bone spindles and takes
/// one Newton iteration either way; what the looser value saves is the
/// contact-onset pass's last quadratic iteration(s), whose multipliers are
/// those of the previous load and move by ε g with g ≈ 0.07 mm there
/// (`benches/contact/spindle_contracted_on_bone.toml`: 18 → 14 iterations
/// with the intermediate steps' full pass dropped; docs/notes/contact.md,
/// ninth session).
pub(crate) const UZAWA_PASS_TOLERANCE: f64 = 1e-2;

impl Solver {
    /// Adds a frictionless contact pair. Refused, naming the pair and the key:
    /// a non-finite or non-positive penalty or tolerance, a surface with
    /// non-finite parameters ([`super::RigidSurface::validate`]), no slave
    /// faces, a face that is not on the mesh's boundary, or a reference state
    /// that already overlaps the surface by more than the tolerance.
    pub fn add_contact(&mut self, pair: ContactPair) -> Result<(), MechError> {
        let name = pair.name.clone();
        let refuse = |why: String| MechError::Setup(format!("contact pair '{name}': {why}"));
        check_scalars(pair.penalty, pair.tolerance, pair.quadrature).map_err(refuse)?;
        if !pair.motion.iter().all(|v| v.is_finite()) {
            return Err(refuse(format!("motion {:?} is not finite", pair.motion)));
        }
        pair.surface.validate().map_err(refuse)?;
        if pair.faces.is_empty() {
            return Err(refuse("the slave face group has no faces".into()));
        }
        let boundary: HashSet<_> = external_faces(&self.mesh, &self.reference)
            .into_iter()
            .collect();
        if let Some(f) = pair.faces.iter().find(|f| !boundary.contains(f)) {
            if f.element >= self.mesh.element_count() {
                return Err(refuse(format!(
                    "slave face names element index {}; the mesh has {} elements",
                    f.element,
                    self.mesh.element_count()
                )));
            }
            return Err(refuse(format!(
                "the slave face ξ{} = {} of element {} is not on the boundary of the mesh",
                f.axis() + 1,
                f.side(),
                self.mesh.element(f.element).id
            )));
        }
        let tolerance = pair.tolerance;
        let mut trial = self.contact.clone();
        trial.push(&self.reference, &self.spaces, pair)?;
        let overlaps = trial.overlaps(&self.spaces, self.reference.values());
        if let Some(&(depth, at)) = overlaps.last()
            && depth > tolerance
        {
            return Err(refuse(format!(
                "the body overlaps the {} by {depth:.4e} mm at ({:.4}, {:.4}, {:.4}) mm in the \
                 reference state (tolerance {tolerance:e} mm): move the surface clear of the body",
                trial.specs().last().map_or("surface", |p| p.surface.kind()),
                at[0],
                at[1],
                at[2]
            )));
        }
        self.contact = trial;
        Ok(())
    }

    /// How the augmented Lagrangian's multiplier updates are relaxed
    /// (default [`ContactRelaxation::Aitken`]). The solution meets the same
    /// gap and residual tolerances either way; its digits below them differ.
    pub fn set_contact_relaxation(&mut self, relaxation: ContactRelaxation) {
        self.contact.relaxation = relaxation;
    }

    /// The relaxation each pair's multiplier updates use, in
    /// [`Solver::contact_report`]'s order (rigid-master pairs, then pairs
    /// between bodies): `None` for a penalty pair (it has no updates), the
    /// solver's setting for an augmented-Lagrangian pair with a rigid master,
    /// and the plain update for one between bodies, which is never relaxed
    /// ([`Self::relax_rigid_pairs`]).
    pub fn contact_relaxations(&self) -> Vec<Option<ContactRelaxation>> {
        let augmented = |m: ContactMethod| matches!(m, ContactMethod::AugmentedLagrangian { .. });
        let rigid = self.contact.specs().map(|p| p.method);
        let bodies = self.contact.coupled.iter().map(|p| p.spec.method);
        (rigid.map(|m| augmented(m).then_some(self.contact.relaxation)))
            .chain(bodies.map(|m| augmented(m).then_some(ContactRelaxation::Plain)))
            .collect()
    }

    /// The contact pairs, in the order they were added.
    pub fn contact_pairs(&self) -> Vec<&ContactPair> {
        self.contact.specs().collect()
    }

    /// The pairs between bodies ([`Solver::add_body_contact`]), in order;
    /// [`Solver::contact_report`] lists them after the rigid pairs.
    pub fn body_contact_pairs(&self) -> Vec<&BodyPair> {
        self.contact.coupled.iter().map(|p| &p.spec).collect()
    }

    /// Whether any contact pair, rigid or between bodies, was added.
    pub fn has_contact(&self) -> bool {
        !(self.contact.is_empty() && self.contact.coupled.is_empty())
    }

    /// Each pair's contact at `solution` (force, penetration, area, and every
    /// slave Gauss point's gap and pressure).
    pub fn contact_report(&self, solution: &Solution) -> Vec<ContactReport> {
        let mut reports = self
            .contact
            .report(&self.spaces, &solution.x, solution.level.load);
        for pair in &self.contact.coupled {
            reports.push(pair.report(&self.spaces, &solution.x));
        }
        reports
    }

    /// Adds a frictionless contact pair between two deformable bodies of the
    /// mesh ([`BodyPair`]); the sparsity pattern is rebuilt with the pair's
    /// couplings. Refused, naming the pair, the bodies and the key: a
    /// penalty or tolerance as for [`Solver::add_contact`], an empty slave or
    /// master face group, a face not on the mesh's boundary, slave and master
    /// faces on the same element, or bodies overlapping in the reference
    /// state beyond the tolerance. The linear solver is rebuilt too, so a
    /// memory budget ([`Solver::set_memory_budget`]) is set after the pairs.
    pub fn add_body_contact(&mut self, pair: BodyPair) -> Result<(), MechError> {
        let name = pair.name.clone();
        let refuse = |why: String| MechError::Setup(format!("contact pair '{name}': {why}"));
        check_scalars(pair.penalty, pair.tolerance, pair.quadrature).map_err(&refuse)?;
        if pair.slave.is_empty() {
            return Err(refuse(format!(
                "the slave face group of body '{}' has no faces",
                pair.slave_body
            )));
        }
        let master_elements: HashSet<usize> = pair.master.iter().map(|f| f.element).collect();
        if pair
            .slave
            .iter()
            .any(|f| master_elements.contains(&f.element))
        {
            return Err(refuse(format!(
                "slave faces (body '{}') and master faces (body '{}') share an element: \
                 a body pair needs two bodies",
                pair.slave_body, pair.master_body
            )));
        }
        self.check_boundary(&pair.slave, "slave", &pair.slave_body)
            .map_err(&refuse)?;
        let surface = MeshSurface::new(&self.mesh, &self.reference, &pair.master)
            .map_err(|e| refuse(format!("master body '{}': {e}", pair.master_body)))?;
        let orientation = surface.orientation().to_vec();
        let forms = CoupledForms::new(&self.reference, &self.spaces, pair, orientation)?;
        let (depth, at) = forms.overlap(&self.spaces, self.reference.values());
        if depth > forms.spec.tolerance {
            return Err(refuse(format!(
                "body '{}' overlaps body '{}' by {depth:.4e} mm at ({:.4}, {:.4}, {:.4}) mm in \
                 the reference state (tolerance {:e} mm): move the bodies apart",
                forms.spec.slave_body,
                forms.spec.master_body,
                at[0],
                at[1],
                at[2],
                forms.spec.tolerance
            )));
        }
        self.contact.coupled.push(forms);
        // a refused rebuild keeps the old pattern, so the pair must go too
        // (else the contact state lists couplings the pattern lacks)
        self.rebuild_pattern().inspect_err(|_| {
            self.contact.coupled.pop();
        })
    }

    /// Rebuilds the pattern and the linear solver with every body pair's
    /// reserved couplings (within its reach; [`super::BodyPair::reach`]).
    /// The memory budget and the strategy are kept. A pattern too large
    /// for the solver's index type is refused (the old one kept).
    fn rebuild_pattern(&mut self) -> Result<(), MechError> {
        let constrained: Vec<usize> = (0..self.pattern.n_total)
            .filter(|&u| self.pattern.free[u] == CONSTRAINED)
            .collect();
        let couplings: Vec<(usize, usize)> = self
            .contact
            .coupled
            .iter()
            .flat_map(|p| p.couplings().iter().copied())
            .collect();
        self.pattern = std::sync::Arc::new(Pattern::with_couplings(
            &self.spaces.elements,
            self.spaces.n_u,
            self.spaces.n_p,
            &constrained,
            &couplings,
        )?);
        let budget = self.linear.memory_budget();
        let (ordering, positions) = (self.linear.ordering(), self.linear.positions());
        self.linear = LinearSolver::with_shared_pattern(
            self.pattern.symbolic.clone(),
            pressure_flags(&self.pattern, self.spaces.n_u),
            self.linear.strategy,
        );
        self.linear.set_memory_budget(budget);
        // the same free numbering (the constrained unknowns are the old ones)
        self.linear.set_ordering(ordering);
        self.linear.set_positions(positions);
        Ok(())
    }

    /// The reach (mm) each body pair's pattern was reserved with (its
    /// [`super::BodyPair::reach`] or the default), in the order added.
    pub fn body_contact_reach(&self) -> Vec<f64> {
        self.contact.coupled.iter().map(|p| p.reach).collect()
    }

    /// How many times the solves so far rebuilt the pattern because a body
    /// pair's contact left its reserved blocks ([`super::BodyPair::reach`]).
    pub fn contact_pattern_rebuilds(&self) -> usize {
        self.contact.pattern_rebuilds
    }

    /// Reserves the element pairs pressed points needed outside the pattern
    /// during the last increment; `true` if there were any (the pattern was
    /// then rebuilt). If the rebuild is refused, every pair's reserved
    /// couplings are put back as they were, matching the old pattern kept.
    fn reserve_escapes(&mut self) -> Result<bool, MechError> {
        let escaped: Vec<Vec<(usize, usize)>> = self
            .contact
            .coupled
            .iter()
            .map(|p| p.take_escapes())
            .collect();
        if escaped.iter().all(|e| e.is_empty()) {
            return Ok(false);
        }
        // saved only when a rebuild is due (a copy of every reserved list)
        let before: Vec<Vec<(usize, usize)>> = self
            .contact
            .coupled
            .iter()
            .map(|p| p.couplings().to_vec())
            .collect();
        for (pair, e) in self.contact.coupled.iter_mut().zip(&escaped) {
            pair.reserve(e);
        }
        if let Err(e) = self.rebuild_pattern() {
            for (pair, reserved) in self.contact.coupled.iter_mut().zip(before) {
                pair.set_couplings(reserved);
            }
            return Err(e);
        }
        self.contact.pattern_rebuilds += 1;
        Ok(true)
    }

    /// Refuses a face of `faces` that is not on the mesh's boundary.
    fn check_boundary(&self, faces: &[FaceRef], role: &str, body: &str) -> Result<(), String> {
        let boundary: HashSet<_> = external_faces(&self.mesh, &self.reference)
            .into_iter()
            .collect();
        let Some(f) = faces.iter().find(|f| !boundary.contains(f)) else {
            return Ok(());
        };
        if f.element >= self.mesh.element_count() {
            return Err(format!(
                "a {role} face of body '{body}' names element index {}; the mesh has {} elements",
                f.element,
                self.mesh.element_count()
            ));
        }
        Err(format!(
            "the {role} face ξ{} = {} of element {} (body '{body}') is not on the boundary of \
             the mesh",
            f.axis() + 1,
            f.side(),
            self.mesh.element(f.element).id
        ))
    }

    /// One load increment with the augmented Lagrangian's Uzawa loop: Newton
    /// converges with fixed multipliers, the multipliers are updated, and
    /// Newton runs again from the converged state, until no multiplier
    /// pressed point's gap is off zero by more than its pair's tolerance. A failure restores the
    /// multipliers of the increment's start (so the cut increment retries
    /// from the same state); running out of updates is a failure too
    /// ([`Rejection::ContactUpdates`]).
    ///
    /// Inexact Uzawa: while the multipliers still move, Newton stops at the
    /// relative residual [`UZAWA_PASS_TOLERANCE`] (the multipliers are
    /// updated from that state); once the gaps are within tolerance, one
    /// more pass at `opts.tolerance` with the same multipliers, whose gaps
    /// are checked again. So the state returned at the end of the path
    /// meets both tolerances, and the passes between updates skip their
    /// last quadratic iterations (their digits would be thrown away by the
    /// next update). That full pass is made only at the end of the
    /// continuation path ([`at_path_end`] of `load`): an increment before it
    /// ends once a loose pass leaves the gaps within tolerance, its state
    /// within the gap tolerance but only [`UZAWA_PASS_TOLERANCE`] in the
    /// residual. That state is not returned or written — it is the next
    /// increment's start — but its Newton records are in the history
    /// (result.json's Newton history), ending at the loose residual; a
    /// continuation that gives up there takes it to the full tolerance
    /// before checking its stability (`Solver::unstable_end`).
    ///
    /// Each update of the rigid-master pairs is relaxed by Aitken's factor
    /// ([`ContactRelaxation`], `relax.rs`) unless the solver was set to the
    /// plain update; pairs between bodies keep the plain one
    /// ([`Self::relax_rigid_pairs`]).
    ///
    /// When a body pair's pressed point needed tangent blocks outside the
    /// pattern ([`super::BodyPair::reach`]), those blocks are reserved, the
    /// pattern rebuilt and the increment repeated from its start (state and
    /// multipliers), so the result is that of a pattern reserving them from
    /// the outset; the Newton records of the discarded attempt are dropped.
    pub(crate) fn contact_increment(
        &mut self,
        x: &mut Vec<f64>,
        p: &mut Vec<f64>,
        load: f64,
        level: Level,
        number: usize,
        opts: &SolverOptions,
    ) -> Result<Attempt, MechError> {
        if self.contact.coupled.is_empty() {
            return self.uzawa_increment(x, p, load, level, number, opts);
        }
        // escapes of assemblies outside an increment (a tangent asked for
        // by a caller) are no part of this increment's contact set
        for pair in &self.contact.coupled {
            pair.take_escapes();
        }
        let start = (x.clone(), p.clone(), self.contact.multipliers());
        loop {
            let attempt = self.uzawa_increment(x, p, load, level, number, opts)?;
            if !self.reserve_escapes()? {
                return Ok(attempt);
            }
            x.clone_from(&start.0);
            p.clone_from(&start.1);
            self.contact.restore(start.2.clone());
        }
    }

    /// Relaxes the last Uzawa update of the rigid-master pairs by Aitken's
    /// factor (`before`: every pair's multipliers before it). Pairs between
    /// bodies keep the plain update: their multipliers are not unique (more
    /// slave points than the master surface has independent dofs, and two
    /// passes press the same interface), so the update residual has null
    /// modes on which the secant factor is not defined; on the non-matching
    /// patch test (`tests/contact_bodies.rs`) the relaxed loop stopped 1.07e-8
    /// mm off the uniform state against the test's 1e-8 mm, the plain one
    /// within it.
    fn relax_rigid_pairs(&mut self, aitken: &mut Aitken, before: &[Vec<f64>]) {
        let rigid = self.contact.specs().count();
        let mut updated = self.contact.multipliers();
        let relaxed = aitken.relax(&before[..rigid], updated[..rigid].to_vec());
        updated.splice(..rigid, relaxed);
        self.contact.restore(updated);
    }

    /// [`Self::contact_increment`] within a fixed pattern.
    fn uzawa_increment(
        &mut self,
        x: &mut Vec<f64>,
        p: &mut Vec<f64>,
        load: f64,
        level: Level,
        number: usize,
        opts: &SolverOptions,
    ) -> Result<Attempt, MechError> {
        let Some(max_updates) = self.contact.augmented() else {
            return self.increment(x, p, load, level, number, Pass::full(opts));
        };
        let saved = self.contact.multipliers();
        let loose = Pass {
            opts,
            stop: opts.tolerance.max(UZAWA_PASS_TOLERANCE),
        };
        let mut tight = loose.stop == opts.tolerance;
        let mut records = Vec::new();
        let mut depth = 0.0;
        let mut aitken = Aitken::default();
        for update in 0..=max_updates {
            // past half the updates allowed, every pass is a full one (as
            // before the inexact passes), so a slowly converging Uzawa loop
            // gets no fewer accurate updates than it had
            let full = tight || 2 * update >= max_updates;
            let pass = if full { Pass::full(opts) } else { loose };
            match self.increment(x, p, load, level, number, pass)? {
                Attempt::Converged(r) => {
                    records.extend(r);
                    let before = self.contact.multipliers();
                    depth = self.contact.augment(&self.spaces, x, level.load);
                    if depth > 0.0 && self.contact.relaxation == ContactRelaxation::Aitken {
                        self.relax_rigid_pairs(&mut aitken, &before);
                    }
                    if depth == 0.0 && (full || !at_path_end(load)) {
                        return Ok(Attempt::Converged(records));
                    }
                    // the gaps are closed: finish at the full tolerance
                    tight = depth == 0.0;
                }
                Attempt::Failed(why, r) => {
                    records.extend(r);
                    self.contact.restore(saved);
                    return Ok(Attempt::Failed(why, records));
                }
            }
        }
        self.contact.restore(saved);
        let why = Rejection::ContactUpdates {
            updates: max_updates,
            gap: depth,
        };
        Ok(Attempt::Failed(why, records))
    }
}
