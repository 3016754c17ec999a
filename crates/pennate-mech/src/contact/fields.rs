//! The contact state as nodal fields of the solution region, for the deformed
//! EX and VTU files: `contact_gap` and `contact_pressure`, one component per
//! pair (named by the pair), trilinear on the corner nodes like the other
//! result fields ([`Solver::nodal_result_fields`]).
//!
//! - `contact_gap` (mm): the signed distance of each corner node's deformed
//!   position to the pair's master surface (negative = penetration), at every
//!   node, so the body's approach to the surface shows before contact; for
//!   a pair between bodies ([`super::BodyPair`]) at the slave faces' corner
//!   nodes only (0 elsewhere: other nodes may lie inside the master body).
//! - `contact_pressure` (MPa, Cauchy): the slave Gauss points' pressures
//!   projected onto the slave faces' corner nodes by the lumped (row-sum) L2
//!   projection `p_a = Σ N_a p dA / Σ N_a dA` with the bilinear corner
//!   functions N_a and the current area dA — exact for a uniform pressure —
//!   and 0 at nodes on no slave face (no pressure acts there).

use pennate_mesh::{Field, Quadrature};

use crate::error::MechError;
use crate::solver::{Solution, Solver};
use crate::space::corner_trilinear_field;

/// Corner `c` of the unit cube (bit k = ξ_{k+1}).
fn corner_xi(c: usize) -> [f64; 3] {
    [(c & 1) as f64, ((c >> 1) & 1) as f64, ((c >> 2) & 1) as f64]
}

/// The trilinear corner function `c` at ξ.
fn corner_weight(c: usize, xi: &[f64; 3]) -> f64 {
    (0..3)
        .map(|k| {
            if (c >> k) & 1 == 1 {
                xi[k]
            } else {
                1.0 - xi[k]
            }
        })
        .product()
}

impl Solver {
    /// `contact_gap` (mm) and `contact_pressure` (MPa) as nodal fields, one
    /// component per contact pair; empty without pairs (so the outputs of a
    /// problem without contact are unchanged).
    pub fn contact_fields(&self, sol: &Solution) -> Result<Vec<Field>, MechError> {
        if self.contact.is_empty() && self.contact.coupled.is_empty() {
            return Ok(Vec::new());
        }
        let rigid = self.contact.specs().count();
        let names: Vec<String> = self
            .contact
            .specs()
            .map(|p| p.name.clone())
            .chain(self.contact.coupled.iter().map(|p| p.spec.name.clone()))
            .collect();
        let comps: Vec<&str> = names.iter().map(|s| s.as_str()).collect();
        let mut gap = corner_trilinear_field(&self.mesh, &self.reference, "contact_gap", &comps)?;
        let mut pressure =
            corner_trilinear_field(&self.mesh, &self.reference, "contact_pressure", &comps)?;
        let load = sol.level.load;
        // the dof of corner c of element e, component k (the same map for both)
        let dof = |e: usize, k: usize, c: usize| {
            let m = gap.element_map(e, k)?;
            let en = m.entries.iter().find(|en| en.function as usize == c)?;
            Some(m.dofs[en.local_dof as usize])
        };
        let current = self.deformed_field(sol);
        let mut gap_values = vec![0.0; gap.dof_count()];
        for e in 0..self.mesh.element_count() {
            for c in 0..8 {
                let Some(x) = current.evaluate(e, &corner_xi(c), 0) else {
                    continue;
                };
                let x = [x.value[0], x.value[1], x.value[2]];
                for k in 0..rigid {
                    if let Some(d) = dof(e, k, c) {
                        gap_values[d] = self.contact.gap(k, x, load);
                    }
                }
            }
        }
        // a body pair's gap at its slave faces' corners only: elsewhere a
        // node may lie inside the master body itself, not in contact
        for (i, pair) in self.contact.coupled.iter().enumerate() {
            let master = pair.master(&sol.x);
            for f in &pair.spec.slave {
                for c in (0..8).filter(|c| (c >> f.axis()) & 1 == f.side()) {
                    let (Some(x), Some(d)) = (
                        current.evaluate(f.element, &corner_xi(c), 0),
                        dof(f.element, rigid + i, c),
                    ) else {
                        continue;
                    };
                    gap_values[d] = pair.gap(&master, [x.value[0], x.value[1], x.value[2]]);
                }
            }
        }
        let mut sums = vec![0.0; pressure.dof_count()];
        let mut weights = vec![0.0; pressure.dof_count()];
        for (k, report) in self.contact_report(sol).iter().enumerate() {
            let mut start = 0;
            while start < report.points.len() {
                let face = report.points[start].face;
                let end = start
                    + report.points[start..]
                        .iter()
                        .take_while(|p| p.face == face)
                        .count();
                // the face's Gauss points, in FaceSpace's order
                let order = ((end - start) as f64).sqrt().round() as usize;
                let q = Quadrature::gauss_uniform(2, order);
                for (point, st) in report.points[start..end].iter().zip(&q.points) {
                    let xi = face.xi(3, &st[..2]);
                    for c in (0..8).filter(|c| (c >> face.axis()) & 1 == face.side()) {
                        let Some(d) = dof(face.element, k, c) else {
                            continue;
                        };
                        let w = corner_weight(c, &xi) * point.area;
                        sums[d] += w * point.pressure;
                        weights[d] += w;
                    }
                }
                start = end;
            }
        }
        gap.values_mut().copy_from_slice(&gap_values);
        for (v, (s, w)) in pressure
            .values_mut()
            .iter_mut()
            .zip(sums.iter().zip(&weights))
        {
            *v = if *w > 0.0 { s / w } else { 0.0 };
        }
        Ok(vec![gap, pressure])
    }
}
