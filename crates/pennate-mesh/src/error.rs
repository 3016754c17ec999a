//! Errors of the mesh and field model.

use thiserror::Error;

use crate::labels::ValueLabel;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum MeshError {
    #[error("node {0} is not in the mesh")]
    UnknownNode(u32),
    #[error("element {0} is not in the mesh")]
    UnknownElement(u32),
    #[error("node identifier {0} is used twice")]
    DuplicateNode(u32),
    #[error("element identifier {0} is used twice")]
    DuplicateElement(u32),
    #[error(
        "element {element}: field `{field}` component {component} needs node {node} \
         parameter {label} version {version}, which that node does not define"
    )]
    MissingNodeParameter {
        element: u32,
        field: String,
        component: usize,
        node: u32,
        label: ValueLabel,
        version: u16,
    },
    #[error(
        "element {element}: field `{field}` template refers to local node {local_node}, \
         but the element has only {node_count} nodes"
    )]
    BadLocalNode {
        element: u32,
        field: String,
        local_node: usize,
        node_count: usize,
    },
    #[error(
        "element {element}: field `{field}` template uses scale factor {index} \
         but the element has only {count}"
    )]
    BadScaleFactor {
        element: u32,
        field: String,
        index: usize,
        count: usize,
    },
    #[error("element {element}: field `{field}` is not defined there")]
    FieldUndefined { element: u32, field: String },
    #[error(
        "element {element}: field `{field}` component {component} template has {got} \
         functions but its basis has {expected}"
    )]
    TemplateSize {
        element: u32,
        field: String,
        component: usize,
        got: usize,
        expected: usize,
    },
    #[error("field `{field}`: {message}")]
    Field { field: String, message: String },
    #[error("{0}")]
    Invalid(String),
}
