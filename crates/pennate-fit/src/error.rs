//! Errors of geometry and fibre fitting. Each names what is wrong (point index,
//! element or node identifier, group) and how to fix it.

use pennate_mesh::MeshError;
use thiserror::Error;

#[derive(Debug, Error, Clone, PartialEq)]
pub enum FitError {
    #[error("no data points were given: a fit needs at least one point")]
    NoPoints,
    #[error(
        "data point {index} has a non-finite coordinate ({:?}, {:?}, {:?}): remove or repair it",
        point[0], point[1], point[2]
    )]
    NonFinitePoint { index: usize, point: [f64; 3] },
    #[error("{weights} weights were given for {points} points: give one weight per point")]
    WeightCount { points: usize, weights: usize },
    #[error("weight of data point {index} is {value}: weights must be finite and ≥ 0")]
    BadWeight { index: usize, value: f64 },
    #[error("every data weight is zero: at least one point must count")]
    ZeroWeights,
    #[error(
        "{count} data point(s) lie farther than {limit:.3} mm from the fitted faces; the \
         first is point {index} at ({:.3}, {:.3}, {:.3}), {distance:.3} mm away. Check that \
         the points are in mm and in the mesh's coordinate frame, or raise max_distance",
        point[0], point[1], point[2]
    )]
    PointTooFar {
        index: usize,
        point: [f64; 3],
        distance: f64,
        limit: f64,
        count: usize,
    },
    #[error(
        "the mesh has no external faces to fit to (every face is shared or collapsed); \
         name a face group instead"
    )]
    NoExternalFaces,
    #[error("there is no group `{name}` in the mesh; its groups are: {available}")]
    UnknownGroup { name: String, available: String },
    #[error("group `{name}` has no faces; name a group of faces (e.g. `surface`)")]
    GroupWithoutFaces { name: String },
    #[error("no faces were selected to fit to")]
    NoFaces,
    #[error("face {face} of element {element} does not exist (a 3-D element has faces 0..5)")]
    BadFace { element: u32, face: u8 },
    #[error("fitting needs {0}")]
    Unsupported(String),
    #[error("field `{field}` is not defined on element {element}")]
    FieldUndefined { field: String, element: u32 },
    #[error(
        "field `{field}` on element {element} uses different bases for different components, \
         which fitting does not support"
    )]
    MixedBases { field: String, element: u32 },
    #[error(
        "iteration {iteration}: the fitted geometry has Jacobian determinant {det:.4e} \
         (initially {initial:.4e}) in element {element} at ξ = ({:.3}, {:.3}, {:.3}); the \
         element would be inverted, so the fit is refused. Increase smoothing (volume \
         smoothing in deformation form lets interior nodes follow the surface), fix nodes, \
         or start from a mesh closer to the data",
        xi[0], xi[1], xi[2]
    )]
    NonPositiveJacobian {
        iteration: usize,
        element: u32,
        xi: [f64; 3],
        det: f64,
        initial: f64,
    },
    #[error(
        "the normal equations are not positive definite ({0}): some parameters are \
         determined neither by the data nor by smoothing; add smoothing weights or data \
         points, or fix those parameters"
    )]
    Singular(String),
    #[error("the linear solver failed: {0}")]
    Solver(String),
    #[error("node {0} is not in the mesh")]
    UnknownNode(u32),
    #[error("node {node} has no parameter {what} in field `{field}`, so it cannot be fixed")]
    UnknownParameter {
        node: u32,
        field: String,
        what: String,
    },
    #[error("{what}: α{alpha} = {value}; smoothing weights must be finite and ≥ 0")]
    BadSmoothingWeight {
        what: String,
        alpha: usize,
        value: f64,
    },
    #[error("option {name} = {value}: {reason}")]
    BadOption {
        name: &'static str,
        value: String,
        reason: &'static str,
    },
    #[error("no fibre samples were given")]
    NoSamples,
    #[error("fibre sample {index}: {reason}")]
    BadFibreSample { index: usize, reason: String },
    #[error(
        "none of the {count} fibre samples lies inside the mesh: check that samples and \
         mesh are in the same coordinate frame (mm)"
    )]
    NoSamplesInside { count: usize },
    #[error(transparent)]
    Mesh(#[from] MeshError),
}
