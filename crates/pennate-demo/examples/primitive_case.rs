//! The thesis-like host-mesh case (9 fibres, σ = 0.2 mm on the targets, four
//! stretch stages; `pennate_fit::synthetic::PennatePrimitive::thesis_like`) as
//! CSV files, the input of `pennate hostmesh fit` (docs/hostmesh.md) and of the
//! GIAS3-style peer script benches/peers/gias3_hostmesh.py:
//!
//! ```text
//! cargo run -p pennate-demo --example primitive_case -- OUT_DIR [--seed 7] [--sigma 0.2]
//! pennate hostmesh fit --landmarks OUT_DIR/rest.csv --targets OUT_DIR/stretch25.csv \
//!     --targets OUT_DIR/stretch50.csv --targets OUT_DIR/stretch75.csv \
//!     --targets OUT_DIR/stretch100.csv --fibre-points OUT_DIR/points.csv --out OUT_DIR/fit
//! ```
//!
//! Writes OUT_DIR/rest.csv, stretch25.csv … stretch100.csv, points.csv and
//! truth100.csv (the noise-free targets of the last stage).

use std::path::PathBuf;

use pennate_demo::primitive::{STAGES, case_files};
use pennate_fit::synthetic::PennatePrimitive;

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut dir: Option<PathBuf> = None;
    let (mut seed, mut sigma) = (7u64, 0.2f64);
    while let Some(a) = args.next() {
        match a.as_str() {
            "--seed" => seed = args.next().ok_or("--seed needs a value")?.parse()?,
            "--sigma" => sigma = args.next().ok_or("--sigma needs a value")?.parse()?,
            s if !s.starts_with("--") && dir.is_none() => dir = Some(PathBuf::from(s)),
            s => return Err(format!("unknown argument `{s}`").into()),
        }
    }
    let dir = dir.ok_or("usage: primitive_case OUT_DIR [--seed N] [--sigma MM]")?;
    std::fs::create_dir_all(&dir)?;
    let mut c = PennatePrimitive::thesis_like().case(&STAGES, sigma, seed);
    for (name, text) in case_files(&c) {
        std::fs::write(dir.join(name), text)?;
    }
    c.targets = c.truth.clone();
    let truth = case_files(&c);
    std::fs::write(dir.join("truth100.csv"), &truth[STAGES.len()].1)?;
    println!(
        "{} fibres, {} landmarks, {} stages (sigma {sigma} mm, seed {seed})",
        c.interior.iter().map(|(f, _)| *f).max().unwrap_or(0),
        c.landmarks.len(),
        STAGES.len()
    );
    for (name, _) in &truth {
        if name.starts_with("stretch") {
            continue;
        }
        println!("wrote {}", dir.join(name).display());
    }
    println!(
        "wrote {} (and stretch25..100.csv)",
        dir.join("truth100.csv").display()
    );
    Ok(())
}
