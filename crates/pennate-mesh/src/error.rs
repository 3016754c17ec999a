//! Errors of the mesh and field model.

use thiserror::Error;

use crate::labels::ValueLabel;

/// What can be wrong with a mesh or a field: identifiers, templates that refer
/// to parameters or scale factors that do not exist, undefined fields.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    #[error("node {0} is not in the mesh")]
    /// A node identifier that the mesh does not have.
    UnknownNode(u32),
    #[error("element {0} is not in the mesh")]
    /// An element identifier that the mesh does not have.
    UnknownElement(u32),
    #[error("node identifier {0} is used twice")]
    /// A node identifier given to two nodes.
    DuplicateNode(u32),
    #[error("element identifier {0} is used twice")]
    /// An element identifier given to two elements.
    DuplicateElement(u32),
    #[error(
        "element {element}: field `{field}` component {component} needs node {node} \
         parameter {label} version {version}, which that node does not define"
    )]
    /// An element template needs a nodal parameter the node does not hold.
    MissingNodeParameter {
        /// Element identifier.
        element: u32,
        /// Field name.
        field: String,
        /// Component index (0-based).
        component: usize,
        /// Node identifier.
        node: u32,
        /// The parameter's label (value or derivative).
        label: ValueLabel,
        /// The parameter's version (1-based).
        version: u16,
    },
    #[error(
        "element {element}: field `{field}` template refers to local node {local_node}, \
         but the element has only {node_count} nodes"
    )]
    /// A template refers to a local node past the element's node list.
    BadLocalNode {
        /// Element identifier.
        element: u32,
        /// Field name.
        field: String,
        /// The local node index used (0-based).
        local_node: usize,
        /// Nodes the element has.
        node_count: usize,
    },
    #[error(
        "element {element}: field `{field}` template uses scale factor {index} \
         but the element has only {count}"
    )]
    /// A template uses a scale factor past the element's scale factor set.
    BadScaleFactor {
        /// Element identifier.
        element: u32,
        /// Field name.
        field: String,
        /// The scale factor index used (0-based).
        index: usize,
        /// Scale factors the element has.
        count: usize,
    },
    #[error("element {element}: field `{field}` is not defined there")]
    /// The field is not defined on the element.
    FieldUndefined {
        /// Element identifier.
        element: u32,
        /// Field name.
        field: String,
    },
    #[error(
        "element {element}: field `{field}` component {component} template has {got} \
         functions but its basis has {expected}"
    )]
    /// A component template's function count differs from its basis's.
    TemplateSize {
        /// Element identifier.
        element: u32,
        /// Field name.
        field: String,
        /// Component index (0-based).
        component: usize,
        /// Functions in the template.
        got: usize,
        /// Functions in the basis.
        expected: usize,
    },
    #[error("field `{field}`: {message}")]
    /// Any other inconsistency of one field.
    Field {
        /// Field name.
        field: String,
        /// What is wrong.
        message: String,
    },
    #[error("{0}")]
    /// Any other inconsistency of the mesh.
    Invalid(String),
    #[error(
        "{what}: {elements} elements would need about {} of memory and {} are \
         available; use fewer elements",
        gib(*needed_bytes),
        gib(*available_bytes)
    )]
    /// A requested mesh that would not fit in the machine's memory (refused
    /// before anything is allocated).
    TooLarge {
        /// What was requested (e.g. `box 1000×1000×200 quadratic-lagrange`).
        what: String,
        /// Elements it would have.
        elements: u64,
        /// Estimated memory (bytes).
        needed_bytes: u64,
        /// Memory available (bytes).
        available_bytes: u64,
    },
}

/// Bytes as GiB (or MiB below 1 GiB), for messages.
fn gib(bytes: u64) -> String {
    let g = bytes as f64 / (1u64 << 30) as f64;
    if g >= 1.0 {
        format!("{g:.1} GiB")
    } else {
        format!("{:.0} MiB", bytes as f64 / (1u64 << 20) as f64)
    }
}
