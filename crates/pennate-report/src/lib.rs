//! # pennate-report
//!
//! What a person reads after a run: `report.md` and `report.html` for a
//! whole-chain run folder (tables of the surface fit, fibre angle errors,
//! calibration per position, sensitivity and stage times; links to the VTU/EX
//! files to open in ParaView or CMGUI) and the PNG plots in it (line charts and
//! histograms, drawn with plotters and a shipped font; with a contraction stage,
//! its force over time and a picture of the deformed muscle coloured by fibre
//! strain; the primitive force calibration's strain-energy curves and
//! forces, [`primitive`]), the calibration's tables (`positions.md`,
//! `sensitivity.md`, intervals, identifiability: [`calibration`]), and the
//! scaling figures of the mechanics benchmark (`scaling`: exponents, ratios
//! to the peer, a log–log plot of the rows `benches/mech/run.sh` writes).
//!
//! It reads the files the stages wrote (through `pennate-io` and
//! `pennate-project`) and renders them; it runs no stage, fits nothing but
//! the scaling figures' power laws (a straight line in log–log) and prints
//! nothing.

#![warn(missing_docs)]

pub mod analysis;
pub mod calibration;
pub mod contraction;
pub mod plots;
pub mod primitive;
pub mod render;
mod report;
pub mod scaling;

pub use report::{Report, RunOutcome, Truth, build, write};
