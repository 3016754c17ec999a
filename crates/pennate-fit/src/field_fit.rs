//! The general least-squares fit of a field's nodal parameters to values at known
//! element locations, with Sobolev smoothing — the machinery the surface, fibre
//! and (later) host-mesh fits share.
//!
//! ```text
//! J(U) = (1/W) Σ_d w_d |u(e_d, ξ_d) − t_d|²
//!      + (1/F) Σ_faces F_face(u or u − u₀) + (1/E) Σ_elements F_vol(u or u − u₀)
//! ```
//!
//! The smoothing matrices are built once per fit (they depend on the basis and the
//! weights, and — deformation form — on the initial element parameters p₀, which
//! are geometry and do not change when scale factors are re-normalised); each
//! solve adds the data Gram matrices `Σ_d w_d φ(ξ_d) φ(ξ_d)ᵀ` per element, in
//! parallel, and hands the element terms to [`NormalEquations`].

use pennate_mesh::basis::{Basis, BasisValues};
use pennate_mesh::faces::FaceRef;
use pennate_mesh::field::Field;
use pennate_mesh::mesh::Mesh;
use rayon::prelude::*;

use crate::error::FitError;
use crate::input::available_groups;
use crate::input::{FixedParameter, resolve_fixed};
use crate::smoothing::{
    FaceSmoothing, GroupWeights, SmoothingForm, TermMatrixCache, VolumeSmoothing,
};
use crate::system::{ElementTerm, NormalEquations, SolveStats};

/// Constant (iteration-independent) smoothing part of one element.
struct ElementSmoothing {
    element: usize,
    /// Absolute-form S (nf × nf) and deformation-form S.
    absolute: Vec<f64>,
    deformation: Vec<f64>,
    /// S_def p₀ per component.
    deformation_rhs: Vec<Vec<f64>>,
    /// p₀ per component.
    initial: Vec<Vec<f64>>,
}

/// The basis shared by every component of `field` on element `e`.
pub(crate) fn element_basis<'f>(
    mesh: &Mesh,
    field: &'f Field,
    e: usize,
) -> Result<&'f Basis, FitError> {
    let def = field
        .element_def(e)
        .ok_or_else(|| FitError::FieldUndefined {
            field: field.name.clone(),
            element: mesh.element(e).id,
        })?;
    let b = &def.templates[0].basis;
    if def.templates.iter().any(|t| t.basis != *b) {
        return Err(FitError::MixedBases {
            field: field.name.clone(),
            element: mesh.element(e).id,
        });
    }
    Ok(b)
}

/// Per-face weights: a face takes the weights of the first listed group that
/// holds it, else the global ones.
pub(crate) fn resolve_face_weights(
    mesh: &Mesh,
    faces: &[FaceRef],
    weights: &GroupWeights<FaceSmoothing>,
) -> Result<Vec<FaceSmoothing>, FitError> {
    weights.global.validate("face smoothing")?;
    let mut groups = Vec::new();
    for (g, w) in &weights.groups {
        w.validate(&format!("face smoothing of group `{g}`"))?;
        let grp = mesh.group(g).ok_or_else(|| FitError::UnknownGroup {
            name: g.clone(),
            available: available_groups(mesh),
        })?;
        groups.push((grp, *w));
    }
    Ok(faces
        .iter()
        .map(|f| {
            groups
                .iter()
                .find(|(g, _)| g.faces.contains(f))
                .map_or(weights.global, |(_, w)| *w)
        })
        .collect())
}

/// Per-element weights (None: no volume smoothing), for the elements where the
/// field is defined: the first listed group holding the element, else global.
pub(crate) fn resolve_volume_weights(
    mesh: &Mesh,
    field: &Field,
    weights: Option<&GroupWeights<VolumeSmoothing>>,
) -> Result<Vec<Option<VolumeSmoothing>>, FitError> {
    let mut out = vec![None; mesh.element_count()];
    let Some(weights) = weights else {
        return Ok(out);
    };
    weights.global.validate("volume smoothing")?;
    let mut groups = Vec::new();
    for (g, w) in &weights.groups {
        w.validate(&format!("volume smoothing of group `{g}`"))?;
        let grp = mesh.group(g).ok_or_else(|| FitError::UnknownGroup {
            name: g.clone(),
            available: available_groups(mesh),
        })?;
        groups.push((grp, *w));
    }
    for (e, slot) in out.iter_mut().enumerate() {
        if field.is_defined_on_element(e) {
            *slot = Some(
                groups
                    .iter()
                    .find(|(g, _)| g.elements.contains(&e))
                    .map_or(weights.global, |(_, w)| *w),
            );
        }
    }
    Ok(out)
}

/// Builds the per-element constant smoothing matrices for a field: face terms on
/// `faces` with per-face weights, volume terms on every element with per-element
/// weights. Shared by the surface and fibre fits.
pub(crate) struct SmoothingSetup<'a> {
    pub faces: &'a [FaceRef],
    pub face_weights: Vec<FaceSmoothing>,
    pub face_form: SmoothingForm,
    /// Per element (None: no volume smoothing there).
    pub volume_weights: Vec<Option<VolumeSmoothing>>,
    pub volume_form: SmoothingForm,
}

fn build_smoothing(
    mesh: &Mesh,
    field: &Field,
    setup: &SmoothingSetup,
) -> Result<Vec<ElementSmoothing>, FitError> {
    let ne = mesh.element_count();
    let mut cache = TermMatrixCache::default();
    let mut by_element: Vec<Option<ElementSmoothing>> = (0..ne).map(|_| None).collect();
    let n_faces = setup.faces.len().max(1) as f64;
    let n_elems = (0..ne)
        .filter(|&e| field.is_defined_on_element(e))
        .count()
        .max(1) as f64;
    for (f, w) in setup.faces.iter().zip(&setup.face_weights) {
        if w.is_zero() {
            continue;
        }
        let basis = element_basis(mesh, field, f.element)?.clone();
        let t = cache.face(&basis, f.face);
        let s = slot(&mut by_element, mesh, field, f.element)?;
        let target = match setup.face_form {
            SmoothingForm::Absolute => &mut s.absolute,
            SmoothingForm::Deformation => &mut s.deformation,
        };
        t.accumulate(&w.alphas(), 1.0 / n_faces, target);
    }
    for (e, w) in setup.volume_weights.iter().enumerate() {
        let Some(w) = w else { continue };
        if w.is_zero() || !field.is_defined_on_element(e) {
            continue;
        }
        let basis = element_basis(mesh, field, e)?.clone();
        let t = cache.volume(&basis);
        let s = slot(&mut by_element, mesh, field, e)?;
        let target = match setup.volume_form {
            SmoothingForm::Absolute => &mut s.absolute,
            SmoothingForm::Deformation => &mut s.deformation,
        };
        t.accumulate(&w.alphas(), 1.0 / n_elems, target);
    }
    let mut out: Vec<ElementSmoothing> = by_element.into_iter().flatten().collect();
    for s in &mut out {
        s.deformation_rhs = s
            .initial
            .iter()
            .map(|p0| matvec(&s.deformation, p0))
            .collect();
    }
    Ok(out)
}

fn slot<'s>(
    by_element: &'s mut [Option<ElementSmoothing>],
    mesh: &Mesh,
    field: &Field,
    e: usize,
) -> Result<&'s mut ElementSmoothing, FitError> {
    if by_element[e].is_none() {
        let basis = element_basis(mesh, field, e)?;
        let nf = basis.function_count();
        let initial = (0..field.component_count())
            .map(|c| field.element_map(e, c).unwrap().parameters(field.values()))
            .collect();
        by_element[e] = Some(ElementSmoothing {
            element: e,
            absolute: vec![0.0; nf * nf],
            deformation: vec![0.0; nf * nf],
            deformation_rhs: Vec::new(),
            initial,
        });
    }
    Ok(by_element[e].as_mut().unwrap())
}

fn matvec(m: &[f64], v: &[f64]) -> Vec<f64> {
    let n = v.len();
    (0..n)
        .map(|i| {
            m[i * n..(i + 1) * n]
                .iter()
                .zip(v)
                .map(|(a, b)| a * b)
                .sum()
        })
        .collect()
}

fn quad(m: &[f64], v: &[f64]) -> f64 {
    matvec(m, v).iter().zip(v).map(|(a, b)| a * b).sum()
}

/// A target value of a field (up to 3 components) at a known element location.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LocatedValue {
    /// Element index.
    pub element: usize,
    /// Location in the element.
    pub xi: [f64; 3],
    /// Data weight w_d ≥ 0 (normalised by Σ w inside the fit).
    pub weight: f64,
    /// Target per component (components beyond the field's are ignored).
    pub value: [f64; 3],
}

/// Shared least-squares machinery of a field fit: constant smoothing terms,
/// assembly of data Gram matrices, solve, smoothing energy.
pub(crate) struct FieldFitCore {
    smoothing: Vec<ElementSmoothing>,
    /// Index into `smoothing` by element.
    smoothing_of: Vec<Option<usize>>,
    pub fixed: Vec<bool>,
    pub solver: NormalEquations,
}

impl FieldFitCore {
    pub(crate) fn new(
        mesh: &Mesh,
        field: &Field,
        setup: &SmoothingSetup,
        fixed: Vec<bool>,
    ) -> Result<FieldFitCore, FitError> {
        let smoothing = build_smoothing(mesh, field, setup)?;
        let mut smoothing_of = vec![None; mesh.element_count()];
        for (i, s) in smoothing.iter().enumerate() {
            smoothing_of[s.element] = Some(i);
        }
        Ok(FieldFitCore {
            smoothing,
            smoothing_of,
            fixed,
            solver: NormalEquations::new(),
        })
    }

    /// Element terms: smoothing plus the data Gram matrices of `observations`
    /// (targets for the first `ncomp` components).
    pub(crate) fn terms(
        &self,
        mesh: &Mesh,
        field: &Field,
        observations: &[LocatedValue],
        ncomp: usize,
    ) -> Result<Vec<ElementTerm>, FitError> {
        self.terms_sliding(mesh, field, observations, ncomp, None)
    }

    /// [`Self::terms`] with an anisotropic data weight: with `sliding = (normals,
    /// s)`, an observation with a unit normal n contributes
    /// `w (u − t)ᵀ (s I + (1 − s) n nᵀ) (u − t)` — the residual's component along
    /// n at full weight, the tangential part at weight s (scaffoldfitter's
    /// "sliding factor") — instead of `w |u − t|²`; observations with no normal
    /// keep the isotropic weight. This couples the components (3-component
    /// fields only).
    pub(crate) fn terms_sliding(
        &self,
        mesh: &Mesh,
        field: &Field,
        observations: &[LocatedValue],
        ncomp: usize,
        sliding: Option<(&[Option<[f64; 3]>], f64)>,
    ) -> Result<Vec<ElementTerm>, FitError> {
        let ne = mesh.element_count();
        let mut by_element: Vec<Vec<usize>> = vec![Vec::new(); ne];
        for (i, o) in observations.iter().enumerate() {
            by_element[o.element].push(i);
        }
        let involved: Vec<usize> = (0..ne)
            .filter(|&e| !by_element[e].is_empty() || self.smoothing_of[e].is_some())
            .collect();
        let sliding = sliding.filter(|(_, s)| *s != 1.0);
        if sliding.is_some() && ncomp != 3 {
            return Err(FitError::Unsupported(
                "a 3-component field for a sliding data term".into(),
            ));
        }
        involved
            .par_iter()
            .map(|&e| {
                let basis = element_basis(mesh, field, e)?;
                let nf = basis.function_count();
                let mut t = ElementTerm::zeros(e, nf, ncomp);
                if let Some(si) = self.smoothing_of[e] {
                    let s = &self.smoothing[si];
                    for (m, (a, d)) in t
                        .matrix
                        .iter_mut()
                        .zip(s.absolute.iter().zip(&s.deformation))
                    {
                        *m = a + d;
                    }
                    for c in 0..ncomp {
                        t.rhs[c].copy_from_slice(&s.deformation_rhs[c]);
                    }
                }
                let mut bv = BasisValues::default();
                let mut nz: Vec<usize> = Vec::with_capacity(nf);
                let ldc = 3 * nf;
                for &i in &by_element[e] {
                    let o = &observations[i];
                    basis.evaluate_into(&o.xi, 0, &mut bv);
                    nz.clear();
                    nz.extend((0..nf).filter(|&f| bv.values[f] != 0.0));
                    let normal = sliding.and_then(|(n, s)| n[i].map(|n| (n, s)));
                    // isotropic part weight and the target W t
                    let (iso, target) = match normal {
                        None => (1.0, o.value),
                        Some((n, s)) => {
                            let nt = n[0] * o.value[0] + n[1] * o.value[1] + n[2] * o.value[2];
                            (
                                s,
                                std::array::from_fn(|c| s * o.value[c] + (1.0 - s) * n[c] * nt),
                            )
                        }
                    };
                    if normal.is_some() && t.coupling.is_empty() {
                        t.coupling = vec![0.0; ldc * ldc];
                    }
                    for &f in &nz {
                        let wf = o.weight * bv.values[f];
                        let row = &mut t.matrix[f * nf..(f + 1) * nf];
                        for &g in &nz {
                            row[g] += iso * wf * bv.values[g];
                        }
                        for c in 0..ncomp {
                            t.rhs[c][f] += wf * target[c];
                        }
                        if let Some((n, s)) = normal {
                            for c in 0..3 {
                                for c2 in 0..3 {
                                    let k = (1.0 - s) * n[c] * n[c2] * wf;
                                    let row = (c * nf + f) * ldc + c2 * nf;
                                    for &g in &nz {
                                        t.coupling[row + g] += k * bv.values[g];
                                    }
                                }
                            }
                        }
                    }
                }
                Ok(t)
            })
            .collect()
    }

    pub(crate) fn solve(
        &mut self,
        mesh: &Mesh,
        field: &mut Field,
        terms: &[ElementTerm],
        ncomp: usize,
    ) -> Result<SolveStats, FitError> {
        let comps: Vec<usize> = (0..ncomp).collect();
        self.solver.solve(mesh, field, &comps, terms, &self.fixed)
    }

    /// Smoothing part of J for the field's current parameters.
    pub(crate) fn smoothing_energy(&self, field: &Field, ncomp: usize) -> f64 {
        self.smoothing
            .par_iter()
            .map(|s| {
                let mut e = 0.0;
                for c in 0..ncomp {
                    let p = field
                        .element_map(s.element, c)
                        .map(|m| m.parameters(field.values()))
                        .unwrap_or_default();
                    e += quad(&s.absolute, &p);
                    let dp: Vec<f64> = p.iter().zip(&s.initial[c]).map(|(a, b)| a - b).collect();
                    e += quad(&s.deformation, &dp);
                }
                e
            })
            .collect::<Vec<f64>>()
            // summed in block order: rayon's parallel sum groups the terms
            // differently from run to run, and the report's smoothing term
            // changed its last digit between identical runs (issue 16 §5)
            .iter()
            .sum()
    }
}

/// Smoothing and fixed parameters of a [`fit_field`].
#[derive(Clone, Debug, PartialEq)]
pub struct FieldFitOptions {
    /// Faces carrying face smoothing (none by default).
    pub faces: Vec<FaceRef>,
    /// Face smoothing weights (dimensionless).
    pub face_smoothing: GroupWeights<FaceSmoothing>,
    /// Whether face smoothing penalises the field or its change.
    pub face_form: SmoothingForm,
    /// Volume smoothing weights (dimensionless), `None` for none.
    pub volume_smoothing: Option<GroupWeights<VolumeSmoothing>>,
    /// Whether volume smoothing penalises the field or its change.
    pub volume_form: SmoothingForm,
    /// Parameters kept at their current values.
    pub fixed: Vec<FixedParameter>,
}

impl Default for FieldFitOptions {
    /// No smoothing, nothing fixed.
    fn default() -> Self {
        FieldFitOptions {
            faces: Vec::new(),
            face_smoothing: GroupWeights::global(FaceSmoothing::NONE),
            face_form: SmoothingForm::Absolute,
            volume_smoothing: None,
            volume_form: SmoothingForm::Absolute,
            fixed: Vec::new(),
        }
    }
}

/// The fitted field with the solve's figures.
#[derive(Clone, Debug)]
pub struct FieldFitResult {
    /// The fitted field (the input's templates, new parameters).
    pub field: Field,
    /// Figures of the linear solve.
    pub stats: SolveStats,
    /// (1/W) Σ w_d |u(ξ_d) − t_d|² after the fit.
    pub data_term: f64,
    /// The smoothing part of J after the fit.
    pub smoothing_term: f64,
}

/// Fits the nodal parameters of `field` to values at known element locations
/// (one linear least-squares solve; no projection). Parameters no datum or
/// smoothing term touches keep their values.
pub fn fit_field(
    mesh: &Mesh,
    field: &Field,
    data: &[LocatedValue],
    options: &FieldFitOptions,
) -> Result<FieldFitResult, FitError> {
    let ncomp = field.component_count();
    if ncomp == 0 || ncomp > 3 {
        return Err(FitError::Unsupported(format!(
            "a field of 1 to 3 components; `{}` has {ncomp}",
            field.name
        )));
    }
    if data.is_empty() {
        return Err(FitError::NoPoints);
    }
    for (index, d) in data.iter().enumerate() {
        if d.element >= mesh.element_count() || !field.is_defined_on_element(d.element) {
            return Err(FitError::Unsupported(format!(
                "data located in elements of the field; datum {index} names element index {}",
                d.element
            )));
        }
        if d.xi.iter().chain(&d.value[..ncomp]).any(|v| !v.is_finite()) {
            return Err(FitError::NonFinitePoint {
                index,
                point: d.value,
            });
        }
        if !(d.weight.is_finite() && d.weight >= 0.0) {
            return Err(FitError::BadWeight {
                index,
                value: d.weight,
            });
        }
    }
    let wsum: f64 = data.iter().map(|d| d.weight).sum();
    if !(wsum > 0.0) {
        return Err(FitError::ZeroWeights);
    }
    let normalised: Vec<LocatedValue> = data
        .iter()
        .map(|d| LocatedValue {
            weight: d.weight / wsum,
            ..*d
        })
        .collect();
    let setup = SmoothingSetup {
        faces: &options.faces,
        face_weights: resolve_face_weights(mesh, &options.faces, &options.face_smoothing)?,
        face_form: options.face_form,
        volume_weights: resolve_volume_weights(mesh, field, options.volume_smoothing.as_ref())?,
        volume_form: options.volume_form,
    };
    let fixed = resolve_fixed(mesh, field, &options.fixed)?;
    let mut core = FieldFitCore::new(mesh, field, &setup, fixed)?;
    let terms = core.terms(mesh, field, &normalised, ncomp)?;
    let mut out = field.clone();
    let stats = core.solve(mesh, &mut out, &terms, ncomp)?;
    let data_term = normalised
        .par_iter()
        .map(|d| {
            let v = out.evaluate(d.element, &d.xi, 0).map_or(0.0, |ev| {
                (0..ncomp).map(|c| (ev.value[c] - d.value[c]).powi(2)).sum()
            });
            d.weight * v
        })
        .sum();
    let smoothing_term = core.smoothing_energy(&out, ncomp);
    Ok(FieldFitResult {
        field: out,
        stats,
        data_term,
        smoothing_term,
    })
}
