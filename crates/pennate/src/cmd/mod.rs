//! One module per subcommand group; each exposes a clap type and a `run` function.

pub mod analyse;
pub mod architecture;
pub mod calibrate;
pub mod compare;
pub mod demo;
pub mod dti;
pub mod fit;
pub mod hostmesh;
pub mod mesh;
pub mod primitive;
pub mod run;
pub mod series;
pub mod solve;

/// Parses one command's arguments as clap would (tests of the typed stage
/// arguments hold their constructors to the command-line defaults with it).
#[cfg(test)]
pub fn parse_args<T: clap::Args + clap::FromArgMatches>(argv: &[&str]) -> T {
    let m = T::augment_args(clap::Command::new("t"))
        .try_get_matches_from(argv)
        .unwrap();
    T::from_arg_matches(&m).unwrap()
}
