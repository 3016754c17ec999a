//! Errors of geometry and fibre fitting. Each names what is wrong (point index,
//! element or node identifier, group) and how to fix it.

use pennate_mesh::MeshError;
use thiserror::Error;

/// Why a fit was refused or failed. Indices are 0-based positions in the
/// caller's slices; `element` and `node` are the mesh's identifiers.
#[derive(Debug, Error, Clone, PartialEq)]
pub enum FitError {
    /// No data points.
    #[error("no data points were given: a fit needs at least one point")]
    NoPoints,
    /// A data point with a NaN or infinite coordinate.
    #[error(
        "data point {index} has a non-finite coordinate ({:?}, {:?}, {:?}): remove or repair it",
        point[0], point[1], point[2]
    )]
    NonFinitePoint {
        /// Which point.
        index: usize,
        /// Its coordinates, mm.
        point: [f64; 3],
    },
    /// Not one weight per point.
    #[error("{weights} weights were given for {points} points: give one weight per point")]
    WeightCount {
        /// Points given.
        points: usize,
        /// Weights given.
        weights: usize,
    },
    /// A negative or non-finite weight.
    #[error("weight of data point {index} is {value}: weights must be finite and ≥ 0")]
    BadWeight {
        /// Which point.
        index: usize,
        /// Its weight.
        value: f64,
    },
    /// Every weight is zero.
    #[error("every data weight is zero: at least one point must count")]
    ZeroWeights,
    /// Too few points to say anything about a surface (issue 16 §4: one point
    /// gave "RMS 0.0000, converged").
    #[error(
        "{points} data point(s) cannot determine a surface: a surface fit needs at least \
         {needed} points (digitise more of the muscle's surface)"
    )]
    TooFewPoints {
        /// Points given.
        points: usize,
        /// The fewest accepted.
        needed: usize,
    },
    /// The start geometry has elements with zero or negative volume (a fit
    /// from it would write inverted elements).
    #[error(
        "the start mesh has {count} element(s) with a Jacobian determinant ≤ 0 (the first is \
         element {element}, det = {det:e}): the mesh is flat or inverted; check its \
         coordinates or generate a start mesh around the points"
    )]
    InvertedStart {
        /// Identifier of the first such element.
        element: u32,
        /// Its smallest determinant at the checked points.
        det: f64,
        /// Elements affected.
        count: usize,
    },
    /// Points farther from the faces than the limit (wrong units or frame).
    #[error(
        "{count} data point(s) lie farther than {limit:.3} mm from the fitted faces; the \
         first is point {index} at ({:.3}, {:.3}, {:.3}), {distance:.3} mm away. Check that \
         the points are in mm and in the mesh's coordinate frame, or raise max_distance",
        point[0], point[1], point[2]
    )]
    PointTooFar {
        /// The first such point.
        index: usize,
        /// Its coordinates, mm.
        point: [f64; 3],
        /// Its distance to the faces, mm.
        distance: f64,
        /// The limit, mm.
        limit: f64,
        /// How many points are too far.
        count: usize,
    },
    /// Every face is shared or collapsed.
    #[error(
        "the mesh has no external faces to fit to (every face is shared or collapsed); \
         name a face group instead"
    )]
    NoExternalFaces,
    /// No group of that name.
    #[error("there is no group `{name}` in the mesh; its groups are: {available}")]
    UnknownGroup {
        /// The name asked for.
        name: String,
        /// The groups there are, comma separated.
        available: String,
    },
    /// The group holds no faces.
    #[error("group `{name}` has no faces; name a group of faces (e.g. `surface`)")]
    GroupWithoutFaces {
        /// The group.
        name: String,
    },
    /// The face selection is empty.
    #[error("no faces were selected to fit to")]
    NoFaces,
    /// A face number outside 0..5.
    #[error("face {face} of element {element} does not exist (a 3-D element has faces 0..5)")]
    BadFace {
        /// Element identifier.
        element: u32,
        /// The face number given.
        face: u8,
    },
    /// A mesh or field this fit cannot handle (what it needs).
    #[error("fitting needs {0}")]
    Unsupported(String),
    /// The field has no definition on an element.
    #[error("field `{field}` is not defined on element {element}")]
    FieldUndefined {
        /// The field.
        field: String,
        /// Element identifier.
        element: u32,
    },
    /// Components of one element interpolated with different bases.
    #[error(
        "field `{field}` on element {element} uses different bases for different components, \
         which fitting does not support"
    )]
    MixedBases {
        /// The field.
        field: String,
        /// Element identifier.
        element: u32,
    },
    /// The fitted geometry would invert an element.
    #[error(
        "iteration {iteration}: the fitted geometry has Jacobian determinant {det:.4e} \
         (initially {initial:.4e}) in element {element} at ξ = ({:.3}, {:.3}, {:.3}); the \
         element would be inverted, so the fit is refused. Increase smoothing (volume \
         smoothing in deformation form lets interior nodes follow the surface), fix nodes, \
         or start from a mesh closer to the data",
        xi[0], xi[1], xi[2]
    )]
    NonPositiveJacobian {
        /// Projection iteration (1-based).
        iteration: usize,
        /// Element identifier.
        element: u32,
        /// Where in the element.
        xi: [f64; 3],
        /// The determinant there, mm³.
        det: f64,
        /// The determinant of the initial mesh there, mm³.
        initial: f64,
    },
    /// Parameters determined neither by data nor by smoothing.
    #[error(
        "the normal equations are not positive definite ({0}): some parameters are \
         determined neither by the data nor by smoothing; add smoothing weights or data \
         points, or fix those parameters"
    )]
    Singular(String),
    /// The sparse solver reported an error.
    #[error("the linear solver failed: {0}")]
    Solver(String),
    /// A point where scattered data are interpolated lies outside the data.
    #[error(
        "point {index} at ({:.6}, {:.6}, {:.6}) mm lies outside the bounding box of the \
         data points ({lo:?} to {hi:?} mm): give data around every point (no extrapolation)",
        point[0], point[1], point[2]
    )]
    OutsideData {
        /// 0-based index of the point.
        index: usize,
        /// Its coordinates, mm.
        point: [f64; 3],
        /// The data's lower corner, mm.
        lo: [f64; 3],
        /// The data's upper corner, mm.
        hi: [f64; 3],
    },
    /// The data points nearest a point do not determine a linear field there.
    #[error(
        "point {index} at ({:.6}, {:.6}, {:.6}) mm: its {neighbours} nearest data points lie on \
         a line or plane that does not pass through it, so the value there is not determined; \
         give data points on both sides of it",
        point[0], point[1], point[2]
    )]
    Undetermined {
        /// 0-based index of the point.
        index: usize,
        /// Its coordinates, mm.
        point: [f64; 3],
        /// How many data points were used.
        neighbours: usize,
    },
    /// A node identifier not in the mesh.
    #[error("node {0} is not in the mesh")]
    UnknownNode(u32),
    /// A fixed parameter the field does not have.
    #[error("node {node} has no parameter {what} in field `{field}`, so it cannot be fixed")]
    UnknownParameter {
        /// Node identifier.
        node: u32,
        /// The field.
        field: String,
        /// The parameter (derivative label, version, component).
        what: String,
    },
    /// A negative or non-finite smoothing weight.
    #[error("{what}: α{alpha} = {value}; smoothing weights must be finite and ≥ 0")]
    BadSmoothingWeight {
        /// Which weights (face, volume, group).
        what: String,
        /// Which α (1-based).
        alpha: usize,
        /// Its value.
        value: f64,
    },
    /// An option out of range.
    #[error("option {name} = {value}: {reason}")]
    BadOption {
        /// The option.
        name: &'static str,
        /// Its value.
        value: String,
        /// What it must be.
        reason: &'static str,
    },
    /// No fibre samples.
    #[error("no fibre samples were given")]
    NoSamples,
    /// An unusable fibre sample.
    #[error("fibre sample {index}: {reason}")]
    BadFibreSample {
        /// Which sample.
        index: usize,
        /// What is wrong with it.
        reason: String,
    },
    /// No sample lies inside the mesh (frames differ).
    #[error(
        "none of the {count} fibre samples lies inside the mesh: check that samples and \
         mesh are in the same coordinate frame (mm)"
    )]
    NoSamplesInside {
        /// Samples given.
        count: usize,
    },
    /// A host-mesh landmark or point outside the host mesh.
    #[error(
        "{what} {index} at ({:.3}, {:.3}, {:.3}) mm lies outside the host mesh: enlarge the \
         host (a larger box or pad) or check the point's frame and units",
        point[0], point[1], point[2]
    )]
    OutsideHost {
        /// Which kind of point (`landmark`, `fibre point`).
        what: &'static str,
        /// Its index (0-based).
        index: usize,
        /// Its coordinates, mm.
        point: [f64; 3],
    },
    /// Not one target per landmark.
    #[error(
        "{targets} targets were given for {landmarks} landmarks: give one target per landmark, in the same order"
    )]
    TargetCount {
        /// Landmarks embedded.
        landmarks: usize,
        /// Targets given.
        targets: usize,
    },
    /// The volume constraint did not converge.
    #[error(
        "the host's volume could not be kept: after {iterations} iterations the volume \
         still differs by {change:.3e} of the rest volume; increase smoothing or check the targets"
    )]
    VolumeNotKept {
        /// Iterations done.
        iterations: usize,
        /// Remaining relative volume change.
        change: f64,
    },
    /// An error of the mesh library.
    #[error(transparent)]
    Mesh(#[from] MeshError),
}
