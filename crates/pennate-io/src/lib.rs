//! # pennate-io
//!
//! File formats, and nothing but file formats: Zinc/CMGUI EX files (new and legacy),
//! VTK XML files for ParaView, triangle surfaces as STL ([`stl`]) or VTK XML PolyData ([`vtp_surface`]), CSV point clouds, NIfTI-1 images, DICOM diffusion
//! series ([`dicom`]: pixels, affine and gradient table, Siemens mosaics and CSA
//! headers) and gradient tables, and the DTI stage's own files — the voxel table
//! ([`voxels_csv`]), fibre samples ([`fibre_samples`]), the folder `pennate dti
//! fit` writes with its QA report ([`dti_fit_dir`]) and the tensor element order
//! ([`tensor_order`]), the fibre landmarks of host-mesh fitting
//! ([`landmarks`]) and the folder `pennate hostmesh fit` writes
//! ([`hostmesh_dir`]), point-wise displacements ([`displacement_csv`]), and
//! the memory the machine has ([`machine`], read
//! from `/proc`) — each reader next to its writer, each user-facing format
//! documented (columns, keys, units, an example) in its module. This crate
//! turns bytes into the types of `pennate-mesh` (and plain image/array types)
//! and back. It must not contain algorithms — no fitting, no mechanics, no
//! tensor estimation: values such as FA arrive computed — and every writer goes
//! through [`atomic::write_atomic`] so no half file is ever left behind.

#![warn(missing_docs)]

pub mod atomic;
pub mod csv_points;
pub mod dicom;
pub mod displacement_csv;
pub mod dti_fit_dir;
pub mod ex;
pub mod exdata;
pub mod fibre_samples;
pub mod format_error;
pub mod g9;
pub mod gradients;
mod gunzip;
pub mod gz_stream;
pub mod hostmesh_dir;
pub mod landmarks;
pub mod machine;
pub mod nifti;
pub mod paths;
pub mod points;
pub mod result_set;
pub mod series;
pub mod stl;
pub mod table;
pub mod tck;
pub mod tensor_order;
pub mod tracts_csv;
pub mod voxels_csv;
pub mod vtk_poly;
pub mod vtp_surface;
pub mod vtu;
pub mod xi_locations;

pub use format_error::FormatError;

/// Result type of this crate.
pub type Result<T> = std::result::Result<T, FormatError>;
