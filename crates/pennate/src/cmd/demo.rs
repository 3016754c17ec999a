//! `pennate demo`: the whole chain on a built-in synthetic subject.

use std::path::PathBuf;

use anyhow::{Context, Result};
use clap::Args;
use pennate_mesh::Region;
use pennate_mesh::generate::{Belly, BellyProfile};
use pennate_mesh::geometry::mesh_volume;

/// Run pennate on a built-in synthetic muscle (no external data needed).
#[derive(Args, Debug)]
pub struct DemoArgs {
    /// Output folder.
    #[arg(long, default_value = "pennate-demo")]
    pub out: PathBuf,
}

pub fn run(args: DemoArgs) -> Result<()> {
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create {}", args.out.display()))?;
    let belly = Belly {
        length: 60.0,
        radii: [10.0, 7.0],
        bow: 4.0,
        elements: [6, 2, 8],
        profile: BellyProfile::Spindle { end_fraction: 0.35 },
    };
    let g = belly.generate();
    let volume = mesh_volume(&g.mesh, &g.coordinates, 4);
    let region = Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    };
    let files = crate::io_bridge::write_region_pair(&region, &args.out, "muscle", 4)?;
    println!(
        "muscle belly: {} elements, volume {:.1} mm³ (analytic {:.1} mm³); wrote {}",
        region.mesh.element_count(),
        volume,
        belly.analytic_volume(),
        files.join(", ")
    );
    Ok(())
}
