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
//! points = "position1.csv"         # measured deformed surface (CSV or EX data points), mm
//! columns = ["x", "y", "z"]        # the CSV columns of the coordinates (default x, y, z)
//! weight_column = "weight"         # per-point weights (default: a column named weight, if any)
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
//! surface_noise_mm = 0.1           # stated measurement noise: the lack-of-fit check
//! force_noise_N = 0.05
//!
//! [uncertainty]
//! level = 0.95                     # confidence level of the intervals
//! profile = true                   # profile-likelihood intervals beside the linearised ones
//!
//! [optimizer]
//! max_iterations = 40
//! global = "none"                  # or "multistart"
//! # starts = 8                     # multistart only (refused with "none")
//! # keep = 2
//! # seed = 1
//!
//! [output]
//! dir = "calibration"
//! ```

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use pennate_calib::objective::Weights;
use pennate_calib::{
    Calibration, CalibrationOptions, GlobalStrategy, IntervalOptions, LmOptions, Noise, Parameter,
    Position, Target,
};
use pennate_io::csv_points::CsvPoints;
use pennate_io::points::PointColumns;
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
    /// `[uncertainty]`: the confidence intervals.
    #[serde(default, skip_serializing_if = "UncertaintySpec::is_default")]
    pub uncertainty: UncertaintySpec,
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
    /// `points`: measured deformed surface (CSV table or EX data points, mm).
    pub points: Option<PathBuf>,
    /// `columns`: the CSV columns holding x, y, z (default `["x", "y", "z"]`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub columns: Option<Vec<String>>,
    /// `weight_column`: the CSV column of per-point weights (default: the
    /// column named `weight`, if there is one).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub weight_column: Option<String>,
    /// `faces`: the face group(s) those points lie on (`a,b` joins groups).
    pub faces: Option<String>,
    /// `force`: the measured force (N) along `direction`.
    pub force: Option<f64>,
    /// `reaction`: the face group whose reaction is that force.
    pub reaction: Option<String>,
    /// `direction`: of the measured force (normalised; default [0, 0, 1]).
    pub direction: Option<[f64; 3]>,
    /// `force_history`: measured forces over time, `[[time s, force N], …]`
    /// at solve times of the problem's `[activation]` (with `reaction`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub force_history: Option<Vec<[f64; 2]>>,
}

/// The levels and measured forces of a `force_history`: each time must be a
/// solve time of the problem's `[activation]` (the level solved there).
fn history_levels(
    history: &[[f64; 2]],
    plan: Option<&crate::problem::SequencePlan>,
    key: &str,
) -> Result<(Vec<pennate_mech::Level>, Vec<f64>)> {
    let plan = plan.ok_or_else(|| {
        anyhow!(
            "{key}.force_history needs an [activation] history in the problem file (the force is measured over time)"
        )
    })?;
    if history.is_empty() {
        bail!("{key}.force_history is empty: give [[time s, force N], …]");
    }
    let mut levels = Vec::with_capacity(history.len());
    let mut measured = Vec::with_capacity(history.len());
    for (i, &[t, f]) in history.iter().enumerate() {
        if !f.is_finite() {
            bail!("{key}.force_history[{i}]: force {f} N is not a finite number");
        }
        if i > 0 && !(t > history[i - 1][0]) {
            bail!(
                "{key}.force_history[{i}]: time {t} s does not follow {} s: times must increase strictly",
                history[i - 1][0]
            );
        }
        let k = plan
            .times
            .iter()
            .position(|s| (s - t).abs() <= 1e-9 * (1.0 + s.abs()))
            .ok_or_else(|| {
                anyhow!(
                    "{key}.force_history[{i}]: time {t} s is not a solve time of [activation] (give it in activation.times, or use the steps' times)"
                )
            })?;
        levels.push(plan.levels[k]);
        measured.push(f);
    }
    Ok((levels, measured))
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
    /// `surface_noise_mm`: the stated noise of a surface point along the
    /// normal (mm; default none), for the lack-of-fit check.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub surface_noise_mm: Option<f64>,
    /// `force_noise_N`: the stated noise of a measured force (N; default none).
    #[serde(
        default,
        rename = "force_noise_N",
        skip_serializing_if = "Option::is_none"
    )]
    pub force_noise_n: Option<f64>,
}

/// `[uncertainty]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize, PartialEq)]
#[serde(deny_unknown_fields)]
pub struct UncertaintySpec {
    /// `level`: confidence level of the intervals (default 0.95).
    pub level: Option<f64>,
    /// `profile`: profile-likelihood intervals beside the linearised ones
    /// (default true).
    pub profile: Option<bool>,
}

impl UncertaintySpec {
    fn is_default(&self) -> bool {
        *self == UncertaintySpec::default()
    }

    /// The interval options, checked (the level strictly between 0 and 1).
    pub fn options(&self) -> Result<IntervalOptions> {
        let mut o = IntervalOptions::default();
        if let Some(level) = self.level {
            if !(level > 0.0 && level < 1.0) {
                bail!("uncertainty.level = {level}: a confidence level between 0 and 1, e.g. 0.95");
            }
            o.level = level;
        }
        o.profile = self.profile.unwrap_or(true);
        Ok(o)
    }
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

/// Reads measured points with their weights: a CSV table whose header names
/// its columns (the coordinates from `columns` of `[position.target]`, default
/// x, y, z; other columns ignored; the weights from `weight_column`, default a
/// column named `weight`), or EX data points (`coordinates`, optional
/// `weight`). `key` names the target in messages.
pub fn read_points(path: &Path, target: &TargetSpec, key: &str) -> Result<CsvPoints> {
    let mut columns = PointColumns::default();
    if let Some(c) = &target.columns {
        let [x, y, z] = c.as_slice() else {
            bail!(
                "{key}.columns: give the three coordinate columns, e.g. [\"x\", \"y\", \"z\"] (got {} names)",
                c.len()
            );
        };
        columns.coordinates = [x.clone(), y.clone(), z.clone()];
    }
    columns.weight = target.weight_column.clone();
    let points = pennate_io::points::read_point_columns(path, &columns)?;
    if let Some(w) = &points.weights
        && !w.iter().any(|v| *v > 0.0)
    {
        bail!(
            "{}: every point has weight 0, so none would be fitted",
            path.display()
        );
    }
    Ok(points)
}

impl CalibrationFile {
    /// Reads and parses a calibration file.
    pub fn read(path: &Path) -> Result<CalibrationFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        toml::from_str(&text).map_err(|e| anyhow!("in calibration file {}: {e}", path.display()))
    }

    /// `objective.surface_weight` and `force_weight`: finite and not
    /// negative (NaN weighted every residual by NaN; a negative weight
    /// would reward misfit).
    pub fn check_weights(&self) -> Result<()> {
        let o = &self.objective;
        for (key, v) in [
            ("objective.surface_weight", o.surface_weight),
            ("objective.force_weight", o.force_weight),
        ] {
            if let Some(w) = v
                && !(w.is_finite() && w >= 0.0)
            {
                bail!("{key} = {w}: expected a finite weight >= 0");
            }
        }
        Ok(())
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

    /// The stated measurement noise of `[objective]`, checked positive.
    pub fn noise(&self) -> Result<Noise> {
        let o = &self.objective;
        for (key, v) in [
            ("surface_noise_mm", o.surface_noise_mm),
            ("force_noise_N", o.force_noise_n),
        ] {
            if let Some(v) = v
                && !(v > 0.0 && v.is_finite())
            {
                bail!("objective.{key} = {v}: the measurement noise must be a positive number");
            }
        }
        Ok(Noise {
            surface_mm: o.surface_noise_mm,
            force_n: o.force_noise_n,
        })
    }

    /// The interval options of `[uncertainty]`, checked.
    pub fn interval_options(&self) -> Result<IntervalOptions> {
        self.uncertainty.options()
    }

    /// The optimiser options of `[optimizer]` and `[objective]`.
    pub fn options(&self) -> Result<CalibrationOptions> {
        let o = &self.optimizer;
        let global = match o.global.as_deref() {
            None | Some("none") => {
                // keys of the multi-start that would silently do nothing (issue 16 §4)
                let given = [
                    ("starts", o.starts.is_some()),
                    ("keep", o.keep.is_some()),
                    ("seed", o.seed.is_some()),
                ];
                if let Some((k, _)) = given.iter().find(|(_, on)| *on) {
                    bail!(
                        "optimizer.{k} is used only by optimizer.global = \"multistart\": set that, or remove {k}"
                    );
                }
                GlobalStrategy::None
            }
            Some("multistart") => {
                let (starts, keep) = (o.starts.unwrap_or(8), o.keep.unwrap_or(2));
                if starts == 0 || keep == 0 || keep > starts {
                    bail!("optimizer.starts = {starts}, keep = {keep}: expected 1 ≤ keep ≤ starts");
                }
                GlobalStrategy::MultiStart {
                    starts,
                    keep,
                    seed: o.seed.unwrap_or(1),
                }
            }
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
            noise: self.noise()?,
        })
    }

    /// Every file a run of the calibration file at `calib_path` reads: the
    /// file, its problem file and what that reads, and each position's target
    /// points — for the guard that no output overwrites an input (issue 16 §1).
    pub fn input_files(&self, calib_path: &Path) -> Result<Vec<PathBuf>> {
        let base_dir = calib_path
            .parent()
            .map(Path::to_path_buf)
            .unwrap_or_default();
        let problem_path = base_dir.join(&self.problem);
        let mut files = vec![calib_path.to_path_buf()];
        files.extend(ProblemFile::read(&problem_path)?.input_files(&problem_path));
        let points = self
            .position
            .iter()
            .filter_map(|p| p.target.points.as_ref());
        files.extend(points.map(|f| base_dir.join(f)));
        Ok(files)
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
        self.check_weights()?;
        if self.parameter.is_empty() {
            bail!("{}: no [[parameter]] to estimate", calib_path.display());
        }
        let mut positions = Vec::new();
        let mut base_law = None;
        // positions of one mesh and boundary-condition layout share one
        // element geometry, pattern and symbolic factorisation (issue 17)
        let mut setups = pennate_calib::Setups::new();
        for (i, p) in self.position.iter().enumerate() {
            let key = format!("position[{i}] (`{}`)", p.name);
            let mut pf = base.clone();
            pf.boundary.extend(p.boundary.iter().cloned());
            let (built, mb) = pf
                .build(problem_dir)
                .with_context(|| format!("building {key}"))?;
            built
                .refuse_contact("calibration")
                .with_context(|| key.clone())?;
            if built.body_laws.is_some() {
                // a trial law replaces the solver's one law (Solver::set_law)
                bail!(
                    "{key}: the problem gives a body its own [body.material]; calibration fits \
                     one [material]: remove the [body.material] tables"
                );
            }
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
                let read = read_points(&base_dir.join(pts), t, &format!("{key}.target"))?;
                targets.push(Target::Surface {
                    points: read.points,
                    weights: read.weights,
                    faces,
                });
            }
            if t.force.is_some() || t.force_history.is_some() {
                let r = t.reaction.as_deref().ok_or_else(|| {
                    anyhow!("{key}.target: `force` / `force_history` needs `reaction = \"FACE\"`")
                })?;
                let faces = face_group(&mb.mesh, r, &format!("{key}.target.reaction"))?;
                if let Some(f) = t.force
                    && !f.is_finite()
                {
                    bail!("{key}.target.force = {f}: expected a finite measured force in N");
                }
                let d = t.direction.unwrap_or([0.0, 0.0, 1.0]);
                let n = (d[0] * d[0] + d[1] * d[1] + d[2] * d[2]).sqrt();
                if !(n > 0.0 && n.is_finite()) {
                    bail!("{key}.target.direction = {d:?}: expected a finite non-zero vector");
                }
                let direction = d.map(|v| v / n);
                if let Some(f) = t.force {
                    targets.push(Target::Force {
                        faces: faces.clone(),
                        direction,
                        measured: f,
                    });
                }
                if let Some(h) = &t.force_history {
                    // the objective solves only the measured times' states
                    // (pennate_calib::Target::ForceHistory): it has no time
                    // steps for a velocity-dependent tension
                    if built.problem.active.is_some_and(|a| a.is_rate_dependent()) {
                        bail!(
                            "{key}.target.force_history: the problem's active.max_velocity makes the force depend on the fibre velocity, which calibration against force histories does not model yet: remove active.max_velocity from the problem file for the calibration"
                        );
                    }
                    let (levels, measured) =
                        history_levels(h, built.sequence.as_ref(), &format!("{key}.target"))?;
                    targets.push(Target::ForceHistory {
                        faces,
                        direction,
                        levels,
                        measured,
                    });
                }
            }
            if targets.is_empty() {
                bail!(
                    "{key}.target: give `points` + `faces`, or `force` / `force_history` + `reaction`"
                );
            }
            let mut solver = setups
                .solver(built.problem)
                .with_context(|| format!("setting up {key}"))?;
            solver.set_iterative_linear_solver(built.linear);
            solver.set_linear_ordering(built.ordering);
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
            on_progress: None,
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
                columns: None,
                weight_column: None,
                faces: None,
                force: Some(*f),
                reaction: reaction.map(str::to_string),
                direction,
                force_history: None,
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

#[cfg(test)]
mod tests {
    use super::*;
    use crate::problem::SequencePlan;
    use pennate_mech::Level;

    /// A force history is matched to the solve times of `[activation]`, and
    /// bad entries are refused with the entry named (issue 11 §3).
    #[test]
    fn force_histories_take_the_levels_of_their_solve_times() {
        let level = |a: f64| Level {
            load: 1.0,
            activation: a,
        };
        let plan = SequencePlan {
            times: vec![0.0, 0.05, 0.1],
            levels: vec![level(0.0), level(1.0), level(0.7)],
        };
        let key = "position[0] (`twitch`).target";
        let (levels, forces) = history_levels(&[[0.0, 0.0], [0.1, 2.0]], Some(&plan), key).unwrap();
        assert_eq!(levels, [level(0.0), level(0.7)]);
        assert_eq!(forces, [0.0, 2.0]);
        for (h, needle) in [
            (
                vec![[0.0, 0.0], [0.07, 1.0]],
                "force_history[1]: time 0.07 s is not a solve time",
            ),
            (
                vec![[0.1, 0.0], [0.05, 1.0]],
                "force_history[1]: time 0.05 s does not follow",
            ),
            (vec![[0.0, f64::NAN]], "force_history[0]: force NaN N"),
            (vec![], "force_history is empty"),
        ] {
            let e = history_levels(&h, Some(&plan), key)
                .unwrap_err()
                .to_string();
            assert!(e.contains(key) && e.contains(needle), "{e}");
        }
        let e = history_levels(&[[0.0, 0.0]], None, key)
            .unwrap_err()
            .to_string();
        assert!(e.contains("needs an [activation] history"), "{e}");
    }
}
