//! The calibration file (TOML) of `pennate calibrate`, `sensitivity` and `predict`.
//!
//! ```toml
//! problem = "base.toml"            # a `pennate solve` problem file: mesh, law, fibres, base boundaries
//!
//! [[position]]
//! name = "10 degrees"
//! [[position.boundary]]            # added to the problem's boundaries
//! face = "insertion"
//! force = [0.0, 0.0, 2.0]          # N
//! [position.target]
//! points = "position1.csv"         # measured deformed surface (CSV x,y,z or EX data points), mm
//! faces = "surface"                # the face group those points lie on
//! # or a force target: force = 1.23 (N), reaction = "insertion", direction = [0, 0, 1]
//!
//! [[parameter]]
//! name = "k11"                     # a law parameter
//! lower = 0.01
//! upper = 1.0
//! start = 0.1
//! tie = ["k33"]                    # law parameters that take the same value
//!
//! [objective]
//! surface_weight = 1.0
//! force_weight = 1.0
//! relative_force = true            # force residuals as fractions of the measured force
//!
//! [optimizer]
//! max_iterations = 40
//! global = "none"                  # or "multistart"
//! starts = 8
//! keep = 2
//! seed = 1
//!
//! [output]
//! dir = "calibration"
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use pennate_calib::objective::Weights;
use pennate_calib::{
    Calibration, CalibrationOptions, GlobalStrategy, LmOptions, Parameter, Position, Target,
};
use pennate_mech::Solver;
use serde::{Deserialize, Serialize};

use crate::problem::{BoundarySpec, ProblemFile, face_group};

/// A calibration file of `pennate calibrate`, `sensitivity` and `predict`
/// (docs/calibration-file.md lists every key with its unit and default).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CalibrationFile {
    /// `problem`: the `pennate solve` problem file (mesh, law, fibres, base
    /// boundaries), relative to this file.
    pub problem: PathBuf,
    /// `[[position]]`: the experimental positions.
    #[serde(default)]
    pub position: Vec<PositionSpec>,
    /// `[[parameter]]`: the law parameters to estimate.
    #[serde(default)]
    pub parameter: Vec<ParameterSpec>,
    /// `[objective]` weights.
    #[serde(default)]
    pub objective: ObjectiveSpec,
    /// `[optimizer]` controls.
    #[serde(default)]
    pub optimizer: OptimizerSpec,
    /// `[output]`.
    #[serde(default)]
    pub output: OutputSpec,
}

/// `[[position]]`: one experimental position.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PositionSpec {
    /// `name`, for reports.
    pub name: String,
    /// `[[position.boundary]]`: added to the problem's boundaries (same keys).
    #[serde(default)]
    pub boundary: Vec<BoundarySpec>,
    /// `[position.target]`: what is measured there.
    pub target: TargetSpec,
}

/// `[position.target]`: surface points (`points` + `faces`), a force
/// (`force` + `reaction`), or both.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TargetSpec {
    /// `points`: measured deformed surface (CSV x,y,z or EX data points, mm).
    pub points: Option<PathBuf>,
    /// `faces`: the face group(s) those points lie on (`a,b` joins groups).
    pub faces: Option<String>,
    /// `force`: the measured force (N) along `direction`.
    pub force: Option<f64>,
    /// `reaction`: the face group whose reaction is that force.
    pub reaction: Option<String>,
    /// `direction`: of the measured force (normalised; default [0, 0, 1]).
    pub direction: Option<[f64; 3]>,
}

/// `[[parameter]]`: one estimated law parameter.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ParameterSpec {
    /// `name`: a parameter of the problem's law (e.g. `k11`, `a11`, `C`, `bf`).
    pub name: String,
    /// `lower` bound (the parameter's unit).
    pub lower: f64,
    /// `upper` bound.
    pub upper: f64,
    /// `start` value, within the bounds.
    pub start: f64,
    /// `tie`: law parameters that take the same value (default none).
    #[serde(default)]
    pub tie: Vec<String>,
}

/// `[objective]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ObjectiveSpec {
    /// `surface_weight` (default 1).
    pub surface_weight: Option<f64>,
    /// `force_weight` (default 1).
    pub force_weight: Option<f64>,
    /// `relative_force`: force residuals as fractions of the measured force
    /// (default true; false: in N).
    pub relative_force: Option<bool>,
}

/// `[optimizer]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OptimizerSpec {
    /// `max_iterations`: Levenberg–Marquardt iterations (default 40).
    pub max_iterations: Option<usize>,
    /// `global`: "none" (default) or "multistart".
    pub global: Option<String>,
    /// `starts`: multi-start Latin-hypercube points (default 8).
    pub starts: Option<usize>,
    /// `keep`: best points LM starts from (default 2).
    pub keep: Option<usize>,
    /// `seed` of the point generator (default 1).
    pub seed: Option<u64>,
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// `dir`: output folder, relative to the calibration file (default "calibration").
    pub dir: Option<PathBuf>,
}

/// Reads measured points from CSV (`x,y,z`) or EX data points, with the
/// surface fit's reader (same checks and messages). A weight column or field
/// is accepted only when every weight is 1: the calibration objective weighs
/// surface points uniformly (`objective.surface_weight` scales them all), and
/// silently dropping other weights would change the fit.
pub fn read_points(path: &Path) -> Result<Vec<[f64; 3]>> {
    let wp = pennate_io::points::read_surface_points(path)?;
    if let Some(w) = &wp.weights
        && let Some(i) = w.iter().position(|&w| w != 1.0)
    {
        bail!(
            "{}: point {} has weight {}; per-point weights are not used by the calibration (remove the column, or scale all points with objective.surface_weight)",
            path.display(),
            i + 1,
            w[i]
        );
    }
    Ok(wp.points)
}

impl CalibrationFile {
    /// Reads and parses a calibration file.
    pub fn read(path: &Path) -> Result<CalibrationFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        toml::from_str(&text).map_err(|e| anyhow!("in calibration file {}: {e}", path.display()))
    }

    /// The residual weights of `[objective]`.
    pub fn weights(&self) -> Weights {
        let d = Weights::default();
        Weights {
            surface: self.objective.surface_weight.unwrap_or(d.surface),
            force: self.objective.force_weight.unwrap_or(d.force),
            relative_force: self.objective.relative_force.unwrap_or(d.relative_force),
            penalty_mm: d.penalty_mm,
        }
    }

    /// The optimiser options of `[optimizer]` and `[objective]`.
    pub fn options(&self) -> Result<CalibrationOptions> {
        let o = &self.optimizer;
        let global = match o.global.as_deref() {
            None | Some("none") => GlobalStrategy::None,
            Some("multistart") => GlobalStrategy::MultiStart {
                starts: o.starts.unwrap_or(8),
                keep: o.keep.unwrap_or(2),
                seed: o.seed.unwrap_or(1),
            },
            Some(g) => bail!("optimizer.global `{g}`: expected `none` or `multistart`"),
        };
        Ok(CalibrationOptions {
            lm: LmOptions {
                max_iterations: o.max_iterations.unwrap_or(40),
                ..Default::default()
            },
            global,
            weights: self.weights(),
            resume: None,
        })
    }

    /// Builds the calibration: one solver per position, the targets, the parameters.
    /// The problem file is read from `problem` relative to the calibration file.
    pub fn build(&self, calib_path: &Path) -> Result<Calibration> {
        let base_dir = calib_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let problem_path = base_dir.join(&self.problem);
        let base = ProblemFile::read(&problem_path)?;
        let problem_dir = problem_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        self.build_with_problem(&base, &problem_dir, calib_path)
            .with_context(|| format!("in calibration file {}", calib_path.display()))
    }

    /// Builds the calibration on a problem already in memory (`pennate run` holds
    /// it): paths in `base` are relative to `problem_dir`, target files relative to
    /// the folder of `calib_path` (which names the file in messages; it need not
    /// exist).
    pub fn build_with_problem(
        &self,
        base: &ProblemFile,
        problem_dir: &Path,
        calib_path: &Path,
    ) -> Result<Calibration> {
        let base_dir = calib_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        if self.position.is_empty() {
            bail!("{}: no [[position]] given", calib_path.display());
        }
        if self.parameter.is_empty() {
            bail!("{}: no [[parameter]] to estimate", calib_path.display());
        }
        let mut positions = Vec::new();
        let mut base_law = None;
        for (i, p) in self.position.iter().enumerate() {
            let key = format!("position[{i}] (`{}`)", p.name);
            let mut pf = base.clone();
            pf.boundary.extend(p.boundary.iter().cloned());
            let (built, mb) = pf
                .build(problem_dir)
                .with_context(|| format!("building {key}"))?;
            if base_law.is_none() {
                base_law = Some(built.problem.law.clone());
            }
            let t = &p.target;
            let mut targets = Vec::new();
            if let Some(pts) = &t.points {
                let faces_name = t
                    .faces
                    .as_deref()
                    .ok_or_else(|| anyhow!("{key}.target: `points` needs `faces = \"GROUP\"`"))?;
                let faces = face_group(&mb.mesh, faces_name, &format!("{key}.target.faces"))?;
                let points = read_points(&base_dir.join(pts))?;
                targets.push(Target::Surface { points, faces });
            }
            if let Some(f) = t.force {
                let r = t
                    .reaction
                    .as_deref()
                    .ok_or_else(|| anyhow!("{key}.target: `force` needs `reaction = \"FACE\"`"))?;
                let faces = face_group(&mb.mesh, r, &format!("{key}.target.reaction"))?;
                let d = t.direction.unwrap_or([0.0, 0.0, 1.0]);
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if !(n > 0.0) {
                    bail!("{key}.target.direction must be a non-zero vector");
                }
                targets.push(Target::Force {
                    faces,
                    direction: d.map(|v| v / n),
                    measured: f,
                });
            }
            if targets.is_empty() {
                bail!("{key}.target: give `points` + `faces`, or `force` + `reaction`");
            }
            let solver = Solver::new(built.problem).with_context(|| format!("setting up {key}"))?;
            positions.push(Position {
                name: p.name.clone(),
                solver,
                targets,
                options: built.options,
                last: None,
            });
        }
        let parameters = self
            .parameter
            .iter()
            .map(|p| Parameter {
                name: p.name.clone(),
                lower: p.lower,
                upper: p.upper,
                start: p.start,
                tied: p.tie.clone(),
            })
            .collect();
        let cal = Calibration {
            base_law: base_law.unwrap(),
            parameters,
            positions,
            on_iteration: None,
        };
        cal.validate()?;
        Ok(cal)
    }

    /// The output folder: `over` (a `--out`), else `[output].dir` relative to
    /// the calibration file, else `calibration` beside it.
    pub fn output_dir(&self, calib_path: &Path, over: Option<&Path>) -> PathBuf {
        if let Some(o) = over {
            return o.to_path_buf();
        }
        let base = calib_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        base.join(
            self.output
                .dir
                .clone()
                .unwrap_or_else(|| PathBuf::from("calibration")),
        )
    }
}

/// `[[position]]` entries with force targets, as calibration-file text to paste
/// into a calibration file: one position per `(name, force in N)`, the force
/// measured as the reaction on face group `reaction` along `direction` (default
/// +z). `what` heads the fragment in a comment; each position still needs its
/// `[[position.boundary]]` conditions, which the comment says.
pub fn force_targets_toml(
    what: &str,
    forces: &[(String, f64)],
    reaction: Option<&str>,
    direction: Option<[f64; 3]>,
) -> Result<String> {
    #[derive(Serialize)]
    struct Fragment<'a> {
        position: &'a [PositionSpec],
    }
    let positions: Vec<PositionSpec> = forces
        .iter()
        .map(|(name, f)| PositionSpec {
            name: name.clone(),
            boundary: Vec::new(),
            target: TargetSpec {
                points: None,
                faces: None,
                force: Some(*f),
                reaction: reaction.map(str::to_string),
                direction,
            },
        })
        .collect();
    let body = toml::to_string(&Fragment {
        position: &positions,
    })?;
    Ok(format!(
        "# {what}, written by pennate analyse as calibration targets (forces in N).\n\
         # Paste these [[position]] entries into the calibration file of\n\
         # `pennate calibrate` and give each its [[position.boundary]] conditions,\n\
         # which produce the state the force was measured in (docs/analysis.md).\n\n{body}"
    ))
}
