//! PNG plots for reports: line charts and histograms, drawn with plotters.
//!
//! plotters draws text with the font registered here — DejaVu Sans, shipped in
//! `assets/` (Bitstream Vera licence, `assets/DejaVuSans-LICENSE.txt`) — because
//! without a registered font it panics on the first label.

use std::path::Path;
use std::sync::Once;

use anyhow::{Result, anyhow};
use plotters::prelude::*;

static FONT: &[u8] = include_bytes!("../assets/DejaVuSans.ttf");
static REGISTER: Once = Once::new();

pub(crate) fn register_font() {
    REGISTER.call_once(|| {
        // registration only fails for a malformed font, which include_bytes rules out
        let _ = plotters::style::register_font("sans-serif", FontStyle::Normal, FONT);
    });
}

/// One named series of (x, y) points.
pub struct Series<'a> {
    /// Legend label.
    pub name: &'a str,
    /// (x, y) in the axes' units.
    pub points: Vec<(f64, f64)>,
}

pub(crate) const COLOURS: [RGBColor; 6] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
];

pub(crate) fn range(values: impl Iterator<Item = f64>) -> (f64, f64) {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for v in values.filter(|v| v.is_finite()) {
        lo = lo.min(v);
        hi = hi.max(v);
    }
    if !lo.is_finite() {
        return (0.0, 1.0);
    }
    if hi - lo < 1e-12 * (1.0 + hi.abs()) {
        return (
            lo - 0.5 * (1.0 + lo.abs()) * 0.1,
            hi + 0.5 * (1.0 + hi.abs()) * 0.1,
        );
    }
    let pad = 0.05 * (hi - lo);
    (lo - pad, hi + pad)
}

/// A line chart (with markers) of several series; `log_y` plots log10(y).
pub fn line_chart(
    path: &Path,
    title: &str,
    x_label: &str,
    y_label: &str,
    series: &[Series],
    log_y: bool,
) -> Result<()> {
    register_font();
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let ty = |y: f64| if log_y { y.max(1e-300).log10() } else { y };
        let (x0, x1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| p.0)));
        let (y0, y1) = range(series.iter().flat_map(|s| s.points.iter().map(|p| ty(p.1))));
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(70)
            .build_cartesian_2d(x0..x1, y0..y1)
            .map_err(|e| anyhow!("{e}"))?;
        let yl = if log_y {
            format!("log10 {y_label}")
        } else {
            y_label.to_string()
        };
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc(yl)
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        for (i, s) in series.iter().enumerate() {
            let c = COLOURS[i % COLOURS.len()];
            let pts: Vec<(f64, f64)> = s
                .points
                .iter()
                .map(|&(x, y)| (x, ty(y)))
                .filter(|p| p.1.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(pts.clone(), c.stroke_width(2)))
                .map_err(|e| anyhow!("{e}"))?
                .label(s.name)
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                });
            chart
                .draw_series(pts.iter().map(|p| Circle::new(*p, 3, c.filled())))
                .map_err(|e| anyhow!("{e}"))?;
        }
        if series.len() > 1 {
            chart
                .configure_series_labels()
                .background_style(WHITE.mix(0.8))
                .border_style(BLACK)
                .label_font(("sans-serif", 14))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// A histogram of `values` with `bins` equal bins.
pub fn histogram(
    path: &Path,
    title: &str,
    x_label: &str,
    values: &[f64],
    bins: usize,
) -> Result<()> {
    register_font();
    let tmp = path.with_extension("tmp.png");
    {
        let root = BitMapBackend::new(&tmp, (800, 500)).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let (lo, hi) = range(values.iter().copied());
        let bins = bins.max(1);
        let w = (hi - lo) / bins as f64;
        let mut counts = vec![0usize; bins];
        for v in values.iter().filter(|v| v.is_finite()) {
            let k = (((v - lo) / w) as usize).min(bins - 1);
            counts[k] += 1;
        }
        let top = *counts.iter().max().unwrap_or(&1) as f64 * 1.1;
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(12)
            .x_label_area_size(45)
            .y_label_area_size(60)
            .build_cartesian_2d(lo..hi, 0.0..top.max(1.0))
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .configure_mesh()
            .x_desc(x_label)
            .y_desc("count")
            .label_style(("sans-serif", 14))
            .draw()
            .map_err(|e| anyhow!("{e}"))?;
        chart
            .draw_series(counts.iter().enumerate().map(|(k, &c)| {
                let x0 = lo + k as f64 * w;
                Rectangle::new(
                    [(x0, 0.0), (x0 + w, c as f64)],
                    COLOURS[0].mix(0.8).filled(),
                )
            }))
            .map_err(|e| anyhow!("{e}"))?;
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    std::fs::rename(&tmp, path)?;
    Ok(())
}

/// A shaded band between a lower and an upper curve, e.g. mean ± SD:
/// points (x, lower, upper).
pub struct Band<'a> {
    /// Legend label.
    pub name: &'a str,
    /// (x, lower, upper) in the axes' units.
    pub points: Vec<(f64, f64, f64)>,
}

/// A vertical line across a panel at `x`, labelled at its top (a stage, a
/// slack length).
pub struct Marker<'a> {
    /// Position on the x axis.
    pub x: f64,
    /// Label at the top of the line.
    pub label: &'a str,
}

/// One panel of [`panels_png`]: bands under lines (solid, or dashed) under
/// points (markers only), with vertical markers. Bands and solid lines take
/// the palette in order (a band and the line drawn over it share one colour
/// when both come first); dashed lines and then points take the colours after
/// the solid lines'.
pub struct Panel<'a> {
    /// Panel title.
    pub title: String,
    /// Shaded bands, drawn first.
    pub bands: Vec<Band<'a>>,
    /// Solid lines.
    pub lines: Vec<Series<'a>>,
    /// Dashed lines.
    pub dashed: Vec<Series<'a>>,
    /// Points (markers only), drawn last.
    pub points: Vec<Series<'a>>,
    /// Vertical markers.
    pub markers: Vec<Marker<'a>>,
    /// Legend at the middle of the left side (for rising curves, whose upper
    /// left holds the marker labels) instead of the upper right.
    pub legend_middle_left: bool,
}

/// The PNG bytes (RGB, 8 bit) of an image already drawn into `rgb`.
fn encode_png(rgb: &[u8], (w, h): (u32, u32)) -> Result<Vec<u8>> {
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, w, h);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut wr = enc.write_header().map_err(|e| anyhow!("{e}"))?;
        wr.write_image_data(rgb).map_err(|e| anyhow!("{e}"))?;
    }
    Ok(out)
}

/// A grid of panels (`columns` wide) sharing axis labels, rendered in memory:
/// the PNG bytes, for the caller to write atomically. Each panel has its own
/// axis ranges (positions or subjects of very different force).
pub fn panels_png(
    title: &str,
    x_label: &str,
    y_label: &str,
    panels: &[Panel],
    columns: usize,
) -> Result<Vec<u8>> {
    register_font();
    let columns = columns.clamp(1, panels.len().max(1));
    let rows = panels.len().div_ceil(columns).max(1);
    let size = (520 * columns as u32, 60 + 380 * rows as u32);
    let mut rgb = vec![255u8; (size.0 * size.1 * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, size).into_drawing_area();
        root.fill(&WHITE).map_err(|e| anyhow!("{e}"))?;
        let root = root
            .titled(title, ("sans-serif", 24))
            .map_err(|e| anyhow!("{e}"))?;
        let areas = root.split_evenly((rows, columns));
        for (panel, area) in panels.iter().zip(&areas) {
            let xs = panel
                .bands
                .iter()
                .flat_map(|b| b.points.iter().map(|p| p.0))
                .chain(
                    panel
                        .lines
                        .iter()
                        .chain(&panel.dashed)
                        .chain(&panel.points)
                        .flat_map(|s| s.points.iter().map(|p| p.0)),
                )
                .chain(panel.markers.iter().map(|m| m.x));
            let (x0, x1) = range(xs);
            let ys = panel
                .bands
                .iter()
                .flat_map(|b| b.points.iter().flat_map(|p| [p.1, p.2]))
                .chain(
                    panel
                        .lines
                        .iter()
                        .chain(&panel.dashed)
                        .chain(&panel.points)
                        .flat_map(|s| s.points.iter().map(|p| p.1)),
                );
            let (y0, y1) = range(ys);
            // head room for the marker labels
            let y1 = y1 + 0.15 * (y1 - y0);
            let mut chart = ChartBuilder::on(area)
                .caption(&panel.title, ("sans-serif", 18))
                .margin(10)
                .x_label_area_size(40)
                .y_label_area_size(60)
                .build_cartesian_2d(x0..x1, y0..y1)
                .map_err(|e| anyhow!("{e}"))?;
            chart
                .configure_mesh()
                .x_desc(x_label)
                .y_desc(y_label)
                .label_style(("sans-serif", 13))
                .draw()
                .map_err(|e| anyhow!("{e}"))?;
            let finite = |p: &(f64, f64)| p.0.is_finite() && p.1.is_finite();
            let mut legend = 0;
            for (i, b) in panel.bands.iter().enumerate() {
                let c = COLOURS[i % COLOURS.len()];
                let mut poly: Vec<(f64, f64)> = b.points.iter().map(|p| (p.0, p.2)).collect();
                poly.extend(b.points.iter().rev().map(|p| (p.0, p.1)));
                poly.retain(finite);
                chart
                    .draw_series(std::iter::once(Polygon::new(poly, c.mix(0.2).filled())))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(b.name)
                    .legend(move |(x, y)| {
                        Rectangle::new([(x, y - 5), (x + 18, y + 5)], c.mix(0.2).filled())
                    });
                legend += 1;
            }
            for (i, s) in panel.lines.iter().enumerate() {
                let c = COLOURS[i % COLOURS.len()];
                let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(finite).collect();
                chart
                    .draw_series(LineSeries::new(pts, c.stroke_width(2)))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(s.name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
                legend += 1;
            }
            for (i, s) in panel.dashed.iter().enumerate() {
                let c = COLOURS[(i + panel.lines.len()) % COLOURS.len()];
                let pts: Vec<(f64, f64)> = s.points.iter().copied().filter(finite).collect();
                chart
                    .draw_series(DashedLineSeries::new(pts, 8, 5, c.stroke_width(2)))
                    .map_err(|e| anyhow!("{e}"))?
                    .label(s.name)
                    .legend(move |(x, y)| {
                        PathElement::new(vec![(x, y), (x + 18, y)], c.stroke_width(2))
                    });
                legend += 1;
            }
            for (i, s) in panel.points.iter().enumerate() {
                // after the lines' colours: a point series is data, not a fit
                let c = COLOURS[(i + panel.lines.len() + panel.dashed.len()) % COLOURS.len()];
                chart
                    .draw_series(
                        s.points
                            .iter()
                            .filter(|p| finite(p))
                            .map(|p| Circle::new(*p, 3, c.filled())),
                    )
                    .map_err(|e| anyhow!("{e}"))?
                    .label(s.name)
                    .legend(move |(x, y)| Circle::new((x + 9, y), 3, c.filled()));
                legend += 1;
            }
            let grey = RGBColor(90, 90, 90);
            // labels staggered down in three rows, so neighbours do not overlap
            for (i, m) in panel.markers.iter().filter(|m| m.x.is_finite()).enumerate() {
                let ylab = y1 - (i % 3) as f64 * 0.045 * (y1 - y0);
                chart
                    .draw_series(DashedLineSeries::new(
                        vec![(m.x, y0), (m.x, y1)],
                        4,
                        4,
                        grey.stroke_width(1),
                    ))
                    .map_err(|e| anyhow!("{e}"))?;
                chart
                    .draw_series(std::iter::once(Text::new(
                        m.label.to_string(),
                        (m.x, ylab),
                        ("sans-serif", 12).into_font().color(&grey),
                    )))
                    .map_err(|e| anyhow!("{e}"))?;
            }
            if legend > 1 {
                chart
                    .configure_series_labels()
                    .position(if panel.legend_middle_left {
                        SeriesLabelPosition::MiddleLeft
                    } else {
                        SeriesLabelPosition::UpperRight
                    })
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .label_font(("sans-serif", 12))
                    .draw()
                    .map_err(|e| anyhow!("{e}"))?;
            }
        }
        root.present().map_err(|e| anyhow!("{e}"))?;
    }
    encode_png(&rgb, size)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn charts_are_written_as_png() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("c.png");
        line_chart(
            &p,
            "convergence",
            "iteration",
            "RMS (mm)",
            &[
                Series {
                    name: "a",
                    points: vec![(0.0, 1.0), (1.0, 0.1), (2.0, 0.01)],
                },
                Series {
                    name: "b",
                    points: vec![(0.0, 2.0), (2.0, 0.5)],
                },
            ],
            true,
        )
        .unwrap();
        if let Ok(keep) = std::env::var("PENNATE_KEEP_PLOT") {
            std::fs::copy(&p, keep).unwrap();
        }
        let bytes = std::fs::read(&p).unwrap();
        assert_eq!(&bytes[1..4], b"PNG");
        let h = dir.path().join("h.png");
        histogram(&h, "FA", "FA", &[0.1, 0.2, 0.25, 0.3, 0.9], 10).unwrap();
        assert_eq!(&std::fs::read(&h).unwrap()[1..4], b"PNG");
    }

    #[test]
    fn panels_are_rendered_in_memory_as_png() {
        let band = Band {
            name: "mean ± SD",
            points: (0..20)
                .map(|i| (i as f64, i as f64 - 1.0, i as f64 + 1.0))
                .collect(),
        };
        let panels: Vec<Panel> = ["15 deg", "30 deg", "45 deg"]
            .iter()
            .map(|t| Panel {
                title: t.to_string(),
                bands: vec![Band {
                    name: band.name,
                    points: band.points.clone(),
                }],
                lines: vec![Series {
                    name: "mean",
                    points: (0..20).map(|i| (i as f64, i as f64)).collect(),
                }],
                dashed: vec![Series {
                    name: "fit",
                    points: vec![(0.0, 0.5), (19.0, 18.5)],
                }],
                points: vec![Series {
                    name: "data",
                    points: vec![(3.0, 3.5), (f64::NAN, 1.0)],
                }],
                markers: vec![Marker {
                    x: 5.0,
                    label: "ROP",
                }],
                legend_middle_left: true,
            })
            .collect();
        let bytes = panels_png("rigor", "time (h)", "force (N)", &panels, 2).unwrap();
        if let Ok(keep) = std::env::var("PENNATE_KEEP_PANELS") {
            std::fs::write(keep, &bytes).unwrap();
        }
        let dec = png::Decoder::new(std::io::Cursor::new(&bytes));
        let mut reader = dec.read_info().unwrap();
        let mut buf = vec![0; reader.output_buffer_size()];
        let info = reader.next_frame(&mut buf).unwrap();
        assert_eq!((info.width, info.height), (1040, 60 + 2 * 380));
        // something was drawn: a good share of the pixels is not white
        let ink = buf.chunks(3).filter(|p| p != &[255, 255, 255]).count();
        assert!(ink > 20_000, "{ink}");
    }
}
