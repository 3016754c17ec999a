//! Fitting a mesh to points of a known surface: `cargo run -p pennate-fit
//! --example fit_mesh_to_points`.
//!
//! 1. A generated mesh: a straight ellipsoidal muscle belly, 50 mm long, semi-axes
//!    8 mm, tricubic Hermite (6 × 2 × 8 elements), with its outer faces in the
//!    group `surface`.
//! 2. The data: 2000 points on a *bowed* analytic ellipsoid (its centre line
//!    shifted sideways by up to 5 mm), with σ = 0.1 mm noise.
//! 3. The fit: project every point onto the closest face, solve the smoothed
//!    linear least-squares problem for the nodal parameters, repeat
//!    (`SurfaceFit::fit`). The RMS point-to-surface distance falls from about
//!    the bow to about the noise; each iteration is printed.
//! 4. The check: the distance of the fitted surface to 5000 noise-free points of
//!    the same analytic surface.

use pennate_fit::synthetic::CurvedEllipsoid;
use pennate_fit::{FaceSelection, SurfaceFit, SurfaceFitOptions, distance};
use pennate_mesh::generate::{Belly, BellyProfile};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let belly = Belly {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 0.0,
        elements: [6, 2, 8],
        profile: BellyProfile::Ellipsoid,
    };
    let generated = belly.generate();
    let (mesh, geometry) = (&generated.mesh, &generated.coordinates);
    let target = CurvedEllipsoid {
        length: 50.0,
        radii: [8.0, 8.0],
        bow: 5.0,
    };
    let (points, _) = target.sample_noisy(2000, 0.1, 11);
    let faces = FaceSelection::Group("surface".into());
    let options = SurfaceFitOptions {
        max_iterations: 6,
        ..SurfaceFitOptions::default()
    };
    let fit = SurfaceFit::new(mesh, geometry, &faces, options)?;
    let result = fit.fit(&points, None)?;
    let r = &result.report;
    println!(
        "{} points, {} faces; initial RMS {:.4} mm",
        r.points, r.faces, r.initial.rms
    );
    for it in &r.iterations {
        println!(
            "  iteration {}: RMS {:.4} mm, max {:.4} mm, {} parameters, {:.3} s",
            it.iteration, it.rms, it.max, it.free_parameters, it.seconds
        );
    }
    println!(
        "stopped: {:?}; volume {:.1} → {:.1} mm³",
        r.stop, r.initial_volume, r.final_volume
    );
    let truth = target.sample(5000, 3);
    let d = distance(mesh, &result.geometry, &faces, &truth)?;
    println!(
        "fitted surface to the noise-free one: RMS {:.4} mm, max {:.4} mm",
        d.rms, d.max
    );
    Ok(())
}
