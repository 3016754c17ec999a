//! The `pennate solve` problem file (TOML): parsing with clear errors, and its
//! translation into a `pennate_mech::Problem`.
//!
//! ```toml
//! [mesh]
//! generator = "box"                 # or "spindle", or: file = "muscle.exf"
//! size = [10.0, 1.0, 1.0]           # mm
//! elements = [10, 1, 1]
//! basis = "quadratic-lagrange"      # "linear-lagrange" | "quadratic-lagrange" | "cubic-hermite"
//! [material]
//! law = "guccione"                  # "neo-hookean" | "mooney-rivlin" | "guccione" | "pole-zero"
//! C = 0.002                         # MPa
//! bf = 8.0
//! bt = 2.0
//! bfs = 4.0
//! # isochoric = true                # law on Ē = (J^(-2/3) C − I)/2 (decoupled form)
//! [fibres]
//! direction = [1.0, 0.0, 0.0]
//! sheet = [0.0, 1.0, 0.0]
//! [[boundary]]
//! face = "x0"
//! fix = ["x", "y", "z"]
//! [[boundary]]
//! face = "z0"
//! pressure = 4.0e-6                 # MPa, follower
//! [solver]
//! load_steps = 4
//! [[probe]]
//! point = [10.0, 0.5, 1.0]
//! [[probe]]
//! reaction = "x1"
//! [output]
//! dir = "out"
//! ```

use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::Arc;

pub use crate::active::{ActivationSpec, ActiveSpec, SequencePlan};
use anyhow::{Context, Result, anyhow, bail};
use pennate_mech::fibres::TruncatedEllipsoid;
use pennate_mech::linear::iterative::IterativeOptions;
use pennate_mech::{
    Constraint, FibreSource, Guccione, Incompressibility, Isochoric, Law, Load, MooneyRivlin,
    NeoHookean, PoleZero, PoleZeroForm, Problem, SolverOptions, Target,
};
use pennate_mesh::generate::{
    Belly, BellyProfile, BoxBasis, check_box_edges, generate_box, grid_size, land_ellipsoid,
    land_ellipsoid_capped,
};
use pennate_mesh::{FaceRef, Field, Mesh};
use serde::{Deserialize, Serialize};

/// A `pennate solve` problem file (docs/problem-file.md lists every key with
/// its unit and default).
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProblemFile {
    /// `[mesh]`: a generated box or spindle, or a mesh file (absent with
    /// `[[body]]` tables).
    #[serde(default)]
    pub mesh: MeshSpec,
    /// `[[body]]`: several bodies, each its own mesh, instead of `[mesh]`.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub body: Vec<crate::body::BodySpec>,
    /// `[material]`: the strain-energy law and its parameters.
    pub material: MaterialSpec,
    /// `[fibres]` (default: fibres along x, sheets along y).
    #[serde(default)]
    pub fibres: Option<FibreSpec>,
    /// `[active]` fibre tension (default: none).
    #[serde(default)]
    pub active: Option<ActiveSpec>,
    /// `[activation]`: activation over time — a quasi-static sequence
    /// (default: one static solve).
    #[serde(default)]
    pub activation: Option<ActivationSpec>,
    /// `[[boundary]]`: constraints and loads, in order.
    #[serde(default)]
    pub boundary: Vec<BoundarySpec>,
    /// `[solver]` controls.
    #[serde(default)]
    pub solver: SolverSpec,
    /// `[[probe]]`: points and reactions reported in result.json.
    #[serde(default)]
    pub probe: Vec<ProbeSpec>,
    /// `[[contact]]`: frictionless contact pairs against rigid surfaces.
    #[serde(default, skip_serializing_if = "Vec::is_empty")]
    pub contact: Vec<crate::contact::ContactSpec>,
    /// `[output]`.
    #[serde(default)]
    pub output: OutputSpec,
}

/// `[mesh]`.
#[derive(Clone, Debug, Default, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MeshSpec {
    /// `generator`: "box" (default), "spindle" or "land-ellipsoid", unless
    /// `file` is given.
    pub generator: Option<String>,
    /// `file`: an EX mesh file, relative to the problem file.
    pub file: Option<PathBuf>,
    /// `size`: box lengths along x, y, z (mm).
    pub size: Option<[f64; 3]>,
    /// `elements`: box: per axis; spindle: along, radial, around (≥ 3);
    /// land-ellipsoid: around (≥ 3), apex to base, through the wall.
    pub elements: Option<[usize; 3]>,
    /// `basis`: "linear-lagrange", "quadratic-lagrange" (box default),
    /// "cubic-lagrange" or "cubic-hermite" (spindle, the only choice there).
    pub basis: Option<String>,
    /// `length`: spindle length along z (mm).
    pub length: Option<f64>,
    /// `radii`: spindle semi-axes of the widest cross-section (mm).
    pub radii: Option<[f64; 2]>,
    /// `bow`: lateral offset of the spindle's centre line at mid-length (mm, default 0).
    pub bow: Option<f64>,
    /// `ends`: "collapsed", "ellipsoid" or "flat:FRACTION" (default "flat:0.3").
    pub ends: Option<String>,
    /// `apex`: land-ellipsoid only, "collapsed" (default: the first row of
    /// elements collapsed onto the axis) or "capped" (an O-grid cap of regular
    /// elements; Lagrange bases, elements around a multiple of 4).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub apex: Option<String>,
}

/// `[material]`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct MaterialSpec {
    /// `law`: "neo-hookean", "mooney-rivlin", "guccione" or "pole-zero".
    pub law: String,
    /// `C`: Guccione's C (MPa); also accepted as neo-Hookean c1.
    #[serde(rename = "C")]
    pub c_upper: Option<f64>,
    /// `c1` (MPa): neo-Hookean, Mooney–Rivlin.
    pub c1: Option<f64>,
    /// `c2` (MPa): Mooney–Rivlin.
    pub c2: Option<f64>,
    /// `bf`: Guccione fibre coefficient.
    pub bf: Option<f64>,
    /// `bt`: Guccione transverse coefficient.
    pub bt: Option<f64>,
    /// `bfs`: Guccione fibre–sheet shear coefficient.
    pub bfs: Option<f64>,
    /// `k`: pole-zero stiffnesses (MPa), order 11 22 33 12 13 23.
    pub k: Option<[f64; 6]>,
    /// `a`: pole-zero poles (strain), same order.
    pub a: Option<[f64; 6]>,
    /// `b`: pole-zero curvatures, same order (default 1).
    pub b: Option<[f64; 6]>,
    /// `preset`: pole-zero thesis set "rabbit" or "human1" … "human4";
    /// `k`, `a`, `b` given beside it override it.
    pub preset: Option<String>,
    /// `form`: pole-zero "standard" (default) or "symmetric".
    pub form: Option<String>,
    /// `isochoric`: evaluate the law on the volume-free strain
    /// Ē = (J^(−2/3) C − I)/2 (the decoupled form; default false).
    pub isochoric: Option<bool>,
}

/// `[fibres]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct FibreSpec {
    /// `direction`: a uniform fibre direction (any length); with `angle`, the
    /// fibre at angle 0 (default x); or three expressions of X, Y, Z (mm) and
    /// `[fibres.variables]`, evaluated at every Gauss point.
    pub direction: Option<DirectionSpec>,
    /// `angle`: an expression of X, Y, Z (mm) and `[fibres.variables]`, the
    /// fibre angle in degrees — a right-handed rotation of `direction` about
    /// `axis` — evaluated at every Gauss point.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub angle: Option<String>,
    /// `axis`: the axis `angle` turns about: "x", "y", "z" or a vector.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub axis: Option<AxisSpec>,
    /// `[fibres.variables]`: named intermediate values (expressions of X, Y, Z
    /// and each other) that `angle` and `direction` may use.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub variables: Option<BTreeMap<String, String>>,
    /// `sheet`: sheet hint, orthogonalised against the fibre (default y).
    pub sheet: Option<[f64; 3]>,
    /// `field`: a fibre vector field in an EX file (component names x, y, z).
    pub field: Option<PathBuf>,
    /// `field_name`: the field's name in that file (default: the only vector field).
    pub field_name: Option<String>,
    /// `rule`: a fibre rule — "land-helix", the transmural helix of Land et
    /// al. 2015 problem 3 on the `land-ellipsoid` mesh.
    pub rule: Option<String>,
    /// `helix_endo`: the rule's fibre angle at the endocardium (degrees,
    /// default +90).
    pub helix_endo: Option<f64>,
    /// `helix_epi`: the rule's fibre angle at the epicardium (degrees,
    /// default −90).
    pub helix_epi: Option<f64>,
}

/// `fibres.direction`: numbers, or expressions of the reference coordinates.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum DirectionSpec {
    /// `[x, y, z]`: a fixed vector.
    Vector([f64; 3]),
    /// `["…", "…", "…"]`: one expression per component.
    Expressions([String; 3]),
}

/// `fibres.axis`: a coordinate axis by name or a vector.
#[derive(Clone, Debug, PartialEq, Deserialize, Serialize)]
#[serde(untagged)]
pub enum AxisSpec {
    /// "x", "y" or "z".
    Named(String),
    /// `[x, y, z]` (any length).
    Vector([f64; 3]),
}

impl AxisSpec {
    /// The unit axis (the error names `fibres.axis`).
    pub fn unit(&self) -> Result<[f64; 3]> {
        let v = match self {
            AxisSpec::Named(n) => match n.as_str() {
                "x" | "X" => [1.0, 0.0, 0.0],
                "y" | "Y" => [0.0, 1.0, 0.0],
                "z" | "Z" => [0.0, 0.0, 1.0],
                _ => bail!(
                    "fibres.axis = \"{n}\": expected \"x\", \"y\", \"z\" or a vector [x, y, z]"
                ),
            },
            AxisSpec::Vector(v) => *v,
        };
        let n = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
        if !(n.is_finite() && n > 0.0) {
            bail!("fibres.axis = {v:?}: expected a finite non-zero vector");
        }
        Ok(v.map(|c| c / n))
    }
}

/// `[[boundary]]`: one face or node group and what acts on it.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BoundarySpec {
    /// `face`: a face group — box faces x0 … z1, spindle origin / insertion /
    /// surface, or a group of the mesh file; `a,b` joins groups.
    pub face: Option<String>,
    /// `nodes`: a node group (their value parameters).
    pub nodes: Option<String>,
    /// `fix`: components held at zero displacement ("x", "y", "z").
    #[serde(default)]
    pub fix: Vec<String>,
    /// `displacement`: prescribed displacement per component at full load (mm).
    pub displacement: Option<BTreeMap<String, f64>>,
    /// `displacement_field`: an EX file (relative to the problem file) with the
    /// fields `coordinates` (deformed) and `reference_coordinates` (rest), as
    /// `pennate hostmesh fit` writes `stage-K.exf`: every node of the group is
    /// moved by that field's displacement at the node (all three components).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub displacement_field: Option<PathBuf>,
    /// `pressure`: follower pressure at full load (MPa, positive pushes in).
    pub pressure: Option<f64>,
    /// `force`: total force at full load (N), a dead traction over the faces.
    pub force: Option<[f64; 3]>,
}

/// `[solver]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct SolverSpec {
    /// `load_steps`: initial equal increments (default 1; halved on failure).
    pub load_steps: Option<usize>,
    /// `max_iterations`: Newton iterations per increment (default 25).
    pub max_iterations: Option<usize>,
    /// `tolerance`: relative residual (default 1e-10).
    pub tolerance: Option<f64>,
    /// `incompressibility`: "mixed" (default), "element-pressure", "penalty".
    pub incompressibility: Option<String>,
    /// `bulk_modulus`: κ for the penalty form (MPa).
    pub bulk_modulus: Option<f64>,
    /// `quadrature`: Gauss points per direction, 1–10 (default: degree + 1).
    pub quadrature: Option<usize>,
    /// `body_force`: dead body force at full load (N/mm³).
    pub body_force: Option<[f64; 3]>,
    /// `pressure_datum`: the value (MPa) the first pressure unknown is held
    /// at — needed when every boundary node is prescribed, which leaves the
    /// pressure of an incompressible body determined only up to a constant.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub pressure_datum: Option<f64>,
    /// `volumetric_stabilisation` (MPa, default none): the bulk modulus κ_s
    /// of a penalty κ_s (J − 1)² beside the mixed form's pressure, holding J
    /// at the Gauss points where the continuous pressure alone cannot (Land
    /// problem 3 on four layers converges with κ_s = the active tension);
    /// it changes the discrete solution by O(h) terms (docs/notes/active.md).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub volumetric_stabilisation: Option<f64>,
    /// `linear`: "direct" (default: sparse LDLᵀ + GMRES) or "iterative"
    /// (FGMRES with smoothed-aggregation AMG and a Schur diagonal: no
    /// factor, for problems past what a factorisation fits in memory).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear: Option<String>,
    /// `linear_tolerance`: relative residual of each iterative linear solve
    /// (default 1e-10).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear_tolerance: Option<f64>,
    /// `linear_max_iterations`: FGMRES iterations per linear solve (default 1000).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear_max_iterations: Option<usize>,
    /// `linear_restart`: Krylov vectors kept before FGMRES restarts (default 40).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear_restart: Option<usize>,
    /// `ordering`: the direct path's fill-reducing ordering, "amd",
    /// "nested_dissection" or "auto" (default: AMD below 50 000 unknowns,
    /// nested dissection from there).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub ordering: Option<String>,
    /// `linear_augmentation`: γ of the augmented-Lagrangian preconditioner
    /// (dimensionless, ≥ 0; 0 turns it off; default
    /// `IterativeOptions::default().augmentation`).
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub linear_augmentation: Option<f64>,
    /// `contact_relaxation`: how the augmented Lagrangian's multiplier
    /// updates are relaxed, "aitken" (default) or "none" (the plain Uzawa
    /// update); `pennate_mech::ContactRelaxation`.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub contact_relaxation: Option<String>,
}

/// `[[probe]]`: exactly one of `point`, `points` or `reaction`.
#[derive(Clone, Debug, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ProbeSpec {
    /// `point`: a reference point (mm), reported with its deformed position.
    pub point: Option<[f64; 3]>,
    /// `points`: a CSV file of reference points (`x,y,z` header, mm; relative
    /// to the problem file), each reported like a `point`, in file order.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub points: Option<PathBuf>,
    /// `reaction`: a face group whose total reaction force (N) is reported.
    pub reaction: Option<String>,
}

/// `[output]`.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct OutputSpec {
    /// `dir`: output folder, relative to the problem file (default "out").
    pub dir: Option<PathBuf>,
    /// `resolution`: VTU sub-cells per element direction (default 4).
    pub resolution: Option<usize>,
    /// `write_mesh`: write the deformed mesh with its result fields
    /// (deformed.exf, deformed.vtu; default true). `false` leaves result.json
    /// alone, for runs that only need the probes.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub write_mesh: Option<bool>,
}

impl ProblemFile {
    /// Every file a run of the problem file at `path` reads: the file itself,
    /// `mesh.file` (each body's too), `fibres.field` (each body's too), probe point files and contact master
    /// meshes and STL surfaces (relative to the file's folder), for the
    /// guard that no output overwrites an input (issue 16 §1).
    pub fn input_files(&self, path: &Path) -> Vec<PathBuf> {
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        let mut files = vec![path.to_path_buf()];
        files.extend(self.mesh.file.iter().map(|f| base.join(f)));
        let body_files = self
            .body
            .iter()
            .filter_map(|b| b.mesh.as_ref()?.file.as_ref());
        files.extend(body_files.map(|f| base.join(f)));
        files.extend(
            self.body
                .iter()
                .filter_map(|b| b.stl.as_ref())
                .map(|f| base.join(f)),
        );
        let fibre_field = self.fibres.as_ref().and_then(|f| f.field.as_ref());
        files.extend(fibre_field.map(|f| base.join(f)));
        let body_fibre_fields =
            (self.body.iter()).filter_map(|b| b.fibres.as_ref()?.field.as_ref());
        files.extend(body_fibre_fields.map(|f| base.join(f)));
        files.extend(
            self.probe
                .iter()
                .filter_map(|p| p.points.as_ref())
                .map(|f| base.join(f)),
        );
        files.extend(
            self.contact
                .iter()
                .flat_map(|c| c.mesh.iter().chain(c.stl.iter()))
                .map(|f| base.join(f)),
        );
        let fields = self
            .boundary
            .iter()
            .filter_map(|b| b.displacement_field.as_ref());
        files.extend(fields.map(|f| base.join(f)));
        files
    }

    /// The output folder of a command run on the problem file at `path`:
    /// `over` (its `--out`), else `[output].dir` relative to the file, else
    /// `default` beside it.
    pub fn output_dir(&self, path: &Path, over: Option<&Path>, default: &str) -> PathBuf {
        if let Some(o) = over {
            return o.to_path_buf();
        }
        let base = path.parent().map(Path::to_path_buf).unwrap_or_default();
        base.join(
            self.output
                .dir
                .clone()
                .unwrap_or_else(|| PathBuf::from(default)),
        )
    }

    /// Reads and parses a problem file (errors name the file and the key).
    pub fn read(path: &Path) -> Result<ProblemFile> {
        let text = std::fs::read_to_string(path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        ProblemFile::parse(&text).with_context(|| format!("in problem file {}", path.display()))
    }

    /// Parses problem-file text.
    pub fn parse(text: &str) -> Result<ProblemFile> {
        toml::from_str(text).map_err(|e| anyhow!("{e}"))
    }
}

fn need<T: Copy>(v: Option<T>, key: &str, form: &str) -> Result<T> {
    v.ok_or_else(|| anyhow!("missing key `{key}` (expected {form})"))
}

fn positive(v: f64, key: &str) -> Result<f64> {
    if v.is_finite() && v > 0.0 {
        Ok(v)
    } else {
        bail!("`{key}` must be a positive number, got {v}")
    }
}

impl MaterialSpec {
    /// The keys given beside `law` (and `isochoric`), by their file names.
    fn given_keys(&self) -> Vec<&'static str> {
        let keys = [
            ("C", self.c_upper.is_some()),
            ("c1", self.c1.is_some()),
            ("c2", self.c2.is_some()),
            ("bf", self.bf.is_some()),
            ("bt", self.bt.is_some()),
            ("bfs", self.bfs.is_some()),
            ("k", self.k.is_some()),
            ("a", self.a.is_some()),
            ("b", self.b.is_some()),
            ("preset", self.preset.is_some()),
            ("form", self.form.is_some()),
        ];
        keys.iter().filter(|(_, on)| *on).map(|(k, _)| *k).collect()
    }

    /// Refuses keys the chosen law does not read (`bf` on neo-Hookean, `C` on
    /// pole-zero): a key that silently does nothing is a typo or a
    /// misunderstanding the user should hear about (issue 16 §4).
    fn check_keys_belong_to_law(&self, table: &str) -> Result<()> {
        let used: &[&str] = match self.law.as_str() {
            "neo-hookean" => &["C", "c1"],
            "mooney-rivlin" => &["c1", "c2"],
            "guccione" => &["C", "bf", "bt", "bfs"],
            "pole-zero" => &["k", "a", "b", "preset", "form"],
            _ => return Ok(()), // the unknown law is reported by to_law
        };
        if let Some(k) = self.given_keys().into_iter().find(|k| !used.contains(k)) {
            bail!(
                "{table}.{k} is not a parameter of the {} law (its keys: {}): remove it or change {table}.law",
                self.law,
                used.join(", ")
            );
        }
        if self.law == "neo-hookean" && self.c1.is_some() && self.c_upper.is_some() {
            bail!("{table}: give neo-Hookean's stiffness once, as c1 (C is accepted as its alias)");
        }
        Ok(())
    }

    /// Sets the law parameter `name` (as the law and a calibration name it:
    /// `C`, `c1`, `c2`, `bf`, `bt`, `bfs`, pole-zero `k11` … `b23`) to `value`,
    /// so that a problem file can be written with calibrated values. A
    /// pole-zero parameter needs its array (`k`, `a` or `b`) given in full.
    pub fn set_parameter(&mut self, name: &str, value: f64) -> Result<()> {
        let scalar = match name {
            "C" => Some(&mut self.c_upper),
            "c1" => Some(&mut self.c1),
            "c2" => Some(&mut self.c2),
            "bf" => Some(&mut self.bf),
            "bt" => Some(&mut self.bt),
            "bfs" => Some(&mut self.bfs),
            _ => None,
        };
        if let Some(slot) = scalar {
            *slot = Some(value);
            return Ok(());
        }
        // pole-zero: k/a/b and the component in the order 11 22 33 12 13 23
        const ORDER: [&str; 6] = ["11", "22", "33", "12", "13", "23"];
        let (head, tail) = name.split_at(name.len().min(1));
        let index = ORDER.iter().position(|c| *c == tail);
        let array = match head {
            "k" => &mut self.k,
            "a" => &mut self.a,
            "b" => &mut self.b,
            _ => bail!("material: no parameter `{name}` to set"),
        };
        let (Some(i), Some(values)) = (index, array.as_mut()) else {
            bail!("material: cannot set `{name}`: give `{head}` as a full array of six values")
        };
        values[i] = value;
        Ok(())
    }

    /// The law the `[material]` table describes, its parameters checked by the
    /// law's own rules ([`Law::validate`]; the error names the key).
    pub fn to_law(&self) -> Result<Arc<dyn Law>> {
        self.to_law_in("material")
    }

    /// [`MaterialSpec::to_law`] for the table `table` (`material`, or a
    /// body's `body[1].material`): errors name the key as `TABLE.KEY`.
    pub fn to_law_in(&self, table: &str) -> Result<Arc<dyn Law>> {
        self.check_keys_belong_to_law(table)?;
        let key = |k: &str| format!("{table}.{k}");
        let law: Box<dyn Law> = match self.law.as_str() {
            "neo-hookean" => Box::new(NeoHookean {
                c1: need(self.c1.or(self.c_upper), &key("c1"), "a stiffness in MPa")?,
            }),
            "mooney-rivlin" => Box::new(MooneyRivlin {
                c1: need(self.c1, &key("c1"), "MPa")?,
                c2: need(self.c2, &key("c2"), "MPa")?,
            }),
            "guccione" => Box::new(Guccione {
                c: need(self.c_upper, &key("C"), "MPa")?,
                bf: need(self.bf, &key("bf"), "a number")?,
                bt: need(self.bt, &key("bt"), "a number")?,
                bfs: need(self.bfs, &key("bfs"), "a number")?,
            }),
            "pole-zero" => Box::new(self.pole_zero(table)?),
            other => bail!(
                "{table}.law `{other}`: expected one of `neo-hookean`, `mooney-rivlin`, `guccione`, `pole-zero`"
            ),
        };
        law.validate().map_err(|e| {
            // neo-Hookean's c1 may be given as `C`: name the key as written
            let key = if self.law == "neo-hookean" && self.c1.is_none() && e.parameter == "c1" {
                "C"
            } else {
                e.parameter.as_str()
            };
            anyhow!("{table}.{key}: {e}")
        })?;
        Ok(if self.isochoric == Some(true) {
            Arc::new(Isochoric::new(law))
        } else {
            Arc::from(law)
        })
    }

    /// Pole-zero parameters: explicit `k`, `a` (`b` defaults to 1), or a
    /// preset with any of them given beside it overriding it.
    fn pole_zero(&self, table: &str) -> Result<PoleZero> {
        let key = |k: &str| format!("{table}.{k}");
        let mut pz = match self.preset.as_deref() {
            None => PoleZero {
                k: need(
                    self.k,
                    &key("k"),
                    "6 values in MPa, order 11 22 33 12 13 23",
                )?,
                a: need(self.a, &key("a"), "6 poles, order 11 22 33 12 13 23")?,
                b: self.b.unwrap_or([1.0; 6]),
                form: PoleZeroForm::Standard,
            },
            Some(s) => {
                let mut pz = PoleZero::preset(s).map_err(|e| anyhow!("{table}.preset: {e}"))?;
                pz.k = self.k.unwrap_or(pz.k);
                pz.a = self.a.unwrap_or(pz.a);
                pz.b = self.b.unwrap_or(pz.b);
                pz
            }
        };
        pz.form = match self.form.as_deref() {
            None | Some("standard") => PoleZeroForm::Standard,
            Some("symmetric") => PoleZeroForm::Symmetric,
            Some(f) => bail!("{table}.form `{f}`: expected `standard` or `symmetric`"),
        };
        Ok(pz)
    }
}

/// The mesh, geometry and named face/node groups a problem refers to.
#[derive(Clone)]
pub struct MeshBuild {
    /// The mesh, with its face and node groups.
    pub mesh: Mesh,
    /// Its reference geometry (mm).
    pub geometry: Field,
    /// Its interpolation (guessed from a mesh file).
    pub basis: BoxBasis,
}

impl MeshSpec {
    /// Generates or reads the mesh (`file` relative to `base_dir`).
    pub fn build(&self, base_dir: &Path) -> Result<MeshBuild> {
        if let Some(file) = &self.file {
            let path = base_dir.join(file);
            let region = pennate_io::ex::read_mesh(&path)?;
            let geometry = region
                .coordinates()
                .cloned()
                .ok_or_else(|| anyhow!("{}: the mesh has no coordinate field", path.display()))?;
            let basis = guess_basis(&geometry);
            return Ok(MeshBuild {
                mesh: region.mesh,
                geometry,
                basis,
            });
        }
        let generator = self.generator.as_deref().unwrap_or("box");
        let basis_name = self.basis.as_deref().unwrap_or(if generator == "spindle" {
            "cubic-hermite"
        } else {
            "quadratic-lagrange"
        });
        let basis = BoxBasis::parse(basis_name).ok_or_else(|| {
            anyhow!(
                "mesh.basis `{basis_name}`: expected `linear-lagrange`, `quadratic-lagrange`, `cubic-lagrange` or `cubic-hermite`"
            )
        })?;
        let counts = need(
            self.elements,
            "mesh.elements",
            "three element counts, e.g. [10, 1, 1]",
        )?;
        if counts.contains(&0) {
            bail!("mesh.elements: every count must be at least 1");
        }
        // refused before anything is allocated (issue 16 §3)
        let kind = if generator == "spindle" {
            "spindle"
        } else {
            "box"
        };
        grid_size(kind, counts, basis)
            .and_then(|size| size.check_fits(pennate_io::machine::memory_budget_bytes()))
            .map_err(|e| anyhow!("mesh.elements: {e}"))?;
        if self.apex.is_some() && generator != "land-ellipsoid" {
            bail!("mesh.apex is a key of generator = \"land-ellipsoid\" only: remove it");
        }
        match generator {
            "box" => {
                let size = need(
                    self.size,
                    "mesh.size",
                    "three lengths in mm, e.g. [10.0, 1.0, 1.0]",
                )?;
                check_box_edges(size, counts).map_err(|e| anyhow!("mesh.{e}"))?;
                let g = generate_box(size, counts, basis);
                Ok(MeshBuild {
                    mesh: g.mesh,
                    geometry: g.coordinates,
                    basis,
                })
            }
            "spindle" => {
                if basis != BoxBasis::CubicHermite {
                    bail!(
                        "mesh.basis: the spindle generator makes tricubic Hermite meshes (`cubic-hermite`)"
                    );
                }
                let profile = match self.ends.as_deref().unwrap_or("flat:0.3") {
                    "collapsed" => BellyProfile::Spindle { end_fraction: 0.0 },
                    "ellipsoid" => BellyProfile::Ellipsoid,
                    s if s.starts_with("flat:") => {
                        let f: f64 = s[5..].parse().map_err(|_| {
                            anyhow!("mesh.ends `{s}`: expected flat:FRACTION with 0 < FRACTION ≤ 1")
                        })?;
                        if !(f > 0.0 && f <= 1.0) {
                            bail!("mesh.ends `{s}`: expected flat:FRACTION with 0 < FRACTION ≤ 1");
                        }
                        BellyProfile::Spindle { end_fraction: f }
                    }
                    s => bail!(
                        "mesh.ends `{s}`: expected `collapsed`, `ellipsoid` or `flat:FRACTION`"
                    ),
                };
                let radii = need(self.radii, "mesh.radii", "two semi-axes in mm")?;
                for (i, r) in radii.iter().enumerate() {
                    positive(*r, &format!("mesh.radii[{i}]"))?;
                }
                let bow = self.bow.unwrap_or(0.0);
                if !bow.is_finite() {
                    bail!("mesh.bow = {bow}: expected a finite offset in mm");
                }
                let belly = Belly {
                    length: positive(need(self.length, "mesh.length", "mm")?, "mesh.length")?,
                    radii,
                    bow,
                    elements: counts,
                    profile,
                };
                if belly.elements[2] < 3 {
                    bail!("mesh.elements[2] (elements around) must be at least 3");
                }
                let g = belly.generate();
                Ok(MeshBuild {
                    mesh: g.mesh,
                    geometry: g.coordinates,
                    basis,
                })
            }
            "land-ellipsoid" => {
                if counts[0] < 3 {
                    bail!("mesh.elements[0] (elements around) must be at least 3");
                }
                let g = match self.apex.as_deref().unwrap_or("collapsed") {
                    "collapsed" => land_ellipsoid(counts, basis),
                    "capped" => land_ellipsoid_capped(counts, basis)?,
                    a => bail!("mesh.apex `{a}`: expected `collapsed` or `capped`"),
                };
                Ok(MeshBuild {
                    mesh: g.mesh,
                    geometry: g.coordinates,
                    basis,
                })
            }
            g => bail!(
                "mesh.generator `{g}`: expected `box`, `spindle` or `land-ellipsoid` (or give mesh.file)"
            ),
        }
    }
}

fn guess_basis(f: &Field) -> BoxBasis {
    use pennate_mesh::Basis1D;
    let Some(def) = (0..f.element_slots()).find_map(|e| f.element_def(e)) else {
        return BoxBasis::LinearLagrange;
    };
    let t = &def.templates[0];
    if t.basis.has_derivatives() {
        return BoxBasis::CubicHermite;
    }
    match t.basis.factors()[0] {
        pennate_mesh::BasisFactor::One(Basis1D::QuadraticLagrange) => BoxBasis::QuadraticLagrange,
        pennate_mesh::BasisFactor::One(Basis1D::CubicLagrange) => BoxBasis::CubicLagrange,
        _ => BoxBasis::LinearLagrange,
    }
}

fn components(names: &[String], key: &str) -> Result<[bool; 3]> {
    let mut out = [false; 3];
    for n in names {
        let i = match n.as_str() {
            "x" => 0,
            "y" => 1,
            "z" => 2,
            other => bail!("{key}: component `{other}`: expected `x`, `y` or `z`"),
        };
        out[i] = true;
    }
    Ok(out)
}

/// A problem with the names the result file refers to.
pub struct BuiltProblem {
    /// The problem for `pennate_mech::Solver::new`.
    pub problem: Problem,
    /// Newton and load-stepping controls.
    pub options: SolverOptions,
    /// Named face groups used by probes.
    pub faces: BTreeMap<String, Vec<FaceRef>>,
    /// The quasi-static sequence of `[activation]`, if any.
    pub sequence: Option<SequencePlan>,
    /// The `[[contact]]` pairs, for `pennate_mech::Solver::add_contact`.
    pub contacts: Vec<pennate_mech::ContactPair>,
    /// Per pair of `contacts`, the rigid body it presses on (`surface =
    /// "body"` with a rigid `master_body`), or `None`.
    pub contact_masters: Vec<Option<String>>,
    /// The `[[body]]` tables with `rigid = true`, in file order.
    pub rigid_bodies: Vec<crate::body::RigidBody>,
    /// The `[[contact]]` pairs between bodies (`surface = "body"`), for
    /// `pennate_mech::Solver::add_body_contact`.
    pub body_contacts: Vec<pennate_mech::BodyPair>,
    /// The bodies' own laws (`[body.material]`), for
    /// `pennate_mech::Solver::set_element_laws` ([`crate::body::BodyLaws::apply`]);
    /// `None`: every element uses `problem.law`.
    pub body_laws: Option<crate::body::BodyLaws>,
    /// Where each deformable `[[body]]` lies in the joined mesh, with its
    /// input's own node and element identifiers (per-body files are written
    /// with them: `pennate_mesh::union::body_region_as_input`); empty
    /// without `[[body]]` tables.
    pub body_ranges: Vec<pennate_mesh::union::BodyRange>,
    /// The `[[probe]]` tables in file order, each `points` file expanded into
    /// its points.
    pub probes: Vec<Probe>,
    /// `solver.linear = "iterative"`: the options for
    /// `pennate_mech::Solver::set_iterative_linear_solver`; `None`: direct.
    pub linear: Option<IterativeOptions>,
    /// `solver.ordering`, for `pennate_mech::Solver::set_linear_ordering`.
    pub ordering: pennate_mech::linear::Ordering,
    /// `solver.contact_relaxation`, for
    /// `pennate_mech::Solver::set_contact_relaxation`.
    pub contact_relaxation: pennate_mech::ContactRelaxation,
}

impl BuiltProblem {
    /// Refuses a problem with contact — `[[contact]]` pairs, with a rigid
    /// surface or between bodies, or a rigid `[[body]]` (it acts only through
    /// contact) — for `command`, which solves without it: silently dropping
    /// the bone would give another answer than `pennate solve`.
    pub fn refuse_contact(&self, command: &str) -> Result<()> {
        if let Some(b) = self.rigid_bodies.first() {
            bail!(
                "{command} does not solve contact, and body `{}` is rigid (it acts only through \
                 [[contact]]): solve this problem with `pennate solve`, or remove the rigid body \
                 and its pairs",
                b.name
            );
        }
        if !self.contacts.is_empty() || !self.body_contacts.is_empty() {
            bail!(
                "{command} does not solve contact, and the problem has {} [[contact]] pair(s): \
                 solve it with `pennate solve`, or remove the [[contact]] tables",
                self.contacts.len() + self.body_contacts.len()
            );
        }
        Ok(())
    }
}

/// One probe of result.json.
#[derive(Clone, Debug, PartialEq)]
pub enum Probe {
    /// A reference point (mm); `origin` names it in errors (`probe[3]`, or
    /// `probe[3].points FILE point 17`).
    Point {
        /// The reference position (mm).
        point: [f64; 3],
        /// Where the file gives it.
        origin: String,
    },
    /// A face group whose total reaction force (N) is reported.
    Reaction(String),
}

/// Faces of one group, or of several groups given as `a,b,c`.
pub fn face_group(mesh: &Mesh, name: &str, key: &str) -> Result<Vec<FaceRef>> {
    if name.contains(',') {
        let mut out = Vec::new();
        for n in name.split(',').map(str::trim).filter(|n| !n.is_empty()) {
            out.extend(face_group(mesh, n, key)?);
        }
        if out.is_empty() {
            bail!("{key}: `{name}` names no group (give one or more group names, `a,b`)");
        }
        return Ok(out);
    }
    let g = mesh.group(name).ok_or_else(|| {
        anyhow!(
            "{key}: no group `{name}` in the mesh (groups: {})",
            mesh.group_names().join(", ")
        )
    })?;
    if g.faces.is_empty() {
        bail!("{key}: group `{name}` has no faces");
    }
    Ok(g.faces.clone())
}

impl BoundarySpec {
    /// The entry's numbers, checked without the mesh (a subject file is
    /// checked whole before its first stage; the problem file's build checks
    /// the same again with the faces): every displacement, the pressure and
    /// the force finite. `key` names the entry (`boundary[1]`).
    pub fn check_values(&self, key: &str) -> Result<()> {
        for (k, v) in self.displacement.iter().flatten() {
            if !v.is_finite() {
                bail!("{key}.displacement.{k} = {v}: expected a finite displacement in mm");
            }
        }
        if let Some(p) = self.pressure
            && !p.is_finite()
        {
            bail!("{key}.pressure = {p}: expected a finite pressure in MPa");
        }
        if let Some(f) = self.force
            && f.iter().any(|v| !v.is_finite())
        {
            bail!("{key}.force = {f:?}: expected three finite components in N");
        }
        Ok(())
    }
}

/// The fibre source of a `[fibres]` table (`[body.fibres]` too; `None`:
/// fibres along x, sheets along y) on the mesh `mb` that `mesh` describes
/// (a rule checks the generator; a field file is read onto `mb`).
pub(crate) fn fibre_source_of(
    fibres: Option<&FibreSpec>,
    mesh: &MeshSpec,
    base_dir: &Path,
    mb: &MeshBuild,
) -> Result<FibreSource> {
    Ok(match fibres {
        None => FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        },
        Some(f) if f.rule.is_some() => fibre_rule(f, mesh)?,
        Some(f) if f.is_expression() => fibre_expression(f, mb)?,
        Some(f) => {
            if let Some(file) = &f.field {
                let path = base_dir.join(file);
                let field =
                    pennate_io::ex::read_vector_field_on(&path, f.field_name.as_deref(), &mb.mesh)?;
                FibreSource::VectorField {
                    field: Box::new(field),
                    sheet: checked_sheet(f.sheet, None)?,
                }
            } else {
                let d = match &f.direction {
                    Some(DirectionSpec::Vector(d)) => *d,
                    _ => need(None, "fibres.direction", "a vector [x, y, z]")?,
                };
                if d.iter().all(|v| *v == 0.0) || d.iter().any(|v| !v.is_finite()) {
                    bail!("fibres.direction must be a finite non-zero vector");
                }
                FibreSource::Uniform {
                    fibre: d,
                    sheet: checked_sheet(f.sheet, Some(d))?,
                }
            }
        }
    })
}

/// A `fibres.rule` (the only other `[fibres]` keys allowed beside it are
/// the rule's own).
fn fibre_rule(f: &FibreSpec, mesh: &MeshSpec) -> Result<FibreSource> {
    if f.direction.is_some()
        || f.field.is_some()
        || f.field_name.is_some()
        || f.sheet.is_some()
        || f.angle.is_some()
        || f.axis.is_some()
        || f.variables.is_some()
    {
        bail!(
            "fibres.rule gives the fibres and sheets itself: remove fibres.direction, sheet, field, field_name, angle, axis and variables"
        );
    }
    match f.rule.as_deref() {
        Some("land-helix") => {
            if mesh.file.is_some() || mesh.generator.as_deref() != Some("land-ellipsoid") {
                bail!(
                    "fibres.rule `land-helix` is defined on the Land ellipsoid: use mesh.generator = \"land-ellipsoid\""
                );
            }
            let endo = f.helix_endo.unwrap_or(90.0);
            let epi = f.helix_epi.unwrap_or(-90.0);
            for (k, v) in [("helix_endo", endo), ("helix_epi", epi)] {
                if !(v.is_finite() && v.abs() <= 180.0) {
                    bail!("fibres.{k} = {v}: expected an angle in degrees within ±180");
                }
            }
            Ok(TruncatedEllipsoid::land_2015().helix_fibres(endo, epi))
        }
        Some(r) => bail!("fibres.rule `{r}`: expected `land-helix`"),
        None => unreachable!("called with a rule"),
    }
}

/// `sheet`: finite and non-zero (the name of the key in `key`).
pub fn check_sheet_vector(s: [f64; 3], key: &str) -> Result<()> {
    if s.iter().any(|v| !v.is_finite()) || s.iter().all(|v| *v == 0.0) {
        bail!("{key} must be a finite non-zero vector [x, y, z], got {s:?}");
    }
    Ok(())
}

impl FibreSpec {
    /// Whether the fibres are expressions (`angle`, or `direction` as strings).
    fn is_expression(&self) -> bool {
        self.angle.is_some() || matches!(self.direction, Some(DirectionSpec::Expressions(_)))
    }
}

/// A `[fibres]` of expressions (issue 17), checked at every node of the mesh;
/// the solver evaluates it at every Gauss point.
fn fibre_expression(f: &FibreSpec, mb: &MeshBuild) -> Result<FibreSource> {
    if f.field.is_some() || f.field_name.is_some() {
        bail!("fibres: give either expressions (angle / direction) or `field`, not both");
    }
    if f.angle.is_none() && f.axis.is_some() {
        bail!("fibres.axis is the axis of fibres.angle: add the angle or remove the axis");
    }
    let empty = BTreeMap::new();
    let (zero, direction) = match &f.direction {
        Some(DirectionSpec::Vector(v)) => (Some(*v), None),
        Some(DirectionSpec::Expressions(e)) => (None, Some(e)),
        None => (None, None),
    };
    if let Some(z) = zero
        && (z.iter().any(|v| !v.is_finite()) || z.iter().all(|v| *v == 0.0))
    {
        bail!("fibres.direction must be a finite non-zero vector");
    }
    let keys = crate::fibre_expr::ExpressionKeys {
        angle: f.angle.as_deref(),
        axis: f.axis.as_ref().map(AxisSpec::unit).transpose()?,
        zero,
        direction,
        variables: f.variables.as_ref().unwrap_or(&empty),
        sheet: checked_sheet(f.sheet, None)?,
    };
    let expressions = crate::fibre_expr::FibreExpressions::new(&keys)?;
    // nodes without a coordinate value (none in the generated meshes) are skipped
    let positions: Vec<[f64; 3]> = (0..mb.mesh.node_count())
        .filter_map(|n| pennate_mech::bc::node_positions(&mb.mesh, &mb.geometry, &[n]).ok())
        .flatten()
        .collect();
    expressions.check_at(&positions)?;
    Ok(expressions.into_source())
}

/// `fibres.sheet` (default y): finite, non-zero and, for a uniform fibre
/// direction, not parallel to it (the sheet axis is its part normal to the
/// fibre).
fn checked_sheet(sheet: Option<[f64; 3]>, fibre: Option<[f64; 3]>) -> Result<[f64; 3]> {
    let s = sheet.unwrap_or([0.0, 1.0, 0.0]);
    let norm = |v: &[f64; 3]| (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if s.iter().any(|v| !v.is_finite()) || norm(&s) == 0.0 {
        bail!("fibres.sheet must be a finite non-zero vector [x, y, z], got {s:?}");
    }
    if let Some(f) = fibre {
        let c = [
            f[1] * s[2] - f[2] * s[1],
            f[2] * s[0] - f[0] * s[2],
            f[0] * s[1] - f[1] * s[0],
        ];
        if norm(&c) <= 1e-8 * norm(&f) * norm(&s) {
            bail!(
                "fibres.sheet {s:?} is parallel to fibres.direction {f:?}: give a sheet direction across the fibres"
            );
        }
    }
    Ok(s)
}

/// Most initial load increments a problem file may ask for: each is at least
/// one linear solve, so more would run for days on a real muscle mesh; the
/// solver halves failed steps by itself (issue 16 §3).
pub const MAX_LOAD_STEPS: usize = 10_000;
/// Most Newton iterations per increment.
pub const MAX_NEWTON_ITERATIONS: usize = 1_000;
/// Most VTU sub-cells per element direction (the CLI's `--resolution` cap):
/// 64³ cells per element is already finer than any screen.
pub const MAX_RESOLUTION: usize = 64;

impl OutputSpec {
    /// `resolution` checked: 1 to [`MAX_RESOLUTION`], default 4.
    pub fn resolution(&self) -> Result<usize> {
        match self.resolution {
            None => Ok(4),
            Some(r) if (1..=MAX_RESOLUTION).contains(&r) => Ok(r),
            Some(r) => bail!(
                "output.resolution = {r}: expected 1 to {MAX_RESOLUTION} VTU sub-cells per element direction"
            ),
        }
    }
}

impl SolverSpec {
    /// Ranges of the numeric solver keys.
    pub(crate) fn check(&self) -> Result<()> {
        if let Some(q) = self.quadrature
            && !(1..=10).contains(&q)
        {
            bail!("solver.quadrature = {q}: expected Gauss points per direction, 1 to 10");
        }
        if let Some(n) = self.load_steps
            && !(1..=MAX_LOAD_STEPS).contains(&n)
        {
            bail!(
                "solver.load_steps = {n}: expected 1 to {MAX_LOAD_STEPS} initial increments \
                 (failed steps are halved automatically)"
            );
        }
        if let Some(n) = self.max_iterations
            && !(1..=MAX_NEWTON_ITERATIONS).contains(&n)
        {
            bail!("solver.max_iterations = {n}: expected 1 to {MAX_NEWTON_ITERATIONS}");
        }
        if let Some(t) = self.tolerance
            && !(t.is_finite() && t > 0.0)
        {
            bail!("solver.tolerance = {t}: expected a positive number (relative residual)");
        }
        if let Some(k) = self.bulk_modulus
            && !(k.is_finite() && k > 0.0)
        {
            bail!("solver.bulk_modulus = {k}: expected a positive number (MPa)");
        }
        if let Some(b) = self.body_force
            && b.iter().any(|v| !v.is_finite())
        {
            bail!("solver.body_force = {b:?}: expected finite numbers (N/mm³)");
        }
        if let Some(p) = self.pressure_datum {
            if !p.is_finite() {
                bail!("solver.pressure_datum = {p}: expected a finite pressure in MPa");
            }
            if self.incompressibility.as_deref() == Some("penalty") {
                bail!(
                    "solver.pressure_datum needs a pressure unknown: remove it, or use \
                     incompressibility = \"mixed\" or \"element-pressure\""
                );
            }
        }
        if let Some(k) = self.volumetric_stabilisation {
            if !(k.is_finite() && k >= 0.0) {
                bail!(
                    "solver.volumetric_stabilisation = {k}: expected a bulk modulus ≥ 0 in MPa \
                     (e.g. the active tension, 0.06 for Land problem 3)"
                );
            }
            if self.incompressibility.as_deref() == Some("penalty") {
                bail!(
                    "solver.volumetric_stabilisation stabilises the mixed form's pressure; \
                     incompressibility = \"penalty\" has none: remove it, or use \
                     incompressibility = \"mixed\" or \"element-pressure\""
                );
            }
        }
        self.iterative()?;
        self.ordering()?;
        self.contact_relaxation()?;
        Ok(())
    }

    /// The relaxation of the augmented Lagrangian's multiplier updates
    /// (`contact_relaxation`; default Aitken's).
    pub fn contact_relaxation(&self) -> Result<pennate_mech::ContactRelaxation> {
        use pennate_mech::ContactRelaxation;
        match self.contact_relaxation.as_deref() {
            None => Ok(ContactRelaxation::Aitken),
            Some(name) => ContactRelaxation::from_name(name).ok_or_else(|| {
                anyhow!(
                    "solver.contact_relaxation = `{name}`: expected `aitken` (default) or `none`"
                )
            }),
        }
    }

    /// Refuses `contact_relaxation` where it would do nothing: it relaxes
    /// the Uzawa updates of augmented-Lagrangian pairs with a rigid master
    /// (`contacts`, built from `[[contact]]`); penalty pairs have no updates
    /// and pairs between bodies always keep the plain update
    /// (`pennate_mech::ContactRelaxation`), so with no such pair the key is
    /// meaningless input.
    fn refuse_unused_relaxation(&self, contacts: &[pennate_mech::ContactPair]) -> Result<()> {
        let Some(name) = self.contact_relaxation.as_deref() else {
            return Ok(());
        };
        let augmented = (contacts.iter()).any(|c| {
            matches!(
                c.method,
                pennate_mech::ContactMethod::AugmentedLagrangian { .. }
            )
        });
        if !augmented {
            bail!(
                "solver.contact_relaxation = `{name}` relaxes the multiplier updates of \
                 augmented-Lagrangian [[contact]] pairs with a rigid master, and this problem \
                 has none (penalty pairs have no updates; pairs between bodies always use the \
                 plain update): remove solver.contact_relaxation"
            );
        }
        Ok(())
    }

    /// The direct path's fill-reducing ordering (`ordering`; default auto);
    /// refused beside `linear = "iterative"`, which has no factor to order.
    pub fn ordering(&self) -> Result<pennate_mech::linear::Ordering> {
        use pennate_mech::linear::Ordering;
        let Some(name) = self.ordering.as_deref() else {
            return Ok(Ordering::Auto);
        };
        let Some(ordering) = Ordering::from_name(name) else {
            bail!(
                "solver.ordering = `{name}`: expected `auto` (default), `amd` or \
                 `nested_dissection`"
            );
        };
        if self.linear.as_deref() == Some("iterative") {
            bail!(
                "solver.ordering orders the direct path's factor; solver.linear = \"iterative\" \
                 has none: remove one of them"
            );
        }
        Ok(ordering)
    }

    /// The iterative linear solver's options (`linear = "iterative"`), or
    /// `None` for the direct path; the `linear_*` keys are refused beside the
    /// direct path, where they would be ignored.
    pub fn iterative(&self) -> Result<Option<IterativeOptions>> {
        let tuned = [
            ("linear_tolerance", self.linear_tolerance.is_some()),
            (
                "linear_max_iterations",
                self.linear_max_iterations.is_some(),
            ),
            ("linear_restart", self.linear_restart.is_some()),
            ("linear_augmentation", self.linear_augmentation.is_some()),
        ];
        match self.linear.as_deref() {
            None | Some("direct") => {
                if let Some((key, _)) = tuned.iter().find(|(_, given)| *given) {
                    bail!(
                        "solver.{key} controls the iterative linear solver: remove it, or set \
                         solver.linear = \"iterative\""
                    );
                }
                Ok(None)
            }
            Some("iterative") => {
                let d = IterativeOptions::default();
                let o = IterativeOptions {
                    tolerance: self.linear_tolerance.unwrap_or(d.tolerance),
                    max_iterations: self.linear_max_iterations.unwrap_or(d.max_iterations),
                    restart: self.linear_restart.unwrap_or(d.restart),
                    augmentation: self.linear_augmentation.unwrap_or(d.augmentation),
                };
                if !(o.augmentation.is_finite() && o.augmentation >= 0.0) {
                    bail!(
                        "solver.linear_augmentation = {}: expected γ ≥ 0 (0: off; default {})",
                        o.augmentation,
                        d.augmentation
                    );
                }
                if !(o.tolerance.is_finite() && o.tolerance > 0.0 && o.tolerance < 1.0) {
                    bail!(
                        "solver.linear_tolerance = {}: expected a relative residual between 0 \
                         and 1 (default 1e-10)",
                        o.tolerance
                    );
                }
                if o.max_iterations == 0 || o.restart == 0 {
                    bail!(
                        "solver.linear_max_iterations and solver.linear_restart must be at least \
                         1 (defaults 1000 and 100)"
                    );
                }
                Ok(Some(o))
            }
            Some(other) => {
                bail!("solver.linear = `{other}`: expected `direct` (default) or `iterative`")
            }
        }
    }
}

impl ProblemFile {
    /// The library problem the file describes (paths relative to `base_dir`),
    /// every key checked.
    pub fn build(&self, base_dir: &Path) -> Result<(BuiltProblem, MeshBuild)> {
        self.solver.check()?;
        self.output.resolution()?;
        if self.output.write_mesh == Some(false) && self.activation.is_some() {
            bail!(
                "output.write_mesh = false is for static solves: a sequence ([activation]) writes one state \
                 per time (remove output.write_mesh, or the [activation] table)"
            );
        }
        let rigid = crate::body::rigid_bodies(&self.body, base_dir)?;
        let (mb, parts) = if self.body.is_empty() {
            (self.mesh.build(base_dir)?, None)
        } else if self.mesh != MeshSpec::default() {
            bail!(
                "[mesh] and [[body]] tables both given: with several bodies give each its mesh \
                 in [body.mesh] and remove [mesh]"
            );
        } else {
            let joined = crate::body::join_bodies(&self.body, base_dir)?;
            (joined.joined, Some(joined.parts))
        };
        let law = self.material.to_law()?;
        let body_laws = crate::body::body_laws(&self.body, law.clone(), &mb)?;
        let mut fibres = self.fibre_source(base_dir, &mb)?;
        if let Some(parts) = &parts {
            fibres = crate::body::body_fibres(&self.body, fibres, parts, base_dir)?;
        }
        let active = self
            .active
            .as_ref()
            .map(|a| a.to_model(self.activation.is_some()))
            .transpose()?;
        let sequence = match (&self.activation, &active) {
            (None, _) => None,
            (Some(h), Some(model)) => Some(h.plan(model)?),
            (Some(_), None) => bail!(
                "[activation] drives an active model: add an [active] table (see docs/problem-file.md)"
            ),
        };
        let mut constraints = Vec::new();
        let mut loads = Vec::new();
        for (i, b) in self.boundary.iter().enumerate() {
            let key = format!("boundary[{i}]");
            let hold = "a rigid body has no unknowns to hold or load: move it by its `motion`";
            if let Some(f) = &b.face {
                crate::body::refuse_rigid_group(f, &format!("{key}.face"), &rigid, hold)?;
            }
            if let Some(n) = &b.nodes {
                crate::body::refuse_rigid_group(n, &format!("{key}.nodes"), &rigid, hold)?;
            }
            b.apply(&key, &mb.mesh, &mut constraints, &mut loads)?;
            b.apply_field(&key, base_dir, &mb, &mut constraints)?;
        }
        if let Some(bf) = self.solver.body_force {
            loads.push(Load::BodyForce(bf));
        }
        let incompressibility = self.solver.incompressibility(mb.basis)?;
        let faces = self.probe_faces(&mb.mesh)?;
        let rigid_master = |c: &crate::contact::ContactSpec| {
            (rigid.iter()).find(|r| c.is_body_pair() && c.master_body.as_deref() == Some(&r.name))
        };
        for (i, c) in self.contact.iter().enumerate() {
            let slave = "a rigid body cannot be a slave: make it the pair's `master_body` and \
                         name a face group of the deformable body in `face`";
            if let Some(f) = &c.face {
                crate::body::refuse_rigid_group(f, &format!("contact[{i}].face"), &rigid, slave)?;
            }
        }
        let mut contact_masters = Vec::new();
        let mut contacts = Vec::new();
        for (i, c) in self.contact.iter().enumerate() {
            if let Some(r) = rigid_master(c) {
                contacts.push(c.to_rigid_body_pair(i, &mb.mesh, r)?);
                contact_masters.push(Some(r.name.clone()));
            } else if !c.is_body_pair() {
                contacts.push(c.to_pair(i, &mb.mesh, base_dir)?);
                contact_masters.push(None);
            }
        }
        let bodies = self.deformable_body_names();
        let body_contacts = (self.contact.iter().enumerate())
            .filter(|(_, c)| c.is_body_pair() && rigid_master(c).is_none())
            .map(|(i, c)| c.to_body_pair(i, &mb.mesh, &mb.geometry, &bodies))
            .collect::<Result<Vec<_>>>()?;
        let probes = self.probes(base_dir)?;
        let linear = self.solver.iterative()?;
        let ordering = self.solver.ordering()?;
        let contact_relaxation = self.solver.contact_relaxation()?;
        self.solver.refuse_unused_relaxation(&contacts)?;
        if linear.is_some() && !self.contact.is_empty() {
            bail!(
                "solver.linear = \"iterative\" does not handle [[contact]] pairs (their \
                 couplings rebuild the linear solver): remove solver.linear or the contact"
            );
        }
        let d = SolverOptions::default();
        let options = SolverOptions {
            load_steps: self.solver.load_steps.unwrap_or(1),
            max_iterations: self.solver.max_iterations.unwrap_or(d.max_iterations),
            tolerance: self.solver.tolerance.unwrap_or(d.tolerance),
            ..d
        };
        let problem = Problem {
            mesh: mb.mesh.clone(),
            reference: mb.geometry.clone(),
            law,
            fibres,
            active,
            incompressibility,
            constraints,
            loads,
            quadrature: self.solver.quadrature,
            pressure_datum: self.solver.pressure_datum,
            volumetric_stabilisation: self.solver.volumetric_stabilisation,
        };
        Ok((
            BuiltProblem {
                problem,
                options,
                faces,
                sequence,
                contacts,
                contact_masters,
                rigid_bodies: rigid,
                body_contacts,
                body_laws,
                body_ranges: (parts.iter().flatten())
                    .map(|(_, range)| range.clone())
                    .collect(),
                probes,
                linear,
                ordering,
                contact_relaxation,
            },
            mb,
        ))
    }
    /// The names of the deformable `[[body]]` tables (those without `rigid =
    /// true`), in file order: the bodies of the joined mesh.
    pub fn deformable_body_names(&self) -> Vec<String> {
        (self.body.iter())
            .filter(|b| !b.is_rigid())
            .filter_map(|b| b.name.clone())
            .collect()
    }

    /// The names of the rigid `[[body]]` tables, in file order.
    pub fn rigid_body_names(&self) -> Vec<String> {
        (self.body.iter())
            .filter(|b| b.is_rigid())
            .filter_map(|b| b.name.clone())
            .collect()
    }

    /// The fibre source of `[fibres]` (default: fibres along x, sheets along y).
    fn fibre_source(&self, base_dir: &Path, mb: &MeshBuild) -> Result<FibreSource> {
        fibre_source_of(self.fibres.as_ref(), &self.mesh, base_dir, mb)
    }

    /// The face groups the `[[probe]]` reactions name (each probe has exactly
    /// one of `point`, `reaction`).
    fn probe_faces(&self, mesh: &Mesh) -> Result<BTreeMap<String, Vec<FaceRef>>> {
        let mut faces = BTreeMap::new();
        for (i, p) in self.probe.iter().enumerate() {
            match (p.point.or(p.points.as_ref().map(|_| [0.0; 3])), &p.reaction) {
                _ if p.point.is_some() && p.points.is_some() => bail!(
                    "probe[{i}]: give exactly one of `point = [x, y, z]`, `points = \"FILE.csv\"` or `reaction = \"FACE\"`"
                ),
                (Some(x), None) if x.iter().all(|c| c.is_finite()) => {}
                (Some(x), None) => {
                    bail!("probe[{i}].point = {x:?}: every coordinate must be a finite number (mm)")
                }
                (None, Some(r)) => {
                    faces.insert(
                        r.clone(),
                        face_group(mesh, r, &format!("probe[{i}].reaction"))?,
                    );
                }
                _ => bail!(
                    "probe[{i}]: give exactly one of `point = [x, y, z]`, `points = \"FILE.csv\"` or `reaction = \"FACE\"`"
                ),
            }
        }
        Ok(faces)
    }

    /// The probes in file order, each `points` CSV (relative to `base_dir`)
    /// read and expanded (an empty file or a bad row is refused with the file
    /// and line named).
    pub fn probes(&self, base_dir: &Path) -> Result<Vec<Probe>> {
        let mut out = Vec::new();
        for (i, p) in self.probe.iter().enumerate() {
            if let Some(point) = p.point {
                if point.iter().any(|v| !v.is_finite()) {
                    bail!("probe[{i}].point = {point:?}: expected three finite coordinates (mm)");
                }
                out.push(Probe::Point {
                    point,
                    origin: format!("probe[{i}]"),
                });
            } else if let Some(file) = &p.points {
                let path = base_dir.join(file);
                let c = pennate_io::points::read_surface_points(&path)
                    .with_context(|| format!("probe[{i}].points"))?;
                out.extend(c.points.iter().enumerate().map(|(k, &point)| Probe::Point {
                    point,
                    origin: format!("probe[{i}].points {} point {}", path.display(), k + 1),
                }));
            } else if let Some(r) = &p.reaction {
                out.push(Probe::Reaction(r.clone()));
            }
        }
        Ok(out)
    }
}

impl BoundarySpec {
    /// Adds this `[[boundary]]`'s constraint and loads (`key` names it in errors).
    fn apply(
        &self,
        key: &str,
        mesh: &Mesh,
        constraints: &mut Vec<Constraint>,
        loads: &mut Vec<Load>,
    ) -> Result<()> {
        let target = match (&self.face, &self.nodes) {
            (Some(f), None) => Target::Faces(face_group(mesh, f, &format!("{key}.face"))?),
            (None, Some(n)) => {
                let g = mesh
                    .group(n)
                    .ok_or_else(|| anyhow!("{key}.nodes: no group `{n}` in the mesh"))?;
                if g.nodes.is_empty() {
                    bail!("{key}.nodes: group `{n}` has no nodes");
                }
                Target::Nodes(g.nodes.clone())
            }
            _ => bail!("{key}: give exactly one of `face = \"NAME\"` or `nodes = \"NAME\"`"),
        };
        let mut used = false;
        let fixed = components(&self.fix, &format!("{key}.fix"))?;
        let mut disp: [Option<f64>; 3] = std::array::from_fn(|c| fixed[c].then_some(0.0));
        if let Some(d) = &self.displacement {
            for (k, v) in d {
                let c = components(std::slice::from_ref(k), &format!("{key}.displacement"))?;
                let ci = c.iter().position(|x| *x).unwrap();
                if !v.is_finite() {
                    bail!("{key}.displacement.{k} must be finite");
                }
                disp[ci] = Some(*v);
            }
        }
        if disp.iter().any(|d| d.is_some()) {
            constraints.push(Constraint {
                target: target.clone(),
                displacement: disp,
            });
            used = true;
        }
        if let Some(p) = self.pressure {
            if !p.is_finite() {
                bail!("{key}.pressure = {p}: expected a finite pressure in MPa");
            }
            let Target::Faces(faces) = &target else {
                bail!("{key}.pressure needs `face`, not `nodes`");
            };
            loads.push(Load::Pressure {
                faces: faces.clone(),
                pressure: p,
            });
            used = true;
        }
        if let Some(f) = self.force {
            if f.iter().any(|v| !v.is_finite()) {
                bail!("{key}.force = {f:?}: expected three finite components in N");
            }
            let Target::Faces(faces) = &target else {
                bail!("{key}.force needs `face`, not `nodes`");
            };
            loads.push(Load::FaceForce {
                faces: faces.clone(),
                force: f,
            });
            used = true;
        }
        if !used && self.displacement_field.is_none() {
            bail!(
                "{key}: nothing to apply — give `fix`, `displacement`, `displacement_field`, \
                 `pressure` or `force`"
            );
        }
        if used
            && self.displacement_field.is_some()
            && (!self.fix.is_empty() || self.displacement.is_some())
        {
            bail!("{key}: give either `fix` / `displacement` or `displacement_field`, not both");
        }
        Ok(())
    }

    /// `displacement_field` (issue 13 §2): the field's displacement x − X at
    /// every node of the group, one nodal constraint per node.
    fn apply_field(
        &self,
        key: &str,
        base_dir: &Path,
        mb: &MeshBuild,
        constraints: &mut Vec<Constraint>,
    ) -> Result<()> {
        let Some(file) = &self.displacement_field else {
            return Ok(());
        };
        // On a face group of a cubic-Hermite mesh the in-face derivative
        // parameters are prescribed too (from the field's gradient), so the
        // face follows the field between nodes; empty on Lagrange meshes.
        let (nodes, derivatives) = match (&self.face, &self.nodes) {
            (Some(f), None) => {
                let faces = face_group(&mb.mesh, f, &format!("{key}.face"))?;
                (
                    pennate_mech::bc::face_nodes(&mb.mesh, &mb.geometry, &faces),
                    pennate_mech::bc::face_derivative_parameters(&mb.mesh, &mb.geometry, &faces),
                )
            }
            (None, Some(n)) => (
                mb.mesh
                    .group(n)
                    .map(|g| g.nodes.clone())
                    .unwrap_or_default(),
                Vec::new(),
            ),
            _ => bail!("{key}: give exactly one of `face = \"NAME\"` or `nodes = \"NAME\"`"),
        };
        let path = base_dir.join(file);
        let what = format!("{key}.displacement_field {}", path.display());
        let x = pennate_mech::bc::node_positions(&mb.mesh, &mb.geometry, &nodes)?;
        let (u, gradients) = if is_csv(&path) {
            csv_displacements(&path, &what, &x, !derivatives.is_empty())?
        } else {
            ex_displacements(&path, &what, &x, !derivatives.is_empty())?
        };
        constraints.extend(pennate_mech::bc::field_displacement(&mb.mesh, &nodes, &u)?);
        if let Some(g) = gradients {
            constraints.extend(
                pennate_mech::bc::field_derivatives(
                    &mb.mesh,
                    &mb.geometry,
                    &nodes,
                    &g,
                    &derivatives,
                )
                .with_context(|| what.clone())?,
            );
        }
        Ok(())
    }
}

fn is_csv(path: &Path) -> bool {
    path.extension()
        .is_some_and(|e| e.eq_ignore_ascii_case("csv"))
}

/// A displacement field at nodes (mm) and, where asked, its gradient there
/// (`[c][j]` = ∂u_c/∂X_j, dimensionless).
type FieldAtNodes = (Vec<[f64; 3]>, Option<Vec<[[f64; 3]; 3]>>);

/// A point-wise CSV (`x,y,z,ux,uy,uz`, mm) interpolated at the nodes `x` by
/// linear moving least squares (`pennate_fit::scattered`: exact for affine
/// fields and at the data points), and with `gradients` the local fit's
/// gradient there (exact for affine fields; along the plane of planar data,
/// which is what a face's in-face derivatives use).
fn csv_displacements(
    path: &Path,
    what: &str,
    x: &[[f64; 3]],
    gradients: bool,
) -> Result<FieldAtNodes> {
    let d = pennate_io::displacement_csv::read(path).with_context(|| what.to_string())?;
    let refused = |e: pennate_fit::FitError| {
        anyhow!(
            "{what}: of the group's nodes, {e} (the file's points must surround every node of the group)"
        )
    };
    if !gradients {
        let u =
            pennate_fit::interpolate_linear_mls(&d.points, &d.displacements, x).map_err(refused)?;
        return Ok((u, None));
    }
    let both = pennate_fit::interpolate_linear_mls_with_gradients(&d.points, &d.displacements, x)
        .map_err(refused)?;
    let (u, g) = both.into_iter().unzip();
    Ok((u, Some(g)))
}

/// An EX field file's displacement x − X (fields `coordinates` and
/// `reference_coordinates`) at the nodes `x`, and with `gradients` its
/// gradient ∂u/∂X there too.
fn ex_displacements(
    path: &Path,
    what: &str,
    x: &[[f64; 3]],
    gradients: bool,
) -> Result<FieldAtNodes> {
    {
        let what = what.to_string();
        let region = pennate_io::ex::read_file(path).with_context(|| what.clone())?;
        let field = |name: &str| {
            region.field(name).ok_or_else(|| {
                anyhow!(
                    "{what}: no field `{name}` (the file needs `coordinates` and \
                     `reference_coordinates`, as `pennate hostmesh fit` writes stage-K.exf)"
                )
            })
        };
        let (deformed, rest) = (field("coordinates")?, field("reference_coordinates")?);
        let outside = |e: pennate_fit::FitError| {
            anyhow!("{what}: {e} (every node of the group must lie inside the field's rest mesh)")
        };
        let u =
            pennate_fit::host_displacements(&region.mesh, rest, deformed, x).map_err(outside)?;
        let g = if gradients {
            Some(
                pennate_fit::host_displacement_gradients(&region.mesh, rest, deformed, x)
                    .map_err(outside)?,
            )
        } else {
            None
        };
        Ok((u, g))
    }
}

impl SolverSpec {
    /// `incompressibility`: "mixed" (element pressure on linear meshes,
    /// trilinear pressure otherwise), "element-pressure" or "penalty".
    fn incompressibility(&self, basis: BoxBasis) -> Result<Incompressibility> {
        if self.bulk_modulus.is_some() && self.incompressibility.as_deref() != Some("penalty") {
            bail!(
                "solver.bulk_modulus is used only by incompressibility = \"penalty\": remove it, \
                 or set solver.incompressibility = \"penalty\""
            );
        }
        Ok(match self.incompressibility.as_deref() {
            None | Some("mixed") => {
                if basis == BoxBasis::LinearLagrange {
                    Incompressibility::ElementPressure
                } else {
                    Incompressibility::TrilinearPressure
                }
            }
            Some("element-pressure") => Incompressibility::ElementPressure,
            Some("penalty") => Incompressibility::Penalty {
                bulk_modulus: positive(
                    need(self.bulk_modulus, "solver.bulk_modulus", "MPa")?,
                    "solver.bulk_modulus",
                )?,
            },
            Some(s) => bail!(
                "solver.incompressibility `{s}`: expected `mixed`, `element-pressure` or `penalty`"
            ),
        })
    }
}
