//! Several bodies in one mesh: the disjoint union of meshes and their
//! geometric fields, nodes and elements renumbered side by side (no node
//! shared, so the bodies stay separate however close they lie), groups
//! kept under the body's name (`BODY.GROUP`). A solver then holds every body's
//! unknowns in one global system, block-diagonal but for contact couplings.

use crate::error::MeshError;
use crate::field::Field;
use crate::generate::Generated;
use crate::mesh::{FaceRef, Mesh};
use crate::region::Region;

/// One body of a union: its name, mesh and geometric field.
pub struct UnionPart<'a> {
    /// The body's name (prefix of its groups in the union).
    pub name: &'a str,
    /// The body's mesh (3-D).
    pub mesh: &'a Mesh,
    /// Its coordinate field.
    pub coordinates: &'a Field,
}

/// Where each body's nodes and elements lie in the union.
#[derive(Clone, Debug, PartialEq)]
pub struct BodyRange {
    /// The body's name.
    pub name: String,
    /// Node indices of the union that are the body's (in its own order).
    pub nodes: std::ops::Range<usize>,
    /// Element indices of the union that are the body's.
    pub elements: std::ops::Range<usize>,
    /// The body's own node identifiers (as its input numbered them), one per
    /// node of `nodes`, in order.
    pub node_ids: Vec<u32>,
    /// The body's own element identifiers, one per element of `elements`.
    pub element_ids: Vec<u32>,
}

/// The disjoint union of `parts` (in order): node and element identifiers are
/// 1.. in union order, every group of body `B` named `B.GROUP`, and a group `B`
/// with all of body `B`'s elements and nodes. Refused (naming the body): a part
/// that is not 3-D or whose field is undefined on one of its elements.
pub fn disjoint_union(parts: &[UnionPart]) -> Result<(Generated, Vec<BodyRange>), MeshError> {
    let mut mesh = Mesh::new(3);
    let mut coordinates = Field::coordinates(3);
    let mut ranges = Vec::with_capacity(parts.len());
    for part in parts {
        if part.mesh.dimension() != 3 {
            return Err(MeshError::Invalid(format!(
                "body '{}': its mesh is {}-D; bodies must be 3-D",
                part.name,
                part.mesh.dimension()
            )));
        }
        let node0 = mesh.node_count();
        let element0 = mesh.element_count();
        for n in 0..part.mesh.node_count() {
            let i = mesh.add_node((node0 + n + 1) as u32)?;
            if let Some(t) = part.coordinates.node_template(n) {
                coordinates.define_node(i, t.clone());
                let (from, to) = (part.coordinates.node_dofs(n), coordinates.node_dofs(i));
                let values = part.coordinates.values()[from].to_vec();
                coordinates.values_mut()[to].copy_from_slice(&values);
            }
        }
        for (e, el) in part.mesh.elements().iter().enumerate() {
            let nodes = el.nodes.iter().map(|n| n + node0).collect();
            let i = mesh.add_element((element0 + e + 1) as u32, nodes)?;
            let def = part.coordinates.element_def(e).cloned().ok_or_else(|| {
                MeshError::Invalid(format!(
                    "body '{}': the coordinates are not defined on element {}",
                    part.name, el.id
                ))
            })?;
            coordinates.define_element(&mesh, i, def)?;
        }
        for g in part.mesh.group_names() {
            let from = part.mesh.group(g).expect("named group");
            let to = mesh.group_mut(&format!("{}.{g}", part.name));
            to.nodes = from.nodes.iter().map(|n| n + node0).collect();
            to.elements = from.elements.iter().map(|e| e + element0).collect();
            to.faces = from
                .faces
                .iter()
                .map(|f| FaceRef::new(f.element + element0, f.axis(), f.side()))
                .collect();
        }
        let whole = mesh.group_mut(part.name);
        whole.nodes = (node0..node0 + part.mesh.node_count()).collect();
        whole.elements = (element0..element0 + part.mesh.element_count()).collect();
        ranges.push(BodyRange {
            name: part.name.to_string(),
            nodes: node0..mesh.node_count(),
            elements: element0..mesh.element_count(),
            node_ids: part.mesh.node_ids().to_vec(),
            element_ids: part.mesh.elements().iter().map(|e| e.id).collect(),
        });
    }
    Ok((Generated { mesh, coordinates }, ranges))
}

/// Body `body` of a region whose mesh is a disjoint union (the inverse of
/// [`disjoint_union`] for one part): the elements of group `body` and the
/// nodes they use, renumbered 1.. in union order; each field defined there
/// restricted to them (element definitions copied, so Hermite scale factors
/// and versions stay); the union's groups `body.GROUP` as `GROUP`. What a
/// Zinc or ParaView user loads to see one body alone. Refused: no element
/// group `body`.
pub fn body_region(region: &Region, body: &str) -> Result<Region, MeshError> {
    // 1.. in union order
    sub_region(region, body, |i, _| (i + 1) as u32, |i, _| (i + 1) as u32)
}

/// [`body_region`] of the body `range` describes, its nodes and elements
/// numbered as the body's input numbered them ([`BodyRange::node_ids`]), so
/// that a body read from an EX file numbered from 101 is written back with
/// 101.. (what a user comparing with the input, or with Zinc, expects).
/// Refused: `range` is not a body of this region's union.
pub fn body_region_as_input(region: &Region, range: &BodyRange) -> Result<Region, MeshError> {
    let input_node =
        |n: usize| (range.nodes.contains(&n)).then(|| range.node_ids.get(n - range.nodes.start));
    let input_element = |e: usize| {
        (range.elements.contains(&e)).then(|| range.element_ids.get(e - range.elements.start))
    };
    let whole = (region.mesh.group(&range.name)).ok_or_else(|| {
        MeshError::Invalid(format!(
            "no body '{}' (an element group of that name)",
            range.name
        ))
    })?;
    // disjoint_union keeps group BODY inside the body's ranges; anything
    // else is another mesh's range, refused rather than numbered wrongly
    let inside = whole.elements.iter().all(|&e| {
        input_element(e).flatten().is_some()
            && (region.mesh.element(e).nodes.iter()).all(|&n| input_node(n).flatten().is_some())
    });
    if !inside {
        return Err(MeshError::Invalid(format!(
            "body '{}': its elements or nodes lie outside its range in the union",
            range.name
        )));
    }
    sub_region(
        region,
        &range.name,
        |_, n| input_node(n).flatten().copied().unwrap_or_default(),
        |_, e| input_element(e).flatten().copied().unwrap_or_default(),
    )
}

/// The sub-region of element group `body` (see [`body_region`]): its node
/// `i`, union node `n`, identified by `node_id(i, n)`; its element `i`,
/// union element `e`, by `element_id(i, e)`.
fn sub_region(
    region: &Region,
    body: &str,
    node_id: impl Fn(usize, usize) -> u32,
    element_id: impl Fn(usize, usize) -> u32,
) -> Result<Region, MeshError> {
    let whole = (region.mesh.group(body)).ok_or_else(|| {
        MeshError::Invalid(format!("no body '{body}' (an element group of that name)"))
    })?;
    let mut elements = whole.elements.clone();
    elements.sort_unstable();
    let mut node_of = vec![usize::MAX; region.mesh.node_count()];
    let mut nodes = Vec::new();
    for &e in &elements {
        for &n in &region.mesh.element(e).nodes {
            if node_of[n] == usize::MAX {
                node_of[n] = 0;
                nodes.push(n);
            }
        }
    }
    nodes.sort_unstable();
    let mut mesh = Mesh::new(region.mesh.dimension());
    for (i, &n) in nodes.iter().enumerate() {
        node_of[n] = mesh.add_node(node_id(i, n))?;
    }
    let mut element_of = vec![usize::MAX; region.mesh.element_count()];
    for (i, &e) in elements.iter().enumerate() {
        let local = region
            .mesh
            .element(e)
            .nodes
            .iter()
            .map(|&n| node_of[n])
            .collect();
        element_of[e] = mesh.add_element(element_id(i, e), local)?;
    }
    let prefix = format!("{body}.");
    for g in &region.mesh.groups {
        let Some(name) = g.name.strip_prefix(&prefix) else {
            continue;
        };
        let to = mesh.group_mut(name);
        to.nodes = (g.nodes.iter())
            .filter(|&&n| n < node_of.len() && node_of[n] != usize::MAX)
            .map(|&n| node_of[n])
            .collect();
        to.elements = (g.elements.iter())
            .filter(|&&e| element_of[e] != usize::MAX)
            .map(|&e| element_of[e])
            .collect();
        to.faces = (g.faces.iter())
            .filter(|f| element_of[f.element] != usize::MAX)
            .map(|f| FaceRef::new(element_of[f.element], f.axis(), f.side()))
            .collect();
    }
    let fields = (region.fields.iter())
        .map(|f| restrict_field(f, &mesh, &nodes, &elements))
        .collect::<Result<Vec<_>, _>>()?;
    Ok(Region {
        path: region.path.clone(),
        mesh,
        fields,
        datapoints: None,
    })
}

/// `field` on the sub-mesh `mesh` whose node `i` is `nodes[i]` and element
/// `i` is `elements[i]` of the field's own mesh.
fn restrict_field(
    field: &Field,
    mesh: &Mesh,
    nodes: &[usize],
    elements: &[usize],
) -> Result<Field, MeshError> {
    let names: Vec<&str> = field.component_names().iter().map(String::as_str).collect();
    let mut out = Field::new(&field.name, field.kind, field.coordinate_system, &names);
    for (i, &n) in nodes.iter().enumerate() {
        if let Some(t) = field.node_template(n) {
            out.define_node(i, t.clone());
            let values = field.values()[field.node_dofs(n)].to_vec();
            let to = out.node_dofs(i);
            out.values_mut()[to].copy_from_slice(&values);
        }
    }
    for (i, &e) in elements.iter().enumerate() {
        if let Some(def) = field.element_def(e) {
            out.define_element(mesh, i, def.clone())?;
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::generate::{BoxBasis, generate_box};

    #[test]
    fn two_boxes_side_by_side_keep_their_geometry_and_groups() {
        let a = generate_box([1.0, 1.0, 1.0], [2, 2, 1], BoxBasis::LinearLagrange);
        let b = generate_box([1.0, 2.0, 1.0], [3, 1, 2], BoxBasis::QuadraticLagrange);
        let (u, ranges) = disjoint_union(&[
            UnionPart {
                name: "a",
                mesh: &a.mesh,
                coordinates: &a.coordinates,
            },
            UnionPart {
                name: "b",
                mesh: &b.mesh,
                coordinates: &b.coordinates,
            },
        ])
        .unwrap();
        assert_eq!(u.mesh.element_count(), 4 + 6);
        assert_eq!(
            u.mesh.node_count(),
            a.mesh.node_count() + b.mesh.node_count()
        );
        assert_eq!(ranges[1].elements, 4..10);
        // the same point of element 2 of b, evaluated in b and in the union
        let xi = [0.3, 0.6, 0.9];
        let in_b = b.coordinates.evaluate(2, &xi, 0).unwrap().value;
        let in_u = u.coordinates.evaluate(6, &xi, 0).unwrap().value;
        assert_eq!(in_b, in_u);
        let top = u.mesh.group("b.z1").unwrap();
        assert_eq!(top.faces.len(), b.mesh.group("z1").unwrap().faces.len());
        assert!(top.faces.iter().all(|f| f.element >= 4 && f.side() == 1));
        assert_eq!(u.mesh.group("a").unwrap().elements, vec![0, 1, 2, 3]);
        // body b back out of the union: the same mesh, geometry and groups
        let region = Region {
            path: "/".into(),
            mesh: u.mesh.clone(),
            fields: vec![u.coordinates.clone()],
            datapoints: None,
        };
        let back = body_region(&region, "b").unwrap();
        assert_eq!(back.mesh.element_count(), b.mesh.element_count());
        assert_eq!(back.mesh.node_count(), b.mesh.node_count());
        assert_eq!(back.fields[0].values(), b.coordinates.values());
        for e in 0..b.mesh.element_count() {
            assert_eq!(back.mesh.element(e).nodes, b.mesh.element(e).nodes);
            let (x, y) = (
                back.fields[0].evaluate(e, &xi, 1),
                b.coordinates.evaluate(e, &xi, 1),
            );
            assert_eq!(x.unwrap().dxi, y.unwrap().dxi);
        }
        for g in b.mesh.group_names() {
            let (x, y) = (back.mesh.group(g).unwrap(), b.mesh.group(g).unwrap());
            assert_eq!(
                (&x.nodes, &x.elements, &x.faces),
                (&y.nodes, &y.elements, &y.faces),
                "{g}"
            );
        }
        assert!(body_region(&region, "c").is_err());
    }

    #[test]
    fn a_body_comes_back_with_the_identifiers_its_input_gave_it() {
        let a = generate_box([1.0, 1.0, 1.0], [2, 2, 1], BoxBasis::LinearLagrange);
        let b = generate_box([1.0, 2.0, 1.0], [3, 1, 2], BoxBasis::QuadraticLagrange);
        // body b as an EX file numbering nodes from 101 and elements from 501
        let mut numbered = Mesh::new(3);
        for n in 0..b.mesh.node_count() {
            numbered.add_node(101 + n as u32).unwrap();
        }
        for (e, el) in b.mesh.elements().iter().enumerate() {
            numbered
                .add_element(501 + e as u32, el.nodes.clone())
                .unwrap();
        }
        let (u, ranges) = disjoint_union(&[
            UnionPart {
                name: "a",
                mesh: &a.mesh,
                coordinates: &a.coordinates,
            },
            UnionPart {
                name: "b",
                mesh: &numbered,
                coordinates: &b.coordinates,
            },
        ])
        .unwrap();
        // the union itself numbers 1.. (one system of identifiers)
        assert_eq!(
            u.mesh.node_id(a.mesh.node_count()),
            a.mesh.node_count() as u32 + 1
        );
        let region = Region {
            path: "/".into(),
            mesh: u.mesh.clone(),
            fields: vec![u.coordinates.clone()],
            datapoints: None,
        };
        let back = body_region_as_input(&region, &ranges[1]).unwrap();
        let expect: Vec<u32> = (101..101 + b.mesh.node_count() as u32).collect();
        assert_eq!(back.mesh.node_ids(), &expect[..]);
        let ids: Vec<u32> = back.mesh.elements().iter().map(|e| e.id).collect();
        assert_eq!(ids, (501..507).collect::<Vec<u32>>());
        // the same region as body_region's but for the identifiers
        let plain = body_region(&region, "b").unwrap();
        assert_eq!(back.fields[0].values(), plain.fields[0].values());
        for e in 0..plain.mesh.element_count() {
            assert_eq!(back.mesh.element(e).nodes, plain.mesh.element(e).nodes);
        }
        assert_eq!(plain.mesh.node_id(0), 1);
        // body a, numbered 1.. by its generator, stays 1..
        let a_back = body_region_as_input(&region, &ranges[0]).unwrap();
        assert_eq!(a_back.mesh.node_ids(), a.mesh.node_ids());
        // a range that is not the named body's is refused
        let mut wrong = ranges[0].clone();
        wrong.name = "b".into();
        let err = body_region_as_input(&region, &wrong)
            .unwrap_err()
            .to_string();
        assert!(err.contains("body 'b'") && err.contains("outside"), "{err}");
    }
}
