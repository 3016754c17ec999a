//! What solvers of one mesh share (issue 17): a calibration solves the same
//! mesh at every position and finite-difference column, with other loads and
//! other parameter values but the same element geometry (Gauss points,
//! Jacobians, fibre frames: [`Spaces`]), the same unknown numbering and
//! tangent pattern ([`Pattern`]) and so the same symbolic LDLᵀ analysis
//! ([`SymbolicStructure`]). [`Solver::setup`] hands these out once built;
//! [`Solver::with_setup`] builds a solver on them instead of anew, after
//! checking that its problem has the same mesh, reference geometry, fibres,
//! quadrature, incompressibility and constrained unknowns — a set-up of
//! anything else is refused with the difference named, never used.

use std::sync::Arc;

use pennate_mesh::{Field, Mesh};

use crate::assembly::{CONSTRAINED, Pattern};
use crate::bc::prescribed_dofs;
use crate::error::MechError;
use crate::fibres::FibreSource;
use crate::linear::SymbolicStructure;
use crate::problem::{Incompressibility, Problem};
use crate::solver::{Solver, constrained_unknowns};
use crate::space::Spaces;

/// The shared, read-only part of a discretised problem (cheap to clone: every
/// part is reference-counted).
#[derive(Clone)]
pub struct SolverSetup {
    key: Arc<SetupKey>,
    pub(crate) spaces: Arc<Spaces>,
    pub(crate) pattern: Arc<Pattern>,
    pub(crate) structure: SymbolicStructure,
}

/// What the shared parts were built from, compared in full (bit for bit)
/// before a set-up is reused.
pub(crate) struct SetupKey {
    pub mesh: Mesh,
    pub reference: Field,
    pub fibres: FibreSource,
    pub incompressibility: Incompressibility,
    pub quadrature: Option<usize>,
}

impl SolverSetup {
    /// Symbolic LDLᵀ analyses run for this set-up so far: 0 before the first
    /// solve, then 1 however many solvers share it.
    pub fn symbolic_analyses(&self) -> usize {
        self.structure.analyses()
    }

    /// Whether `self` and `other` are one set-up (the same shared parts).
    pub fn same(&self, other: &SolverSetup) -> bool {
        Arc::ptr_eq(&self.spaces, &other.spaces)
            && Arc::ptr_eq(&self.pattern, &other.pattern)
            && self.structure.same(&other.structure)
    }

    /// `Ok` when a solver of `problem` may share this set-up
    /// ([`Solver::with_setup`]); else the error names the first difference
    /// (mesh, reference geometry, fibres, incompressibility, quadrature,
    /// constrained unknowns) — or the problem's own error (a boundary
    /// condition naming no face, a free rigid motion).
    pub fn fits(&self, problem: &Problem) -> Result<(), MechError> {
        self.check_geometry(problem).map_err(|why| refused(&why))?;
        let prescribed = prescribed_dofs(&problem.mesh, &problem.reference, &problem.constraints)?;
        let constrained = constrained_unknowns(
            &problem.mesh,
            &problem.reference,
            &self.spaces,
            &prescribed,
            problem.pressure_datum,
        )?;
        if !leaves_out(&self.pattern, &constrained) {
            return Err(refused(
                "other constrained unknowns (a different boundary-condition layout needs its own \
                 set-up)",
            ));
        }
        Ok(())
    }

    /// `Err` naming the first difference when `problem` was not discretised
    /// into this set-up's geometry.
    fn check_geometry(&self, problem: &Problem) -> Result<(), String> {
        let k = &self.key;
        if !same_mesh(&k.mesh, &problem.mesh) {
            return Err("another mesh (its nodes or elements differ)".into());
        }
        if !same_field(&k.reference, &problem.reference) {
            return Err("another reference geometry (its values or interpolation differ)".into());
        }
        if !same_fibres(&k.fibres, &problem.fibres) {
            return Err("another fibre field".into());
        }
        if k.incompressibility != problem.incompressibility {
            return Err(format!(
                "another incompressibility ({:?}, the set-up's {:?})",
                problem.incompressibility, k.incompressibility
            ));
        }
        if k.quadrature != problem.quadrature {
            return Err(format!(
                "another quadrature order ({:?}, the set-up's {:?})",
                problem.quadrature, k.quadrature
            ));
        }
        Ok(())
    }
}

impl Solver {
    /// The parts of this solver that another solver of the same mesh,
    /// reference geometry, fibres, quadrature and constrained unknowns can
    /// share ([`Solver::with_setup`]). Refused when contact pairs are set
    /// (their couplings change the pattern).
    pub fn setup(&self) -> Result<SolverSetup, MechError> {
        if !self.contact.is_empty() {
            return Err(MechError::Setup(
                "a solver with contact pairs has its own pattern; its set-up is not shared".into(),
            ));
        }
        Ok(SolverSetup {
            key: Arc::new(SetupKey {
                mesh: self.mesh.clone(),
                reference: self.reference.clone(),
                fibres: self.fibres.clone(),
                incompressibility: self.spaces.incompressibility,
                quadrature: self.quadrature,
            }),
            spaces: self.spaces.clone(),
            pattern: self.pattern.clone(),
            structure: self.linear.structure(),
        })
    }

    /// As [`Solver::new`], but on `setup`'s element geometry, pattern and
    /// symbolic factorisation instead of building them: loads, prescribed
    /// values, the law and its parameters may differ; the mesh, reference
    /// geometry, fibres, quadrature, incompressibility and constrained
    /// unknowns must be the set-up's, or the call fails naming the
    /// difference. Results are bit for bit those of [`Solver::new`].
    pub fn with_setup(problem: Problem, setup: &SolverSetup) -> Result<Solver, MechError> {
        setup.fits(&problem)?;
        Solver::build(problem, Some(setup))
    }

    /// Symbolic LDLᵀ analyses run so far for this solver's pattern, counted
    /// over every solver that shares it (1 once the first has solved).
    pub fn symbolic_analyses(&self) -> usize {
        self.linear.structure().analyses()
    }
}

/// Whether the unknowns `pattern` leaves out are exactly `constrained`
/// (in any order, repeats allowed).
pub(crate) fn leaves_out(pattern: &Pattern, constrained: &[usize]) -> bool {
    let mut wanted = constrained.to_vec();
    wanted.sort_unstable();
    wanted.dedup();
    (0..pattern.n_total)
        .filter(|&u| pattern.free[u] == CONSTRAINED)
        .eq(wanted)
}

/// The error of a set-up that does not fit.
pub(crate) fn refused(why: &str) -> MechError {
    MechError::Setup(format!(
        "the shared solver set-up does not fit this problem: {why}; build this position's solver \
         with Solver::new (pennate does so for each mesh and boundary-condition layout)"
    ))
}

fn same_mesh(a: &Mesh, b: &Mesh) -> bool {
    a.dimension() == b.dimension()
        && a.node_count() == b.node_count()
        && a.elements() == b.elements()
}

/// Same values bit for bit, and the same interpolation on every element.
fn same_field(a: &Field, b: &Field) -> bool {
    let bits = |f: &Field| f.values().iter().map(|v| v.to_bits()).collect::<Vec<_>>();
    a.component_count() == b.component_count()
        && a.element_slots() == b.element_slots()
        && bits(a) == bits(b)
        && (0..a.element_slots()).all(|e| {
            a.element_def(e) == b.element_def(e)
                && (0..a.component_count()).all(|c| a.element_map(e, c) == b.element_map(e, c))
        })
}

/// Same fibre source: equal values, or the same function (by pointer: two
/// closures cannot be compared otherwise, so equal but separate ones are
/// refused, which costs a rebuild, never a wrong answer).
fn same_fibres(a: &FibreSource, b: &FibreSource) -> bool {
    let bits = |v: &[f64; 3]| v.map(f64::to_bits);
    match (a, b) {
        (FibreSource::Uniform { fibre, sheet }, FibreSource::Uniform { fibre: f, sheet: s }) => {
            bits(fibre) == bits(f) && bits(sheet) == bits(s)
        }
        (
            FibreSource::VectorField { field, sheet },
            FibreSource::VectorField { field: f, sheet: s },
        ) => bits(sheet) == bits(s) && same_field(field, f),
        (FibreSource::AngleField { field }, FibreSource::AngleField { field: f }) => {
            same_field(field, f)
        }
        (FibreSource::Function(f), FibreSource::Function(g)) => Arc::ptr_eq(f, g),
        (
            FibreSource::PerElement {
                sources,
                of_element,
            },
            FibreSource::PerElement {
                sources: s,
                of_element: o,
            },
        ) => {
            of_element == o
                && sources.len() == s.len()
                && sources.iter().zip(s).all(|(x, y)| same_fibres(x, y))
        }
        _ => false,
    }
}
