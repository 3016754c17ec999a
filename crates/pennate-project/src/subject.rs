//! The subject file of `pennate run` (TOML): one subject's inputs and options for
//! the whole chain — DTI, surface fit, fibre fit, calibration and sensitivity.
//! `docs/subject-file.md` documents every key with a complete example.

use std::path::{Path, PathBuf};

use anyhow::{Context, Result, anyhow, bail};
use serde::{Deserialize, Serialize};

use crate::active::ActivationSpec;
use crate::calibration::{
    ObjectiveSpec, OptimizerSpec, OutputSpec as CalOutput, ParameterSpec, PositionSpec,
    UncertaintySpec,
};
use crate::problem::{ActiveSpec, BoundarySpec, MaterialSpec, SolverSpec};

/// A subject file of `pennate run`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SubjectFile {
    /// `[dti]`: the diffusion data and the `pennate dti fit`/`fibres` options.
    pub dti: DtiStage,
    /// `[surface]`: the starting mesh and the digitised rest shape.
    pub surface: SurfaceStage,
    /// `[fibres]`: the fibre-field fit options.
    #[serde(default)]
    pub fibres: FibreStage,
    /// `[mechanics]`: the problem file's law, loads and solver, without mesh and fibres.
    pub mechanics: MechanicsStage,
    /// `[[position]]`: as in a calibration file.
    #[serde(default)]
    pub position: Vec<PositionSpec>,
    /// `[[parameter]]`: as in a calibration file.
    #[serde(default)]
    pub parameter: Vec<ParameterSpec>,
    /// `[objective]`: as in a calibration file.
    #[serde(default)]
    pub objective: ObjectiveSpec,
    /// `[optimizer]`: as in a calibration file.
    #[serde(default)]
    pub optimizer: OptimizerSpec,
    /// `[uncertainty]`: as in a calibration file (`profile = false` skips the
    /// profile-likelihood intervals, the calibration stage's largest cost).
    #[serde(default)]
    pub uncertainty: UncertaintySpec,
    /// `[sensitivity]`.
    #[serde(default)]
    pub sensitivity: SensitivityStage,
    /// `[output]`.
    #[serde(default)]
    pub output: CalOutput,
    /// Known truth of a synthetic subject, for the report to compare with.
    #[serde(default)]
    pub truth: Option<TruthSpec>,
    /// `[contraction]`: an active contraction of the fitted, calibrated muscle
    /// after the calibration (optional).
    #[serde(default)]
    pub contraction: Option<ContractionStage>,
}

/// `[contraction]`: the last stage of a run — the fitted mesh with its fitted
/// fibres and the calibrated parameters, held at `hold` besides
/// `[[mechanics.boundary]]` (an isometric contraction when both ends are
/// held), activated over time by `activation`; the reaction force on `force`
/// (and on every other held face) is reported at every time.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ContractionStage {
    /// `active`: as `[active]` of a problem file (without `ca` / `activation`:
    /// the history gives the activation).
    pub active: ActiveSpec,
    /// `activation`: as `[activation]` of a problem file.
    pub activation: ActivationSpec,
    /// `hold`: face groups held fixed (all three components) during the
    /// contraction, besides `[[mechanics.boundary]]`.
    #[serde(default)]
    pub hold: Vec<String>,
    /// `force`: the face group whose total reaction force (N) is reported over
    /// time.
    pub force: String,
}

/// `[truth]`: what is known of a synthetic subject (the demo's), so that the
/// report of any run of it shows recovered against true values.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct TruthSpec {
    /// JSON file with `{"parameters": {"k11": 0.05, …}}` (the law's units).
    pub parameters: Option<PathBuf>,
    /// EX mesh holding the true geometry and fibre field.
    pub fibres: Option<PathBuf>,
    /// Name of the fibre field in `fibres` (default `fibre_direction`).
    pub fibre_field: Option<String>,
}

/// `[dti]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct DtiStage {
    /// `dwi`: the diffusion-weighted volumes (NIfTI).
    pub dwi: PathBuf,
    /// `bval`: b-values (s/mm², FSL text).
    pub bval: PathBuf,
    /// `bvec`: gradient directions (FSL text).
    pub bvec: PathBuf,
    /// `method`: "ols" (default), "wls" or "thesis".
    pub method: Option<String>,
    /// `fa_threshold`: lowest FA of a fibre sample (default 0.3).
    pub fa_threshold: Option<f64>,
    /// `s0_threshold`: mask by S0 in signal units.
    pub s0_threshold: Option<f64>,
    /// `s0_threshold_frac`: mask by S0 as a fraction of its maximum.
    pub s0_threshold_frac: Option<f64>,
    /// `average`: neighbourhood averaging of the samples, e.g. "cube:1".
    pub average: Option<String>,
    /// `orient`: sign convention of the samples, "auto" or the long axis "X,Y,Z".
    pub orient: Option<String>,
}

/// `[surface]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SurfaceStage {
    /// `mesh`: the generic starting mesh (EX).
    pub mesh: PathBuf,
    /// `points`: the digitised rest shape (CSV or EX data points, mm).
    pub points: PathBuf,
    /// `faces`: the face groups the points lie on (default: the external faces).
    pub faces: Option<String>,
    /// `iterations`: projection–fit iterations (default 4).
    pub iterations: Option<usize>,
    /// `smoothing`: Sobolev weights, as `pennate fit surface --smoothing`.
    pub smoothing: Option<String>,
    /// `mode`: as `pennate fit surface --mode`.
    pub mode: Option<String>,
}

/// `[fibres]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FibreStage {
    /// `basis`: as `pennate fit fibres --basis` (default "linear").
    pub basis: Option<String>,
    /// `form`: as `pennate fit fibres --form` (default "vector").
    pub form: Option<String>,
    /// `smoothing`: as `pennate fit fibres --smoothing`.
    pub smoothing: Option<String>,
}

/// `[mechanics]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MechanicsStage {
    /// `material`: as `[material]` of a problem file.
    pub material: MaterialSpec,
    /// `active`: as `[active]` of a problem file.
    pub active: Option<ActiveSpec>,
    /// `[[mechanics.boundary]]`: as `[[boundary]]` of a problem file.
    #[serde(default)]
    pub boundary: Vec<BoundarySpec>,
    /// `solver`: as `[solver]` of a problem file.
    #[serde(default)]
    pub solver: SolverSpec,
    /// Sheet direction hint for the fibre field (default y).
    pub sheet: Option<[f64; 3]>,
}

/// `[sensitivity]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SensitivityStage {
    /// `delta`: relative perturbation of each parameter (default 0.1).
    pub delta: Option<f64>,
}

impl SubjectFile {
    /// Reads and parses a subject file.
    pub fn read(path: &Path) -> Result<SubjectFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        let file: SubjectFile = toml::from_str(&text)
            .map_err(|e| anyhow!("in subject file {}: {e}", path.display()))?;
        file.check()
            .map_err(|e| anyhow!("in subject file {}: {e}", path.display()))?;
        Ok(file)
    }

    /// Checks every number and option that can be checked without running a
    /// stage, so that a bad value late in the file (`sensitivity.delta = nan`)
    /// is refused before the first stage rather than after the calibration
    /// (issue 16 §4). The stages check the rest (files, meshes) as they start.
    pub fn check(&self) -> Result<()> {
        let d = &self.dti;
        in_range(
            d.fa_threshold,
            "dti.fa_threshold",
            0.0,
            1.0,
            "an FA in [0, 1]",
        )?;
        in_range(
            d.s0_threshold_frac,
            "dti.s0_threshold_frac",
            0.0,
            1.0,
            "a fraction of the largest S0 in [0, 1]",
        )?;
        in_range(
            d.s0_threshold,
            "dti.s0_threshold",
            0.0,
            f64::MAX,
            "a non-negative signal level",
        )?;
        if let Some(n) = self.surface.iterations
            && !(1..=1000).contains(&n)
        {
            bail!("surface.iterations = {n}: expected 1 to 1000 projection–fit iterations");
        }
        self.mechanics
            .solver
            .check()
            .map_err(|e| anyhow!("mechanics.{e}"))?;
        self.mechanics
            .material
            .to_law()
            .map_err(|e| anyhow!("mechanics.{e}"))?;
        if let Some(sheet) = self.mechanics.sheet {
            crate::problem::check_sheet_vector(sheet, "mechanics.sheet")?;
        }
        for (i, b) in self.mechanics.boundary.iter().enumerate() {
            b.check_values(&format!("mechanics.boundary[{i}]"))?;
        }
        for (i, p) in self.position.iter().enumerate() {
            for (j, b) in p.boundary.iter().enumerate() {
                b.check_values(&format!("position[{i}] (`{}`).boundary[{j}]", p.name))?;
            }
        }
        if let Some(delta) = self.sensitivity.delta
            && !(delta > 0.0 && delta < 1.0)
        {
            bail!("sensitivity.delta = {delta}: expected a fraction between 0 and 1 (e.g. 0.1)");
        }
        self.uncertainty.options()?;
        for p in &self.parameter {
            pennate_calib::Parameter::new(&p.name, p.lower, p.upper, p.start).check_bounds()?;
        }
        if let Some(c) = &self.contraction {
            let model = c
                .active
                .to_model(true)
                .map_err(|e| anyhow!("contraction.{e}"))?;
            c.activation
                .plan(&model)
                .map_err(|e| anyhow!("contraction.{e}"))?;
        }
        Ok(())
    }
}

impl ContractionStage {
    /// The contraction's problem file: `base` (the calibration's problem on
    /// the fitted mesh and fibres) with the `fitted` parameter values (law
    /// or active parameters, by name), this stage's active model and history,
    /// `hold` fixed and a reaction probe on `force`.
    pub fn problem(
        &self,
        base: &crate::ProblemFile,
        fitted: &[(String, f64)],
    ) -> Result<crate::ProblemFile> {
        let mut p = base.clone();
        let mut active = self.active.clone();
        for (name, value) in fitted {
            if !active.set_parameter(name, *value) {
                p.material
                    .set_parameter(name, *value)
                    .map_err(|e| anyhow!("contraction: calibrated parameter `{name}`: {e}"))?;
            }
        }
        p.active = Some(active);
        p.activation = Some(self.activation.clone());
        for face in &self.hold {
            p.boundary.push(BoundarySpec {
                face: Some(face.clone()),
                nodes: None,
                fix: vec!["x".into(), "y".into(), "z".into()],
                displacement: None,
                displacement_field: None,
                pressure: None,
                force: None,
            });
        }
        // `force` first (the force reported), then every other held face, so
        // that the reactions can be checked to balance (no other load acts)
        let mut faces = vec![self.force.clone()];
        for b in &p.boundary {
            if let Some(f) = &b.face
                && !b.fix.is_empty()
                && !faces.contains(f)
            {
                faces.push(f.clone());
            }
        }
        p.probe = faces
            .into_iter()
            .map(|f| crate::problem::ProbeSpec {
                point: None,
                points: None,
                reaction: Some(f),
            })
            .collect();
        Ok(p)
    }
}

/// An optional number that must be finite and within [lo, hi].
fn in_range(v: Option<f64>, key: &str, lo: f64, hi: f64, what: &str) -> Result<()> {
    match v {
        Some(x) if !(x.is_finite() && x >= lo && x <= hi) => {
            bail!("{key} = {x}: expected {what}")
        }
        _ => Ok(()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SUBJECT: &str = r#"
[dti]
dwi = "dwi.nii.gz"
bval = "dwi.bval"
bvec = "dwi.bvec"
[surface]
mesh = "start.exf"
points = "surface.csv"
[mechanics.material]
law = "pole-zero"
preset = "rabbit"
[[parameter]]
name = "k11"
lower = 0.01
upper = 1.0
start = 0.1
[sensitivity]
delta = 0.1
"#;

    fn check(text: &str) -> Result<()> {
        let f: SubjectFile = toml::from_str(text).unwrap();
        f.check()
    }

    /// Every value the file can be checked for is checked before a stage
    /// runs, and the error names the key (issue 16 §4).
    #[test]
    fn bad_values_are_refused_before_any_stage() {
        check(SUBJECT).unwrap();
        for (from, to, key) in [
            ("delta = 0.1", "delta = nan", "sensitivity.delta"),
            ("delta = 0.1", "delta = 1.5", "sensitivity.delta"),
            ("start = 0.1", "start = 2.0", "parameter `k11`"),
            ("lower = 0.01", "lower = inf", "parameter `k11`"),
            (
                "bvec = \"dwi.bvec\"",
                "bvec = \"dwi.bvec\"\nfa_threshold = -0.2",
                "dti.fa_threshold",
            ),
            (
                "points = \"surface.csv\"",
                "points = \"surface.csv\"\niterations = 0",
                "surface.iterations",
            ),
            (
                "preset = \"rabbit\"",
                "preset = \"rabbit\"\nk = [-1.0, 0.1, 0.1, 0.1, 0.1, 0.1]",
                "mechanics.material",
            ),
            (
                "[sensitivity]",
                "[mechanics.solver]\nload_steps = 0\n[sensitivity]",
                "mechanics.solver.load_steps",
            ),
            (
                "[sensitivity]",
                "[uncertainty]\nlevel = 1.5\n[sensitivity]",
                "uncertainty.level",
            ),
        ] {
            assert!(SUBJECT.contains(from), "{from}");
            let e = check(&SUBJECT.replacen(from, to, 1))
                .unwrap_err()
                .to_string();
            assert!(e.contains(key), "{to}: {e}");
        }
    }

    const CONTRACTION: &str = r#"
[contraction]
hold = ["insertion"]
force = "insertion"
[contraction.active]
model = "hill"
sigma_max = 0.05
[contraction.activation]
table = [[0.0, 0.0], [0.1, 1.0]]
"#;

    /// A `[contraction]` table is checked with the subject, its keys named
    /// (`contraction.activation.table[1]`), before any stage.
    #[test]
    fn a_bad_contraction_is_refused_with_its_key() {
        check(&format!("{SUBJECT}{CONTRACTION}")).unwrap();
        for (from, to, key) in [
            (
                "[0.1, 1.0]",
                "[0.1, 1.5]",
                "contraction.activation.table[1]",
            ),
            (
                "[0.1, 1.0]",
                "[-0.1, 1.0]",
                "contraction.activation.table[1]",
            ),
            ("sigma_max = 0.05", "sigma_max = nan", "sigma_max"),
            (
                "sigma_max = 0.05",
                "sigma_max = 0.05\nactivation = 1.0",
                "contraction.active",
            ),
        ] {
            let text = format!("{SUBJECT}{}", CONTRACTION.replacen(from, to, 1));
            let e = check(&text).unwrap_err().to_string();
            assert!(e.contains(key), "{to}: {e}");
        }
    }

    /// The contraction's problem: the calibrated values in the law (pole-zero
    /// k11 into `k[0]`) and the active model, the held face fixed, reaction
    /// probes on `force` first and on every other fixed face.
    #[test]
    fn the_contraction_problem_carries_the_calibrated_values() {
        let f: SubjectFile = toml::from_str(&format!("{SUBJECT}{CONTRACTION}")).unwrap();
        let c = f.contraction.as_ref().unwrap();
        let base: crate::ProblemFile = toml::from_str(
            r#"
[mesh]
file = "m.exf"
[material]
law = "pole-zero"
k = [0.1, 0.1, 0.1, 0.1, 0.1, 0.1]
a = [0.5, 0.5, 0.5, 0.5, 0.5, 0.5]
[[boundary]]
face = "origin"
fix = ["x", "y", "z"]
"#,
        )
        .unwrap();
        let fitted = [("k11".to_string(), 0.05), ("sigma_max".to_string(), 0.2)];
        let p = c.problem(&base, &fitted).unwrap();
        assert_eq!(p.material.k.unwrap()[0], 0.05);
        assert_eq!(p.material.k.unwrap()[1], 0.1);
        assert_eq!(p.active.as_ref().unwrap().sigma_max, Some(0.2));
        assert!(p.activation.is_some());
        let held: Vec<_> = p.boundary.iter().filter_map(|b| b.face.clone()).collect();
        assert_eq!(held, ["origin", "insertion"]);
        let probes: Vec<_> = p.probe.iter().filter_map(|q| q.reaction.clone()).collect();
        assert_eq!(probes, ["insertion", "origin"]);
        // a pole-zero value needs its array; an unknown name is refused by name
        let mut m = base.material.clone();
        m.a = None;
        assert!(
            m.set_parameter("a11", 0.3)
                .unwrap_err()
                .to_string()
                .contains("`a`")
        );
        let e = c.problem(&base, &[("zeta".into(), 1.0)]).unwrap_err();
        assert!(e.to_string().contains("zeta"), "{e}");
    }
}
