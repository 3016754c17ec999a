//! The scaling figures of `benches/mech/run.sh`'s rows: the exponent of each
//! stage against the unknowns, pennate's ratios to the peer per mesh (as
//! Markdown tables on stdout) and the log–log PNG.
//!
//! ```sh
//! cargo run --release -p pennate-report --example mech_scaling -- benches/mech/rows.csv scaling.png
//! ```

use std::path::PathBuf;

use anyhow::{Context, Result};
use pennate_report::scaling::{exponents, ratios, read_rows, scaling_png};

fn main() -> Result<()> {
    let mut args = std::env::args().skip(1);
    let csv = PathBuf::from(
        args.next()
            .context("usage: mech_scaling ROWS.csv OUT.png")?,
    );
    let png = PathBuf::from(
        args.next()
            .context("usage: mech_scaling ROWS.csv OUT.png")?,
    );
    let rows = read_rows(&csv)?;
    println!("| family | tool | quantity | sizes | exponent |");
    println!("| --- | --- | --- | --- | --- |");
    for e in exponents(&rows) {
        let k = e
            .fit
            .map(|f| format!("{:.2}", f.exponent))
            .unwrap_or_else(|| "–".into());
        let sizes: Vec<String> = e.points.iter().map(|p| format!("{:.0}", p.0)).collect();
        println!(
            "| {} | {} | {} | {} | {k} |",
            e.family,
            e.tool,
            e.quantity,
            sizes.join(", ")
        );
    }
    println!();
    println!("| family | mesh | peer | wall (pennate / peer) | CPU | peak RSS |");
    println!("| --- | --- | --- | --- | --- | --- |");
    for (family, mesh, peer, [w, c, m]) in ratios(&rows) {
        println!("| {family} | {mesh} | {peer} | {w:.2} | {c:.2} | {m:.2} |");
    }
    scaling_png(&png, &rows)?;
    println!("\nwrote {}", png.display());
    Ok(())
}
