//! `pennate dti …` subcommands: `fit`, `fibres`, `track`, `angle-error`, `bench`.
//!
//! Argument handling, progress and the JSON reports only: the numerics are
//! `pennate-dti`'s (model, maps, QA statistics, mask rule, frame, tracking), the
//! files `pennate-io`'s (NIfTI, voxels.csv, fibre samples, the fit folder,
//! qa.json/qa.txt, tck, vtp). Every command reads and checks all its inputs
//! before it creates its output folder, so a bad input leaves nothing behind;
//! no output may be one of the files it read.

use std::path::{Path, PathBuf};
use std::sync::OnceLock;
use std::time::{Duration, Instant};

use anyhow::{Context, Result, anyhow, bail};
use clap::{Args, Subcommand, ValueEnum};
use indicatif::{ProgressBar, ProgressStyle};
use nalgebra::Matrix4;
use rayon::prelude::*;
use serde_json::{Value, json};

use pennate_dti::angle::{angle_map, angle_stats};
use pennate_dti::fibres::{FibreMaps, FibreOptions, Orientation, fibre_samples};
use pennate_dti::fit::FitCounts;
use pennate_dti::gradient_table::GradientTable;
use pennate_dti::maps::{MAP_NAMES, SCALAR_MAPS, TensorMaps};
use pennate_dti::mask::{FitMask, S0Threshold, affines_mismatch_mm, and, mask_from_image};
use pennate_dti::qa::QA_PERCENTILES;
use pennate_dti::smooth::Neighbourhood;
use pennate_dti::stream::VoxelRows;
use pennate_dti::synth::synthetic_muscle;
use pennate_dti::track::{TensorField, TrackOptions, seeds_in_mask, seeds_on_grid};
use pennate_dti::world::Frame;
use pennate_dti::{
    DwiSamples, EigenRule, FitMethod, FitOptions, FitSummary, SliceDone, TensorModel, TensorOrder,
    stored_source,
};
use pennate_io::atomic::commit_all;
use pennate_io::dti_fit_dir::{FitDir, read_fit_dir, vectors, write_qa};
use pennate_io::fibre_samples::{write_fibre_csv, write_fibre_exdata, write_fibre_vtp};
use pennate_io::gradients::{GradientFile, VectorConvention, read_fsl, read_mrtrix};
use pennate_io::nifti::{
    Samples, SlabType, SlabWriter, StoredVolume, WriteOptions, read_volume, read_volume_stored,
    write_volume,
};
use pennate_io::result_set::ResultSet;
use pennate_io::voxels_csv::write_voxels_csv;
use pennate_math::vec3::normalised;

#[derive(Subcommand)]
pub enum DtiCommand {
    /// Fit diffusion tensors to a DWI volume and write maps (FA, MD, L1–3,
    /// V1–3, S0, tensor, mask by default; more with --with) and a QA report.
    Fit(FitArgs),
    /// Turn a fit into fibre samples for the mesh stage (world mm, CSV + EX + VTP).
    Fibres(FibreArgs),
    /// Deterministic streamlines along the principal eigenvector (RK4), .tck and .vtp.
    Track(TrackArgs),
    /// Angle error of the fitted directions against a gold-standard field or direction.
    AngleError(AngleArgs),
    /// Print voxels per second of the tensor fit on a synthetic 21-volume volume.
    Bench(BenchArgs),
    /// Convert a DICOM diffusion series to NIfTI with FSL bval/bvec beside it (as
    /// dcm2niix does): X.nii.gz, X.bval, X.bvec.
    Convert(ConvertArgs),
    /// Fascicle length, pennation angle against an aponeurosis and curvature
    /// of tracts (MuscleDTI_Toolbox's measures): tracts.csv, architecture.json,
    /// tracts.vtp, histograms; see docs/dti-architecture.md.
    Architecture(super::architecture::ArchitectureArgs),
}

#[derive(Args)]
pub struct ConvertArgs {
    /// Folder of DICOM files (searched recursively) holding the series.
    pub dicom: PathBuf,
    /// SeriesInstanceUID to convert when the folder holds several series.
    #[arg(long)]
    pub series: Option<String>,
    /// Output image `X.nii.gz` (or `X.nii`); X.bval and X.bvec (FSL, image frame)
    /// are written beside it. Its folder is created.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum MethodArg {
    /// Log-linear ordinary least squares, ln S0 unknown (DIPY's OLS).
    Ols,
    /// Weighted least squares, weights = OLS-predicted signal (DIPY's WLS).
    Wls,
    /// Signal normalised by the mean b0, six unknowns (the thesis).
    Thesis,
    /// Nonlinear least squares on the signal from the OLS start (DIPY's NLLS).
    Nlls,
    /// NLLS constrained to positive-definite tensors (D = L Lᵀ, Cholesky
    /// parametrisation) where the NLLS tensor is not positive definite.
    NllsPd,
    /// RESTORE outlier rejection (Chang et al. 2005, as DIPY runs it); --sigma
    /// sets the noise level.
    Restore,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum EigenRuleArg {
    /// Eigenvalues below 1e-6 / max b-matrix entry (≈1e-6/b_max mm²/s) are raised to it (DIPY).
    Dipy,
    /// abs() when all three are negative, then non-positive → --thesis-epsilon.
    Thesis,
    /// Keep raw eigenvalues (FA may exceed 1).
    None,
}

#[derive(Clone, Copy, Debug, PartialEq, ValueEnum)]
pub enum OrderArg {
    /// Dxx Dxy Dxz Dyy Dyz Dzz (FSL dtifit).
    Fsl,
    /// Dxx Dxy Dyy Dxz Dyz Dzz (DIPY lower triangular, NIfTI SYMMATRIX).
    Dipy,
    /// Dxx Dyy Dzz Dxy Dxz Dyz (MRtrix).
    Mrtrix,
}

#[derive(Args, Clone, Debug, PartialEq)]
pub struct FitArgs {
    /// 4D DWI image (.nii or .nii.gz; any stored type; scl_slope/inter applied).
    #[arg(long, required_unless_present = "dicom", conflicts_with = "dicom")]
    pub dwi: Option<PathBuf>,
    /// A folder of DICOM files holding one diffusion series (Siemens mosaics,
    /// classic or enhanced multi-frame; b-values and directions from the
    /// standard tags or the Siemens CSA header), instead of --dwi and a table.
    #[arg(long, conflicts_with_all = ["bval", "bvec", "grad"])]
    pub dicom: Option<PathBuf>,
    /// FSL b-values file (s/mm²).
    #[arg(long, requires = "bvec", conflicts_with = "grad")]
    pub bval: Option<PathBuf>,
    /// FSL b-vectors file (3 x N or N x 3, image frame).
    #[arg(long, requires = "bval")]
    pub bvec: Option<PathBuf>,
    /// MRtrix gradient table (x y z b per line, scanner frame) instead of --bval/--bvec.
    #[arg(long)]
    pub grad: Option<PathBuf>,
    /// Mask image on the DWI grid (non-zero = fit); combined with mean(b0) > 0.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Fit method (DIPY's names; `thesis` normalises by the mean b0; `nlls`,
    /// `nlls-pd` and `restore` fit the signal itself: see docs/notes/dti.md).
    #[arg(long, value_enum, default_value = "ols")]
    pub method: MethodArg,
    /// RESTORE's noise standard deviation σ (signal units) for the 3σ outlier
    /// test; default: per voxel, 1.4826 √(N/(N−7)) × MAD of the NLLS residuals
    /// (DIPY's default).
    #[arg(long)]
    pub sigma: Option<f64>,
    /// Volumes with b <= this are b0s (s/mm²).
    #[arg(long, default_value_t = 50.0)]
    pub b0_threshold: f64,
    /// Background threshold: fit only voxels whose mean b0 exceeds this (stored signal units).
    #[arg(long, conflicts_with = "s0_threshold_frac")]
    pub s0_threshold: Option<f64>,
    /// Background threshold as a fraction of the maximum mean b0 (e.g. 0.12 ≈ 30/255).
    #[arg(long)]
    pub s0_threshold_frac: Option<f64>,
    /// Samples below this are raised to it before the log (signal units; DIPY: 1e-4).
    #[arg(long, default_value_t = 1e-4)]
    pub min_signal: f64,
    /// What to do with eigenvalues that are not positive (noise): the rule is
    /// named in qa.json because FA depends on it.
    #[arg(long, value_enum, default_value = "dipy")]
    pub eigen_rule: EigenRuleArg,
    /// ε of the thesis eigenvalue rule (mm²/s).
    #[arg(long, default_value_t = 1e-9)]
    pub thesis_epsilon: f64,
    /// Element order of the six volumes of tensor.nii (written into its
    /// description and qa.json).
    #[arg(long, value_enum, default_value = "fsl")]
    pub tensor_order: OrderArg,
    /// Tolerance on | |g| - 1 | before a non-unit vector is reported (it is then normalised).
    #[arg(long, default_value_t = 1e-3)]
    pub unit_tolerance: f64,
    /// Write .nii.gz instead of .nii (gzip level 1, as nibabel writes them;
    /// slower: each map is compressed, in file order, while the fit runs).
    #[arg(long)]
    pub compress: bool,
    /// Exactly these outputs instead of the defaults (FA, MD, L1, L2, L3, V1,
    /// V2, V3, S0, tensor, mask — what FSL's dtifit writes per subject, and the
    /// mask), comma separated, e.g. `FA,MD,V1`; qa.json and qa.txt are always
    /// written.
    #[arg(long, value_delimiter = ',')]
    pub outputs: Vec<String>,
    /// Outputs to write besides the defaults, comma separated: AD, RD,
    /// colorFA, residual, voxels.csv (the per-voxel table, ~100 bytes a
    /// voxel), or `all`.
    #[arg(long, value_delimiter = ',')]
    pub with: Vec<String>,
    /// Outputs not to write, comma separated (e.g. `V2,V3`).
    #[arg(long, value_delimiter = ',')]
    pub skip: Vec<String>,
    /// Worker threads (default: all cores).
    #[arg(long)]
    pub threads: Option<usize>,
    /// Output directory (created; existing files of the same names are replaced).
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Args, Clone, Debug, PartialEq)]
pub struct FibreArgs {
    /// Directory written by `pennate dti fit`.
    #[arg(long)]
    pub fit: PathBuf,
    /// Keep voxels with FA above this.
    #[arg(long, default_value_t = 0.3)]
    pub fa_threshold: f64,
    /// Keep voxels whose S0 exceeds this (signal units; e.g. 30 for 8-bit data).
    #[arg(long, conflicts_with = "s0_threshold_frac")]
    pub s0_threshold: Option<f64>,
    /// Keep voxels whose S0 exceeds this fraction of the maximum S0 (non-8-bit data).
    #[arg(long)]
    pub s0_threshold_frac: Option<f64>,
    /// Optional mask image on the fit's grid.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Neighbourhood averaging of e1 e1ᵀ: `cube:R` ((2R+1)³ voxels, e.g. cube:1 = 3x3x3) or `radius:MM`.
    #[arg(long)]
    pub average: Option<String>,
    /// Orient every vector along this world axis `x,y,z` (e.g. the muscle's long axis), or `auto`.
    #[arg(long)]
    pub orient: Option<String>,
    /// Output prefix: writes PREFIX.csv, PREFIX.exdata, PREFIX.vtp (folders
    /// are created).
    #[arg(long)]
    pub out: PathBuf,
}

impl FitArgs {
    /// What `pennate dti fit --dwi DWI --bval BVAL --bvec BVEC --out OUT` gets:
    /// every other option at its default (a test holds these to clap's).
    pub fn new(dwi: PathBuf, bval: PathBuf, bvec: PathBuf, out: PathBuf) -> FitArgs {
        FitArgs {
            dwi: Some(dwi),
            dicom: None,
            bval: Some(bval),
            bvec: Some(bvec),
            grad: None,
            mask: None,
            method: MethodArg::Ols,
            sigma: None,
            b0_threshold: 50.0,
            s0_threshold: None,
            s0_threshold_frac: None,
            min_signal: 1e-4,
            eigen_rule: EigenRuleArg::Dipy,
            thesis_epsilon: 1e-9,
            tensor_order: OrderArg::Fsl,
            unit_tolerance: 1e-3,
            compress: false,
            outputs: Vec::new(),
            with: Vec::new(),
            skip: Vec::new(),
            threads: None,
            out,
        }
    }
}

impl FibreArgs {
    /// What `pennate dti fibres --fit FIT --out OUT` gets (defaults held to
    /// clap's by a test).
    pub fn new(fit: PathBuf, out: PathBuf) -> FibreArgs {
        FibreArgs {
            fit,
            fa_threshold: 0.3,
            s0_threshold: None,
            s0_threshold_frac: None,
            mask: None,
            average: None,
            orient: None,
            out,
        }
    }
}

#[derive(Args)]
pub struct TrackArgs {
    /// Directory written by `pennate dti fit`.
    #[arg(long)]
    pub fit: PathBuf,
    /// Seed mask image (default: fit mask with FA >= --fa-stop).
    #[arg(long)]
    pub seed_mask: Option<PathBuf>,
    /// Seeds per voxel along each axis (n³ per voxel).
    #[arg(long, default_value_t = 1, conflicts_with = "seed_grid")]
    pub seeds_per_axis: usize,
    /// Seeds on a regular grid with this spacing (mm) inside the seed mask.
    #[arg(long)]
    pub seed_grid: Option<f64>,
    /// RK4 step (mm).
    #[arg(long, default_value_t = 0.5)]
    pub step: f64,
    /// Stop where FA falls below this.
    #[arg(long, default_value_t = 0.2)]
    pub fa_stop: f64,
    /// Stop where FA rises above this (in muscle e.g. 0.5: higher FA marks
    /// aponeurosis, tendon or noise); 1 = no upper stop.
    #[arg(long, default_value_t = 1.0)]
    pub fa_max: f64,
    /// Stop each streamline where it leaves this mesh (EX file, scanner mm,
    /// e.g. the fitted muscle); seeds outside it are skipped.
    #[arg(long, value_name = "MESH.exf")]
    pub within_mesh: Option<PathBuf>,
    /// Stop on a turn sharper than this per step (degrees).
    #[arg(long, default_value_t = 45.0)]
    pub max_angle: f64,
    /// Discard streamlines shorter than this (mm).
    #[arg(long, default_value_t = 10.0)]
    pub min_length: f64,
    /// Stop each direction at this length (mm).
    #[arg(long, default_value_t = 500.0)]
    pub max_length: f64,
    /// Output .tck file (scanner mm); a .vtp of the same stem is written beside
    /// it (folders are created).
    #[arg(long)]
    pub out: PathBuf,
    /// How the .vtp stores its arrays: base64 (appended binary, VTK's writer
    /// default; exact, about two-thirds the size of ascii), raw (appended bytes,
    /// smallest) or ascii (numbers as text).
    #[arg(long, value_enum, default_value = "base64")]
    pub vtp_format: super::architecture::VtpFormatArg,
}

#[derive(Args)]
pub struct AngleArgs {
    /// Directory written by `pennate dti fit`.
    #[arg(long)]
    pub fit: PathBuf,
    /// Gold-standard direction image (4D, 3 components) on the fit grid, in the gradient table's frame.
    #[arg(long, conflicts_with = "direction")]
    pub gold: Option<PathBuf>,
    /// A single known direction `x,y,z` (world frame unless --direction-frame table).
    #[arg(long)]
    pub direction: Option<String>,
    /// Frame of --direction: `world` (scanner mm axes, as fibre samples and
    /// meshes) or `table` (the gradient table's frame, as V1.nii).
    #[arg(long, value_enum, default_value = "world")]
    pub direction_frame: DirFrameArg,
    /// Evaluate only voxels with FA above this.
    #[arg(long, default_value_t = 0.0)]
    pub fa_threshold: f64,
    /// Optional mask image on the fit grid.
    #[arg(long)]
    pub mask: Option<PathBuf>,
    /// Output directory (created): angle_error.nii (degrees), angle_error.json.
    #[arg(long)]
    pub out: PathBuf,
}

#[derive(Clone, Copy, ValueEnum)]
pub enum DirFrameArg {
    /// Scanner (world) mm axes of the image affine.
    World,
    /// The gradient table's frame (the frame of V1.nii).
    Table,
}

#[derive(Args)]
pub struct BenchArgs {
    /// Volume shape nx,ny,nz (21 volumes: thesis table, b = 500 s/mm²).
    #[arg(long, default_value = "128,128,60")]
    pub shape: String,
    /// Thread counts to time, comma separated.
    #[arg(long, default_value = "1,2")]
    pub threads: String,
    /// Best of this many runs.
    #[arg(long, default_value_t = 3)]
    pub repeats: usize,
    /// Fit methods to time, comma separated (any of `dti fit --method`).
    #[arg(long, default_value = "ols,wls,thesis")]
    pub methods: String,
}

pub fn run(cmd: DtiCommand) -> Result<()> {
    match cmd {
        DtiCommand::Fit(a) => fit(a),
        DtiCommand::Fibres(a) => fibres(a),
        DtiCommand::Track(a) => track(a),
        DtiCommand::AngleError(a) => angle_error(a),
        DtiCommand::Bench(a) => bench(a),
        DtiCommand::Convert(a) => convert(a),
        DtiCommand::Architecture(a) => super::architecture::run(a),
    }
}

// ---------------------------------------------------------------- helpers

fn set_threads(n: Option<usize>) -> Result<()> {
    if let Some(n) = n {
        rayon::ThreadPoolBuilder::new()
            .num_threads(n.max(1))
            .build_global()
            .map_err(|e| anyhow!("cannot set {n} threads: {e}"))?;
    }
    Ok(())
}

/// Refuses to write over an input file (the one guard of `pennate_io::paths`).
fn guard_outputs<I: AsRef<Path>>(inputs: &[I], outputs: &[PathBuf]) -> Result<()> {
    Ok(pennate_io::paths::check_outputs(inputs, outputs)?)
}

/// Prints the files a command wrote (stderr, one line).
fn print_written(paths: &[PathBuf]) {
    let names: Vec<String> = paths.iter().map(|p| p.display().to_string()).collect();
    eprintln!("wrote {}", names.join(", "));
}

fn to_f32(v: &[f64]) -> Vec<f32> {
    v.par_iter().map(|&x| x as f32).collect()
}

/// Shows a progress bar once the work has taken more than a second.
struct LazyProgress {
    start: Instant,
    bar: OnceLock<ProgressBar>,
    what: &'static str,
}

impl LazyProgress {
    fn new(what: &'static str) -> Self {
        LazyProgress {
            start: Instant::now(),
            bar: OnceLock::new(),
            what,
        }
    }
    fn tick(&self, done: usize, total: usize) {
        if self.start.elapsed() < Duration::from_secs(1) && self.bar.get().is_none() {
            return;
        }
        let bar = self.bar.get_or_init(|| {
            let b = ProgressBar::new(total as u64);
            b.set_style(
                ProgressStyle::with_template("{msg} [{bar:40}] {pos}/{len} slices ({eta})")
                    .unwrap_or_else(|_| ProgressStyle::default_bar()),
            );
            b.set_message(self.what);
            b
        });
        bar.set_position(done as u64);
    }
    fn finish(&self) {
        if let Some(b) = self.bar.get() {
            b.finish_and_clear();
        }
    }
}

/// `x,y,z` as a unit vector.
fn parse_vec3(s: &str, what: &str) -> Result<[f64; 3]> {
    let v: Vec<f64> = s
        .split(',')
        .map(|t| t.trim().parse::<f64>())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| anyhow!("{what} '{s}' must be three numbers x,y,z"))?;
    if v.len() != 3 || v.iter().any(|x| !x.is_finite()) || v.iter().all(|x| *x == 0.0) {
        bail!("{what} '{s}' must be three finite numbers x,y,z, not all zero");
    }
    normalised([v[0], v[1], v[2]]).ok_or_else(|| anyhow!("{what} '{s}' is too long or short"))
}

fn s0_rule(abs: Option<f64>, frac: Option<f64>) -> Result<S0Threshold> {
    Ok(match (abs, frac) {
        (Some(a), _) => {
            if !a.is_finite() {
                bail!("--s0-threshold must be a finite number");
            }
            S0Threshold::Absolute(a)
        }
        (None, Some(f)) => {
            if !(0.0..1.0).contains(&f) {
                bail!("--s0-threshold-frac must be in [0, 1) (got {f})");
            }
            S0Threshold::FractionOfMax(f)
        }
        _ => S0Threshold::None,
    })
}

/// A mask image on a `dims` grid as booleans; its path joins `inputs`.
fn read_mask(path: &Path, dims: [usize; 3], inputs: &mut Vec<PathBuf>) -> Result<Vec<bool>> {
    let m = mask_from_image(&read_volume(path)?, dims, &path.display().to_string())?;
    inputs.push(path.to_path_buf());
    Ok(m)
}

fn affine_json(a: &Matrix4<f64>) -> Value {
    json!(
        (0..4)
            .map(|r| (0..4).map(|c| a[(r, c)]).collect::<Vec<f64>>())
            .collect::<Vec<_>>()
    )
}

// ---------------------------------------------------------------- fit

/// Everything `dti fit` reads, checked.
struct Inputs {
    /// The samples as stored (no f64 copy of the 4-D image).
    dwi: StoredVolume,
    grad: GradientFile,
    gtab: GradientTable,
    mask: FitMask,
    s0_rule: S0Threshold,
    mask_grid_warning: Option<String>,
    /// Every file read.
    files: Vec<PathBuf>,
}

/// The DWI, its gradient table and the files they came from: a NIfTI image
/// with an FSL or MRtrix table, or a DICOM series (which carries its own).
fn read_dwi_and_table(a: &FitArgs) -> Result<(StoredVolume, GradientFile, Vec<PathBuf>)> {
    if let Some(dir) = &a.dicom {
        let series = pennate_io::dicom::read_diffusion_series(dir)?;
        let grad = series.gradient_file(dir);
        let files = series.report.files.clone();
        return Ok((StoredVolume::from_volume(series.volume), grad, files));
    }
    let path = a
        .dwi
        .as_ref()
        .context("give --dwi IMAGE or --dicom FOLDER")?;
    let dwi = read_volume_stored(path)?;
    let grad = match (&a.bval, &a.bvec, &a.grad) {
        (Some(bv), Some(bc), None) => read_fsl(bv, bc)?,
        (None, None, Some(g)) => read_mrtrix(g)?,
        _ => bail!("give either --bval and --bvec (FSL) or --grad (MRtrix) with --dwi"),
    };
    let mut files = vec![path.clone()];
    files.extend(grad.sources.iter().cloned());
    Ok((dwi, grad, files))
}

/// The DWI as given (image path or DICOM folder), for messages and qa.json.
fn dwi_source(a: &FitArgs) -> String {
    a.dwi
        .as_ref()
        .or(a.dicom.as_ref())
        .map(|p| p.display().to_string())
        .unwrap_or_default()
}

fn read_fit_inputs(a: &FitArgs) -> Result<Inputs> {
    let (dwi, grad, mut files) = read_dwi_and_table(a)?;
    let gtab = GradientTable::from_file(&grad, a.b0_threshold, a.unit_tolerance)?;
    let nt = dwi.dims[3];
    if nt != gtab.len() {
        bail!(
            "{} has {nt} volumes but the gradient table ({}) lists {}; they must describe the same acquisition (wrong bval/bvec pair?)",
            dwi_source(a),
            gtab.report.source,
            gtab.len()
        );
    }
    let (image_mask, mask_grid_warning) = match &a.mask {
        Some(p) => {
            let (m, w) = read_fit_mask_image(p, &dwi)?;
            files.push(p.clone());
            (Some(m), w)
        }
        None => (None, None),
    };
    let s0_rule = s0_rule(a.s0_threshold, a.s0_threshold_frac)?;
    let mask = FitMask::new(&*stored_source(&dwi), &gtab, image_mask.as_deref(), s0_rule)?;
    Ok(Inputs {
        dwi,
        grad,
        gtab,
        mask,
        s0_rule,
        mask_grid_warning,
        files,
    })
}

/// The --mask image as booleans, and a warning (printed here, kept for
/// qa.json) when it was not made on the DWI's grid.
fn read_fit_mask_image(path: &Path, dwi: &StoredVolume) -> Result<(Vec<bool>, Option<String>)> {
    let m = read_volume(path)?;
    let diff = affines_mismatch_mm(&m.affine, &dwi.affine);
    let warning = (diff > 1e-3).then(|| {
        format!(
            "mask {}: its affine differs from the DWI's by up to {diff:.4} mm; the mask is applied voxel by voxel, so check that it was made on this image's grid",
            path.display()
        )
    });
    if let Some(w) = &warning {
        eprintln!("warning: {w}");
    }
    let [nx, ny, nz, _] = dwi.dims;
    let mask = mask_from_image(&m, [nx, ny, nz], &path.display().to_string())?;
    Ok((mask, warning))
}

fn fit_options(a: &FitArgs) -> (FitMethod, FitOptions, TensorOrder) {
    let method = match a.method {
        MethodArg::Ols => FitMethod::Ols,
        MethodArg::Wls => FitMethod::Wls,
        MethodArg::Thesis => FitMethod::Thesis,
        MethodArg::Nlls => FitMethod::Nlls,
        MethodArg::NllsPd => FitMethod::NllsPd,
        MethodArg::Restore => FitMethod::Restore,
    };
    let eigen_rule = match a.eigen_rule {
        EigenRuleArg::Dipy => EigenRule::Dipy,
        EigenRuleArg::Thesis => EigenRule::Thesis {
            epsilon: a.thesis_epsilon,
        },
        EigenRuleArg::None => EigenRule::None,
    };
    let order = match a.tensor_order {
        OrderArg::Fsl => TensorOrder::Fsl,
        OrderArg::Dipy => TensorOrder::Dipy,
        OrderArg::Mrtrix => TensorOrder::Mrtrix,
    };
    let options = FitOptions {
        min_signal: a.min_signal,
        eigen_rule,
        restore_sigma: a.sigma,
    };
    (method, options, order)
}

/// Seconds spent per phase of `dti fit`.
struct Timings {
    start: Instant,
    read: f64,
    fit: f64,
    write: f64,
}

/// `pennate dti fit`.
pub fn fit(a: FitArgs) -> Result<()> {
    set_threads(a.threads)?;
    let start = Instant::now();
    let inp = read_fit_inputs(&a)?;
    let read = start.elapsed().as_secs_f64();
    for w in &inp.gtab.report.warnings {
        eprintln!("warning: {w}");
    }
    let (method, options, order) = fit_options(&a);
    let model = TensorModel::with_options(inp.gtab.clone(), method, options)?;
    let selected = selected_outputs(&a)?;
    let all: Vec<PathBuf> = fit_outputs(&a).into_iter().map(|(_, p)| p).collect();
    guard_outputs(&inp.files, &all)?;
    // Inputs are checked; the folder is made (and locked) now because the
    // maps are written while the fit runs, into its staging folder: the set
    // (maps, voxels.csv, qa.json, qa.txt) replaces the old one whole at the
    // commit, or not at all. A fit that fails after all (NaN samples) leaves
    // the folder as it was, and no folder if it made it.
    let mut set = ResultSet::in_folder(&a.out)?;
    // maps an earlier fit wrote and this one does not (`--with`) go too
    set.replaces_previous(&a.out, "dti-fit")?;
    for name in written_names(&a, &selected) {
        set.stage(&a.out.join(name))?; // a folder in the way is named now
    }
    let staged = set.folder(&a.out)?;
    let t1 = Instant::now();
    let (summary, fit_s) = fit_and_write(&a, &staged, &inp, &model, order, &selected)?;
    let t = Timings {
        start,
        read,
        fit: fit_s,
        write: t1.elapsed().as_secs_f64() - fit_s,
    };
    let qa = qa_json(&a, &inp, &model, &summary, &t);
    write_qa(&staged, &qa)?;
    set.commit()?;
    report_fit(&a, &summary, fit_s, &selected);
    Ok(())
}

/// The terminal summary of `dti fit`.
fn report_fit(a: &FitArgs, summary: &FitSummary, fit_s: f64, selected: &[&str]) {
    let counts = &summary.counts;
    eprintln!(
        "fitted {} voxels ({}) in {:.3} s ({:.2} M voxels/s), {} regularised; outputs in {}",
        counts.fitted,
        summary.method.name(),
        fit_s,
        counts.fitted as f64 / fit_s.max(1e-9) / 1e6,
        counts.regularised,
        a.out.display()
    );
    let written = written_names(a, selected);
    eprintln!(
        "wrote {} files in {}: {}",
        written.len(),
        a.out.display(),
        written.join(", ")
    );
}

/// The names of the files `dti fit` writes for the selected outputs.
fn written_names(a: &FitArgs, selected: &[&str]) -> Vec<String> {
    let ext = map_extension(a);
    selected
        .iter()
        .map(|n| {
            if *n == "voxels.csv" {
                n.to_string()
            } else {
                format!("{n}.{ext}")
            }
        })
        .chain(["qa.json".to_string(), "qa.txt".to_string()])
        .collect()
}

/// What `dti fit` writes unless told otherwise: the maps FSL's `dtifit`
/// writes per subject (with the tensor), S0, and the mask the later commands
/// read.
pub const DEFAULT_OUTPUTS: [&str; 11] = [
    "FA", "MD", "L1", "L2", "L3", "V1", "V2", "V3", "S0", "tensor", "mask",
];

/// Every output name --outputs, --with and --skip know.
fn known_outputs() -> Vec<&'static str> {
    MAP_NAMES.iter().copied().chain(["voxels.csv"]).collect()
}

/// The outputs to write (besides qa.json and qa.txt), in [`MAP_NAMES`] order
/// with voxels.csv last: --outputs (or the defaults), plus --with, minus
/// --skip; every name checked.
fn selected_outputs(a: &FitArgs) -> Result<Vec<&'static str>> {
    let known = known_outputs();
    for (option, names) in [
        ("--outputs", &a.outputs),
        ("--with", &a.with),
        ("--skip", &a.skip),
    ] {
        for n in names {
            let all = option == "--with" && n == "all";
            if !(all || known.contains(&n.as_str())) {
                bail!(
                    "{option} {n}: not an output (choose from {}{})",
                    known.join(", "),
                    if option == "--with" { ", all" } else { "" }
                );
            }
        }
    }
    let base: Vec<&str> = if a.outputs.is_empty() {
        DEFAULT_OUTPUTS.to_vec()
    } else {
        a.outputs.iter().map(String::as_str).collect()
    };
    let all_extra = a.with.iter().any(|n| n == "all");
    Ok(known
        .into_iter()
        .filter(|n| base.contains(n) || all_extra || a.with.iter().any(|w| w == n))
        .filter(|n| !a.skip.iter().any(|s| s == n))
        .collect())
}

/// Every file `dti fit` may write, by its output name and as a path (those
/// not selected too: none may be an input).
fn fit_outputs(a: &FitArgs) -> Vec<(String, PathBuf)> {
    let ext = map_extension(a);
    let maps = MAP_NAMES
        .iter()
        .map(|n| (n.to_string(), format!("{n}.{ext}")));
    let others = ["voxels.csv", "qa.json", "qa.txt"].map(|n| (n.to_string(), n.to_string()));
    maps.chain(others)
        .map(|(name, file)| (name, a.out.join(file)))
        .collect()
}

fn map_extension(a: &FitArgs) -> &'static str {
    if a.compress { "nii.gz" } else { "nii" }
}

/// Fits and writes the selected outputs while the fit runs: each worker
/// writes the slice it has just fitted into every map (`.nii` in place,
/// `.nii.gz` gzipped in file order: `SlabWriter`), and keeps its
/// voxels.csv values if the table is asked for (`VoxelRows`, 48 bytes a
/// voxel); the table is written after the fit (its rows run k fastest, so
/// the first needs every slice). No per-voxel tensor array is kept
/// (`TensorModel::fit_stored_streamed`). Every file appears at once at the
/// end, or none. Returns the fit's counts and statistics and the seconds the
/// fit (with the streamed writes) took.
fn fit_and_write(
    a: &FitArgs,
    out: &Path,
    inp: &Inputs,
    model: &TensorModel,
    order: TensorOrder,
    selected: &[&str],
) -> Result<(FitSummary, f64)> {
    let wanted = |n: &str| selected.contains(&n);
    let files = selected_map_files(inp, model, order, &wanted);
    let t0 = Instant::now();
    let progress = LazyProgress::new("fitting");
    let writers = slab_writers(a, out, inp, &files)?;
    let [nx, ny, nz, _] = inp.dwi.dims;
    let rows = wanted("voxels.csv").then(|| VoxelRows::new([nx, ny, nz]));
    let failed: std::sync::Mutex<Option<anyhow::Error>> = Default::default();
    let on_slice = |d: SliceDone<'_>| {
        progress.tick(d.done, d.slices);
        if let Some(r) = &rows {
            r.record(&d);
        }
        if let Err(e) = write_slice(&files, &writers, order, &d) {
            failed.lock().unwrap().get_or_insert(e);
        }
    };
    let (dwi, mask) = (&inp.dwi, &inp.mask.mask);
    let summary = model.fit_stored_streamed(dwi, mask, &on_slice)?;
    if let Some(e) = failed.into_inner().unwrap() {
        return Err(e);
    }
    progress.finish();
    let fit_s = t0.elapsed().as_secs_f64();
    let maps = writers
        .into_iter()
        .map(SlabWriter::finish)
        .collect::<pennate_io::Result<Vec<_>>>()?;
    if let Some(rows) = rows {
        let table = rows.into_table();
        write_voxels_csv(&out.join("voxels.csv"), [nx, ny, nz], |v| table.row(v))?;
    }
    if let Err(e) = commit_all(maps) {
        let _ = std::fs::remove_file(out.join("voxels.csv"));
        return Err(e.into());
    }
    Ok((summary, fit_s))
}

/// The selected outputs' map files.
fn selected_map_files(
    inp: &Inputs,
    model: &TensorModel,
    order: TensorOrder,
    wanted: &dyn Fn(&str) -> bool,
) -> Vec<MapFile> {
    let note = format!(
        "pennate {} {}; vectors in gradient-table frame ({})",
        model.method.name(),
        env!("CARGO_PKG_VERSION"),
        inp.gtab.convention.name()
    );
    map_files(order, &note)
        .into_iter()
        .filter(|f| wanted(f.name))
        .collect()
}

/// One slab writer per map file (`.nii`, or `.nii.gz` with --compress), in
/// `files` order.
fn slab_writers(
    a: &FitArgs,
    out: &Path,
    inp: &Inputs,
    files: &[MapFile],
) -> Result<Vec<SlabWriter>> {
    let [nx, ny, nz, _] = inp.dwi.dims;
    files
        .iter()
        .map(|f| {
            let path = out.join(format!("{}.{}", f.name, map_extension(a)));
            let kind = match f.name {
                "colorFA" => SlabType::Rgb24,
                "mask" => SlabType::U8,
                _ => SlabType::F32,
            };
            let dims = [nx, ny, nz, f.components];
            Ok(SlabWriter::create(&path, dims, kind, &map_options(inp, f))?)
        })
        .collect()
}

/// Writes the maps of one fitted slice into their files.
fn write_slice(
    files: &[MapFile],
    writers: &[SlabWriter],
    order: TensorOrder,
    d: &SliceDone<'_>,
) -> Result<()> {
    let wanted = |n: &str| files.iter().any(|f| f.name == n);
    let maps = TensorMaps::of_voxels(d.voxels, order, &wanted);
    let n = d.voxels.len();
    let mut bytes = Vec::with_capacity(4 * n);
    for (f, w) in files.iter().zip(writers) {
        match f.name {
            "colorFA" => w.write(0, d.first_voxel, maps.color_fa())?,
            "mask" => {
                bytes.clear();
                bytes.extend(d.mask.iter().map(|&m| m as u8));
                w.write(0, d.first_voxel, &bytes)?;
            }
            name => {
                for (c, plane) in maps.plane(name).chunks(n.max(1)).enumerate() {
                    w.write_f32(c, d.first_voxel, plane, &mut bytes)?;
                }
            }
        }
    }
    Ok(())
}

/// One NIfTI file of `dti fit`.
struct MapFile {
    name: &'static str,
    components: usize,
    intent_code: i16,
    description: String,
}

/// The map files, with the NIfTI intent and description each is written with.
fn map_files(order: TensorOrder, note: &str) -> Vec<MapFile> {
    let file = |name, components, intent_code, description| MapFile {
        name,
        components,
        intent_code,
        description,
    };
    let mut v: Vec<MapFile> = SCALAR_MAPS
        .iter()
        .map(|(name, what)| file(*name, 1, 0, format!("{what}; {note}")))
        .collect();
    for (k, name) in ["V1", "V2", "V3"].into_iter().enumerate() {
        // 1007: NIFTI_INTENT_VECTOR
        v.push(file(
            name,
            3,
            1007,
            format!("eigenvector {}; {note}", k + 1),
        ));
    }
    let labels = order.labels().join(" ");
    // 1005: NIFTI_INTENT_SYMMATRIX
    let tensor = format!("tensor {} order {labels}; mm^2/s", order.name());
    v.push(file("tensor", 6, 1005, tensor));
    v.push(file("colorFA", 1, 0, format!("RGB = 255 FA |V1|; {note}")));
    // 2001 is what the mask has always carried (NIfTI calls it TIME_SERIES);
    // kept so the files stay byte-identical.
    v.push(file("mask", 1, 2001, "mask used by the fit".into()));
    v
}

/// The header fields of a map file: the DWI's affine and codes, the file's
/// intent and description.
fn map_options(inp: &Inputs, f: &MapFile) -> WriteOptions {
    let h = &inp.dwi.header;
    WriteOptions {
        affine: inp.dwi.affine,
        qform_code: h.qform_code.max(1),
        sform_code: h.sform_code.max(1),
        description: f.description.clone(),
        scl_slope: 1.0,
        scl_inter: 0.0,
        intent_code: f.intent_code,
        intent_name: String::new(),
    }
}

/// The qa.json report (documented in `pennate_io::dti_fit_dir`).
fn qa_json(
    a: &FitArgs,
    inp: &Inputs,
    model: &TensorModel,
    summary: &FitSummary,
    t: &Timings,
) -> Value {
    let (counts, stats) = (&summary.counts, &summary.qa);
    let pct = |p: &Option<Vec<f64>>| {
        p.as_ref().map(|p| {
            QA_PERCENTILES
                .iter()
                .zip(p)
                .map(|(q, x)| (format!("p{q}"), json!(x)))
                .collect::<serde_json::Map<_, _>>()
        })
    };
    let mut qa = json!({
        "software": format!("pennate {}", env!("CARGO_PKG_VERSION")),
        "command": std::env::args().collect::<Vec<_>>().join(" "),
        "input": input_json(a, &inp.dwi),
        "gradient_table": table_json(inp, model),
        "fit": fit_json(a, inp, summary),
        "voxels": mask_json(inp),
        "counts": {
            "fitted": counts.fitted,
            "voxels_with_clamped_samples": counts.clamped_voxels,
            "clamped_samples": counts.clamped_samples,
            "voxels_raw_min_eigenvalue_lt_0": counts.raw_negative,
            "voxels_regularised": counts.regularised,
            "wls_fallback_to_ols": counts.wls_fallback,
            "fa_gt_0.3": stats.fa_above_threshold,
        },
        "fa_percentiles": pct(&stats.fa_percentiles),
        "md_percentiles_mm2_s": pct(&stats.md_percentiles),
        "residual_rms_median": stats.residual_median,
        "timings_s": {"read": t.read, "fit": t.fit, "write": t.write, "total": t.start.elapsed().as_secs_f64()},
        "threads": rayon::current_num_threads(),
    });
    if summary.method.is_nonlinear() {
        qa["nonlinear"] = nonlinear_json(a, summary, counts);
    }
    qa
}

/// The nonlinear fits' settings and counts.
fn nonlinear_json(a: &FitArgs, summary: &FitSummary, c: &FitCounts) -> Value {
    json!({
        "objective": "sum over volumes of (S - exp(X beta))^2 (RESTORE: Geman-McClure weights, then without outliers)",
        "start": "OLS",
        "restore_sigma": if summary.method == FitMethod::Restore {
            a.sigma.map_or(json!("per voxel: 1.4826 sqrt(N/(N-7)) MAD of the NLLS residuals"), |s| json!(s))
        } else {
            Value::Null
        },
        "not_converged": c.not_converged,
        "refitted_positive_definite": c.constrained,
        "restore_voxels_with_outliers": c.outlier_voxels,
        "restore_excluded_samples": c.outlier_samples,
        "step_tolerance": pennate_dti::nonlinear::STEP_TOL,
        "max_iterations": pennate_dti::nonlinear::MAX_ITERATIONS,
    })
}

fn input_json(a: &FitArgs, dwi: &StoredVolume) -> Value {
    let h = &dwi.header;
    json!({
        "dwi": dwi_source(a),
        "shape": dwi.dims,
        "stored_type": h.stored_type.name(),
        "scl_slope_applied": h.scl_slope,
        "scl_inter_applied": h.scl_inter,
        "voxel_size_mm": dwi.voxel_size,
        "qform_code": h.qform_code,
        "sform_code": h.sform_code,
        "affine_source": format!("{:?}", h.affine_source),
        "affine": affine_json(&dwi.affine),
        "det_affine": dwi.affine.fixed_view::<3, 3>(0, 0).determinant(),
    })
}

fn table_json(inp: &Inputs, model: &TensorModel) -> Value {
    let r = &inp.gtab.report;
    json!({
        "files": inp.grad.sources.iter().map(|p| p.display().to_string()).collect::<Vec<_>>(),
        "layout": r.layout,
        "convention": inp.gtab.convention.name(),
        "volumes": r.volumes,
        "b0_threshold": inp.gtab.b0_threshold,
        "b0_volumes": r.b0_volumes,
        "shells": r.shells.iter().map(|(b, c)| json!({"b": b, "volumes": c})).collect::<Vec<_>>(),
        "b_max": r.b_max,
        "dw_vector_norm_min": r.norm_min,
        "dw_vector_norm_max": r.norm_max,
        "nonfinite_b0_vectors_set_to_zero": r.nonfinite_b0_fixed,
        "renormalised_vectors": r.renormalised,
        "non_collinear_directions": r.distinct_directions,
        "design_condition_number": model.design().condition_number,
        "warnings": r.warnings,
    })
}

fn fit_json(a: &FitArgs, inp: &Inputs, summary: &FitSummary) -> Value {
    let (method, options, order) = fit_options(a);
    let frame = Frame::new(inp.dwi.affine, inp.gtab.convention);
    json!({
        "method": method.name(),
        "min_signal": a.min_signal,
        "eigen_rule": options.eigen_rule.name(),
        "min_diffusivity": summary.min_diffusivity,
        "tensor_order": order.name(),
        "tensor_labels": order.labels(),
        "vector_frame": format!("gradient table frame ({}); e1 sign: largest component positive in voxels.csv", inp.gtab.convention.name()),
        "world_frame_rule": frame.describe(),
    })
}

fn mask_json(inp: &Inputs) -> Value {
    let c = &inp.mask.counts;
    json!({
        "total": c.total,
        "mean_b0_gt_0": c.mean_b0_positive,
        "after_mask_image": c.after_image_mask,
        "after_s0_threshold": c.after_s0_threshold,
        "s0_threshold": inp.s0_rule.describe(),
        "s0_cutoff": c.s0_cutoff,
        "mask_grid_warning": inp.mask_grid_warning,
    })
}

// ---------------------------------------------------------------- fibres

/// `cube:R` or `radius:MM`.
fn parse_average(text: Option<&str>) -> Result<Option<Neighbourhood>> {
    let Some(s) = text else {
        return Ok(None);
    };
    let (kind, val) = s
        .split_once(':')
        .ok_or_else(|| anyhow!("--average '{s}': use cube:R or radius:MM"))?;
    match kind {
        "cube" => {
            Ok(Some(Neighbourhood::Cube(val.parse().map_err(|_| {
                anyhow!("--average cube:R needs an integer R")
            })?)))
        }
        "radius" => {
            let r: f64 = val
                .parse()
                .map_err(|_| anyhow!("--average radius:MM needs a number"))?;
            if r.is_nan() || r <= 0.0 {
                bail!("--average radius must be positive");
            }
            Ok(Some(Neighbourhood::Radius(r)))
        }
        _ => bail!("--average '{s}': use cube:R or radius:MM"),
    }
}

fn fibre_options(a: &FibreArgs, f: &FitDir, inputs: &mut Vec<PathBuf>) -> Result<FibreOptions> {
    let mask = match &a.mask {
        Some(p) => Some(read_mask(p, f.dims, inputs)?),
        None => None,
    };
    let average = parse_average(a.average.as_deref())?;
    if let Some(nb) = &average {
        nb.check(f.dims, Frame::new(f.affine, f.convention).voxel_size)?;
    }
    let orientation = match a.orient.as_deref() {
        None => Orientation::None,
        Some("auto") => Orientation::Dominant,
        Some(s) => Orientation::Axis(parse_vec3(s, "--orient")?),
    };
    Ok(FibreOptions {
        mask,
        s0_threshold: s0_rule(a.s0_threshold, a.s0_threshold_frac)?,
        fa_threshold: a.fa_threshold,
        average,
        orientation,
    })
}

/// `pennate dti fibres`.
pub fn fibres(a: FibreArgs) -> Result<()> {
    let f = read_fit_dir(&a.fit)?;
    let mut inputs = f.files.clone();
    let opts = fibre_options(&a, &f, &mut inputs)?;
    let frame = Frame::new(f.affine, f.convention);
    let maps = FibreMaps {
        dims: f.dims,
        e1: &f.e1,
        fa: &f.fa,
        md: &f.md,
        s0: &f.s0,
        fitted: &f.mask,
    };
    let s = fibre_samples(&maps, &frame, &opts);
    let c = s.counts;
    if s.points.is_empty() {
        bail!(
            "no voxel passes the filters (fitted {}, after mask {}, after S0 {}, after FA > {} {}); lower the thresholds",
            c.fitted,
            c.after_mask,
            c.after_s0,
            a.fa_threshold,
            c.after_fa
        );
    }
    let stem = a.out.to_string_lossy().to_string();
    let paths = ["csv", "exdata", "vtp"].map(|e| PathBuf::from(format!("{stem}.{e}")));
    guard_outputs(&inputs, &paths)?;
    // the three files replace an earlier run's together, or not at all
    let mut files = ResultSet::new();
    let staged = paths
        .iter()
        .map(|p| files.stage(p))
        .collect::<pennate_io::Result<Vec<_>>>()?;
    let set = s.to_sample_set(&opts);
    let note = format!("pennate dti fibres: {}", set.comments[0]);
    write_fibre_csv(&staged[0], &set)?;
    write_fibre_exdata(&staged[1], &set, &note)?;
    write_fibre_vtp(&staged[2], &set, &note)?;
    files.commit()?;
    eprintln!(
        "{} fibre samples (fitted {}, after mask {}, after S0 {}, after FA {})",
        s.points.len(),
        c.fitted,
        c.after_mask,
        c.after_s0,
        c.after_fa
    );
    print_written(&paths);
    Ok(())
}

// ---------------------------------------------------------------- track

fn track_options(a: &TrackArgs) -> Result<TrackOptions> {
    let o = TrackOptions {
        step_mm: a.step,
        fa_stop: a.fa_stop,
        fa_max: a.fa_max,
        max_angle_deg: a.max_angle,
        min_length_mm: a.min_length,
        max_length_mm: a.max_length,
    };
    o.check()?;
    Ok(o)
}

/// Seeds in continuous voxel indices: in --seed-mask (or the fit mask with
/// FA ≥ --fa-stop), per voxel or on a grid.
fn seeds(
    a: &TrackArgs,
    f: &FitDir,
    frame: &Frame,
    inputs: &mut Vec<PathBuf>,
) -> Result<Vec<[f64; 3]>> {
    let seed_mask = match &a.seed_mask {
        Some(p) => and(&read_mask(p, f.dims, inputs)?, &f.mask),
        None => f
            .mask
            .iter()
            .zip(&f.fa)
            .map(|(m, fa)| *m && *fa >= a.fa_stop)
            .collect(),
    };
    let seeds = match a.seed_grid {
        Some(s) if s > 0.0 => seeds_on_grid(&seed_mask, f.dims, frame.voxel_size, s),
        Some(_) => bail!("--seed-grid must be positive (mm)"),
        None => {
            pennate_dti::track::check_seed_count(&seed_mask, a.seeds_per_axis)?;
            seeds_in_mask(&seed_mask, f.dims, a.seeds_per_axis)
        }
    };
    if seeds.is_empty() {
        bail!(
            "no seed: the seed mask is empty (FA >= {} inside the fit mask)",
            a.fa_stop
        );
    }
    Ok(seeds)
}

fn track(a: TrackArgs) -> Result<()> {
    let mut f = read_fit_dir(&a.fit)?;
    let opts = track_options(&a)?;
    let planes = f.read_tensor()?;
    let frame = Frame::new(f.affine, f.convention);
    let field = TensorField::from_planes(&planes, f.tensor_order, f.dims, &frame, f.mask.clone())?;
    let mut inputs = f.files.clone();
    let seeds = seeds(&a, &f, &frame, &mut inputs)?;
    let locator = match &a.within_mesh {
        Some(p) => {
            inputs.push(p.clone());
            Some(mesh_locator(p)?)
        }
        None => None,
    };
    let t0 = Instant::now();
    let lines = match &locator {
        Some(loc) => {
            let inside = |v: [f64; 3]| loc.locate(frame.point_world(v)).is_some();
            field.track_within(&seeds, &opts, &inside)
        }
        None => field.track(&seeds, &opts),
    };
    let world: Vec<Vec<[f64; 3]>> = lines
        .iter()
        .map(|l| l.iter().map(|p| frame.point_world(*p)).collect())
        .collect();
    let p_vtp = a.out.with_extension("vtp");
    let paths = [a.out.clone(), p_vtp.clone()];
    guard_outputs(&inputs, &paths)?;
    // .tck and .vtp replace an earlier run's together, or not at all
    let mut files = ResultSet::new();
    let staged = files.stage(&a.out)?;
    let staged_vtp = files.stage(&a.out.with_extension("vtp"))?;
    write_tracks(&a, &staged, &staged_vtp, &world, seeds.len())?;
    files.commit()?;
    eprintln!(
        "{} streamlines from {} seeds in {:.2} s",
        world.len(),
        seeds.len(),
        t0.elapsed().as_secs_f64(),
    );
    print_written(&paths);
    Ok(())
}

/// Point location in the mesh of an EX file (its geometric field), for
/// `--within-mesh`.
fn mesh_locator(path: &Path) -> Result<pennate_mesh::ElementLocator> {
    let region = pennate_io::ex::read_files(&[path.to_path_buf()])?;
    let geometry = region.coordinates().with_context(|| {
        format!(
            "{}: --within-mesh needs a mesh with a coordinate field",
            path.display()
        )
    })?;
    if region.mesh.dimension() != 3 {
        bail!(
            "{}: --within-mesh needs a 3-D (volume) mesh; this one is {}-D",
            path.display(),
            region.mesh.dimension()
        );
    }
    Ok(pennate_mesh::ElementLocator::new(&region.mesh, geometry))
}

/// The streamlines (scanner mm) as .tck with the options in its header, and
/// as .vtp polylines.
fn write_tracks(
    a: &TrackArgs,
    tck: &Path,
    vtp: &Path,
    world: &[Vec<[f64; 3]>],
    seeds: usize,
) -> Result<()> {
    let mut props: Vec<(String, String)> = [
        (
            "pennate",
            format!("dti track {}", env!("CARGO_PKG_VERSION")),
        ),
        ("step_size", format!("{}", a.step)),
        ("fa_stop", format!("{}", a.fa_stop)),
        ("max_angle", format!("{}", a.max_angle)),
        ("min_dist", format!("{}", a.min_length)),
        ("max_dist", format!("{}", a.max_length)),
        ("seeds", format!("{seeds}")),
        ("frame", "scanner mm (image affine)".to_string()),
    ]
    .map(|(k, v)| (k.to_string(), v))
    .to_vec();
    // the new stops only when used, so that earlier headers stay as they were
    if a.fa_max < 1.0 {
        props.push(("fa_max".into(), format!("{}", a.fa_max)));
    }
    if let Some(m) = &a.within_mesh {
        props.push(("within_mesh".into(), m.display().to_string()));
    }
    pennate_io::tck::write_tck(
        tck,
        &pennate_io::tck::Tracks {
            streamlines: world.to_vec(),
            properties: props,
        },
    )?;
    let mut pd = pennate_io::vtk_poly::PolyData {
        comment: "pennate dti track: streamlines in scanner mm (image affine)".into(),
        ..Default::default()
    };
    for l in world {
        let start = pd.points.len();
        pd.points.extend_from_slice(l);
        pd.lines.push((start..pd.points.len()).collect());
    }
    pennate_io::vtk_poly::write_vtp_encoded(vtp, &pd, a.vtp_format.encoding())?;
    Ok(())
}

// ---------------------------------------------------------------- angle error

/// Gold directions in the gradient table's frame, per voxel.
fn gold_directions(a: &AngleArgs, f: &FitDir, inputs: &mut Vec<PathBuf>) -> Result<Vec<[f64; 3]>> {
    let n = f.dims.iter().product::<usize>();
    match (&a.gold, &a.direction) {
        (Some(p), None) => {
            let g = read_volume(p)?;
            if g.dims != [f.dims[0], f.dims[1], f.dims[2], 3] {
                bail!(
                    "{}: gold standard must be {:?} x 3 components, got {:?}",
                    p.display(),
                    f.dims,
                    g.dims
                );
            }
            inputs.push(p.clone());
            Ok(vectors(&g.data, n))
        }
        (None, Some(s)) => {
            let d = parse_vec3(s, "--direction")?;
            let t = match a.direction_frame {
                DirFrameArg::Table => d,
                DirFrameArg::World => Frame::new(f.affine, f.convention).vector_table(d),
            };
            Ok(vec![t; n])
        }
        _ => bail!("give --gold IMAGE or --direction x,y,z"),
    }
}

fn angle_error(a: AngleArgs) -> Result<()> {
    let f = read_fit_dir(&a.fit)?;
    let mut inputs = f.files.clone();
    let gold = gold_directions(&a, &f, &mut inputs)?;
    let mask = match &a.mask {
        Some(p) => and(&read_mask(p, f.dims, &mut inputs)?, &f.mask),
        None => f.mask.clone(),
    };
    let m = angle_map(&gold, &f.e1, |v| mask[v] && f.fa[v] > a.fa_threshold);
    let st = angle_stats(&m.angles)
        .ok_or_else(|| anyhow!("no voxel to evaluate (mask and FA > {})", a.fa_threshold))?;
    let p_map = a.out.join("angle_error.nii");
    let p_json = a.out.join("angle_error.json");
    let paths = [p_map.clone(), p_json.clone()];
    guard_outputs(&inputs, &paths)?;
    let mut files = ResultSet::in_folder(&a.out)?;
    let mut o = WriteOptions::new(f.affine);
    o.description = "angle error deg, acos(|vg.v|/(|vg||v|))".into();
    let [nx, ny, nz] = f.dims;
    let map = to_f32(&m.degrees);
    write_volume(
        &files.stage(&p_map)?,
        [nx, ny, nz, 1],
        Samples::F32(&map),
        &o,
    )?;
    let j = json!({
        "voxels": st.count, "mean_deg": st.mean, "median_deg": st.median, "p95_deg": st.p95, "max_deg": st.max,
        "fa_threshold": a.fa_threshold,
        "gold": a.gold.as_ref().map(|p| p.display().to_string()).or_else(|| a.direction.clone()),
        "definition": "theta = acos(|vg.v| / (|vg| |v|)), degrees, per voxel",
    });
    let text = serde_json::to_string_pretty(&j)? + "\n";
    files.write(&p_json, text.as_bytes())?;
    files.commit()?;
    println!(
        "angle error over {} voxels: mean {:.3} deg, median {:.3}, p95 {:.3}, max {:.3}",
        st.count, st.mean, st.median, st.p95, st.max
    );
    print_written(&paths);
    Ok(())
}

// ---------------------------------------------------------------- bench

/// A comma-separated list of integers.
fn parse_usizes(s: &str, what: &str) -> Result<Vec<usize>> {
    s.split(',')
        .map(|t| t.trim().parse())
        .collect::<std::result::Result<_, _>>()
        .map_err(|_| anyhow!("{what} must be a list of integers like 1,2 (got '{s}')"))
}

fn bench(a: BenchArgs) -> Result<()> {
    let shape = parse_usizes(&a.shape, "--shape")?;
    if shape.len() != 3 || shape.contains(&0) {
        bail!("--shape must be three positive integers nx,ny,nz");
    }
    let threads = parse_usizes(&a.threads, "--threads")?;
    let methods = a
        .methods
        .split(',')
        .map(|m| {
            FitMethod::from_name(m.trim()).ok_or_else(|| {
                anyhow!(
                    "--methods: unknown method '{}' (ols, wls, thesis, nlls, nlls-pd, restore)",
                    m.trim()
                )
            })
        })
        .collect::<Result<Vec<_>>>()?;
    let m = synthetic_muscle([shape[0], shape[1], shape[2]], 40.0, 1234);
    let gtab = GradientTable::new(
        &m.bvals,
        &m.bvecs,
        50.0,
        1e-3,
        VectorConvention::FslImage,
        "thesis table",
    )?;
    let nvox = shape.iter().product::<usize>();
    let dwi = DwiSamples {
        dims: m.dims,
        data: &m.data,
    };
    println!(
        "pennate dti bench: {}x{}x{} x {} volumes ({} voxels, all fitted), best of {}, {} cores available",
        shape[0],
        shape[1],
        shape[2],
        m.dims[3],
        nvox,
        a.repeats.max(1),
        std::thread::available_parallelism()
            .map(|n| n.get())
            .unwrap_or(1)
    );
    for &nt in &threads {
        bench_threads(&gtab, &dwi, nt, a.repeats.max(1), &methods)?;
    }
    Ok(())
}

/// Best-of-`repeats` fit time of every method on `nt` threads.
fn bench_threads(
    gtab: &GradientTable,
    dwi: &DwiSamples<'_>,
    nt: usize,
    repeats: usize,
    methods: &[FitMethod],
) -> Result<()> {
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(nt.max(1))
        .build()?;
    let nvox = dwi.dims[..3].iter().product::<usize>();
    let mask = vec![true; nvox];
    for &method in methods {
        let model = TensorModel::new(gtab.clone(), method)?;
        let mut best = f64::INFINITY;
        for _ in 0..repeats {
            let t = Instant::now();
            let fit = pool.install(|| model.fit(dwi, &mask))?;
            let fa = pool.install(|| fit.fa());
            best = best.min(t.elapsed().as_secs_f64());
            std::hint::black_box(fa);
        }
        println!(
            "threads {nt}  {:<6}  {:8.4} s  {:7.3} M voxels/s",
            method.name(),
            best,
            nvox as f64 / best / 1e6
        );
    }
    Ok(())
}

// ---------------------------------------------------------------- convert

fn convert(a: ConvertArgs) -> Result<()> {
    let series = match &a.series {
        Some(uid) => pennate_io::dicom::read_diffusion_series_uid(&a.dicom, uid)?,
        None => pennate_io::dicom::read_diffusion_series(&a.dicom)?,
    };
    if let Some(parent) = a.out.parent().filter(|p| !p.as_os_str().is_empty()) {
        std::fs::create_dir_all(parent)
            .with_context(|| format!("cannot create {}", parent.display()))?;
    }
    let o = pennate_io::dicom::write_nifti_fsl(&series, &a.out)?;
    let d = series.volume.dims;
    eprintln!(
        "series {} ({}): {}x{}x{} voxels x {} volumes from {} files",
        series.report.series_uid,
        series.report.series_description,
        d[0],
        d[1],
        d[2],
        d[3],
        series.report.files.len()
    );
    eprintln!(
        "wrote {}, {}, {}",
        o.nifti.display(),
        o.bval.display(),
        o.bvec.display()
    );
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::{FibreArgs, FitArgs};
    use crate::cmd::parse_args as parse;

    #[test]
    fn typed_stage_arguments_have_the_command_line_defaults() {
        let fit: FitArgs = parse(&[
            "t", "--dwi", "d", "--bval", "b", "--bvec", "v", "--out", "o",
        ]);
        assert_eq!(
            fit,
            FitArgs::new("d".into(), "b".into(), "v".into(), "o".into())
        );
        let fib: FibreArgs = parse(&["t", "--fit", "f", "--out", "o"]);
        assert_eq!(fib, FibreArgs::new("f".into(), "o".into()));
    }
}
