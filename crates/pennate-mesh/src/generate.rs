//! Mesh generators: boxes of any basis, and a curved spindle-shaped muscle belly
//! (or an ellipsoid) in tricubic Hermite with collapsed or non-collapsed ends.

use std::collections::HashMap;
use std::sync::Arc;

use crate::basis::{Basis, Basis1D};
use crate::error::MeshError;
use crate::faces::FaceRef;
use crate::field::{Field, NodeFieldTemplate};
use crate::hyperdual::HyperDual3;
use crate::labels::ValueLabel;
use crate::mesh::Mesh;
use crate::template::{ElementFieldDef, ElementFieldTemplate, Term};

mod land_cap;
pub use land_cap::land_ellipsoid_capped;

/// A generated mesh with its geometric field `coordinates`.
#[derive(Clone, Debug)]
pub struct Generated {
    /// The generated mesh, with face groups.
    pub mesh: Mesh,
    /// Its geometric field `coordinates` (mm).
    pub coordinates: Field,
}

/// Interpolation of a generated box.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum BoxBasis {
    /// Trilinear Lagrange.
    LinearLagrange,
    /// Triquadratic Lagrange.
    QuadraticLagrange,
    /// Tricubic Lagrange.
    CubicLagrange,
    /// Tricubic Hermite (unit scale factors, exact for a box).
    CubicHermite,
}

impl BoxBasis {
    /// Parses `linear-lagrange`, `quadratic-lagrange`, `cubic-lagrange`, `cubic-hermite` (and short forms).
    pub fn parse(s: &str) -> Option<BoxBasis> {
        match s {
            "linear-lagrange" | "linear" | "trilinear" => Some(BoxBasis::LinearLagrange),
            "quadratic-lagrange" | "quadratic" | "triquadratic" => {
                Some(BoxBasis::QuadraticLagrange)
            }
            "cubic-lagrange" | "tricubic-lagrange" => Some(BoxBasis::CubicLagrange),
            "cubic-hermite" | "hermite" | "tricubic-hermite" => Some(BoxBasis::CubicHermite),
            _ => None,
        }
    }
    fn lagrange_1d(self) -> Option<Basis1D> {
        match self {
            BoxBasis::LinearLagrange => Some(Basis1D::LinearLagrange),
            BoxBasis::QuadraticLagrange => Some(Basis1D::QuadraticLagrange),
            BoxBasis::CubicLagrange => Some(Basis1D::CubicLagrange),
            BoxBasis::CubicHermite => None,
        }
    }
}

/// The size of a mesh a generator would build, known before it is built, so
/// that a request too large for the machine is refused with a number instead
/// of aborting on a failed allocation (issue 16 §3).
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct GeneratedSize {
    /// What is requested, for messages (`box 10×1×1 quadratic-lagrange`).
    pub what: String,
    /// Elements.
    pub elements: u64,
    /// Estimated memory (bytes) of the mesh and its coordinate field.
    pub bytes: u64,
}

impl GeneratedSize {
    /// Refuses a mesh whose estimated memory exceeds `available_bytes`.
    pub fn check_fits(&self, available_bytes: u64) -> Result<(), MeshError> {
        if self.bytes > available_bytes {
            return Err(MeshError::TooLarge {
                what: self.what.clone(),
                elements: self.elements,
                needed_bytes: self.bytes,
                available_bytes,
            });
        }
        Ok(())
    }
}

impl BoxBasis {
    /// Resident memory (bytes) one generated element costs with its share of
    /// the nodes and the coordinate field: measured from the resident set of
    /// boxes of 20³ and 40³ elements (1.3, 4.0, 8.8 and 7.4 kB for linear,
    /// quadratic, cubic Lagrange and cubic Hermite), rounded up by about 15 %.
    fn bytes_per_element(self) -> u64 {
        match self {
            BoxBasis::LinearLagrange => 1_500,
            BoxBasis::QuadraticLagrange => 4_600,
            BoxBasis::CubicLagrange => 10_000,
            BoxBasis::CubicHermite => 8_500,
        }
    }

    /// The name `parse` reads.
    pub fn name(self) -> &'static str {
        match self {
            BoxBasis::LinearLagrange => "linear-lagrange",
            BoxBasis::QuadraticLagrange => "quadratic-lagrange",
            BoxBasis::CubicLagrange => "cubic-lagrange",
            BoxBasis::CubicHermite => "cubic-hermite",
        }
    }
}

/// The size of a generated grid of `counts` elements of `basis`; counts whose
/// product overflows or exceeds the 32-bit element identifiers of EX files are
/// refused here.
pub fn grid_size(
    kind: &str,
    counts: [usize; 3],
    basis: BoxBasis,
) -> Result<GeneratedSize, MeshError> {
    let what = format!(
        "{kind} {}×{}×{} {}",
        counts[0],
        counts[1],
        counts[2],
        basis.name()
    );
    if counts.contains(&0) {
        return Err(MeshError::Invalid(format!(
            "{what}: element counts must be ≥ 1"
        )));
    }
    let elements = counts
        .iter()
        .try_fold(1u64, |a, &c| a.checked_mul(c as u64))
        .filter(|&e| e <= u32::MAX as u64)
        .ok_or_else(|| {
            MeshError::Invalid(format!(
                "{what}: more elements than EX identifiers can number (2³² − 1)"
            ))
        })?;
    Ok(GeneratedSize {
        what,
        elements,
        bytes: elements.saturating_mul(basis.bytes_per_element()),
    })
}

/// Shortest element edge a generator accepts (mm): one nanometre. Below it
/// the Jacobian determinant (∝ h³) loses its digits, and at 1e-320 mm it is a
/// subnormal zero and every element looks inverted (issue 16 §4).
pub const MIN_ELEMENT_EDGE_MM: f64 = 1e-6;
/// Longest box edge a generator accepts (mm): ten kilometres.
pub const MAX_EDGE_MM: f64 = 1e7;

/// Refuses box edge lengths that are not finite, not positive, longer than
/// [`MAX_EDGE_MM`], or whose elements would be shorter than
/// [`MIN_ELEMENT_EDGE_MM`].
pub fn check_box_edges(size: [f64; 3], counts: [usize; 3]) -> Result<(), MeshError> {
    for (axis, (&s, &n)) in size.iter().zip(&counts).enumerate() {
        let h = s / n.max(1) as f64;
        if !(s.is_finite() && s > 0.0 && s <= MAX_EDGE_MM && h >= MIN_ELEMENT_EDGE_MM) {
            return Err(MeshError::Invalid(format!(
                "size[{axis}] = {s} mm with {n} elements: edges must be at most {MAX_EDGE_MM:e} mm \
                 and elements at least {MIN_ELEMENT_EDGE_MM:e} mm long (lengths are in mm)"
            )));
        }
    }
    Ok(())
}

/// Names of the six box faces as groups: x0 (x = 0), x1 (x = size), y0, y1, z0, z1.
pub const BOX_FACE_GROUPS: [&str; 6] = ["x0", "x1", "y0", "y1", "z0", "z1"];

/// A box [0, size] (mm) with `counts` elements per direction. Groups `x0` … `z1` hold
/// the faces and nodes of each side.
pub fn generate_box(size: [f64; 3], counts: [usize; 3], basis: BoxBasis) -> Generated {
    assert!(counts.iter().all(|&c| c >= 1), "element counts must be ≥ 1");
    let mut g = match basis.lagrange_1d() {
        Some(b1) => lagrange_box(size, counts, b1),
        None => {
            let map = |p: [HyperDual3; 3]| [p[0] * size[0], p[1] * size[1], p[2] * size[2]];
            hermite_from_map(counts, [[0.0, 1.0]; 3], &map, true)
        }
    };
    add_box_groups(&mut g, counts);
    g
}

fn lagrange_box(size: [f64; 3], counts: [usize; 3], b1: Basis1D) -> Generated {
    let ranges = [[0.0, size[0]], [0.0, size[1]], [0.0, size[2]]];
    lagrange_from_map(counts, ranges, &|p| p, b1)
}

fn add_box_groups(g: &mut Generated, counts: [usize; 3]) {
    for (f, name) in BOX_FACE_GROUPS.iter().enumerate() {
        let (axis, side) = (f / 2, f % 2);
        let mut faces = Vec::new();
        for e in 0..g.mesh.element_count() {
            let idx = e;
            let ijk = [
                idx % counts[0],
                (idx / counts[0]) % counts[1],
                idx / (counts[0] * counts[1]),
            ];
            let on = if side == 0 {
                ijk[axis] == 0
            } else {
                ijk[axis] == counts[axis] - 1
            };
            if on {
                faces.push(FaceRef::new(e, axis, side));
            }
        }
        let nodes = nodes_of_faces(&g.mesh, &g.coordinates, &faces);
        let grp = g.mesh.group_mut(name);
        grp.faces = faces;
        grp.nodes = nodes;
    }
}

/// Nodes whose value parameters influence any of the given faces (the nodes that
/// lie on them), sorted.
pub fn nodes_of_faces(mesh: &Mesh, field: &Field, faces: &[FaceRef]) -> Vec<usize> {
    let mut out = Vec::new();
    for f in faces {
        let Some(def) = field.element_def(f.element) else {
            continue;
        };
        let t = &def.templates[0];
        let el = mesh.element(f.element);
        for (fi, func) in t.basis.functions().iter().enumerate() {
            let xi = t.basis.node_xi(func.node);
            if (xi[f.axis()] - f.side() as f64).abs() > 1e-12 {
                continue;
            }
            for term in &t.functions[fi] {
                out.push(el.nodes[term.local_node]);
            }
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// Merges points that coincide (within 1e-9 of the largest coordinate) into nodes:
/// returns the node of every point and the node positions, in first-seen order.
fn merge_coincident(points: &[[f64; 3]]) -> (Vec<usize>, Vec<[f64; 3]>) {
    let scale = points
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-300);
    let tol = 1e-9 * scale;
    let mut cells: HashMap<[i64; 3], Vec<usize>> = HashMap::new();
    let mut node_pos: Vec<[f64; 3]> = Vec::new();
    let mut node_of = Vec::with_capacity(points.len());
    for x in points {
        let key = x.map(|v| (v / (4.0 * tol)).floor() as i64);
        let mut found = None;
        'search: for dz in -1..=1 {
            for dy in -1..=1 {
                for dx in -1..=1 {
                    if let Some(list) = cells.get(&[key[0] + dx, key[1] + dy, key[2] + dz]) {
                        for &n in list {
                            if (0..3).all(|c| (node_pos[n][c] - x[c]).abs() <= tol) {
                                found = Some(n);
                                break 'search;
                            }
                        }
                    }
                }
            }
        }
        node_of.push(found.unwrap_or_else(|| {
            node_pos.push(*x);
            cells.entry(key).or_default().push(node_pos.len() - 1);
            node_pos.len() - 1
        }));
    }
    (node_of, node_pos)
}

/// Builds a tricubic Hermite mesh (unit scale factors, so nodal derivatives are
/// ∂x/∂ξ) from a smooth map of a parameter box, with `counts` elements per
/// direction over `ranges`.
///
/// Grid points that map to the same place become one node. Where an element edge
/// collapses (both ends on one node) the derivatives along it are zero terms — the
/// CMISS collapsed element — and where merged grid points disagree on a derivative
/// the node gets versions of it. `cross` includes the cross derivatives
/// d2/ds1ds2 … d3/ds1ds2ds3 (full tricubic Hermite); without them the template
/// has `zero` terms there, as scaffoldmaker writes.
pub fn hermite_from_map(
    counts: [usize; 3],
    ranges: [[f64; 2]; 3],
    map: &dyn Fn([HyperDual3; 3]) -> [HyperDual3; 3],
    cross: bool,
) -> Generated {
    let ng = [counts[0] + 1, counts[1] + 1, counts[2] + 1];
    let h: [f64; 3] = std::array::from_fn(|i| (ranges[i][1] - ranges[i][0]) / counts[i] as f64);
    let gidx = |i: usize, j: usize, k: usize| i + ng[0] * (j + ng[1] * k);
    let ngrid = ng[0] * ng[1] * ng[2];
    // Hermite parameters per grid point: params[g][c][label bits]
    let mut params = vec![[[0.0f64; 8]; 3]; ngrid];
    for k in 0..ng[2] {
        for j in 0..ng[1] {
            for i in 0..ng[0] {
                let p = [
                    HyperDual3::variable(ranges[0][0] + h[0] * i as f64, 0, h[0]),
                    HyperDual3::variable(ranges[1][0] + h[1] * j as f64, 1, h[1]),
                    HyperDual3::variable(ranges[2][0] + h[2] * k as f64, 2, h[2]),
                ];
                let x = map(p);
                for c in 0..3 {
                    params[gidx(i, j, k)][c] = x[c].0;
                }
            }
        }
    }
    // merge coincident grid points into nodes
    let positions: Vec<[f64; 3]> = params.iter().map(|p| [p[0][0], p[1][0], p[2][0]]).collect();
    let (node_of_grid, node_pos) = merge_coincident(&positions);
    let scale = positions
        .iter()
        .flatten()
        .fold(0.0f64, |m, v| m.max(v.abs()))
        .max(1e-300);
    // collapsed directions per grid point: a neighbour along that direction is the
    // same node
    let collapsed = |i: usize, j: usize, k: usize, dir: usize| -> bool {
        let g = gidx(i, j, k);
        let ijk = [i, j, k];
        let mut nb = Vec::new();
        if ijk[dir] > 0 {
            let mut q = ijk;
            q[dir] -= 1;
            nb.push(gidx(q[0], q[1], q[2]));
        }
        if ijk[dir] + 1 < ng[dir] {
            let mut q = ijk;
            q[dir] += 1;
            nb.push(gidx(q[0], q[1], q[2]));
        }
        nb.iter().any(|&q| node_of_grid[q] == node_of_grid[g])
    };
    let labels: Vec<ValueLabel> = ValueLabel::ALL
        .iter()
        .copied()
        .filter(|l| cross || l.order() <= 1)
        .collect();
    // versions: for each node and label, the distinct derivative vectors
    let nnodes = node_pos.len();
    let mut versions: Vec<HashMap<ValueLabel, Vec<[f64; 3]>>> = vec![HashMap::new(); nnodes];
    let mut version_of = vec![[u16::MAX; 8]; ngrid];
    let vtol = |v: &[f64; 3], w: &[f64; 3]| -> bool {
        let s = v
            .iter()
            .chain(w)
            .map(|a| a.abs())
            .fold(0.0, f64::max)
            .max(scale * 1e-12);
        (0..3).all(|c| (v[c] - w[c]).abs() <= 1e-9 * s)
    };
    for k in 0..ng[2] {
        for j in 0..ng[1] {
            for i in 0..ng[0] {
                let g = gidx(i, j, k);
                let n = node_of_grid[g];
                let coll: [bool; 3] = std::array::from_fn(|d| collapsed(i, j, k, d));
                for &l in &labels {
                    if (0..3).any(|d| l.has_direction(d) && coll[d]) {
                        continue;
                    }
                    let v = [
                        params[g][0][l.bits() as usize],
                        params[g][1][l.bits() as usize],
                        params[g][2][l.bits() as usize],
                    ];
                    let list = versions[n].entry(l).or_default();
                    let ver = match list.iter().position(|w| vtol(&v, w)) {
                        Some(p) => p,
                        None => {
                            list.push(v);
                            list.len() - 1
                        }
                    };
                    version_of[g][l.bits() as usize] = ver as u16;
                }
            }
        }
    }
    let mut mesh = Mesh::new(3);
    let mut field = Field::coordinates(3);
    for (n, vers) in versions.iter().enumerate() {
        let idx = mesh.add_node(n as u32 + 1).expect("unique ids");
        let mut comp: Vec<(ValueLabel, u16)> = ValueLabel::ALL
            .iter()
            .filter_map(|l| vers.get(l).map(|v| (*l, v.len() as u16)))
            .collect();
        if comp.is_empty() || comp[0].0 != ValueLabel::Value {
            comp.insert(0, (ValueLabel::Value, 1));
        }
        let t = Arc::new(NodeFieldTemplate {
            components: vec![comp; 3],
        });
        field.define_node(idx, t);
        field.set_node_value(idx, 0, ValueLabel::Value, 0, node_pos[n][0]);
        field.set_node_value(idx, 1, ValueLabel::Value, 0, node_pos[n][1]);
        field.set_node_value(idx, 2, ValueLabel::Value, 0, node_pos[n][2]);
        for (l, list) in vers {
            for (v, w) in list.iter().enumerate() {
                for (c, wc) in w.iter().enumerate() {
                    field.set_node_value(idx, c, *l, v as u16, *wc);
                }
            }
        }
    }
    let basis = Arc::new(Basis::uniform(Basis1D::CubicHermite, 3));
    let mut templates: HashMap<ElementFieldTemplate, Arc<ElementFieldTemplate>> = HashMap::new();
    for ek in 0..counts[2] {
        for ej in 0..counts[1] {
            for ei in 0..counts[0] {
                let corner_g: Vec<usize> = (0..8)
                    .map(|c| gidx(ei + (c & 1), ej + ((c >> 1) & 1), ek + ((c >> 2) & 1)))
                    .collect();
                let nodes: Vec<usize> = corner_g.iter().map(|&g| node_of_grid[g]).collect();
                let functions = basis
                    .functions()
                    .iter()
                    .map(|f| {
                        let g = corner_g[f.node];
                        let ver = version_of[g][f.label.bits() as usize];
                        if ver == u16::MAX {
                            Vec::new()
                        } else {
                            vec![Term {
                                local_node: f.node,
                                label: f.label,
                                version: ver,
                                scale_factors: Vec::new(),
                            }]
                        }
                    })
                    .collect();
                let t = ElementFieldTemplate {
                    basis: basis.clone(),
                    functions,
                };
                let t = templates
                    .entry(t.clone())
                    .or_insert_with(|| Arc::new(t))
                    .clone();
                let id = ei + counts[0] * (ej + counts[1] * ek) + 1;
                let e = mesh.add_element(id as u32, nodes).expect("unique ids");
                field
                    .define_element(&mesh, e, ElementFieldDef::uniform(t, 3))
                    .expect("generated template is consistent");
            }
        }
    }
    Generated {
        mesh,
        coordinates: field,
    }
}

/// Shape of a muscle belly along its length.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum BellyProfile {
    /// Cross-section scale ρ + (1 − ρ) sin(πu) along a straight axis z = L u:
    /// `end_fraction` ρ = 0 collapses both ends to a point (a tendon tip), ρ > 0
    /// leaves flat end faces of ρ times the belly radii.
    Spindle {
        /// ρ: end cross-section as a fraction of the belly's (0 = pointed).
        end_fraction: f64,
    },
    /// An ellipsoid of semi-axes (a, b, L/2): z = L(1 − cos πu)/2, scale sin(πu);
    /// both ends collapsed.
    Ellipsoid,
}

/// A curved muscle belly along z, in tricubic Hermite with full cross derivatives.
///
/// ξ1 runs along the muscle (z), ξ2 from the axis to the surface, ξ3 around; the
/// innermost elements are collapsed onto the axis and, when the profile closes,
/// the end elements onto the tips. Cross-sections lie in planes z = const, centred
/// on x = bow·sin(πz/L), so the volume is π a b ∫ s(z)² dz whatever the bow.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Belly {
    /// Length along z (mm).
    pub length: f64,
    /// Semi-axes of the widest cross-section in x and y (mm).
    pub radii: [f64; 2],
    /// Largest lateral (x) offset of the centre line, at mid-length (mm).
    pub bow: f64,
    /// Elements along, radially, around (around ≥ 3).
    pub elements: [usize; 3],
    /// Shape along the length.
    pub profile: BellyProfile,
}

impl Belly {
    /// Analytic volume (mm³) of the shape being discretised.
    pub fn analytic_volume(&self) -> f64 {
        let ab = std::f64::consts::PI * self.radii[0] * self.radii[1];
        match self.profile {
            BellyProfile::Spindle { end_fraction: r } => {
                ab * self.length
                    * (r * r
                        + 4.0 * r * (1.0 - r) / std::f64::consts::PI
                        + (1.0 - r) * (1.0 - r) / 2.0)
            }
            BellyProfile::Ellipsoid => ab * self.length * 2.0 / 3.0,
        }
    }

    /// The size of the mesh [`Belly::generate`] builds (cubic Hermite).
    pub fn size(&self) -> Result<GeneratedSize, MeshError> {
        grid_size("spindle", self.elements, BoxBasis::CubicHermite)
    }

    /// Whether the ends are collapsed to points.
    pub fn collapsed_ends(&self) -> bool {
        match self.profile {
            BellyProfile::Spindle { end_fraction } => end_fraction == 0.0,
            BellyProfile::Ellipsoid => true,
        }
    }

    /// Builds the mesh. Groups: `surface` (outer faces), `origin` / `insertion` (end
    /// faces at z = 0 / z = L, or the tip nodes when collapsed).
    pub fn generate(&self) -> Generated {
        assert!(self.elements[2] >= 3, "need at least 3 elements around");
        assert!(self.elements[0] >= 1 && self.elements[1] >= 1);
        let (l, a, b, bow, profile) = (
            self.length,
            self.radii[0],
            self.radii[1],
            self.bow,
            self.profile,
        );
        let pi = std::f64::consts::PI;
        let map = move |p: [HyperDual3; 3]| {
            let (u, r, th) = (p[0], p[1], p[2]);
            let (z, s) = match profile {
                BellyProfile::Spindle { end_fraction } => {
                    (u * l, (u * pi).sin() * (1.0 - end_fraction) + end_fraction)
                }
                BellyProfile::Ellipsoid => ((-(u * pi).cos() + 1.0) * (l / 2.0), (u * pi).sin()),
            };
            let xc = (z * (pi / l)).sin() * bow;
            [xc + s * r * th.cos() * a, s * r * th.sin() * b, z]
        };
        let mut g = hermite_from_map(
            self.elements,
            [[0.0, 1.0], [0.0, 1.0], [0.0, 2.0 * pi]],
            &map,
            true,
        );
        let [n1, n2, n3] = self.elements;
        let eidx = |i: usize, j: usize, k: usize| i + n1 * (j + n2 * k);
        let surface: Vec<FaceRef> = (0..n3)
            .flat_map(|k| (0..n1).map(move |i| FaceRef::new(eidx(i, n2 - 1, k), 1, 1)))
            .collect();
        let nodes = nodes_of_faces(&g.mesh, &g.coordinates, &surface);
        let grp = g.mesh.group_mut("surface");
        grp.faces = surface;
        grp.nodes = nodes;
        for (name, i, side) in [("origin", 0usize, 0usize), ("insertion", n1 - 1, 1)] {
            let faces: Vec<FaceRef> = (0..n3)
                .flat_map(|k| (0..n2).map(move |j| FaceRef::new(eidx(i, j, k), 0, side)))
                .collect();
            let nodes = nodes_of_faces(&g.mesh, &g.coordinates, &faces);
            let collapsed = self.collapsed_ends();
            let grp = g.mesh.group_mut(name);
            grp.nodes = nodes;
            if !collapsed {
                grp.faces = faces;
            }
        }
        g
    }
}

/// Builds a Lagrange mesh (`b1` in every direction) from a map of a parameter
/// box; nodes at coincident positions are merged, so elements whose edges collapse
/// simply repeat nodes.
pub fn lagrange_from_map(
    counts: [usize; 3],
    ranges: [[f64; 2]; 3],
    map: &dyn Fn([f64; 3]) -> [f64; 3],
    b1: Basis1D,
) -> Generated {
    let order = b1.node_count() - 1;
    let ng = [
        counts[0] * order + 1,
        counts[1] * order + 1,
        counts[2] * order + 1,
    ];
    let gidx = |i: usize, j: usize, k: usize| i + ng[0] * (j + ng[1] * k);
    let mut pos = Vec::with_capacity(ng[0] * ng[1] * ng[2]);
    for k in 0..ng[2] {
        for j in 0..ng[1] {
            for i in 0..ng[0] {
                let p: [f64; 3] = std::array::from_fn(|d| {
                    let g = [i, j, k][d] as f64 / (ng[d] - 1) as f64;
                    ranges[d][0] + g * (ranges[d][1] - ranges[d][0])
                });
                pos.push(map(p));
            }
        }
    }
    let p = order + 1;
    let mut element_points = Vec::with_capacity(counts.iter().product());
    for ek in 0..counts[2] {
        for ej in 0..counts[1] {
            for ei in 0..counts[0] {
                let mut pts = Vec::with_capacity(p * p * p);
                for c in 0..p {
                    for b in 0..p {
                        for a in 0..p {
                            pts.push(gidx(ei * order + a, ej * order + b, ek * order + c));
                        }
                    }
                }
                element_points.push(pts);
            }
        }
    }
    lagrange_generated(b1, &pos, &element_points)
}

/// A Lagrange mesh from the positions of its grid points and, per element
/// (numbered 1, 2, … in this order), the indices of its points in the basis'
/// node order: coincident points (a seam, a collapsed edge) become one node.
pub(super) fn lagrange_generated(
    b1: Basis1D,
    pos: &[[f64; 3]],
    element_points: &[Vec<usize>],
) -> Generated {
    let (node_of, node_pos) = merge_coincident(pos);
    let mut mesh = Mesh::new(3);
    let mut field = Field::coordinates(3);
    let nt = Arc::new(NodeFieldTemplate::uniform(3, &[ValueLabel::Value]));
    for (n, x) in node_pos.iter().enumerate() {
        let idx = mesh.add_node(n as u32 + 1).expect("unique ids");
        field.define_node(idx, nt.clone());
        for c in 0..3 {
            field.set_node_value(idx, c, ValueLabel::Value, 0, x[c]);
        }
    }
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        b1, 3,
    ))));
    for (e, pts) in element_points.iter().enumerate() {
        let nodes = pts.iter().map(|&q| node_of[q]).collect();
        let el = mesh.add_element(e as u32 + 1, nodes).expect("unique ids");
        field
            .define_element(&mesh, el, ElementFieldDef::uniform(eft.clone(), 3))
            .expect("consistent template");
    }
    Generated {
        mesh,
        coordinates: field,
    }
}

/// The truncated thick-walled ellipsoid of Land et al. 2015 (problems 2 and 3):
/// `x = r_s sin ν cos θ`, `y = r_s sin ν sin θ`, `z = r_l cos ν`, with the
/// endocardium r_s = 7, r_l = 17 mm and the epicardium r_s = 10, r_l = 20 mm,
/// radii varying linearly through the wall, ν from the apex (−π) to the flat base
/// z = 5 mm (ν = −arccos(5/r_l)).
///
/// ξ1 runs around (θ), ξ2 from the apex to the base, ξ3 from the endocardium out;
/// the apex elements are collapsed ([`land_ellipsoid_capped`] builds the same
/// wall with a regular O-grid cap instead). Groups: `endocardium`, `epicardium`, `base`
/// (faces) and `apex_endocardium`, `apex_epicardium` (the apex node of each
/// surface). `basis` is quadratic Lagrange or cubic Hermite.
pub fn land_ellipsoid(counts: [usize; 3], basis: BoxBasis) -> Generated {
    let (rs, rl) = ([7.0f64, 10.0], [17.0f64, 20.0]);
    let pi = std::f64::consts::PI;
    let shape = move |t: f64| {
        let r_s = rs[0] + t * (rs[1] - rs[0]);
        let r_l = rl[0] + t * (rl[1] - rl[0]);
        (r_s, r_l, -(5.0 / r_l).acos())
    };
    let mut g = match basis {
        BoxBasis::CubicHermite => {
            let map = move |p: [HyperDual3; 3]| {
                let (th, u, t) = (p[0], p[1], p[2]);
                // radii and base angle as hyper-dual functions of t
                let r_s = t * (rs[1] - rs[0]) + rs[0];
                let r_l = t * (rl[1] - rl[0]) + rl[0];
                let q = HyperDual3::constant(5.0) * r_l.powi(-1);
                let nu_base = acos_hd(q) * -1.0;
                let nu = (nu_base + pi) * u + (-pi);
                let (sn, cs) = (nu.sin(), nu.cos());
                [r_s * sn * th.cos(), r_s * sn * th.sin(), r_l * cs]
            };
            hermite_from_map(
                counts,
                [[0.0, 2.0 * pi], [0.0, 1.0], [0.0, 1.0]],
                &map,
                true,
            )
        }
        other => {
            let b1 = other.lagrange_1d().expect("Lagrange basis");
            let map = move |p: [f64; 3]| {
                let (th, u, t) = (p[0], p[1], p[2]);
                let (r_s, r_l, nb) = shape(t);
                let nu = -pi + u * (nb + pi);
                [
                    r_s * nu.sin() * th.cos(),
                    r_s * nu.sin() * th.sin(),
                    r_l * nu.cos(),
                ]
            };
            lagrange_from_map(counts, [[0.0, 2.0 * pi], [0.0, 1.0], [0.0, 1.0]], &map, b1)
        }
    };
    let [n1, n2, n3] = counts;
    let eidx = |i: usize, j: usize, k: usize| i + n1 * (j + n2 * k);
    let endo: Vec<FaceRef> = (0..n2)
        .flat_map(|j| (0..n1).map(move |i| FaceRef::new(eidx(i, j, 0), 2, 0)))
        .collect();
    let epi: Vec<FaceRef> = (0..n2)
        .flat_map(|j| (0..n1).map(move |i| FaceRef::new(eidx(i, j, n3 - 1), 2, 1)))
        .collect();
    let base: Vec<FaceRef> = (0..n3)
        .flat_map(|k| (0..n1).map(move |i| FaceRef::new(eidx(i, n2 - 1, k), 1, 1)))
        .collect();
    for (name, faces) in [("endocardium", endo), ("epicardium", epi), ("base", base)] {
        let nodes = nodes_of_faces(&g.mesh, &g.coordinates, &faces);
        let grp = g.mesh.group_mut(name);
        grp.faces = faces;
        grp.nodes = nodes;
    }
    // apex nodes: the value node at (ν = −π) of the inner and outer surfaces
    for (name, z) in [("apex_endocardium", -rl[0]), ("apex_epicardium", -rl[1])] {
        let n = (0..g.mesh.node_count()).find(|&n| {
            let v = |c| {
                g.coordinates
                    .node_value(n, c, ValueLabel::Value, 0)
                    .unwrap_or(f64::NAN)
            };
            v(0).abs() < 1e-9 && v(1).abs() < 1e-9 && (v(2) - z).abs() < 1e-9
        });
        if let Some(n) = n {
            g.mesh.group_mut(name).nodes = vec![n];
        }
    }
    g
}

/// arccos of a hyper-dual number (exact derivatives through the chain rule:
/// d/dq acos q = −1/√(1 − q²)).
fn acos_hd(q: HyperDual3) -> HyperDual3 {
    let x = q.re();
    let s = 1.0 - x * x;
    let d1 = -1.0 / s.sqrt();
    let d2 = -x / (s * s.sqrt());
    let d3 = -(1.0 + 2.0 * x * x) / (s * s * s.sqrt());
    q.apply_public([x.acos(), d1, d2, d3])
}

#[cfg(test)]
mod size_tests {
    use super::*;

    #[test]
    fn grid_sizes_are_known_before_building() {
        let s = grid_size("box", [3, 2, 1], BoxBasis::QuadraticLagrange).unwrap();
        assert_eq!(s.elements, 6);
        assert_eq!(s.what, "box 3×2×1 quadratic-lagrange");
        let g = generate_box([1.0; 3], [3, 2, 1], BoxBasis::QuadraticLagrange);
        assert_eq!(g.mesh.element_count() as u64, s.elements);
        assert!(s.check_fits(1 << 30).is_ok());
    }

    #[test]
    fn too_large_or_overflowing_grids_are_refused() {
        // issue 16 §3: these aborted with a failed allocation
        let s = grid_size("box", [1000, 1000, 200], BoxBasis::QuadraticLagrange).unwrap();
        let e = s.check_fits(24 << 30).unwrap_err().to_string();
        assert!(
            e.contains("200000000 elements") && e.contains("GiB") && e.contains("24.0 GiB"),
            "{e}"
        );
        let e = grid_size("box", [100_000; 3], BoxBasis::LinearLagrange).unwrap_err();
        assert!(e.to_string().contains("2³² − 1"), "{e}");
        assert!(grid_size("box", [usize::MAX, 2, 2], BoxBasis::CubicHermite).is_err());
        assert!(grid_size("box", [0, 2, 2], BoxBasis::CubicHermite).is_err());
        let belly = Belly {
            length: 50.0,
            radii: [5.0, 5.0],
            bow: 0.0,
            elements: [500, 500, 500],
            profile: BellyProfile::Ellipsoid,
        };
        assert!(belly.size().unwrap().check_fits(24 << 30).is_err());
    }

    #[test]
    fn box_edges_are_bounded() {
        assert!(check_box_edges([10.0, 1.0, 1.0], [10, 1, 1]).is_ok());
        for size in [
            [1e-320, 2.0, 2.0],
            [-1.0, 2.0, 2.0],
            [f64::NAN, 1.0, 1.0],
            [1e9, 1.0, 1.0],
        ] {
            let e = check_box_edges(size, [1, 1, 1]).unwrap_err().to_string();
            assert!(e.contains("size[0]"), "{e}");
        }
        assert!(check_box_edges([1e-5, 1.0, 1.0], [100, 1, 1]).is_err());
    }
}
