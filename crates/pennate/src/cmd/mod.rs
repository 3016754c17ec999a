//! One module per subcommand group; each exposes a clap type and a `run` function.

pub mod analyse;
pub mod calibrate;
pub mod compare;
pub mod demo;
pub mod dti;
pub mod fit;
pub mod hostmesh;
pub mod mesh;
pub mod run;
pub mod solve;
