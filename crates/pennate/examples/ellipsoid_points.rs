//! Deterministic surface points for the geometry-fit comparison with
//! scaffoldfitter (docs/notes/fit.md): area-uniform points on the analytic curved
//! ellipsoid of `pennate_fit::synthetic::CurvedEllipsoid` — semi-axes 8, 8, 25 mm,
//! centre line bowed 5 mm in x — shifted to z ∈ [−25, 25] mm so that it overlays
//! `../shared/data/geometry/ellipsoid_4x4x6_8x8x25mm.exf`, with isotropic Gaussian
//! noise σ (mm) per coordinate.
//!
//! ```text
//! cargo run --release -p pennate --example ellipsoid_points -- OUT_DIR \
//!     [--points 3000] [--sigma 0.3] [--seed 42] [--bow 5] [--truth 20000]
//! ```
//!
//! Writes OUT_DIR/noisy.csv (the points to fit), OUT_DIR/clean.csv (the same
//! points before noise) and OUT_DIR/truth.csv (a denser noise-free sample of the
//! analytic surface, seed 7), all `x,y,z` in mm.

use std::path::PathBuf;

use pennate_fit::synthetic::CurvedEllipsoid;
use pennate_io::csv_points::{CsvPoints, write_csv_points};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let mut args = std::env::args().skip(1);
    let mut dir: Option<PathBuf> = None;
    let (mut n, mut sigma, mut seed, mut bow, mut truth) =
        (3000usize, 0.3f64, 42u64, 5.0f64, 20000usize);
    while let Some(a) = args.next() {
        let mut value = |name: &str| -> Result<String, Box<dyn std::error::Error>> {
            args.next()
                .ok_or_else(|| format!("{name} needs a value").into())
        };
        match a.as_str() {
            "--points" => n = value("--points")?.parse()?,
            "--sigma" => sigma = value("--sigma")?.parse()?,
            "--seed" => seed = value("--seed")?.parse()?,
            "--bow" => bow = value("--bow")?.parse()?,
            "--truth" => truth = value("--truth")?.parse()?,
            s if !s.starts_with("--") && dir.is_none() => dir = Some(PathBuf::from(s)),
            s => return Err(format!("unknown argument `{s}`").into()),
        }
    }
    let dir = dir.ok_or("usage: ellipsoid_points OUT_DIR [--points N] [--sigma MM] [--seed S] [--bow MM] [--truth N]")?;
    if !(sigma.is_finite() && sigma >= 0.0) || n == 0 {
        return Err("--sigma must be ≥ 0 mm and --points ≥ 1".into());
    }
    std::fs::create_dir_all(&dir)?;
    let surface = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow,
    };
    // CurvedEllipsoid runs along z ∈ [0, L]; the scaffoldmaker ellipsoid is centred
    let centre = |v: Vec<[f64; 3]>| -> Vec<[f64; 3]> {
        v.into_iter().map(|p| [p[0], p[1], p[2] - 25.0]).collect()
    };
    let (noisy, clean) = surface.sample_noisy(n, sigma, seed);
    let write = |name: &str, points: Vec<[f64; 3]>| -> Result<(), Box<dyn std::error::Error>> {
        let path = dir.join(name);
        let count = points.len();
        write_csv_points(
            &path,
            &CsvPoints {
                points,
                weights: None,
            },
        )?;
        println!("wrote {} ({count} points)", path.display());
        Ok(())
    };
    write("noisy.csv", centre(noisy))?;
    write("clean.csv", centre(clean))?;
    if truth > 0 {
        write("truth.csv", centre(surface.sample(truth, 7)))?;
    }
    Ok(())
}
