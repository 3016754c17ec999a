//! `pennate dti …` subcommands.

use clap::Subcommand;

#[derive(Subcommand)]
pub enum DtiCommand {
    /// Print voxels per second of the tensor fit on a synthetic volume.
    Bench,
}

pub fn run(cmd: DtiCommand) -> anyhow::Result<()> {
    match cmd {
        DtiCommand::Bench => anyhow::bail!("not implemented yet"),
    }
}
