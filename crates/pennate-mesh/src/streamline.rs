//! Streamlines of a vector field on a mesh: the fibre tracts of a fitted
//! finite-element fibre field (the thesis's Fig. 3-6 traces fibres through the
//! fitted field, not through the tensors). Classical RK4 in world mm; each
//! stage's direction is the field normalised where the point lies, its sign
//! aligned with the current direction (a fibre field has no sign). A line
//! stops where it leaves the mesh, where the field vanishes or is undefined,
//! on a turn sharper than `max_angle_deg` in one step, or at `max_length_mm`.

use crate::field::Field;
use crate::locate::ElementLocator;
use crate::mesh::Mesh;

/// Step and stop rules of [`FieldStreamlines::trace`].
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct StreamlineOptions {
    /// RK4 step, mm.
    pub step_mm: f64,
    /// Each direction from a seed stops at this length, mm.
    pub max_length_mm: f64,
    /// Largest turn per step, degrees.
    pub max_angle_deg: f64,
}

impl Default for StreamlineOptions {
    fn default() -> Self {
        StreamlineOptions {
            step_mm: 0.5,
            max_length_mm: 500.0,
            max_angle_deg: 45.0,
        }
    }
}

/// A vector field on a mesh, ready to trace.
pub struct FieldStreamlines<'a> {
    locator: ElementLocator,
    field: &'a Field,
}

impl<'a> FieldStreamlines<'a> {
    /// Traces `field` (three components) on `mesh` with geometry `geometry`.
    pub fn new(mesh: &Mesh, geometry: &Field, field: &'a Field) -> FieldStreamlines<'a> {
        FieldStreamlines {
            locator: ElementLocator::new(mesh, geometry),
            field,
        }
    }

    /// The unit field direction at `p` (world mm), sign-aligned with `prev`.
    fn direction(&self, p: [f64; 3], prev: [f64; 3]) -> Option<[f64; 3]> {
        let at = self.locator.locate(p)?;
        let v = self.field.evaluate(at.element, &at.xi, 0)?.value;
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n > 1e-12) || v.len() < 3 {
            return None;
        }
        let s = if v[0] * prev[0] + v[1] * prev[1] + v[2] * prev[2] < 0.0 {
            -1.0 / n
        } else {
            1.0 / n
        };
        Some([v[0] * s, v[1] * s, v[2] * s])
    }

    /// One direction from `seed`: the points after it.
    fn grow(&self, seed: [f64; 3], d0: [f64; 3], o: &StreamlineOptions) -> Vec<[f64; 3]> {
        let h = o.step_mm;
        let cos_max = o.max_angle_deg.to_radians().cos();
        let at =
            |p: [f64; 3], d: [f64; 3], t: f64| [p[0] + t * d[0], p[1] + t * d[1], p[2] + t * d[2]];
        let (mut p, mut d, mut out) = (seed, d0, Vec::new());
        // the direction at the current point, from the step that reached it
        let mut here = self.direction(p, d);
        for _ in 0..(o.max_length_mm / h).floor() as usize {
            let step = (|| {
                let k1 = here?;
                let k2 = self.direction(at(p, k1, 0.5 * h), k1)?;
                let k3 = self.direction(at(p, k2, 0.5 * h), k2)?;
                let k4 = self.direction(at(p, k3, h), k3)?;
                let mut nd = [0.0; 3];
                for a in 0..3 {
                    nd[a] = (k1[a] + 2.0 * k2[a] + 2.0 * k3[a] + k4[a]) / 6.0;
                }
                let n = (nd[0] * nd[0] + nd[1] * nd[1] + nd[2] * nd[2]).sqrt();
                (n > 0.0).then(|| [nd[0] / n, nd[1] / n, nd[2] / n])
            })();
            let Some(nd) = step else { break };
            if nd[0] * d[0] + nd[1] * d[1] + nd[2] * d[2] < cos_max {
                break;
            }
            let np = at(p, nd, h);
            here = self.direction(np, nd);
            if here.is_none() {
                break; // left the mesh, or the field vanishes there
            }
            out.push(np);
            (p, d) = (np, nd);
        }
        out
    }

    /// The streamline through `seed` (world mm), grown both ways, or `None`
    /// where the seed is outside the mesh or the field vanishes there.
    pub fn trace(&self, seed: [f64; 3], o: &StreamlineOptions) -> Option<Vec<[f64; 3]>> {
        let at = self.locator.locate(seed)?;
        let v = self.field.evaluate(at.element, &at.xi, 0)?.value;
        let d0 = self.direction(seed, [v[0], v[1], v[2]])?;
        let fwd = self.grow(seed, d0, o);
        let bwd = self.grow(seed, [-d0[0], -d0[1], -d0[2]], o);
        let mut line: Vec<[f64; 3]> = bwd.into_iter().rev().collect();
        line.push(seed);
        line.extend(fwd);
        Some(line)
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{BoxBasis, generate_box};

    /// The geometry itself as the field: x ↦ x/|x| has the rays from the
    /// origin as streamlines. From (2, 3, 4) in the cube [0, 10]³ the line is
    /// straight along (2, 3, 4), ends within a step of where the ray leaves
    /// the cube (z = 10: (5, 7.5, 10)) and, backwards, before the origin
    /// where the field vanishes.
    #[test]
    fn radial_field_gives_rays_to_the_boundary() {
        let g = generate_box([10.0; 3], [2, 2, 2], BoxBasis::CubicHermite);
        let s = FieldStreamlines::new(&g.mesh, &g.coordinates, &g.coordinates);
        let o = StreamlineOptions {
            step_mm: 0.25,
            ..Default::default()
        };
        let line = s.trace([2.0, 3.0, 4.0], &o).unwrap();
        let u = {
            let n = (4.0f64 + 9.0 + 16.0).sqrt();
            [2.0 / n, 3.0 / n, 4.0 / n]
        };
        for p in &line {
            let t = p[0] * u[0] + p[1] * u[1] + p[2] * u[2];
            let off = (0..3)
                .map(|a| (p[a] - t * u[a]).powi(2))
                .sum::<f64>()
                .sqrt();
            assert!(off < 1e-9, "off the ray by {off} at {p:?}");
        }
        let end = line.last().unwrap();
        assert!(
            end[2] <= 10.0 && end[2] > 10.0 - 0.25 * u[2] - 1e-9,
            "{end:?}"
        );
        let start = line[0];
        let r = (start[0].powi(2) + start[1].powi(2) + start[2].powi(2)).sqrt();
        assert!(r < 0.5, "the backward half runs to the origin: {r}");
        assert!(
            s.trace([11.0, 3.0, 4.0], &o).is_none(),
            "seed outside the mesh"
        );
    }
}
