//! # pennate (command-line program)
//!
//! The `pennate` binary: subcommands, project files, progress bars, plots, reports
//! and the built-in demo. It owns user interaction only — parsing arguments,
//! choosing defaults, printing progress and errors — and delegates every
//! computation to the library crates (`pennate-mesh`, `-io`, `-dti`, `-fit`,
//! `-mech`, `-calib`). Nothing here should be needed to use pennate as a library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod calibration_file;
mod cmd;
mod io_bridge;
mod plots;
mod problem_file;

/// From muscle imaging to a calibrated, fibre-informed finite element model.
///
/// Units everywhere: lengths in mm, stresses in MPa (N/mm²), forces in N,
/// b-values in s/mm², diffusivities in mm²/s.
#[derive(Parser)]
#[command(name = "pennate", version, about, long_about = None, propagate_version = true)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Run the whole chain on a built-in synthetic muscle (no external data).
    Demo(cmd::demo::DemoArgs),
    /// Diffusion tensor imaging: fit tensors, extract fibres, track, evaluate.
    #[command(subcommand)]
    Dti(cmd::dti::DtiCommand),
    /// Fit a mesh's geometry to surface points, or a fibre field to DTI samples.
    /// Lengths in mm, volumes in mm³, angles in degrees (reports).
    #[command(subcommand)]
    Fit(cmd::fit::FitCommand),
    /// Finite element meshes: inspect, convert (EX, VTU, CSV points), generate.
    /// Lengths in mm, volumes in mm³.
    #[command(subcommand)]
    Mesh(cmd::mesh::MeshCommand),
    /// Solve a finite-elasticity problem described by a TOML file.
    Solve(cmd::solve::SolveArgs),
    /// Estimate material parameters from measured shapes or forces.
    Calibrate(cmd::calibrate::CalibrateArgs),
    /// Change of the calibration objective for ±δ changes of each parameter.
    Sensitivity(cmd::calibrate::SensitivityArgs),
    /// Errors of fitted parameters on another subject's calibration file.
    Predict(cmd::calibrate::PredictArgs),
    /// Deformed shape with the fibre field versus with parallel fibres.
    CompareFibres(cmd::compare::CompareFibresArgs),
}

fn main() -> ExitCode {
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Dti(c) => cmd::dti::run(c),
        Command::Fit(c) => cmd::fit::run(c),
        Command::Mesh(c) => cmd::mesh::run(c),
        Command::Solve(a) => cmd::solve::run(a),
        Command::Calibrate(a) => cmd::calibrate::run_calibrate(a),
        Command::Sensitivity(a) => cmd::calibrate::run_sensitivity(a),
        Command::Predict(a) => cmd::calibrate::run_predict(a),
        Command::CompareFibres(a) => cmd::compare::run(a),
    };
    match result {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::FAILURE
        }
    }
}
