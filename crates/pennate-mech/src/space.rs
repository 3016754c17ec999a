//! Function spaces: the displacement space (the reference geometry's own
//! interpolation, so x = X + u is isoparametric) and the pressure space, plus the
//! reference-configuration data every Gauss point needs.

use std::sync::Arc;

use nalgebra::{Matrix3, Vector3};
use pennate_mesh::{
    Basis, Basis1D, ElementFieldDef, ElementFieldTemplate, Field, FieldKind, Mesh,
    NodeFieldTemplate, Quadrature, ValueLabel, field::CoordinateSystem,
};
use rayon::prelude::*;

use crate::error::MechError;
use crate::fibres::{FibreSource, frame_from_angles, orthonormal_frame};
use crate::problem::Incompressibility;

/// Reference data at one Gauss point.
#[derive(Clone, Debug)]
pub struct GaussPoint {
    /// Element coordinates.
    pub xi: [f64; 3],
    /// Quadrature weight × det(∂X/∂ξ): the reference volume it represents (mm³).
    pub weight: f64,
    /// Displacement basis values, one per local dof. Shared by every Gauss
    /// point of the mesh with the same values bit for bit (the same element
    /// type at the same ξ: [`share_basis_values`]).
    pub n: Arc<[f64]>,
    /// ∂N/∂X' in the local fibre frame (X' = Qᵀ X).
    pub dndx: Vec<[f64; 3]>,
    /// Pressure basis values (shared as `n` is).
    pub psi: Arc<[f64]>,
    /// Q = [f s n]: fibre, sheet, normal (reference configuration).
    pub frame: Matrix3<f64>,
    /// Reference position (mm).
    pub position: [f64; 3],
}

/// Per-element degrees of freedom and Gauss data.
#[derive(Clone, Debug)]
pub struct ElementSpace {
    /// Global displacement dofs of each component, in local order.
    pub u_dofs: [Vec<usize>; 3],
    /// Pressure unknowns (indices into the pressure vector).
    pub p_dofs: Vec<usize>,
    /// Gauss-point data.
    pub gauss: Vec<GaussPoint>,
}

impl ElementSpace {
    /// Displacement basis functions (local dofs per component).
    pub fn nloc(&self) -> usize {
        self.u_dofs[0].len()
    }
    /// Pressure unknowns of the element.
    pub fn np(&self) -> usize {
        self.p_dofs.len()
    }
    /// Size of the local system: 3·nloc + np.
    pub fn size(&self) -> usize {
        3 * self.nloc() + self.np()
    }
}

/// The discretised problem's spaces.
#[derive(Clone, Debug)]
pub struct Spaces {
    /// Number of displacement (geometry) parameters.
    pub n_u: usize,
    /// Number of pressure unknowns.
    pub n_p: usize,
    /// Per element.
    pub elements: Vec<ElementSpace>,
    /// The pressure field (trilinear case), with the mesh's node numbering.
    pub pressure_field: Option<Field>,
    /// How incompressibility is imposed.
    pub incompressibility: Incompressibility,
}

/// Default Gauss order for a basis: its highest polynomial degree + 1 (exact for
/// the volume of affine elements and sufficient for the nonlinear integrands).
pub fn default_gauss_order(basis: &Basis) -> usize {
    let d = basis.degrees().into_iter().max().unwrap_or(1);
    (d + 1).clamp(2, 6)
}

/// Dof-basis values and ξ-gradients of one element component at ξ.
pub(crate) fn dof_basis(
    field: &Field,
    element: usize,
    component: usize,
    xi: &[f64; 3],
) -> (Vec<f64>, Vec<[f64; 3]>) {
    let def = field.element_def(element).expect("field defined");
    let t = &def.templates[component];
    let bv = t.basis.evaluate(xi, 1);
    let map = field.element_map(element, component).expect("compiled");
    let nd = map.dofs.len();
    let mut n = vec![0.0; nd];
    let mut dn = vec![[0.0; 3]; nd];
    for e in &map.entries {
        let f = e.function as usize;
        let j = e.local_dof as usize;
        n[j] += e.coef * bv.values[f];
        for a in 0..3 {
            dn[j][a] += e.coef * bv.d1[f][a];
        }
    }
    (n, dn)
}

fn same_structure(field: &Field, element: usize) -> bool {
    let m0 = field.element_map(element, 0).unwrap();
    (1..3).all(|c| {
        let m = field.element_map(element, c).unwrap();
        m.dofs.len() == m0.dofs.len()
            && m.entries.len() == m0.entries.len()
            && m.entries.iter().zip(&m0.entries).all(|(a, b)| {
                a.function == b.function
                    && a.local_dof == b.local_dof
                    && (a.coef - b.coef).abs() <= 1e-14 * b.coef.abs()
            })
    })
}

/// A continuous trilinear field on the element corner nodes (pressure, or any
/// post-processed nodal quantity), with `components` components.
pub fn corner_trilinear_field(
    mesh: &Mesh,
    geometry: &Field,
    name: &str,
    components: &[&str],
) -> Result<Field, MechError> {
    let mut f = Field::new(
        name,
        FieldKind::General,
        CoordinateSystem::RectangularCartesian,
        components,
    );
    let basis = Arc::new(Basis::uniform(Basis1D::LinearLagrange, 3));
    let nt = Arc::new(NodeFieldTemplate::uniform(
        components.len(),
        &[ValueLabel::Value],
    ));
    let mut corners = Vec::new();
    for e in 0..mesh.element_count() {
        let c = geometry.corner_local_nodes(e).ok_or_else(|| {
            MechError::Setup(format!(
                "element {}: cannot find the corner nodes of the geometry",
                mesh.element(e).id
            ))
        })?;
        for &l in &c {
            let n = mesh.element(e).nodes[l];
            if !f.is_defined_at_node(n) {
                f.define_node(n, nt.clone());
            }
        }
        corners.push(c);
    }
    let mut cache: std::collections::HashMap<Vec<usize>, Arc<ElementFieldTemplate>> =
        Default::default();
    for (e, c) in corners.into_iter().enumerate() {
        let t = cache
            .entry(c.clone())
            .or_insert_with(|| Arc::new(ElementFieldTemplate::standard_on_nodes(basis.clone(), &c)))
            .clone();
        f.define_element(mesh, e, ElementFieldDef::uniform(t, components.len()))?;
    }
    Ok(f)
}

fn frame_at(
    fibres: &FibreSource,
    reference: &Field,
    element: usize,
    xi: &[f64; 3],
    position: [f64; 3],
    dx_dxi: &Matrix3<f64>,
) -> Result<Matrix3<f64>, MechError> {
    let bad = |what: &str| MechError::Setup(format!("element {element}: {what} at ξ = {xi:?}"));
    match fibres {
        FibreSource::Uniform { fibre, sheet } => orthonormal_frame(*fibre, *sheet)
            .ok_or_else(|| bad("fibre direction is zero or not finite")),
        FibreSource::VectorField { field, sheet } => {
            let v = field
                .evaluate(element, xi, 0)
                .ok_or_else(|| bad("the fibre field is not defined"))?;
            orthonormal_frame([v.value[0], v.value[1], v.value[2]], *sheet)
                .ok_or_else(|| bad("the fibre field is zero"))
        }
        FibreSource::AngleField { field } => {
            let v = field
                .evaluate(element, xi, 0)
                .ok_or_else(|| bad("the fibre angle field is not defined"))?;
            let a = [
                v.value[0],
                v.value.get(1).copied().unwrap_or(0.0),
                v.value.get(2).copied().unwrap_or(0.0),
            ];
            let _ = reference;
            frame_from_angles(dx_dxi, a).ok_or_else(|| bad("degenerate element frame"))
        }
        FibreSource::Function(f) => {
            let (fi, s) = f(position);
            orthonormal_frame(fi, s).ok_or_else(|| {
                bad(&format!(
                    "the fibre function returned {fi:?} (zero or not finite) at the reference point {position:?} mm"
                ))
            })
        }
        FibreSource::PerElement {
            sources,
            of_element,
        } => {
            // checked by `check_per_element` before any Gauss point
            let (source, local) = of_element[element];
            frame_at(&sources[source], reference, local, xi, position, dx_dxi)
        }
    }
}

/// A [`FibreSource::PerElement`]'s map: one entry per element, each naming a
/// source that exists and is not itself per-element.
fn check_per_element(mesh: &Mesh, fibres: &FibreSource) -> Result<(), MechError> {
    let FibreSource::PerElement {
        sources,
        of_element,
    } = fibres
    else {
        return Ok(());
    };
    if of_element.len() != mesh.element_count() {
        return Err(MechError::Setup(format!(
            "per-element fibres: {} entries for {} elements (one per element)",
            of_element.len(),
            mesh.element_count()
        )));
    }
    if let Some(s) = sources
        .iter()
        .position(|s| matches!(s, FibreSource::PerElement { .. }))
    {
        return Err(MechError::Setup(format!(
            "per-element fibres: source {s} is itself per-element (give its sources directly)"
        )));
    }
    for (e, &(s, _)) in of_element.iter().enumerate() {
        if s >= sources.len() {
            return Err(MechError::Setup(format!(
                "element {}: fibre source {s} does not exist ({} sources)",
                mesh.element(e).id,
                sources.len()
            )));
        }
    }
    Ok(())
}

impl Spaces {
    /// Builds the spaces and all reference Gauss data.
    pub fn new(
        mesh: &Mesh,
        reference: &Field,
        fibres: &FibreSource,
        incompressibility: Incompressibility,
        quadrature: Option<usize>,
    ) -> Result<Spaces, MechError> {
        if reference.component_count() != 3 || mesh.dimension() != 3 {
            return Err(MechError::Setup(
                "mechanics needs a 3-D mesh with a 3-component geometry".into(),
            ));
        }
        let pressure_field = match incompressibility {
            Incompressibility::TrilinearPressure => {
                Some(corner_trilinear_field(mesh, reference, "pressure", &["p"])?)
            }
            _ => None,
        };
        check_per_element(mesh, fibres)?;
        let n_p = match incompressibility {
            Incompressibility::TrilinearPressure => pressure_field.as_ref().unwrap().dof_count(),
            Incompressibility::ElementPressure => mesh.element_count(),
            Incompressibility::Penalty { .. } => 0,
        };
        let elements: Result<Vec<ElementSpace>, MechError> = (0..mesh.element_count())
            .into_par_iter()
            .map(|e| {
                element_space(
                    mesh,
                    reference,
                    fibres,
                    incompressibility,
                    quadrature,
                    pressure_field.as_ref(),
                    e,
                )
            })
            .collect();
        let mut elements = elements?;
        share_basis_values(&mut elements);
        Ok(Spaces {
            n_u: reference.dof_count(),
            n_p,
            elements,
            pressure_field,
            incompressibility,
        })
    }
}

/// A Gauss point's basis values as a set key: equal when bit for bit equal.
struct BitsKey(Arc<[f64]>);

impl PartialEq for BitsKey {
    fn eq(&self, other: &BitsKey) -> bool {
        self.0.len() == other.0.len()
            && self
                .0
                .iter()
                .zip(other.0.iter())
                .all(|(a, b)| a.to_bits() == b.to_bits())
    }
}

impl Eq for BitsKey {}

impl std::hash::Hash for BitsKey {
    fn hash<H: std::hash::Hasher>(&self, h: &mut H) {
        self.0.len().hash(h);
        for v in self.0.iter() {
            v.to_bits().hash(h);
        }
    }
}

/// Makes every Gauss point's `n` and `psi` one shared allocation per
/// distinct set of values (compared bit for bit, so no value changes).
/// They are reference-element values: in a mesh of one Lagrange element
/// type they repeat at each quadrature point of every element, and stored
/// per point they were ≈ 100 MiB of the Gauss data at 295 k unknowns
/// (docs/notes/mech.md, issue 17 eighth and ninth sessions). Values scaled
/// per element (a Hermite mesh's scale factors) stay one each.
fn share_basis_values(elements: &mut [ElementSpace]) {
    let mut seen: std::collections::HashSet<BitsKey> = Default::default();
    let mut share = |v: &mut Arc<[f64]>| {
        let key = BitsKey(v.clone());
        match seen.get(&key) {
            Some(k) => *v = k.0.clone(),
            None => {
                seen.insert(key);
            }
        }
    };
    for el in elements.iter_mut() {
        for g in el.gauss.iter_mut() {
            share(&mut g.n);
            share(&mut g.psi);
        }
    }
}

/// The dofs and reference Gauss-point data of element `e`.
fn element_space(
    mesh: &Mesh,
    reference: &Field,
    fibres: &FibreSource,
    incompressibility: Incompressibility,
    quadrature: Option<usize>,
    pressure_field: Option<&Field>,
    e: usize,
) -> Result<ElementSpace, MechError> {
    let id = mesh.element(e).id;
    if !reference.is_defined_on_element(e) {
        return Err(MechError::Setup(format!(
            "element {id}: the geometry is not defined"
        )));
    }
    if !same_structure(reference, e) {
        return Err(MechError::Setup(format!(
            "element {id}: x, y and z are not interpolated alike; mechanics needs one interpolation for all components"
        )));
    }
    let t = &reference.element_def(e).unwrap().templates[0];
    let order = quadrature.unwrap_or_else(|| default_gauss_order(&t.basis));
    let q = Quadrature::gauss_uniform(3, order);
    let u_dofs: [Vec<usize>; 3] =
        std::array::from_fn(|c| reference.element_map(e, c).unwrap().dofs.clone());
    let p_dofs: Vec<usize> = match incompressibility {
        Incompressibility::TrilinearPressure => pressure_field
            .unwrap()
            .element_map(e, 0)
            .unwrap()
            .dofs
            .clone(),
        Incompressibility::ElementPressure => vec![e],
        Incompressibility::Penalty { .. } => Vec::new(),
    };
    let params: Vec<Vec<f64>> = (0..3)
        .map(|c| u_dofs[c].iter().map(|&d| reference.values()[d]).collect())
        .collect();
    let mut gauss = Vec::with_capacity(q.len());
    for (xi, w) in q.points.iter().zip(&q.weights) {
        let at = GaussAt {
            element: e,
            id,
            xi,
            weight: *w,
        };
        gauss.push(gauss_point(
            reference,
            fibres,
            incompressibility,
            pressure_field,
            &params,
            &at,
        )?);
    }
    Ok(ElementSpace {
        u_dofs,
        p_dofs,
        gauss,
    })
}

/// Where a Gauss point is: element index and identifier, ξ, quadrature weight.
struct GaussAt<'a> {
    element: usize,
    id: u32,
    xi: &'a [f64; 3],
    weight: f64,
}

/// The reference data of one Gauss point (`params`: the element's geometry
/// parameters per component).
fn gauss_point(
    reference: &Field,
    fibres: &FibreSource,
    incompressibility: Incompressibility,
    pressure_field: Option<&Field>,
    params: &[Vec<f64>],
    at: &GaussAt,
) -> Result<GaussPoint, MechError> {
    let (e, id, xi, w) = (at.element, at.id, at.xi, at.weight);
    let (n, dn) = dof_basis(reference, e, 0, xi);
    let mut j0 = Matrix3::zeros();
    let mut pos = [0.0; 3];
    for (k, dnk) in dn.iter().enumerate() {
        for c in 0..3 {
            pos[c] += params[c][k] * n[k];
            for a in 0..3 {
                j0[(c, a)] += params[c][k] * dnk[a];
            }
        }
    }
    let det = j0.determinant();
    if !(det > 0.0) {
        return Err(MechError::Setup(format!(
            "element {id}: reference Jacobian det = {det:.3e} ≤ 0 at ξ = {xi:?} (inverted or degenerate element)"
        )));
    }
    let frame = frame_at(fibres, reference, e, xi, pos, &j0)?;
    let jinv_t = j0.try_inverse().unwrap().transpose();
    let qt = frame.transpose();
    let dndx = dn
        .iter()
        .map(|d| {
            let g = qt * (jinv_t * Vector3::new(d[0], d[1], d[2]));
            [g.x, g.y, g.z]
        })
        .collect();
    let psi = match incompressibility {
        Incompressibility::TrilinearPressure => dof_basis(pressure_field.unwrap(), e, 0, xi).0,
        Incompressibility::ElementPressure => vec![1.0],
        Incompressibility::Penalty { .. } => Vec::new(),
    };
    Ok(GaussPoint {
        xi: *xi,
        weight: w * det,
        n: n.into(),
        dndx,
        psi: psi.into(),
        frame,
        position: pos,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use pennate_mesh::generate::{BoxBasis, generate_box};

    /// On a box of one element type, Gauss point k of every element shares
    /// one allocation of basis values (`n`, `psi`), and holds exactly what
    /// `dof_basis` gives at that element: the sharing changes no value.
    #[test]
    fn basis_values_are_shared_and_unchanged() {
        let g = generate_box([4.0, 2.0, 1.0], [3, 2, 2], BoxBasis::QuadraticLagrange);
        let fibres = FibreSource::Uniform {
            fibre: [1.0, 0.0, 0.0],
            sheet: [0.0, 1.0, 0.0],
        };
        let incompressibility = Incompressibility::TrilinearPressure;
        let s = Spaces::new(&g.mesh, &g.coordinates, &fibres, incompressibility, None).unwrap();
        let pressure = s.pressure_field.as_ref().unwrap();
        let first = &s.elements[0];
        assert_eq!(s.elements.len(), 12);
        for (e, el) in s.elements.iter().enumerate() {
            assert_eq!(el.gauss.len(), 27);
            for (k, gp) in el.gauss.iter().enumerate() {
                assert!(
                    Arc::ptr_eq(&gp.n, &first.gauss[k].n),
                    "element {e} point {k}"
                );
                assert!(
                    Arc::ptr_eq(&gp.psi, &first.gauss[k].psi),
                    "element {e} point {k}"
                );
                let n = dof_basis(&g.coordinates, e, 0, &gp.xi).0;
                let psi = dof_basis(pressure, e, 0, &gp.xi).0;
                let bits = |v: &[f64]| v.iter().map(|x| x.to_bits()).collect::<Vec<_>>();
                assert_eq!(bits(&gp.n), bits(&n), "element {e} point {k}");
                assert_eq!(bits(&gp.psi), bits(&psi), "element {e} point {k}");
            }
        }
        // the points of one element differ (no false sharing)
        assert!(!Arc::ptr_eq(&first.gauss[0].n, &first.gauss[1].n));
    }
}
