//! The plots of `pennate analyse`: force through rigor mortis per position
//! (mean ± SD band, segmented fit, stages marked) and passive tension–length
//! per subject (data, fits, slack lengths), as PNG bytes.

use anyhow::Result;
use pennate_analysis::input::Rows;
use pennate_analysis::tension_length::Model;
use pennate_analysis::{RigorAnalysis, TensionLengthAnalysis, TensionSample};

use crate::plots::{Band, Marker, Panel, Series, panels_png};

/// Force against time per position: mean ± SD across animals, the
/// piecewise-linear fit and the stages EP, ROP, PR, RD, SS.
pub fn rigor_png(a: &RigorAnalysis) -> Result<Vec<u8>> {
    let panels: Vec<Panel> = a
        .positions
        .iter()
        .map(|p| {
            let s = &p.stages_h;
            let mut markers = vec![
                Marker {
                    x: s.EP,
                    label: "EP",
                },
                Marker {
                    x: s.ROP,
                    label: "ROP",
                },
                Marker {
                    x: s.PR,
                    label: "PR",
                },
            ];
            if p.segments == 5 {
                markers.push(Marker {
                    x: s.RD,
                    label: "RD",
                });
                markers.push(Marker {
                    x: s.SS,
                    label: "SS",
                });
            } else {
                markers.push(Marker {
                    x: s.RD,
                    label: "RD = SS",
                });
            }
            Panel {
                title: p.position.clone(),
                bands: vec![Band {
                    name: "mean ± SD across animals",
                    points: p
                        .series
                        .iter()
                        .map(|q| {
                            let sd = q.sd_N.unwrap_or(0.0);
                            (q.time_h, q.mean_N - sd, q.mean_N + sd)
                        })
                        .collect(),
                }],
                lines: vec![Series {
                    name: "mean",
                    points: p.series.iter().map(|q| (q.time_h, q.mean_N)).collect(),
                }],
                dashed: vec![Series {
                    name: "piecewise-linear fit",
                    points: p.fitted_curve(200),
                }],
                points: Vec::new(),
                markers,
                legend_middle_left: false,
            }
        })
        .collect();
    panels_png(
        "Passive force through rigor mortis",
        "time since euthanasia (h)",
        if a.reference_mass_kg.is_some() {
            "force, normalised (N)"
        } else {
            "force (N)"
        },
        &panels,
        2,
    )
}

/// Tension against length per subject: the pairs kept and those dropped as
/// gross errors, each fitted model and its slack length.
pub fn tension_length_png(
    a: &TensionLengthAnalysis,
    pairs: &Rows<TensionSample>,
) -> Result<Vec<u8>> {
    let mut subjects: Vec<&str> = Vec::new();
    for f in &a.fits {
        if !subjects.contains(&f.subject.as_str()) {
            subjects.push(&f.subject);
        }
    }
    let panels: Vec<Panel> = subjects
        .iter()
        .map(|&s| {
            let fits: Vec<_> = a.fits.iter().filter(|f| f.subject == s).collect();
            let dropped: Vec<usize> = fits.iter().flat_map(|f| f.rejected.clone()).collect();
            let (kept, out): (Vec<_>, Vec<_>) = pairs
                .rows
                .iter()
                .enumerate()
                .filter(|(_, r)| r.subject == s)
                .partition(|(i, _)| !dropped.contains(i));
            let mut points = vec![Series {
                name: "measured",
                points: kept
                    .iter()
                    .map(|(_, r)| (r.length_m, r.tension_N))
                    .collect(),
            }];
            if !out.is_empty() {
                points.push(Series {
                    name: "dropped (gross error)",
                    points: out.iter().map(|(_, r)| (r.length_m, r.tension_N)).collect(),
                });
            }
            Panel {
                title: format!("subject {s}"),
                bands: Vec::new(),
                lines: fits
                    .iter()
                    .map(|f| Series {
                        name: match f.model {
                            Model::Exponential => "exponential fit",
                            Model::Hoang => "Hoang et al. fit",
                        },
                        points: f.curve(200),
                    })
                    .collect(),
                dashed: Vec::new(),
                points,
                markers: fits
                    .iter()
                    .map(|f| Marker {
                        x: f.slack_length_m,
                        label: match f.model {
                            Model::Exponential => "slack (exp)",
                            Model::Hoang => "slack (Hoang)",
                        },
                    })
                    .collect(),
                legend_middle_left: true,
            }
        })
        .collect();
    panels_png(
        "Passive tension–length",
        "length (m)",
        "tension (N)",
        &panels,
        2,
    )
}
