//! # pennate-project
//!
//! The TOML files a pennate user writes by hand, as Rust types: the problem file
//! of `pennate solve` ([`problem`]), the calibration file of `pennate calibrate`,
//! `sensitivity` and `predict` ([`calibration`]), the primitive calibration
//! file of `pennate primitive calibrate` ([`primitive`]) and the subject file of
//! `pennate run` ([`subject`]). It owns their schema (every key, its unit and
//! default), their checks (a bad key or value is refused with the key named) and
//! their translation into the library objects that do the work
//! (`pennate_mech::Problem`, `pennate_calib::Calibration`). Paths in a file are
//! relative to the file's folder.
//!
//! It reads meshes and points through `pennate-io` and computes nothing itself:
//! no mechanics, fitting or optimisation happens here, and it prints nothing.
//! (A fibre expression, [`fibre_expr`], is parsed here and handed to the
//! solver as a function it evaluates at its Gauss points.)
//! The documented forms with complete examples are `docs/problem-file.md`,
//! `docs/calibration-file.md` and `docs/subject-file.md`.

#![warn(missing_docs)]

pub mod active;
pub mod body;
pub mod calibration;
pub mod contact;
pub mod fibre_expr;
pub mod primitive;
pub mod problem;
pub mod subject;

pub use calibration::CalibrationFile;
pub use primitive::PrimitiveFile;
pub use problem::ProblemFile;
pub use subject::SubjectFile;
