//! # pennate (command-line program)
//!
//! The `pennate` binary: subcommands, project files, progress bars, plots, reports
//! and the built-in demo. It owns user interaction only — parsing arguments,
//! choosing defaults, printing progress and errors — and delegates every
//! computation to the library crates (`pennate-mesh`, `-io`, `-dti`, `-fit`,
//! `-mech`, `-calib`). Nothing here should be needed to use pennate as a library.

use std::process::ExitCode;

use clap::{Parser, Subcommand};

mod cmd;
mod io_bridge;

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
    /// Run the whole chain for one subject described by a TOML file.
    Run(cmd::run::RunArgs),
    /// Diffusion tensor imaging: fit tensors, extract fibres, track, evaluate.
    #[command(subcommand)]
    Dti(cmd::dti::DtiCommand),
    /// Fit a mesh's geometry to surface points, or a fibre field to DTI samples.
    /// Lengths in mm, volumes in mm³, angles in degrees (reports).
    #[command(subcommand)]
    Fit(cmd::fit::FitCommand),
    /// Host-mesh fitting of fibre landmarks (free-form deformation of a muscle
    /// primitive through stretch stages). Lengths in mm, angles in degrees; see
    /// docs/hostmesh.md.
    #[command(subcommand)]
    Hostmesh(cmd::hostmesh::HostmeshCommand),
    /// The ultrasound muscle primitive: force calibration of its fibre pole per
    /// subject from host-mesh stages, and a synthetic demo with known truth.
    /// Forces in N, energies in MPa; see docs/calibration-file.md.
    #[command(subcommand)]
    Primitive(cmd::primitive::PrimitiveCommand),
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
    /// Analyse experiments for calibration: passive force through rigor mortis,
    /// passive tension–length curves. Forces in N, times in h, lengths in m;
    /// see docs/analysis.md.
    #[command(subcommand)]
    Analyse(cmd::analyse::AnalyseCommand),
}

/// Runs one parsed command.
fn dispatch(cli: Cli) -> anyhow::Result<()> {
    match cli.command {
        Command::Demo(a) => cmd::demo::run(a),
        Command::Run(a) => cmd::run::run(a),
        Command::Dti(c) => cmd::dti::run(c),
        Command::Fit(c) => cmd::fit::run(c),
        Command::Hostmesh(c) => cmd::hostmesh::run(c),
        Command::Mesh(c) => cmd::mesh::run(c),
        Command::Primitive(c) => cmd::primitive::run(c),
        Command::Solve(a) => cmd::solve::run(a),
        Command::Calibrate(a) => cmd::calibrate::run_calibrate(a),
        Command::Sensitivity(a) => cmd::calibrate::run_sensitivity(a),
        Command::Predict(a) => cmd::calibrate::run_predict(a),
        Command::CompareFibres(a) => cmd::compare::run(a),
        Command::Analyse(c) => cmd::analyse::run(c),
    }
}

/// `PENNATE_PROFILE=1` shows the libraries' timing events (assembly,
/// factorisation, solves; `tracing` debug level) on stderr.
fn init_tracing() {
    if std::env::var_os("PENNATE_PROFILE").is_some_and(|v| !v.is_empty() && v != "0") {
        tracing_subscriber::fmt()
            .with_max_level(tracing::Level::DEBUG)
            .with_writer(std::io::stderr)
            .with_target(false)
            .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()))
            .init();
    }
}

/// Restores the default action of SIGPIPE, which the Rust runtime ignores:
/// every `println!` to a pipe whose reader has gone (`pennate mesh info F |
/// head`) would otherwise panic with "failed printing to stdout". With the
/// default the process ends quietly at the first such write, as `cat` or `ls`
/// do. Output files are written atomically, so none is left half-written.
fn reset_sigpipe() {
    #[cfg(unix)]
    // SAFETY: called first in main, before any other thread exists; SIG_DFL is
    // a valid disposition for SIGPIPE.
    unsafe {
        libc::signal(libc::SIGPIPE, libc::SIG_DFL);
    }
}

/// On SIGINT, SIGTERM or SIGHUP: removes every unfinished output (temporary
/// files, staging folders, folder locks: `pennate_io::atomic::abandon_all`,
/// which waits for a commit under way) and exits with 128 + the signal, as a
/// shell reports a process killed by it. Without this the default action
/// ended the process at once and left `.NAME.tmpPID` files behind.
fn clean_up_on_signals() {
    #[cfg(unix)]
    {
        use signal_hook::consts::{SIGHUP, SIGINT, SIGTERM};
        let Ok(mut signals) = signal_hook::iterator::Signals::new([SIGINT, SIGTERM, SIGHUP]) else {
            return; // the default action stays: outputs are still atomic
        };
        std::thread::spawn(move || {
            if let Some(sig) = signals.forever().next() {
                let removed = pennate_io::atomic::abandon_all();
                let name = match sig {
                    SIGINT => "SIGINT",
                    SIGTERM => "SIGTERM",
                    _ => "SIGHUP",
                };
                eprintln!(
                    "\npennate: stopped by {name}; {removed} unfinished output(s) removed, \
                     earlier results left as they were"
                );
                std::process::exit(128 + sig);
            }
        });
    }
}

fn main() -> ExitCode {
    reset_sigpipe();
    clean_up_on_signals();
    init_tracing();
    match dispatch(Cli::parse()) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            // an error raised inside a staging folder names the final file
            let message = pennate_io::result_set::final_paths_in(&format!("{e:#}"));
            eprintln!("error: {message}");
            ExitCode::FAILURE
        }
    }
}

#[cfg(test)]
mod tests {
    use clap::CommandFactory;

    /// Every option of every command, and every value of an enumerated
    /// option, has help text.
    #[test]
    fn every_option_has_help() {
        fn check(cmd: &clap::Command, path: &str) {
            for sub in cmd.get_subcommands() {
                let name = format!("{path} {}", sub.get_name());
                check(sub, &name);
            }
            for arg in cmd.get_arguments() {
                let id = arg.get_id().as_str();
                if id == "help" || id == "version" {
                    continue;
                }
                assert!(arg.get_help().is_some(), "{path} {id} has no help");
                if !arg.get_action().takes_values() {
                    continue; // a flag: its values are true/false
                }
                for v in arg.get_possible_values() {
                    assert!(
                        v.get_help().is_some(),
                        "{path} {id} {} has no help",
                        v.get_name()
                    );
                }
            }
        }
        check(&super::Cli::command(), "pennate");
    }
}
