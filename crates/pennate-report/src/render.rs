//! A PNG picture of a mesh coloured by a scalar field (a deformed muscle
//! coloured by its fibre strain): what a person would otherwise open ParaView
//! for, drawn here so the report shows it.
//!
//! Written by hand because no well-kept Rust crate renders finite-element
//! surfaces headless (plotters draws 2-D primitives; a GPU renderer would be a
//! heavy dependency for one picture): the external faces are cut into small
//! quadrilaterals, projected orthographically onto the plane of the mesh's two
//! longest extents (the side view of a muscle belly), drawn far to near
//! (painter's algorithm) with a Lambert shade so the shape reads, and coloured
//! by a diverging blue–white–red map symmetric about zero (negative = fibre
//! shortening, blue), as ParaView's "Cool to Warm" is commonly used for
//! strains.

use std::path::Path;

use anyhow::{Context, Result, anyhow};
use pennate_mesh::Region;
use pennate_mesh::faces::external_faces;
use plotters::prelude::*;

/// Sub-quadrilaterals per face edge.
const CUTS: usize = 4;

/// One projected piece of the surface: its corners in the view plane, depth
/// towards the viewer, shade factor and scalar value.
struct Piece {
    corners: [(f64, f64); 4],
    depth: f64,
    shade: f64,
    value: f64,
}

/// Renders the external surface of `region` (its `coordinates` field) coloured
/// by component `component` of the field `field`, to `path` (800 × 500 PNG),
/// with a colour bar labelled `label`. Returns the colour range (±max |value|).
pub fn surface_png(
    path: &Path,
    title: &str,
    region: &Region,
    field: &str,
    component: usize,
    label: &str,
) -> Result<f64> {
    let x = region
        .field("coordinates")
        .context("the region has no `coordinates` field")?;
    let s = region
        .field(field)
        .with_context(|| format!("the region has no `{field}` field"))?;
    let faces = external_faces(&region.mesh, x);
    let mut points = Vec::new();
    let mut raw = Vec::new();
    for f in &faces {
        let free = f.free_axes(3);
        for a in 0..CUTS {
            for b in 0..CUTS {
                let at = |da: usize, db: usize| {
                    let mut xi = [0.0; 3];
                    xi[f.axis()] = f.side() as f64;
                    xi[free[0]] = (a + da) as f64 / CUTS as f64;
                    xi[free[1]] = (b + db) as f64 / CUTS as f64;
                    xi
                };
                let mut c = [[0.0; 3]; 4];
                for (k, (da, db)) in [(0, 0), (1, 0), (1, 1), (0, 1)].into_iter().enumerate() {
                    let v = x.evaluate(f.element, &at(da, db), 0).map(|e| e.value);
                    let Some(v) = v else { continue };
                    c[k] = [v[0], v[1], v[2]];
                    points.push(c[k]);
                }
                let mut mid = at(0, 0);
                mid[free[0]] += 0.5 / CUTS as f64;
                mid[free[1]] += 0.5 / CUTS as f64;
                let value = s
                    .evaluate(f.element, &mid, 0)
                    .and_then(|e| e.value.get(component).copied())
                    .unwrap_or(f64::NAN);
                raw.push((c, value));
            }
        }
    }
    if points.is_empty() {
        return Err(anyhow!("the mesh has no external faces to draw"));
    }
    let (axes, lo, hi) = view_axes(&points);
    let pieces = project(&raw, axes);
    let vmax = pieces
        .iter()
        .map(|p| p.value.abs())
        .filter(|v| v.is_finite())
        .fold(0.0f64, f64::max)
        .max(1e-12);
    draw(path, title, label, &pieces, (lo, hi), vmax)?;
    Ok(vmax)
}

/// The view: horizontal = the longest bounding-box extent, vertical = the
/// second, depth = the shortest (towards the viewer); the extents of the
/// first two.
fn view_axes(points: &[[f64; 3]]) -> ([usize; 3], [f64; 2], [f64; 2]) {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    for p in points {
        for ((l, h), v) in lo.iter_mut().zip(hi.iter_mut()).zip(p) {
            *l = l.min(*v);
            *h = h.max(*v);
        }
    }
    let mut order = [0usize, 1, 2];
    order.sort_by(|a, b| (hi[*b] - lo[*b]).total_cmp(&(hi[*a] - lo[*a])));
    let [h, v, _] = order;
    (order, [lo[h], lo[v]], [hi[h], hi[v]])
}

/// Projects the pieces, with the Lambert shade |n · view| of each.
fn project(raw: &[([[f64; 3]; 4], f64)], axes: [usize; 3]) -> Vec<Piece> {
    let [h, v, d] = axes;
    let mut pieces: Vec<Piece> = raw
        .iter()
        .map(|(c, value)| {
            let e1: [f64; 3] = std::array::from_fn(|i| c[2][i] - c[0][i]);
            let e2: [f64; 3] = std::array::from_fn(|i| c[3][i] - c[1][i]);
            let n = [
                e1[1] * e2[2] - e1[2] * e2[1],
                e1[2] * e2[0] - e1[0] * e2[2],
                e1[0] * e2[1] - e1[1] * e2[0],
            ];
            let norm = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            let shade = if norm > 0.0 { (n[d] / norm).abs() } else { 1.0 };
            Piece {
                corners: std::array::from_fn(|k| (c[k][h], c[k][v])),
                depth: c.iter().map(|p| p[d]).sum::<f64>() / 4.0,
                shade,
                value: *value,
            }
        })
        .collect();
    pieces.sort_by(|a, b| a.depth.total_cmp(&b.depth));
    pieces
}

/// Blue (−1) – white (0) – red (+1).
fn cool_warm(t: f64) -> RGBColor {
    let t = t.clamp(-1.0, 1.0);
    let (r, g, b) = if t < 0.0 {
        let u = -t;
        (1.0 - 0.77 * u, 1.0 - 0.7 * u, 1.0 - 0.25 * u)
    } else {
        (1.0 - 0.3 * t, 1.0 - 0.85 * t, 1.0 - 0.85 * t)
    };
    RGBColor((r * 255.0) as u8, (g * 255.0) as u8, (b * 255.0) as u8)
}

fn draw(
    path: &Path,
    title: &str,
    label: &str,
    pieces: &[Piece],
    (lo, hi): ([f64; 2], [f64; 2]),
    vmax: f64,
) -> Result<()> {
    crate::plots::register_font();
    let (w, h) = (800i32, 500i32);
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (w as u32, h as u32)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        root.draw(&Text::new(title, (20, 12), ("sans-serif", 22)))
            .map_err(|e| anyhow!("{e}"))?;
        // the picture keeps the mesh's proportions in a 640 × 420 box
        let (bw, bh) = (640.0, 420.0);
        let span = [(hi[0] - lo[0]).max(1e-12), (hi[1] - lo[1]).max(1e-12)];
        let scale = (bw / span[0]).min(bh / span[1]);
        let (ox, oy) = (
            20.0 + 0.5 * (bw - scale * span[0]),
            60.0 + 0.5 * (bh - scale * span[1]),
        );
        let px = |(a, b): (f64, f64)| {
            (
                (ox + scale * (a - lo[0])) as i32,
                (oy + scale * (hi[1] - b)) as i32,
            )
        };
        for p in pieces {
            let base = cool_warm(p.value / vmax);
            let k = 0.55 + 0.45 * p.shade;
            let c = RGBColor(
                (base.0 as f64 * k) as u8,
                (base.1 as f64 * k) as u8,
                (base.2 as f64 * k) as u8,
            );
            let poly: Vec<(i32, i32)> = p.corners.iter().map(|&q| px(q)).collect();
            root.draw(&Polygon::new(poly, c.filled()))
                .map_err(|e| anyhow!("{e}"))?;
        }
        colour_bar(&root, label, vmax, w)?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

fn colour_bar(
    root: &DrawingArea<BitMapBackend, plotters::coord::Shift>,
    label: &str,
    vmax: f64,
    w: i32,
) -> Result<()> {
    let (x0, y0, bar_h) = (w - 110, 70, 360);
    for i in 0..bar_h {
        let t = 1.0 - 2.0 * i as f64 / (bar_h - 1) as f64;
        root.draw(&Rectangle::new(
            [(x0, y0 + i), (x0 + 24, y0 + i + 1)],
            cool_warm(t).filled(),
        ))
        .map_err(|e| anyhow!("{e}"))?;
    }
    for (t, y) in [(vmax, y0), (0.0, y0 + bar_h / 2), (-vmax, y0 + bar_h)] {
        root.draw(&Text::new(
            format!("{t:+.3}"),
            (x0 + 30, y - 7),
            ("sans-serif", 14),
        ))
        .map_err(|e| anyhow!("{e}"))?;
    }
    root.draw(&Text::new(label, (x0 - 40, y0 - 24), ("sans-serif", 14)))
        .map_err(|e| anyhow!("{e}"))?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use pennate_mesh::ValueLabel;
    use pennate_mesh::generate::{BoxBasis, generate_box};

    /// The pixel (x, y) of an RGB(A) PNG.
    fn pixel(path: &Path, x: usize, y: usize) -> [u8; 3] {
        let decoder = png::Decoder::new(std::fs::File::open(path).unwrap());
        let mut reader = decoder.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        let channels = info.color_type.samples();
        let i = (y * info.width as usize + x) * channels;
        [buf[i], buf[i + 1], buf[i + 2]]
    }

    /// A 10 × 4 × 2 mm box coloured by s = x − 5: seen from +z (the shortest
    /// extent, its top face unshaded), a point on the left has the colour of
    /// its piece's s (blue side), one on the right that of its own (red side),
    /// and the background stays white.
    #[test]
    fn a_box_is_drawn_from_its_thin_side_coloured_by_the_field() {
        let g = generate_box([10.0, 4.0, 2.0], [4, 2, 1], BoxBasis::QuadraticLagrange);
        let mut s = g.coordinates.clone();
        s.name = "s".into();
        for n in 0..g.mesh.node_count() {
            let x = g
                .coordinates
                .node_value(n, 0, ValueLabel::Value, 0)
                .unwrap();
            s.set_node_value(n, 0, ValueLabel::Value, 0, x - 5.0);
        }
        let region = Region {
            path: "/".into(),
            mesh: g.mesh.clone(),
            fields: vec![g.coordinates.clone(), s],
            datapoints: None,
        };
        let dir = tempfile::tempdir().unwrap();
        let png = dir.path().join("box.png");
        let range = surface_png(&png, "box", &region, "s", 0, "s").unwrap();
        // ±max |s| over the pieces: the end faces x = 0 and 10 mm carry ±5
        assert!((range - 5.0).abs() < 1e-9, "range {range}");
        // 64 px per mm: the box spans x 20…660 px, y 142…398 px
        let expect = |v: f64| {
            let c = cool_warm(v / range);
            [c.0, c.1, c.2]
        };
        // sub-quads are 0.625 mm wide: x = 2.4 lies in [1.875, 2.5] (centre
        // 2.1875), x = 7.6 in [7.5, 8.125] (centre 7.8125)
        let left = pixel(&png, 20 + (64.0 * 2.4) as usize, 270);
        let right = pixel(&png, 20 + (64.0 * 7.6) as usize, 270);
        assert_eq!(left, expect(2.1875 - 5.0), "left");
        assert_eq!(right, expect(7.8125 - 5.0), "right");
        assert!(left[2] > left[0] && right[0] > right[2]);
        assert_eq!(pixel(&png, 5, 490), [255, 255, 255]);
    }
}
