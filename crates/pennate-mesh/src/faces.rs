//! Element faces: local face numbering, corner nodes from a field's templates, and
//! the external (boundary) faces of a mesh found from topology.

use std::collections::HashMap;

use crate::field::Field;
use crate::labels::ValueLabel;
pub use crate::mesh::FaceRef;
use crate::mesh::Mesh;

/// Global node index at each corner of an element (corner bits: ξ1 = bit 0 …),
/// read from the field's first component template: the node of the value
/// parameter of the basis function at that corner.
pub fn element_corner_nodes(mesh: &Mesh, field: &Field, element: usize) -> Option<Vec<usize>> {
    let def = field.element_def(element)?;
    let t = &def.templates[0];
    let el = mesh.element(element);
    let mut out = Vec::new();
    for bn in t.basis.corner_nodes() {
        let f = t
            .basis
            .functions()
            .iter()
            .position(|f| f.node == bn && f.label == ValueLabel::Value)?;
        let term = t.functions[f].first()?;
        out.push(*el.nodes.get(term.local_node)?);
    }
    Some(out)
}

/// Corner nodes of one face (those corners whose bit `axis` equals `side`).
pub fn face_corner_nodes(mesh: &Mesh, field: &Field, face: FaceRef) -> Option<Vec<usize>> {
    let corners = element_corner_nodes(mesh, field, face.element)?;
    let a = face.axis();
    Some(
        corners
            .iter()
            .enumerate()
            .filter(|(c, _)| (c >> a) & 1 == face.side())
            .map(|(_, n)| *n)
            .collect(),
    )
}

/// Key identifying a face by its distinct corner nodes; `None` for a face that is
/// collapsed to a line or point (fewer distinct corners than a face needs).
fn face_key(nodes: &[usize], dim: usize) -> Option<Vec<usize>> {
    let mut k = nodes.to_vec();
    k.sort_unstable();
    k.dedup();
    let needed = if dim == 3 { 3 } else { 2 };
    (k.len() >= needed).then_some(k)
}

/// All non-degenerate faces of the mesh that belong to exactly one element, in
/// element order. Faces collapsed to a line or a point are not faces.
pub fn external_faces(mesh: &Mesh, field: &Field) -> Vec<FaceRef> {
    let dim = mesh.dimension();
    let mut count: HashMap<Vec<usize>, usize> = HashMap::new();
    let mut all = Vec::new();
    for e in 0..mesh.element_count() {
        for f in 0..(2 * dim) as u8 {
            let face = FaceRef {
                element: e,
                face: f,
            };
            if let Some(nodes) = face_corner_nodes(mesh, field, face)
                && let Some(k) = face_key(&nodes, dim)
            {
                *count.entry(k.clone()).or_insert(0) += 1;
                all.push((face, k));
            }
        }
    }
    all.into_iter()
        .filter(|(_, k)| count[k] == 1)
        .map(|(f, _)| f)
        .collect()
}

/// Points on a regular `per_face × per_face` grid of each face, at the
/// centres of its cells in the face's (s, t) — so no point is shared by two
/// faces and none lies on an edge — in face order, mm. Used to seed tracts on
/// an aponeurosis given as a face group of a fitted mesh.
pub fn face_grid_points(geometry: &Field, faces: &[FaceRef], per_face: usize) -> Vec<[f64; 3]> {
    let n = per_face as f64;
    let mut points = Vec::with_capacity(faces.len() * per_face * per_face);
    for f in faces {
        for j in 0..per_face {
            for i in 0..per_face {
                let st = [(i as f64 + 0.5) / n, (j as f64 + 0.5) / n];
                if let Some(v) = geometry.evaluate(f.element, &f.xi(3, &st), 0) {
                    points.push([v.value[0], v.value[1], v.value[2]]);
                }
            }
        }
    }
    points
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{BoxBasis, generate_box};

    /// On the face z = 0 of a 2 × 1 element box 6 × 3 × 2 mm, 2 × 2 points
    /// per face are the cell centres (0.75, 2.25, 3.75, 5.25) × (0.75, 2.25).
    #[test]
    fn face_grid_points_are_the_cell_centres_of_each_face() {
        let g = generate_box([6.0, 3.0, 2.0], [2, 1, 1], BoxBasis::CubicHermite);
        let faces = g.mesh.group("z0").unwrap().faces.clone();
        let mut p = face_grid_points(&g.coordinates, &faces, 2);
        assert_eq!(p.len(), 8);
        p.sort_by(|a, b| (a[0], a[1]).partial_cmp(&(b[0], b[1])).unwrap());
        let mut k = 0;
        for x in [0.75, 2.25, 3.75, 5.25] {
            for y in [0.75, 2.25] {
                let q = p[k];
                assert!(
                    (q[0] - x).abs() < 1e-12 && (q[1] - y).abs() < 1e-12,
                    "{q:?}"
                );
                assert!(q[2].abs() < 1e-12);
                k += 1;
            }
        }
    }
}
