//! Geometry fitting to surface data points (thesis ch. 2; CMISS `fit geometry`).
//!
//! Each outer iteration:
//!
//! 1. project every data point z_d orthogonally onto the closest selected face,
//!    giving (element, ξ_d);
//! 2. with the ξ_d fixed, find the nodal parameters U minimising
//!
//!    ```text
//!    J(U) = (1/W) Σ_d w_d |u(ξ_d) − z_d|²                       (data, W = Σ w_d)
//!         + (1/F) Σ_faces  F_face(u or u − u₀; α1..α5)            (face Sobolev)
//!         + (1/E) Σ_elems  F_vol(u or u − u₀; α1..α10)            (volume Sobolev)
//!    ```
//!
//!    (F faces fitted, E elements with the geometry; see [`crate::smoothing`]) —
//!    a linear least-squares problem solved through sparse normal equations
//!    ([`crate::system`]);
//! 3. refuse the result if any element's Jacobian determinant changed sign
//!    (naming the element);
//! 4. optionally re-normalise arc-length scale factors (CMISS `update
//!    scale_factor`);
//! 5. re-project and report RMS and maximum distance; stop after
//!    `max_iterations`, when the RMS improves by less than `min_improvement`
//!    (relative), or when it increases (that iterate is discarded).
//!
//! With the point-to-point data term (`sliding = 1`) steps 1–2 never increase J
//! (the projection minimises each data distance for the current U, the solve
//! minimises J for the current ξ), so without scale-factor re-normalisation J is
//! non-increasing; the RMS is checked, not assumed.
//!
//! That alternation converges slowly where the surface has to slide along itself
//! under the points (a bowed or stretched shape: every iteration the points keep
//! their old ξ, which pins the surface tangentially). The *sliding* data term
//! (scaffoldfitter's sliding factor s; Gauss–Newton on the point-to-surface
//! distance for s → 0) weighs each residual r_d = u(ξ_d) − z_d as
//!
//! ```text
//! w_d r_dᵀ (s I + (1 − s) n_d n_dᵀ) r_d       (n_d the unit surface normal at ξ_d)
//! ```
//!
//! At the current projection r_d ∥ n_d, so both terms have the same value and
//! gradient there and the same fixed points; with s < 1 the solve lets the
//! surface slide tangentially under the points and the loop needs several times
//! fewer iterations (`tests/surface.rs::sliding_converges_faster_to_the_same_fit`).
//! The normal couples the x, y, z components, so they are solved as one system.
//!
//! Only parameters that some term touches are unknowns: with face smoothing only,
//! interior nodes and normal derivatives stay where they are; adding volume
//! smoothing in deformation form (the default) lets the interior follow the
//! surface smoothly.

use std::time::Instant;

use pennate_mesh::faces::FaceRef;
use pennate_mesh::field::Field;
use pennate_mesh::geometry::bounding_box;
use pennate_mesh::locate::{FaceProjector, Projection};
use pennate_mesh::mesh::Mesh;
use pennate_mesh::poly::ElementPoly;
use pennate_mesh::scale::{ScaleFactorMode, normalise_scale_factors};
use rayon::prelude::*;

use crate::distance::{DistanceStats, project_points};
use crate::error::FitError;
use crate::field_fit::{
    FieldFitCore, LocatedValue, SmoothingSetup, resolve_face_weights, resolve_volume_weights,
};
use crate::input::{FaceSelection, FixedParameter, check_points, resolve_fixed};
use crate::jacobian::{JacobianGuard, mesh_volume_fast};
use crate::smoothing::{FaceSmoothing, GroupWeights, SmoothingForm, VolumeSmoothing};

/// Options of a surface fit. `Default` gives the documented defaults.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceFitOptions {
    /// Outer iterations (projection + solve) at most. Default 8.
    pub max_iterations: usize,
    /// Stop when the RMS improves by less than this fraction. Default 1e-3.
    pub min_improvement: f64,
    /// Face Sobolev weights on the fitted faces (global, or per face group).
    /// Default α1 = α2 = 1e-4, α3 = α4 = 1e-3, α5 = 1e-3 (see `docs/notes/fit.md`).
    pub face_smoothing: GroupWeights<FaceSmoothing>,
    /// Default [`SmoothingForm::Deformation`]. (CMISS used the absolute form; at
    /// the default weights it shrinks the surface and, measured on the collapsed
    /// tips of an ellipsoid mesh, inverted the tip elements — see the notes.)
    pub face_form: SmoothingForm,
    /// Volume Sobolev weights (global, or per element group); `None` for none.
    /// Default: all ten weights 1e-3.
    pub volume_smoothing: Option<GroupWeights<VolumeSmoothing>>,
    /// Default [`SmoothingForm::Deformation`]: the interior follows the surface.
    pub volume_form: SmoothingForm,
    /// Re-normalise Hermite scale factors after each solve (`None`: keep them).
    /// Default `None`.
    pub scale_factors: Option<ScaleFactorMode>,
    /// Parameters held at their initial values.
    pub fixed: Vec<FixedParameter>,
    /// Points farther than this (mm) from the initial faces are an error. `None`:
    /// the diagonal of the geometry's bounding box.
    pub max_distance: Option<f64>,
    /// Weight of the tangential part of each point's residual relative to its
    /// normal part in the solve (scaffoldfitter's "sliding factor"), in [0, 1]:
    /// 1 is the classic point-to-point term `|u(ξ_d) − z_d|²`; below 1 the
    /// surface may slide along itself under the points, so the projection loop
    /// converges in fewer iterations to the same fitted surface (the converged
    /// residuals are normal to the surface either way). Below 1 the components
    /// are solved as one coupled system (about twice the time per iteration), and
    /// J is no longer guaranteed to decrease every iteration (an iterate that
    /// raises the RMS is discarded as always). Default 0.1 (scaffoldfitter's
    /// default; measured in `docs/notes/fit.md`).
    pub sliding: f64,
}

impl Default for SurfaceFitOptions {
    fn default() -> Self {
        SurfaceFitOptions {
            max_iterations: 8,
            min_improvement: 1e-3,
            face_smoothing: GroupWeights::global(FaceSmoothing {
                arc_length: [1e-4; 2],
                curvature: [1e-3; 2],
                area: 1e-3,
            }),
            face_form: SmoothingForm::Deformation,
            volume_smoothing: Some(GroupWeights::global(VolumeSmoothing::uniform(
                1e-3, 1e-3, 1e-3, 1e-3,
            ))),
            volume_form: SmoothingForm::Deformation,
            scale_factors: None,
            fixed: Vec::new(),
            max_distance: None,
            sliding: 0.1,
        }
    }
}

impl SurfaceFitOptions {
    /// No smoothing at all (exact fits of well-sampled representable surfaces).
    pub fn unsmoothed() -> Self {
        SurfaceFitOptions {
            face_smoothing: GroupWeights::global(FaceSmoothing::NONE),
            volume_smoothing: None,
            ..Default::default()
        }
    }
}

/// Figures of one outer iteration (after its solve and re-projection).
#[derive(Clone, Debug, PartialEq)]
pub struct IterationStats {
    /// 1-based.
    pub iteration: usize,
    /// Point-to-surface distances after this iteration (mm).
    pub rms: f64,
    /// Mean distance (mm).
    pub mean: f64,
    /// Largest distance (mm).
    pub max: f64,
    /// (1/W) Σ w_d d_d² with the re-projected distances (mm²).
    pub data_term: f64,
    /// The smoothing part of J (mm²).
    pub smoothing_term: f64,
    /// data_term + smoothing_term.
    pub objective: f64,
    /// Parameters solved for.
    pub free_parameters: usize,
    /// The sparse factorisation's symbolic analysis was reused.
    pub symbolic_reused: bool,
    /// Arc-length scale-factor updates after the solve.
    pub scale_factor_iterations: usize,
    /// false: RMS increased, the iterate was discarded and the fit stopped.
    pub accepted: bool,
    /// Wall time of the iteration, s.
    pub seconds: f64,
}

/// Why the iterations ended.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// The iteration limit was reached.
    MaxIterations,
    /// RMS improved by less than `min_improvement`.
    Converged,
    /// RMS increased; the last iterate was discarded.
    RmsIncreased,
}

/// What a surface fit did, iteration by iteration (distances in mm).
#[derive(Clone, Debug, PartialEq)]
pub struct FitReport {
    /// Data points.
    pub points: usize,
    /// Faces fitted to.
    pub faces: usize,
    /// Distances to the initial mesh.
    pub initial: DistanceStats,
    /// One entry per outer iteration.
    pub iterations: Vec<IterationStats>,
    /// Distances to the returned mesh.
    pub final_stats: DistanceStats,
    /// mm³ (4×4×4 Gauss points per element).
    pub initial_volume: f64,
    /// Volume of the returned mesh, mm³.
    pub final_volume: f64,
    /// Why the iterations ended.
    pub stop: StopReason,
    /// Wall time of the whole fit (s).
    pub seconds: f64,
}

/// The fitted geometry with its report and the final projections.
#[derive(Clone, Debug)]
pub struct SurfaceFitResult {
    /// The fitted geometric field (same templates; scale factors re-normalised if
    /// asked).
    pub geometry: Field,
    /// What the fit did.
    pub report: FitReport,
    /// The faces fitted (what [`Projection::face`] indexes).
    pub faces: Vec<FaceRef>,
    /// Final projection of every point onto the fitted surface.
    pub projections: Vec<Projection>,
}

/// Fewest data points a surface fit accepts: four points not in one plane are
/// the least that locate a patch of surface in 3-D; fewer leave the shape to
/// the smoothing alone while the report says "converged" at RMS 0.
pub const MIN_SURFACE_POINTS: usize = 4;

/// A prepared geometry fit: mesh, initial geometry, faces and options.
pub struct SurfaceFit<'a> {
    mesh: &'a Mesh,
    geometry: &'a Field,
    faces: Vec<FaceRef>,
    options: SurfaceFitOptions,
    face_weights: Vec<FaceSmoothing>,
    volume_weights: Vec<Option<VolumeSmoothing>>,
    fixed: Vec<bool>,
}

impl<'a> SurfaceFit<'a> {
    /// Checks the mesh, faces and options.
    pub fn new(
        mesh: &'a Mesh,
        geometry: &'a Field,
        faces: &FaceSelection,
        options: SurfaceFitOptions,
    ) -> Result<SurfaceFit<'a>, FitError> {
        let faces = faces.resolve(mesh, geometry)?;
        if options.max_iterations == 0 {
            return Err(FitError::BadOption {
                name: "max_iterations",
                value: "0".into(),
                reason: "at least one iteration is needed",
            });
        }
        if !(options.min_improvement >= 0.0) {
            return Err(FitError::BadOption {
                name: "min_improvement",
                value: options.min_improvement.to_string(),
                reason: "must be ≥ 0",
            });
        }
        if let Some(d) = options.max_distance
            && !(d > 0.0)
        {
            return Err(FitError::BadOption {
                name: "max_distance",
                value: d.to_string(),
                reason: "must be > 0 mm",
            });
        }
        if !(0.0..=1.0).contains(&options.sliding) {
            return Err(FitError::BadOption {
                name: "sliding",
                value: options.sliding.to_string(),
                reason: "must be in [0, 1] (1: point-to-point; 0: normal distance only)",
            });
        }
        let bad = pennate_mesh::geometry::nonpositive_jacobians(mesh, geometry, 3);
        if let Some(&(e, det)) = bad.first() {
            return Err(FitError::InvertedStart {
                element: mesh.element(e).id,
                det,
                count: bad.len(),
            });
        }
        let face_weights = resolve_face_weights(mesh, &faces, &options.face_smoothing)?;
        let volume_weights =
            resolve_volume_weights(mesh, geometry, options.volume_smoothing.as_ref())?;
        let fixed = resolve_fixed(mesh, geometry, &options.fixed)?;
        Ok(SurfaceFit {
            mesh,
            geometry,
            faces,
            options,
            face_weights,
            volume_weights,
            fixed,
        })
    }

    /// The faces fitted to.
    pub fn faces(&self) -> &[FaceRef] {
        &self.faces
    }

    /// Fits the geometry to `points` (mm) with optional per-point weights.
    pub fn fit(
        &self,
        points: &[[f64; 3]],
        weights: Option<&[f64]>,
    ) -> Result<SurfaceFitResult, FitError> {
        let t0 = Instant::now();
        let w = check_points(points, weights)?;
        if points.len() < MIN_SURFACE_POINTS {
            return Err(FitError::TooFewPoints {
                points: points.len(),
                needed: MIN_SURFACE_POINTS,
            });
        }
        let wsum: f64 = w.iter().sum();
        let wn: Vec<f64> = w.iter().map(|v| v / wsum).collect();
        let mesh = self.mesh;
        let mut geom = self.geometry.clone();
        let setup = SmoothingSetup {
            faces: &self.faces,
            face_weights: self.face_weights.clone(),
            face_form: self.options.face_form,
            volume_weights: self.volume_weights.clone(),
            volume_form: self.options.volume_form,
        };
        let mut core = FieldFitCore::new(mesh, &geom, &setup, self.fixed.clone())?;
        let guard = JacobianGuard::new(mesh, &geom);
        let initial_volume = mesh_volume_fast(mesh, &geom);

        let mut projections = project_points(&FaceProjector::new(&geom, &self.faces), points);
        let limit = self.options.max_distance.unwrap_or_else(|| {
            let (lo, hi) = bounding_box(mesh, &geom);
            (0..3).map(|i| (hi[i] - lo[i]).powi(2)).sum::<f64>().sqrt()
        });
        let far: Vec<usize> = (0..points.len())
            .filter(|&i| projections[i].distance > limit)
            .collect();
        if let Some(&index) = far.first() {
            return Err(FitError::PointTooFar {
                index,
                point: points[index],
                distance: projections[index].distance,
                limit,
                count: far.len(),
            });
        }
        let distances = |p: &[Projection]| -> Vec<f64> { p.iter().map(|q| q.distance).collect() };
        let initial = DistanceStats::from_distances(&distances(&projections));
        let rounding = 1e-12 * limit.max(1e-300);
        let mut best = initial;
        let mut iterations = Vec::new();
        let mut stop = StopReason::MaxIterations;
        for it in 1..=self.options.max_iterations {
            let ti = Instant::now();
            let obs: Vec<LocatedValue> = projections
                .iter()
                .zip(points)
                .zip(&wn)
                .map(|((p, z), w)| LocatedValue {
                    element: self.faces[p.face].element,
                    xi: p.xi,
                    weight: *w,
                    value: *z,
                })
                .collect();
            let terms = if self.options.sliding < 1.0 {
                let normals = face_normals(&geom, &self.faces, &projections, points);
                core.terms_sliding(mesh, &geom, &obs, 3, Some((&normals, self.options.sliding)))?
            } else {
                core.terms(mesh, &geom, &obs, 3)?
            };
            let t_terms = ti.elapsed().as_secs_f64();
            let mut next = geom.clone();
            let solve = core.solve(mesh, &mut next, &terms, 3)?;
            let t_solve = ti.elapsed().as_secs_f64();
            guard.check(mesh, &next, it)?;
            let t_check = ti.elapsed().as_secs_f64();
            let mut sf_its = 0;
            if let Some(mode) = self.options.scale_factors {
                sf_its = normalise_scale_factors(mesh, &mut next, mode, 20)?.iterations;
            }
            let t_sf = ti.elapsed().as_secs_f64();
            let new_proj = reproject(&next, &self.faces, points, &projections);
            tracing::debug!(
                "surface fit iteration {it}: terms {:.1} ms, solve {:.1} ms, jacobian {:.1} ms, scale factors {:.1} ms, projection {:.1} ms",
                1e3 * t_terms,
                1e3 * (t_solve - t_terms),
                1e3 * (t_check - t_solve),
                1e3 * (t_sf - t_check),
                1e3 * (ti.elapsed().as_secs_f64() - t_sf)
            );
            let d = distances(&new_proj);
            let stats = DistanceStats::from_distances(&d);
            let data_term: f64 = d.iter().zip(&wn).map(|(d, w)| w * d * d).sum();
            let smoothing_term = core.smoothing_energy(&next, 3);
            // an increase below rounding level (an exact fit) is no increase
            let accepted = it == 1 || stats.rms <= best.rms * (1.0 + 1e-9) + rounding;
            iterations.push(IterationStats {
                iteration: it,
                rms: stats.rms,
                mean: stats.mean,
                max: stats.max,
                data_term,
                smoothing_term,
                objective: data_term + smoothing_term,
                free_parameters: solve.free,
                symbolic_reused: solve.symbolic_reused,
                scale_factor_iterations: sf_its,
                accepted,
                seconds: ti.elapsed().as_secs_f64(),
            });
            if !accepted {
                stop = StopReason::RmsIncreased;
                break;
            }
            let improvement = (best.rms - stats.rms) / best.rms.max(1e-300);
            geom = next;
            projections = new_proj;
            let first = it == 1;
            best = stats;
            if !first && improvement < self.options.min_improvement {
                stop = StopReason::Converged;
                break;
            }
        }
        let final_volume = mesh_volume_fast(mesh, &geom);
        Ok(SurfaceFitResult {
            geometry: geom,
            report: FitReport {
                points: points.len(),
                faces: self.faces.len(),
                initial,
                iterations,
                final_stats: best,
                initial_volume,
                final_volume,
                stop,
                seconds: t0.elapsed().as_secs_f64(),
            },
            faces: self.faces.clone(),
            projections,
        })
    }
}

/// Projects the points onto the faces of `geometry`; where a point's previous
/// location (element, ξ) is now closer than the projection found (the projection is
/// a local search from sampled starts), it is kept, so re-projection never
/// increases a point's distance and the objective J never increases.
fn reproject(
    geometry: &Field,
    faces: &[FaceRef],
    points: &[[f64; 3]],
    previous: &[Projection],
) -> Vec<Projection> {
    let mut polys: Vec<Option<ElementPoly>> = Vec::new();
    let mut poly_of = std::collections::HashMap::new();
    for f in faces {
        poly_of.entry(f.element).or_insert_with(|| {
            polys.push(ElementPoly::new(geometry, f.element));
            polys.len() - 1
        });
    }
    let projector = FaceProjector::new(geometry, faces);
    points
        .par_iter()
        .zip(previous)
        .map(|(p, old)| {
            let new = projector.project(p).expect("at least one face");
            let Some(poly) = &polys[poly_of[&faces[old.face].element]] else {
                return new;
            };
            let x = poly.eval::<3>(old.xi, 0).value;
            let d = ((x[0] - p[0]).powi(2) + (x[1] - p[1]).powi(2) + (x[2] - p[2]).powi(2)).sqrt();
            if d < new.distance {
                Projection {
                    point: x,
                    distance: d,
                    ..*old
                }
            } else {
                new
            }
        })
        .collect()
}

/// Unit surface normal at each projection (the cross product of the face's two
/// tangents ∂x/∂s × ∂x/∂t), or — where the face is degenerate there (a collapsed
/// edge or tip) — the direction from the surface point to the data point; `None`
/// where neither is defined (the point lies on a degenerate spot), so that point
/// keeps the isotropic weight.
fn face_normals(
    geometry: &Field,
    faces: &[FaceRef],
    projections: &[Projection],
    points: &[[f64; 3]],
) -> Vec<Option<[f64; 3]>> {
    let mut poly_of = std::collections::HashMap::new();
    let mut polys: Vec<Option<ElementPoly>> = Vec::new();
    for f in faces {
        poly_of.entry(f.element).or_insert_with(|| {
            polys.push(ElementPoly::new(geometry, f.element));
            polys.len() - 1
        });
    }
    projections
        .par_iter()
        .zip(points)
        .map(|(p, z)| {
            let f = faces[p.face];
            let poly = polys[poly_of[&f.element]].as_ref()?;
            let ev = poly.eval::<3>(p.xi, 1);
            let axes = f.free_axes(3);
            let t1 = [ev.d1[0][axes[0]], ev.d1[1][axes[0]], ev.d1[2][axes[0]]];
            let t2 = [ev.d1[0][axes[1]], ev.d1[1][axes[1]], ev.d1[2][axes[1]]];
            let n = pennate_math::vec3::cross(t1, t2);
            let (ln, l1, l2) = (
                pennate_math::vec3::norm(n),
                pennate_math::vec3::norm(t1),
                pennate_math::vec3::norm(t2),
            );
            if ln > 1e-6 * l1 * l2 {
                return Some(n.map(|v| v / ln));
            }
            let r = [z[0] - ev.value[0], z[1] - ev.value[1], z[2] - ev.value[2]];
            let lr = pennate_math::vec3::norm(r);
            (lr > 1e-9 * (l1 + l2)).then(|| r.map(|v| v / lr))
        })
        .collect()
}

/// Fits with default options to the selected faces (convenience).
pub fn fit_surface(
    mesh: &Mesh,
    geometry: &Field,
    faces: &FaceSelection,
    points: &[[f64; 3]],
    weights: Option<&[f64]>,
    options: SurfaceFitOptions,
) -> Result<SurfaceFitResult, FitError> {
    SurfaceFit::new(mesh, geometry, faces, options)?.fit(points, weights)
}
