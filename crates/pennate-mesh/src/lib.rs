//! # pennate-mesh
//!
//! The finite element mesh and field model every other stage shares: interpolation
//! bases (Lagrange 1–3, cubic Hermite, Hermite serendipity, mixed products),
//! element field templates in the Zinc sense (basis functions mapped to nodal
//! parameters with labels, versions and scale factors — so collapsed elements and
//! sign flips are exact), nodes, fields, quadrature, evaluation of values and
//! ξ-derivatives, Jacobians and volumes, faces, point location and closest-face
//! projection, arc-length scale factors, streamlines of a vector field, and
//! mesh generators (boxes, muscle bellies). It owns no file formats (that is `pennate-io`), no fitting and no
//! mechanics; it must stay free of I/O and of anything above it in the pipeline.
//!
//! Lengths are in mm wherever a physical meaning is implied (generators, volumes).
//!
//! ```
//! use pennate_mesh::generate::{BoxBasis, generate_box};
//! use pennate_mesh::geometry::mesh_volume;
//! // a 10 × 4 × 4 mm box of 3 × 2 × 2 tricubic Hermite elements
//! let g = generate_box([10.0, 4.0, 4.0], [3, 2, 2], BoxBasis::CubicHermite);
//! assert_eq!(g.mesh.element_count(), 12);
//! assert!((mesh_volume(&g.mesh, &g.coordinates, 4) - 160.0).abs() < 1e-9);
//! // the position and ξ-derivatives at the centre of the first element
//! let x = g.coordinates.evaluate(0, &[0.5, 0.5, 0.5], 1).unwrap();
//! assert!((x.value[0] - 10.0 / 6.0).abs() < 1e-12);
//! assert!((x.dxi[0][0] - 10.0 / 3.0).abs() < 1e-12); // ∂x/∂ξ1 = element length
//! ```

#![warn(missing_docs)]

pub mod basis;
pub mod error;
pub mod faces;
pub mod field;
pub mod generate;
pub mod geometry;
pub mod hyperdual;
pub mod labels;
pub mod locate;
pub mod mesh;
pub mod poly;
pub mod quadrature;
pub mod region;
pub mod scale;
pub mod streamline;
pub mod template;
pub mod union;

pub use basis::{Basis, Basis1D, BasisFactor, BasisValues};
pub use error::MeshError;
pub use faces::{FaceRef, external_faces, face_grid_points};
pub use field::{CoordinateSystem, ElementMap, Field, FieldEval, FieldKind, NodeFieldTemplate};
pub use generate::{
    Belly, BellyProfile, BoxBasis, Generated, GeneratedSize, generate_box, grid_size,
};
pub use labels::ValueLabel;
pub use locate::{ElementLocator, FaceProjector, Location, Projection};
pub use mesh::{Element, Group, LowerMesh, Mesh};
pub use quadrature::{Quadrature, gauss_legendre};
pub use region::{PointField, PointSet, Region};
pub use scale::{ScaleFactorMode, normalise_scale_factors};
pub use streamline::{FieldStreamlines, StreamlineOptions};
pub use template::{ElementFieldDef, ElementFieldTemplate, ScaleFactorSet, Term};
