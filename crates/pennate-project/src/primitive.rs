//! The primitive calibration file of `pennate primitive calibrate`
//! (docs/calibration-file.md, "Primitive calibration"; issue 13 §3): per
//! subject, the stages of a `pennate hostmesh fit` folder moving the
//! primitive's driven faces and the muscle force measured at each stage; one
//! law parameter (the fibre pole a11) fitted per subject.
//!
//! It is turned into one ordinary [`CalibrationFile`] per subject — a position
//! per stage with `[[position.boundary]] displacement_field = "stage-K.exf"`
//! and a force target — so the fit, its standard error and its checks are
//! those of `pennate calibrate`.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use pennate_calib::Calibration;
use serde::{Deserialize, Serialize};

use crate::calibration::{
    CalibrationFile, ObjectiveSpec, OptimizerSpec, ParameterSpec, PositionSpec, TargetSpec,
    UncertaintySpec,
};
use crate::problem::BoundarySpec;

/// A primitive calibration file.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveFile {
    /// `problem`: the primitive's problem file (mesh, pole-zero law, fibres;
    /// its own `[[boundary]]` tables apply at every stage), relative to this file.
    pub problem: PathBuf,
    /// `driven`: the face group(s) each host stage moves (default "x0,x1").
    #[serde(default)]
    pub driven: Option<String>,
    /// `reaction`: the face group(s) whose reaction is the muscle force
    /// (default "x1").
    #[serde(default)]
    pub reaction: Option<String>,
    /// `direction`: the direction the force is measured along (default x).
    #[serde(default)]
    pub direction: Option<[f64; 3]>,
    /// `[parameter]`: the one law parameter fitted per subject (default a11
    /// within [0.01, 5] from 1).
    #[serde(default)]
    pub parameter: Option<ParameterSpec>,
    /// `[[subject]]`: the subjects, each fitted on its own.
    #[serde(default)]
    pub subject: Vec<SubjectSpec>,
    /// `[optimizer]`, as in a calibration file.
    #[serde(default)]
    pub optimizer: OptimizerSpec,
    /// `[output]`.
    #[serde(default)]
    pub output: PrimitiveOutput,
}

/// `[[subject]]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SubjectSpec {
    /// `name`, for tables and plots.
    pub name: String,
    /// `hostmesh`: a `pennate hostmesh fit` output folder (its `stage-1.exf`,
    /// `stage-2.exf`, … in stage order), relative to this file.
    pub hostmesh: PathBuf,
    /// `forces`: the measured muscle force at each stage (N), one per stage.
    pub forces: Vec<f64>,
    /// `true_value`: the parameter's known value (synthetic subjects), shown
    /// beside the fitted one.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub true_value: Option<f64>,
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct PrimitiveOutput {
    /// `dir`: output folder, relative to the file (default "primitive").
    pub dir: Option<PathBuf>,
}

impl PrimitiveFile {
    /// Reads and parses a primitive calibration file (errors name the key).
    pub fn read(path: &Path) -> Result<PrimitiveFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let f: PrimitiveFile = toml::from_str(&text)
            .map_err(|e| anyhow!("{e}"))
            .with_context(|| format!("in primitive calibration file {}", path.display()))?;
        if f.subject.is_empty() {
            bail!(
                "{}: no [[subject]] given (each needs name, hostmesh and forces)",
                path.display()
            );
        }
        Ok(f)
    }

    /// The fitted parameter (default a11 in [0.01, 5] from 1, the thesis's bounds).
    pub fn parameter(&self) -> ParameterSpec {
        self.parameter.clone().unwrap_or(ParameterSpec {
            name: "a11".into(),
            lower: 0.01,
            upper: 5.0,
            start: 1.0,
            tie: Vec::new(),
        })
    }

    /// The stage files of subject `i` (`stage-1.exf` … in its hostmesh folder,
    /// as many as it has forces; absolute, so they hold from any folder).
    pub fn stage_files(&self, i: usize, path: &Path) -> Result<Vec<PathBuf>> {
        let s = &self.subject[i];
        let key = format!("subject[{i}] (`{}`)", s.name);
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let dir = std::path::absolute(base.join(&s.hostmesh))
            .with_context(|| format!("{key}.hostmesh"))?;
        if s.forces.is_empty() {
            bail!("{key}.forces is empty: give the measured force (N) of each stage");
        }
        if let Some((k, f)) =
            (s.forces.iter().enumerate()).find(|(_, f)| !(f.is_finite() && **f != 0.0))
        {
            bail!("{key}.forces[{k}] = {f}: expected a finite, non-zero force in N");
        }
        let stage = |k: usize| dir.join(format!("stage-{k}.exf"));
        let found = (1..).take_while(|k| stage(*k).is_file()).count();
        if found != s.forces.len() {
            bail!(
                "{key}: {} forces, but {} holds {found} stages (stage-1.exf …): give one force per \
                 stage of the `pennate hostmesh fit` folder",
                s.forces.len(),
                dir.display()
            );
        }
        Ok((1..=found).map(stage).collect())
    }

    /// Subject `i` as a calibration file: a position per stage, its host stage
    /// on `driven`, its force on `reaction` (relative force residuals).
    pub fn calibration_file(&self, i: usize, path: &Path) -> Result<CalibrationFile> {
        let s = &self.subject[i];
        let driven = self.driven.clone().unwrap_or_else(|| "x0,x1".into());
        let reaction = self.reaction.clone().unwrap_or_else(|| "x1".into());
        let direction = self.direction.unwrap_or([1.0, 0.0, 0.0]);
        let stages = self.stage_files(i, path)?;
        let position = stages
            .into_iter()
            .zip(&s.forces)
            .enumerate()
            .map(|(k, (file, force))| PositionSpec {
                name: format!("stage {}", k + 1),
                boundary: vec![BoundarySpec {
                    face: Some(driven.clone()),
                    nodes: None,
                    fix: Vec::new(),
                    displacement: None,
                    displacement_field: Some(file),
                    pressure: None,
                    force: None,
                }],
                target: TargetSpec {
                    points: None,
                    columns: None,
                    weight_column: None,
                    faces: None,
                    force: Some(*force),
                    reaction: Some(reaction.clone()),
                    direction: Some(direction),
                    force_history: None,
                },
            })
            .collect();
        Ok(CalibrationFile {
            problem: self.problem.clone(),
            position,
            parameter: vec![self.parameter()],
            objective: ObjectiveSpec::default(),
            optimizer: self.optimizer.clone(),
            uncertainty: UncertaintySpec::default(),
            output: Default::default(),
        })
    }

    /// Subject `i`'s calibration, built (errors name the subject and key).
    pub fn build(&self, i: usize, path: &Path) -> Result<(CalibrationFile, Calibration)> {
        let key = format!("subject[{i}] (`{}`)", self.subject[i].name);
        let cf = self.calibration_file(i, path)?;
        let cal = cf.build(path).with_context(|| key)?;
        Ok((cf, cal))
    }

    /// Every file a run reads: this file, the problem file and what it reads,
    /// and every subject's stage files (for the no-overwrite guard).
    pub fn input_files(&self, path: &Path) -> Result<Vec<PathBuf>> {
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let problem = base.join(&self.problem);
        let mut files = vec![path.to_path_buf()];
        files.extend(crate::ProblemFile::read(&problem)?.input_files(&problem));
        for i in 0..self.subject.len() {
            files.extend(self.stage_files(i, path)?);
        }
        Ok(files)
    }

    /// The output folder: `over` (a `--out`), else `[output].dir` relative to
    /// the file, else `primitive` beside it.
    pub fn output_dir(&self, path: &Path, over: Option<&Path>) -> PathBuf {
        if let Some(o) = over {
            return o.to_path_buf();
        }
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        base.join(
            self.output
                .dir
                .clone()
                .unwrap_or_else(|| "primitive".into()),
        )
    }
}
