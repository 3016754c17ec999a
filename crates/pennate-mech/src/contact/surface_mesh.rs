//! A rigid master given as a 2-D surface mesh (a bone surface exported from
//! Zinc/CMGUI as 2-D Lagrange or cubic Hermite elements): the master faces
//! are the elements themselves ([`FaceRef::surface_element`]), projected on
//! and searched exactly as a volume mesh's boundary faces
//! ([`MeshSurface`]: pennate-mesh's closest-point projection, the face-box
//! tree).
//!
//! **Which side is outside.** A 2-D element has no interior to point away
//! from, so the outward normal is the element's own orientation,
//! x_ξ1 × x_ξ2 (the normal Zinc/CMGUI draw a 2-D element's front with),
//! or its reverse for every element when `flip_normals` is set. That one
//! rule only means something if all elements agree, so the orientation is
//! checked across shared edges: two elements sharing an edge must run it in
//! opposite directions (as the triangles of a closed STL must). An element
//! that disagrees is refused by name rather than silently turned: for an
//! open surface nothing but the user's data says which side the muscle is
//! on, and a turned element in an export is more often a meshing error to
//! be seen than one to be guessed. Each connected piece is checked on its
//! own (a tibia and a fibula in one file are two pieces): a closed piece
//! (every edge of its elements shared by two of them) must enclose a
//! positive volume with its normals — they point out of the bone, as for
//! an STL — so an inside-out closed piece is refused, naming its lowest
//! element. An open piece has no inside, so which side of it the muscle is
//! on is the user's to give (the elements' orientation, or `flip_normals`).
//!
//! An element with a collapsed edge (two corners on one node, as at the
//! pole of a sphere-like Zinc export) is refused: along that edge
//! x_ξ1 × x_ξ2 = 0, so a point projecting there has no normal and no gap.

use std::collections::{HashMap, VecDeque};

use pennate_math::vec3::{cross, dot, norm};
use pennate_mesh::faces::element_corner_nodes;
use pennate_mesh::{FaceProjector, FaceRef, Field, Mesh};

use super::mesh_master::MeshSurface;

/// A 2-D element's boundary loop in the sense of x_ξ1 × x_ξ2 (corner bits
/// ξ1 = bit 0, ξ2 = bit 1): (0,0) → (1,0) → (1,1) → (0,1).
const LOOP: [(usize, usize); 4] = [(0, 1), (1, 3), (3, 2), (2, 0)];

/// Per undirected edge (its two nodes, lower first), the elements running
/// it, each with whether it runs from the lower node to the higher.
type EdgeUses = HashMap<(usize, usize), Vec<(usize, bool)>>;

/// An element's neighbour across an edge: (neighbour, whether the two run
/// the shared edge the same way — then their normals are opposite —, the
/// edge's nodes).
type Neighbour = (usize, bool, (usize, usize));

impl MeshSurface {
    /// The elements of the 2-D mesh `mesh` with geometry `geometry` (mm, three
    /// components) as a master surface whose outward normal is each element's
    /// x_ξ1 × x_ξ2, or its reverse with `flip_normals` (see the module doc).
    /// Refused, naming the element or node by its identifier: a mesh that is
    /// not 2-D, no elements, geometry that is not 3-component or not finite,
    /// an element without geometry or without a normal, an element with a
    /// collapsed edge, an edge shared by more than two elements, an element
    /// oriented against its neighbours (or a surface that cannot be
    /// oriented), a closed piece whose normals point inwards.
    pub fn of_surface_mesh(
        mesh: &Mesh,
        geometry: &Field,
        flip_normals: bool,
    ) -> Result<MeshSurface, String> {
        check_surface_geometry(mesh, geometry)?;
        let faces: Vec<FaceRef> = (0..mesh.element_count())
            .map(FaceRef::surface_element)
            .collect();
        let projector = FaceProjector::new(geometry, &faces);
        if let Some(missing) =
            (0..faces.len()).find(|&e| projector.faces().get(e) != Some(&faces[e]))
        {
            return Err(format!(
                "element {} has no geometry to project on",
                mesh.element(missing).id
            ));
        }
        for (k, f) in faces.iter().enumerate() {
            let ev = projector.face_poly(k).eval(0.5, 0.5);
            if !(norm(cross(ev.ds, ev.dt)) > 0.0) {
                return Err(format!(
                    "element {} has no normal at its centre (collapsed to a line or a point)",
                    mesh.element(f.element).id
                ));
            }
        }
        let uses = edge_uses(mesh, geometry)?;
        let pieces = check_orientation(mesh, &uses)?;
        let sign = if flip_normals { -1.0 } else { 1.0 };
        check_closed_pieces(mesh, &projector, &uses, &pieces, sign)?;
        Ok(MeshSurface::with_orientation(
            projector,
            vec![sign; faces.len()],
        ))
    }
}

/// A 2-D mesh with a finite 3-component geometry, else the error.
fn check_surface_geometry(mesh: &Mesh, geometry: &Field) -> Result<(), String> {
    if mesh.dimension() != 2 {
        return Err(format!(
            "the mesh has {}-D elements; a surface mesh has 2-D elements",
            mesh.dimension()
        ));
    }
    if mesh.element_count() == 0 {
        return Err("the surface mesh has no elements".into());
    }
    if geometry.component_count() != 3 {
        return Err(format!(
            "the geometry has {} components; a surface in space needs x, y and z",
            geometry.component_count()
        ));
    }
    for node in 0..mesh.node_count() {
        for (dof, c, label, _) in geometry.node_parameters(node) {
            let v = geometry.values()[dof];
            if v.is_finite() {
                continue;
            }
            let user = mesh.elements().iter().find(|el| el.nodes.contains(&node));
            let of = user.map_or(String::new(), |el| format!(" (of element {})", el.id));
            return Err(format!(
                "node {}{of} has a non-finite coordinate: component {} {label:?} = {v}",
                mesh.node_id(node),
                ["x", "y", "z"][c.min(2)]
            ));
        }
    }
    Ok(())
}

/// Every element's boundary edges with the direction it runs them; an
/// element with a collapsed edge, or an edge of more than two elements, is
/// refused.
fn edge_uses(mesh: &Mesh, geometry: &Field) -> Result<EdgeUses, String> {
    let mut uses: EdgeUses = HashMap::new();
    for e in 0..mesh.element_count() {
        let corners = element_corner_nodes(mesh, geometry, e)
            .filter(|c| c.len() == 4)
            .ok_or_else(|| format!("element {} has no corner nodes", mesh.element(e).id))?;
        for (a, b) in LOOP {
            let (na, nb) = (corners[a], corners[b]);
            if na == nb {
                return Err(collapsed_edge(mesh, e, na));
            }
            uses.entry((na.min(nb), na.max(nb)))
                .or_default()
                .push((e, na < nb));
        }
    }
    // the lowest such edge, so that the message does not depend on the
    // map's order
    let mut shared: Vec<_> = uses.iter().filter(|(_, l)| l.len() > 2).collect();
    shared.sort_unstable_by_key(|(edge, _)| **edge);
    if let Some(&(&(a, b), list)) = shared.first() {
        let ids: Vec<String> = list
            .iter()
            .map(|(e, _)| mesh.element(*e).id.to_string())
            .collect();
        return Err(format!(
            "the edge from node {} to node {} is shared by {} elements ({}): an edge of a \
             surface bounds one or two elements",
            mesh.node_id(a),
            mesh.node_id(b),
            list.len(),
            ids.join(", ")
        ));
    }
    Ok(uses)
}

/// The refusal of element `e`, two of whose corners are node `node`.
fn collapsed_edge(mesh: &Mesh, e: usize, node: usize) -> String {
    format!(
        "element {} has a collapsed edge (two of its corners are node {}, as at a pole): \
         its normal x_ξ1 × x_ξ2 vanishes along that edge, so a point projecting there has \
         no gap; split the pole into triangles of distinct nodes in the mesher, or give the \
         bone as an STL",
        mesh.element(e).id,
        mesh.node_id(node)
    )
}

/// Refuses an element whose x_ξ1 × x_ξ2 disagrees with its neighbours'
/// (by a breadth-first walk over shared edges, the elements of each
/// connected piece split into the two orientations; the smaller side is
/// the one named), or a piece that cannot be oriented at all. Returns the
/// connected pieces (element indices).
fn check_orientation(mesh: &Mesh, uses: &EdgeUses) -> Result<Vec<Vec<usize>>, String> {
    let n = mesh.element_count();
    let next = neighbours(n, uses);
    let mut parity: Vec<Option<bool>> = vec![None; n];
    let mut pieces = Vec::new();
    for root in 0..n {
        if parity[root].is_some() {
            continue;
        }
        parity[root] = Some(false);
        let mut piece = vec![root];
        let mut queue = VecDeque::from([root]);
        while let Some(e) = queue.pop_front() {
            let pe = parity[e] == Some(true);
            for &(o, turned, edge) in &next[e] {
                // o is turned against the root iff e is, or their normals
                // are opposite — not both
                let want = pe ^ turned;
                match parity[o] {
                    None => {
                        parity[o] = Some(want);
                        piece.push(o);
                        queue.push_back(o);
                    }
                    Some(p) if p == want => {}
                    Some(_) => {
                        return Err(format!(
                            "the surface cannot be oriented (a Möbius-like band): element {} \
                             and element {} disagree across the edge from node {} to node {} \
                             whichever way the elements are turned",
                            mesh.element(e).id,
                            mesh.element(o).id,
                            mesh.node_id(edge.0),
                            mesh.node_id(edge.1)
                        ));
                    }
                }
            }
        }
        let turned: Vec<usize> = piece
            .iter()
            .copied()
            .filter(|&e| parity[e] == Some(true))
            .collect();
        if !turned.is_empty() {
            return Err(disagreement(mesh, &piece, &turned, &parity, &next));
        }
        pieces.push(piece);
    }
    Ok(pieces)
}

/// Refuses a closed piece (every edge of its elements shared by two of
/// them) whose normals, `sign` · x_ξ1 × x_ξ2, enclose a non-positive
/// volume: they point into the bone. Open pieces are left as given.
fn check_closed_pieces(
    mesh: &Mesh,
    projector: &FaceProjector,
    uses: &EdgeUses,
    pieces: &[Vec<usize>],
    sign: f64,
) -> Result<(), String> {
    let mut open = vec![false; mesh.element_count()];
    for list in uses.values().filter(|l| l.len() == 1) {
        open[list[0].0] = true;
    }
    for piece in pieces.iter().filter(|p| !p.iter().any(|&e| open[e])) {
        let volume = sign * enclosed_volume(projector, piece);
        if volume > 0.0 {
            continue;
        }
        let lowest = piece.iter().map(|&e| mesh.element(e).id).min().unwrap_or(0);
        let fix = if pieces.len() > 1 {
            "reverse that piece's elements' ξ1/ξ2 in the exporter (for Hermite, swap the \
             d/ds1 and d/ds2 derivatives too), or, if every piece is so, toggle flip_normals"
        } else if sign < 0.0 {
            "remove flip_normals"
        } else {
            "set flip_normals = true"
        };
        return Err(format!(
            "the closed piece of the surface with element {lowest} ({} elements) has its \
             normals ({}x_ξ1 × x_ξ2) pointing into the volume it encloses ({volume:.4e} mm³): \
             a closed master's normals point out of the bone; {fix}",
            piece.len(),
            if sign < 0.0 { "−" } else { "" }
        ));
    }
    Ok(())
}

/// Per element, its [`Neighbour`]s in element order, so that the walk, and
/// so the message, do not depend on the map's order.
fn neighbours(n: usize, uses: &EdgeUses) -> Vec<Vec<Neighbour>> {
    let mut next: Vec<Vec<Neighbour>> = vec![Vec::new(); n];
    for (&edge, list) in uses {
        if let [(e1, f1), (e2, f2)] = list[..] {
            next[e1].push((e2, f1 == f2, edge));
            next[e2].push((e1, f1 == f2, edge));
        }
    }
    for list in &mut next {
        list.sort_unstable_by_key(|&(o, _, edge)| (o, edge));
    }
    next
}

/// The message for a piece `piece` of which `turned` are oriented against
/// its first element: names the first element of the smaller side that has
/// a neighbour on the other side (the piece is connected, so one has), and
/// that neighbour.
fn disagreement(
    mesh: &Mesh,
    piece: &[usize],
    turned: &[usize],
    parity: &[Option<bool>],
    next: &[Vec<Neighbour>],
) -> String {
    let minority = turned.len() * 2 <= piece.len();
    let side = |e: usize| (parity[e] == Some(true)) == minority;
    let mut named: Vec<usize> = piece.iter().copied().filter(|&e| side(e)).collect();
    named.sort_unstable();
    let (e, (o, _, edge)) = named
        .iter()
        .find_map(|&e| next[e].iter().find(|(o, _, _)| !side(*o)).map(|n| (e, *n)))
        .expect("a connected piece with two sides has an edge between them");
    format!(
        "element {} is oriented against its neighbour element {}: both run the edge from \
         node {} to node {} the same way, so their x_ξ1 × x_ξ2 normals point to opposite sides \
         ({} of the {} elements of that connected surface are turned so); reverse the \
         element's ξ1/ξ2 in the exporter (for Hermite, swap the d/ds1 and d/ds2 derivatives \
         too) or set flip_normals, so that every element's normal points to one side",
        mesh.element(e).id,
        mesh.element(o).id,
        mesh.node_id(edge.0),
        mesh.node_id(edge.1),
        named.len(),
        piece.len()
    )
}

/// The volume the faces `faces` enclose with their x_s × x_t normals (mm³),
/// V = ⅓ ∮ x·n dA (divergence theorem), by 6 × 6 Gauss points per face
/// (exact for bicubic faces: x·(x_s × x_t) has degree ≤ 3 + 2 + 3 = 8 per
/// direction, and 6 points integrate degree 11).
fn enclosed_volume(projector: &FaceProjector, faces: &[usize]) -> f64 {
    let (points, weights) = pennate_mesh::quadrature::gauss_legendre(6);
    let mut volume = 0.0;
    for &k in faces {
        let poly = projector.face_poly(k);
        for (s, ws) in points.iter().zip(&weights) {
            for (t, wt) in points.iter().zip(&weights) {
                let ev = poly.eval(*s, *t);
                volume += ws * wt * dot(ev.x, cross(ev.ds, ev.dt)) / 3.0;
            }
        }
    }
    volume
}
