//! The solver's side of contact: adding pairs (with their checks), the Uzawa
//! loop around a load increment, and the contact summary of a solution.

use std::collections::HashSet;

use pennate_mesh::faces::external_faces;

use super::{ContactPair, ContactReport};
use crate::error::{MechError, Rejection};
use crate::newton::Attempt;
use crate::solver::{Level, Solution, Solver, SolverOptions};

impl Solver {
    /// Adds a frictionless contact pair. Refused, naming the pair and the key:
    /// a non-finite or non-positive penalty or tolerance, a surface with
    /// non-finite parameters ([`super::RigidSurface::validate`]), no slave
    /// faces, a face that is not on the mesh's boundary, or a reference state
    /// that already overlaps the surface by more than the tolerance.
    pub fn add_contact(&mut self, pair: ContactPair) -> Result<(), MechError> {
        let name = pair.name.clone();
        let refuse = |why: String| MechError::Setup(format!("contact pair '{name}': {why}"));
        if !(pair.penalty.is_finite() && pair.penalty > 0.0) {
            return Err(refuse(format!(
                "penalty = {} must be finite and > 0 (MPa/mm)",
                pair.penalty
            )));
        }
        if !(pair.tolerance.is_finite() && pair.tolerance > 0.0) {
            return Err(refuse(format!(
                "tolerance = {} must be finite and > 0 (mm)",
                pair.tolerance
            )));
        }
        if !pair.motion.iter().all(|v| v.is_finite()) {
            return Err(refuse(format!("motion {:?} is not finite", pair.motion)));
        }
        if pair.quadrature == Some(0) {
            return Err(refuse("quadrature must be ≥ 1 point per direction".into()));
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

    /// The contact pairs, in the order they were added.
    pub fn contact_pairs(&self) -> Vec<&ContactPair> {
        self.contact.specs().collect()
    }

    /// Each pair's contact at `solution` (force, penetration, area, and every
    /// slave Gauss point's gap and pressure).
    pub fn contact_report(&self, solution: &Solution) -> Vec<ContactReport> {
        self.contact
            .report(&self.spaces, &solution.x, solution.level.load)
    }

    /// One load increment with the augmented Lagrangian's Uzawa loop: Newton
    /// converges with fixed multipliers, the multipliers are updated, and
    /// Newton runs again from the converged state, until no multiplier
    /// pressed point's gap is off zero by more than its pair's tolerance. A failure restores the
    /// multipliers of the increment's start (so the cut increment retries
    /// from the same state); running out of updates is a failure too
    /// ([`Rejection::ContactUpdates`]).
    pub(crate) fn contact_increment(
        &mut self,
        x: &mut Vec<f64>,
        p: &mut Vec<f64>,
        load: f64,
        level: Level,
        number: usize,
        opts: &SolverOptions,
    ) -> Result<Attempt, MechError> {
        let Some(max_updates) = self.contact.augmented() else {
            return self.increment(x, p, load, level, number, opts);
        };
        let saved = self.contact.multipliers();
        let mut records = Vec::new();
        let mut depth = 0.0;
        for _ in 0..=max_updates {
            match self.increment(x, p, load, level, number, opts)? {
                Attempt::Converged(r) => {
                    records.extend(r);
                    depth = self.contact.augment(&self.spaces, x, level.load);
                    if depth == 0.0 {
                        return Ok(Attempt::Converged(records));
                    }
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
