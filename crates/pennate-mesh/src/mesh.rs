//! Mesh topology: nodes, elements (with their local node lists), lower-dimensional
//! face/line meshes kept from files, and named groups.

use std::collections::HashMap;

use crate::error::MeshError;

/// One element of the top-dimensional mesh (or of a face/line mesh).
#[derive(Clone, Debug, PartialEq)]
pub struct Element {
    /// Identifier as written in EX files (unique within its mesh).
    pub id: u32,
    /// Local node list: indices into the mesh's node table. Repeated entries are
    /// allowed (collapsed elements).
    pub nodes: Vec<usize>,
    /// Identifiers of the face elements of each local face (`Faces:` in EX files), in
    /// the order ξ1=0, ξ1=1, ξ2=0, ξ2=1, ξ3=0, ξ3=1; 0 where no face element exists.
    /// Empty when the mesh has no face mesh.
    pub faces: Vec<u32>,
}

/// A face or line mesh read from a file (topology only; fields are inherited from
/// the parent elements).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct LowerMesh {
    /// Dimension of its elements (2 faces, 1 lines).
    pub dimension: usize,
    /// Its elements.
    pub elements: Vec<Element>,
}

/// A named set of nodes, elements and faces (Zinc group, CMISS group).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Group {
    /// Group name.
    pub name: String,
    /// Node indices.
    pub nodes: Vec<usize>,
    /// Top-dimensional element indices.
    pub elements: Vec<usize>,
    /// Faces of top-dimensional elements.
    pub faces: Vec<FaceRef>,
    /// Face-mesh and line-mesh element identifiers, as read from an EX file (kept so
    /// a read–write round trip preserves them).
    pub lower_ids: Vec<(usize, Vec<u32>)>,
}

/// Nodes and elements of one region.
#[derive(Clone, Debug, Default)]
pub struct Mesh {
    dimension: usize,
    node_ids: Vec<u32>,
    node_lookup: HashMap<u32, usize>,
    elements: Vec<Element>,
    element_lookup: HashMap<u32, usize>,
    /// Face (dimension − 1) and line (dimension − 2) meshes read from a file.
    pub lower: Vec<LowerMesh>,
    /// Named groups of nodes, elements and faces.
    pub groups: Vec<Group>,
}

impl Mesh {
    /// An empty mesh of `dimension`-dimensional elements (1–3).
    pub fn new(dimension: usize) -> Mesh {
        assert!((1..=3).contains(&dimension));
        Mesh {
            dimension,
            ..Default::default()
        }
    }

    /// Dimension of the top elements (1–3).
    pub fn dimension(&self) -> usize {
        self.dimension
    }

    /// Adds a node with the given identifier and returns its index.
    pub fn add_node(&mut self, id: u32) -> Result<usize, MeshError> {
        if self.node_lookup.contains_key(&id) {
            return Err(MeshError::DuplicateNode(id));
        }
        let i = self.node_ids.len();
        self.node_ids.push(id);
        self.node_lookup.insert(id, i);
        Ok(i)
    }

    /// Adds an element whose local nodes are given as node *indices*.
    pub fn add_element(&mut self, id: u32, nodes: Vec<usize>) -> Result<usize, MeshError> {
        if self.element_lookup.contains_key(&id) {
            return Err(MeshError::DuplicateElement(id));
        }
        if let Some(&bad) = nodes.iter().find(|&&n| n >= self.node_ids.len()) {
            return Err(MeshError::Invalid(format!(
                "element {id}: node index {bad} out of range"
            )));
        }
        let i = self.elements.len();
        self.elements.push(Element {
            id,
            nodes,
            faces: Vec::new(),
        });
        self.element_lookup.insert(id, i);
        Ok(i)
    }

    /// Number of nodes.
    pub fn node_count(&self) -> usize {
        self.node_ids.len()
    }
    /// Number of top-dimensional elements.
    pub fn element_count(&self) -> usize {
        self.elements.len()
    }
    /// The identifier of node index `index` (as in EX files).
    pub fn node_id(&self, index: usize) -> u32 {
        self.node_ids[index]
    }
    /// All node identifiers, by index.
    pub fn node_ids(&self) -> &[u32] {
        &self.node_ids
    }
    /// The index of node identifier `id`.
    pub fn node_index(&self, id: u32) -> Option<usize> {
        self.node_lookup.get(&id).copied()
    }
    /// Element index `index`.
    pub fn element(&self, index: usize) -> &Element {
        &self.elements[index]
    }
    /// Element index `index`, to change.
    pub fn element_mut(&mut self, index: usize) -> &mut Element {
        &mut self.elements[index]
    }
    /// All elements, by index.
    pub fn elements(&self) -> &[Element] {
        &self.elements
    }
    /// The index of element identifier `id`.
    pub fn element_index(&self, id: u32) -> Option<usize> {
        self.element_lookup.get(&id).copied()
    }

    /// The group named `name`.
    pub fn group(&self, name: &str) -> Option<&Group> {
        self.groups.iter().find(|g| g.name == name)
    }

    /// Returns the group called `name`, creating an empty one if needed.
    pub fn group_mut(&mut self, name: &str) -> &mut Group {
        if let Some(i) = self.groups.iter().position(|g| g.name == name) {
            &mut self.groups[i]
        } else {
            self.groups.push(Group {
                name: name.to_string(),
                ..Default::default()
            });
            self.groups.last_mut().unwrap()
        }
    }

    /// Names of all groups, in order.
    pub fn group_names(&self) -> Vec<&str> {
        self.groups.iter().map(|g| g.name.as_str()).collect()
    }
}

/// Face `face` of top-dimensional element index `element`. Local faces are numbered
/// `2·axis + side`: 0 = ξ1=0, 1 = ξ1=1, 2 = ξ2=0, 3 = ξ2=1, 4 = ξ3=0, 5 = ξ3=1 (the
/// order of Zinc's `Faces:` lists).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub struct FaceRef {
    /// Top-dimensional element index.
    pub element: usize,
    /// Local face number `2·axis + side`.
    pub face: u8,
}

impl FaceRef {
    /// Face of `element` where ξ_{axis+1} = `side` (0 or 1).
    pub fn new(element: usize, axis: usize, side: usize) -> FaceRef {
        FaceRef {
            element,
            face: (2 * axis + side) as u8,
        }
    }
    /// A 2-D element as a face of itself: the ξ3 = 0 face of an element that
    /// has no ξ3 (the basis is constant along it), so the face coordinates
    /// (s, t) are (ξ1, ξ2) and x_s × x_t is the element's ξ1 × ξ2 normal. For
    /// projecting onto the elements of a surface mesh (a bone exported from
    /// Zinc as 2-D elements) with the faces' machinery
    /// ([`crate::FaceProjector`]).
    pub fn surface_element(element: usize) -> FaceRef {
        FaceRef::new(element, 2, 0)
    }
    /// The ξ direction held fixed on this face.
    pub fn axis(self) -> usize {
        (self.face / 2) as usize
    }
    /// 0 for ξ = 0, 1 for ξ = 1.
    pub fn side(self) -> usize {
        (self.face % 2) as usize
    }
    /// The free ξ directions of a face of a `dim`-dimensional element, ascending.
    pub fn free_axes(self, dim: usize) -> Vec<usize> {
        (0..dim).filter(|&a| a != self.axis()).collect()
    }
    /// Element ξ of face coordinates `st` (one per free axis).
    pub fn xi(self, dim: usize, st: &[f64]) -> [f64; 3] {
        let mut xi = [0.0; 3];
        xi[self.axis()] = self.side() as f64;
        for (k, a) in self.free_axes(dim).into_iter().enumerate() {
            xi[a] = st[k];
        }
        xi
    }
}
