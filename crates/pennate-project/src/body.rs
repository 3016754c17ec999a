//! `[[body]]`: several bodies in one problem, each its own mesh (a generator
//! or a mesh file, the keys of `[mesh]`) placed by a translation, joined into
//! one mesh by `pennate_mesh::union::disjoint_union` (no node shared), their
//! groups named `BODY.GROUP` and each body a group `BODY`. Boundary conditions
//! and contact pairs name those groups; a `[[contact]]` with `surface =
//! "body"` presses a slave face group of one body against the boundary faces
//! of another (both deformable, `pennate_mech::BodyPair`). A body's own
//! `[body.material]` (the keys of `[material]`) gives its elements their own
//! law (`pennate_mech::Solver::set_element_laws`); bodies without one use
//! `[material]`. Likewise a body's own `[body.fibres]` (the keys of
//! `[fibres]`, a field file on the body's own mesh) gives its elements their
//! own fibre source (`pennate_mech::FibreSource::PerElement`); bodies without
//! one use `[fibres]`.
//!
//! A body with `rigid = true` (a bone) is not joined: it has no unknowns, is
//! given as a volume mesh (`[body.mesh]`, whose boundary faces are its
//! surface), a 2-D surface mesh (`[body.mesh]` of 2-D elements, which are
//! the surface; outward along each element's x_ξ1 × x_ξ2, or reversed by
//! `flip_normals`) or a closed triangle surface (`stl`), moves by its prescribed
//! `motion` (a translation at full load, scaled by the load) after an
//! optional `rotation_deg` about `centre` (scaled by the load), and is the
//! master of the `[[contact]]` pairs that name it (`master_body`): a rigid
//! master of `pennate_mech::ContactPair` ([`RigidBody`]).

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use pennate_mesh::ValueLabel;
use pennate_mesh::union::{BodyRange, UnionPart, disjoint_union};
use serde::{Deserialize, Serialize};

use std::sync::Arc;

use pennate_mech::{
    ContactReport, FibreSource, Law, MechError, MeshMaster, MeshSurface, RigidRotation,
    RigidSurface, Solver, TriangleMaster, TriangleSurface,
};

use crate::problem::{FibreSpec, MaterialSpec, MeshBuild, MeshSpec};

/// `[[body]]`: one body.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// `name`: the body's name (required; letters, digits, `_`, `-`), the
    /// prefix of its groups.
    pub name: Option<String>,
    /// `[body.mesh]`: the body's mesh, the keys of `[mesh]` (required unless
    /// the body is rigid and given by `stl`).
    pub mesh: Option<MeshSpec>,
    /// `offset`: translation of the body's mesh or STL (mm, default [0, 0, 0]).
    pub offset: Option<[f64; 3]>,
    /// `[body.material]`: the body's own law, the keys of `[material]`
    /// (default: `[material]`).
    pub material: Option<MaterialSpec>,
    /// `[body.fibres]`: the body's own fibres, the keys of `[fibres]` (a
    /// `field` file is a field on the body's own mesh; default: `[fibres]`).
    pub fibres: Option<FibreSpec>,
    /// `rigid`: true for a rigid body (a bone): no unknowns, not deformed,
    /// the master of the contact pairs naming it (default false).
    pub rigid: Option<bool>,
    /// `motion`: a rigid body's translation at full load (mm, scaled by the
    /// load; default [0, 0, 0]).
    pub motion: Option<[f64; 3]>,
    /// `stl`: a rigid body given as a closed, outward-oriented triangle
    /// surface (STL file, mm, relative to the problem file) instead of
    /// `[body.mesh]`.
    pub stl: Option<String>,
    /// `rotation_deg`: a rigid body's rotation at full load, a rotation
    /// vector (axis × angle, degrees, right-handed), scaled by the load,
    /// about `centre`; applied before the translation `motion`
    /// ([`pennate_mech::RigidRotation`]). Default: none.
    pub rotation_deg: Option<[f64; 3]>,
    /// `centre`: the centre of `rotation_deg` (mm, in the problem's frame at
    /// load 0, after `offset`; required with `rotation_deg`).
    pub centre: Option<[f64; 3]>,
    /// `flip_normals`: a rigid 2-D surface mesh's outward side is against
    /// its elements' x_ξ1 × x_ξ2 (default false: along it;
    /// `pennate_mech::MeshSurface::of_surface_mesh`).
    pub flip_normals: Option<bool>,
}

impl BodySpec {
    /// Whether the body is rigid (`rigid = true`).
    pub fn is_rigid(&self) -> bool {
        self.rigid == Some(true)
    }

    /// A rigid body's moved-geometry files beside `stem` in `dir`, named as
    /// [`RigidBody::output_files`] names them (known before the body is
    /// built, for the output-is-input guard); none for a deformable body.
    pub fn rigid_output_files(&self, dir: &Path, stem: &str) -> Vec<std::path::PathBuf> {
        if !self.is_rigid() {
            return Vec::new();
        }
        let name = self.name.as_deref().unwrap_or_default();
        rigid_output_files(dir, stem, name, self.stl.is_some())
    }
}

/// The one naming rule of a rigid body's moved geometry: `STEM.BODY.exf` and
/// `STEM.BODY.vtu` (in that order) for a mesh, `STEM.BODY.stl` for triangles.
fn rigid_output_files(
    dir: &Path,
    stem: &str,
    name: &str,
    triangles: bool,
) -> Vec<std::path::PathBuf> {
    let body_stem = format!("{stem}.{name}");
    if triangles {
        vec![dir.join(format!("{body_stem}.stl"))]
    } else {
        vec![
            dir.join(format!("{body_stem}.exf")),
            dir.join(format!("{body_stem}.vtu")),
        ]
    }
}

/// What a rigid body is made of.
#[derive(Clone)]
pub enum RigidShape {
    /// A volume mesh (translated by the body's offset); its boundary faces
    /// (or a face group of it) are the master surface.
    Mesh(Box<MeshBuild>),
    /// A closed triangle surface (mm, translated by the body's offset).
    Triangles(Vec<pennate_io::stl::Triangle>),
    /// A 2-D surface mesh (translated by the body's offset) and the master
    /// surface of its elements, checked and oriented when the body was built.
    Surface {
        /// The mesh and its geometry.
        mesh: Box<MeshBuild>,
        /// Its elements as a master surface (outward as `flip_normals` said).
        master: MeshMaster,
    },
}

/// A `[[body]]` with `rigid = true`.
#[derive(Clone)]
pub struct RigidBody {
    /// The body's name.
    pub name: String,
    /// Its place among the `[[body]]` tables (for `body[i]` in messages).
    pub index: usize,
    /// Translation at full load (mm), scaled by the load.
    pub motion: [f64; 3],
    /// Rotation at full load (rad) about its centre, scaled by the load and
    /// applied before the translation; `None` without `rotation_deg`.
    pub rotation: Option<RigidRotation>,
    /// The rotation as the file gave it (`rotation_deg`, degrees), for
    /// result.json: the user's numbers back, not a round trip via radians.
    pub rotation_deg: Option<[f64; 3]>,
    /// Its mesh or triangles in the reference state.
    pub shape: RigidShape,
}

impl RigidBody {
    /// The master surface of a contact pair on this body: the boundary
    /// faces of its mesh, or the face group `faces` of it (`key` names the
    /// pair's key in messages), or its triangles.
    pub fn master_surface(&self, faces: Option<&str>, key: &str) -> Result<RigidSurface> {
        match &self.shape {
            RigidShape::Mesh(mb) => {
                let faces = match faces {
                    Some(g) => {
                        crate::problem::face_group(&mb.mesh, g, &format!("{key}.master_faces"))?
                    }
                    None => pennate_mesh::external_faces(&mb.mesh, &mb.geometry),
                };
                let surface = MeshSurface::new(&mb.mesh, &mb.geometry, &faces)
                    .map_err(|e| anyhow!("`{key}.master_body` = \"{}\": {e}", self.name))?;
                Ok(self.turned(RigidSurface::Mesh(MeshMaster(Arc::new(surface)))))
            }
            RigidShape::Triangles(t) => {
                if faces.is_some() {
                    bail!(
                        "`{key}.master_faces`: rigid body '{}' is a triangle surface (stl) and has \
                         no face groups: remove master_faces",
                        self.name
                    );
                }
                let surface = TriangleSurface::new(t)
                    .map_err(|e| anyhow!("`{key}.master_body` = \"{}\": {e}", self.name))?;
                Ok(self.turned(RigidSurface::Triangles(TriangleMaster(Arc::new(surface)))))
            }
            RigidShape::Surface { master, .. } => {
                if faces.is_some() {
                    bail!(
                        "`{key}.master_faces`: rigid body '{}' is a 2-D surface mesh, whose \
                         elements are all its surface: remove master_faces",
                        self.name
                    );
                }
                Ok(self.turned(RigidSurface::Mesh(master.clone())))
            }
        }
    }

    /// `surface` with the body's rotation, if it has one (without, the
    /// surface itself: the pair is then the translation-only one, bit for bit).
    fn turned(&self, surface: RigidSurface) -> RigidSurface {
        match self.rotation {
            Some(rotation) => RigidSurface::Rotated {
                surface: Box::new(surface),
                rotation,
            },
            None => surface,
        }
    }

    /// Where the body's point `p` (mm, load 0) is at `load`: turned about
    /// the centre, then translated ([`RigidRotation::place`]).
    fn place(&self, p: [f64; 3], load: f64) -> [f64; 3] {
        match self.rotation {
            Some(r) => r.place(p, self.motion, load),
            None => {
                let d = self.displacement(load);
                [p[0] + d[0], p[1] + d[1], p[2] + d[2]]
            }
        }
    }

    /// The files its moved geometry is written to beside `stem` in `dir`:
    /// `STEM.BODY.exf` and `STEM.BODY.vtu` (a mesh: EX, then VTU) or
    /// `STEM.BODY.stl` (triangles) — the one rule the CLI's listing and its
    /// writer both use ([`BodySpec::rigid_output_files`]).
    pub fn output_files(&self, dir: &Path, stem: &str) -> Vec<std::path::PathBuf> {
        let triangles = matches!(self.shape, RigidShape::Triangles(_));
        rigid_output_files(dir, stem, &self.name, triangles)
    }

    /// The body's displacement at `load` (mm): its motion scaled by the load.
    pub fn displacement(&self, load: f64) -> [f64; 3] {
        self.motion.map(|m| m * load)
    }

    /// The body's mesh moved to `load` (a region with its `coordinates`),
    /// or `None` for a triangle surface ([`RigidBody::moved_triangles`]).
    pub fn moved_region(&self, load: f64) -> Option<pennate_mesh::Region> {
        let (RigidShape::Mesh(mb) | RigidShape::Surface { mesh: mb, .. }) = &self.shape else {
            return None;
        };
        let mut moved = MeshBuild::clone(mb);
        match self.rotation {
            Some(r) => rotate(&mut moved, &r, self.motion, load),
            None => translate(&mut moved, self.displacement(load)),
        }
        Some(pennate_mesh::Region {
            path: "/".into(),
            mesh: moved.mesh,
            fields: vec![moved.geometry],
            datapoints: None,
        })
    }

    /// The body's triangles moved to `load`, or `None` for a mesh.
    pub fn moved_triangles(&self, load: f64) -> Option<Vec<pennate_io::stl::Triangle>> {
        let RigidShape::Triangles(t) = &self.shape else {
            return None;
        };
        Some(
            t.iter()
                .map(|tri| tri.map(|v| self.place(v, load)))
                .collect(),
        )
    }

    /// The contact force on the body (N): minus the sum of the forces on the
    /// slaves of `pairs` (the solver's pair names, in the order of
    /// `reports`) whose master is this body — what holding it in place
    /// against the muscle takes, reversed.
    pub fn contact_force(
        &self,
        master_of: &[Option<String>],
        reports: &[ContactReport],
    ) -> [f64; 3] {
        let mut f = [0.0; 3];
        for (m, r) in master_of.iter().zip(reports) {
            if m.as_deref() == Some(self.name.as_str()) {
                for c in 0..3 {
                    f[c] -= r.force[c];
                }
            }
        }
        f
    }
}

/// The rigid bodies of `bodies` (`base_dir`: mesh and STL files' folder).
/// Refused naming `body[i].KEY` and the body: a rigid body with a
/// `[body.material]` or `[body.fibres]`, with neither or both of
/// `[body.mesh]` and `stl`, a mesh that is neither a volume nor a 2-D
/// surface mesh, a surface mesh that is not finite or not consistently
/// oriented (or a closed one inside out), `flip_normals` on anything but a
/// 2-D surface mesh, an STL that
/// is not closed, a non-finite motion or offset; `motion` or `stl` on a
/// deformable body; no deformable body at all.
pub fn rigid_bodies(bodies: &[BodySpec], base_dir: &Path) -> Result<Vec<RigidBody>> {
    let mut out = Vec::new();
    for (i, b) in bodies.iter().enumerate() {
        let key = format!("body[{i}]");
        let name = b.name.clone().unwrap_or_default();
        if !b.is_rigid() {
            let rigid_only = [
                ("motion", b.motion.is_some()),
                ("stl", b.stl.is_some()),
                ("rotation_deg", b.rotation_deg.is_some()),
                ("centre", b.centre.is_some()),
                ("flip_normals", b.flip_normals.is_some()),
            ];
            if let Some((k, _)) = rigid_only.iter().find(|(_, given)| *given) {
                bail!(
                    "`{key}.{k}`: body '{name}' is deformable; `{k}` is for a rigid body \
                     (add `rigid = true`, or remove `{k}`)"
                );
            }
            continue;
        }
        let rigid_refuse = |what: &str| {
            anyhow!(
                "`{key}.{what}`: body '{name}' is rigid (rigid = true) and has no {what}: remove \
                 [body.{what}]"
            )
        };
        if b.material.is_some() {
            return Err(rigid_refuse("material"));
        }
        if b.fibres.is_some() {
            return Err(rigid_refuse("fibres"));
        }
        let motion = b.motion.unwrap_or([0.0; 3]);
        if motion.iter().any(|v| !v.is_finite()) {
            bail!("`{key}.motion` = {motion:?} is not finite (mm)");
        }
        let offset = b.offset.unwrap_or([0.0; 3]);
        if offset.iter().any(|v| !v.is_finite()) {
            bail!("`{key}.offset` = {offset:?} is not finite (mm)");
        }
        let rotation = rigid_rotation(b, &key, &name)?;
        let shape = match (&b.mesh, &b.stl) {
            (Some(_), Some(_)) | (None, None) => bail!(
                "rigid body '{name}' ({key}): give exactly one of `[body.mesh]` (a volume or \
                 2-D surface mesh) and `{key}.stl` (a closed triangle surface)"
            ),
            (Some(spec), None) => {
                let mut mb = spec
                    .build(base_dir)
                    .with_context(|| format!("`{key}.mesh` (rigid body '{name}')"))?;
                translate(&mut mb, offset);
                rigid_mesh_shape(mb, b.flip_normals, &key, &name)?
            }
            (None, Some(_)) if b.flip_normals.is_some() => bail!(
                "`{key}.flip_normals`: rigid body '{name}' is an STL surface, outward by its \
                 triangles' vertex order: remove flip_normals"
            ),
            (None, Some(file)) => {
                let path = base_dir.join(file);
                let t = pennate_io::stl::read_stl(&path)
                    .with_context(|| format!("`{key}.stl` = \"{file}\" (rigid body '{name}')"))?;
                let t = translated(&t, offset);
                TriangleSurface::new(&t)
                    .map_err(|e| anyhow!("`{key}.stl` = \"{file}\" (rigid body '{name}'): {e}"))?;
                RigidShape::Triangles(t)
            }
        };
        out.push(RigidBody {
            name,
            index: i,
            motion,
            rotation,
            rotation_deg: rotation.and(b.rotation_deg),
            shape,
        });
    }
    if !bodies.is_empty() && bodies.iter().all(BodySpec::is_rigid) {
        bail!("every [[body]] is rigid: add a deformable body (rigid = false, the default)");
    }
    Ok(out)
}

/// Refuses a group name (`a,b` lists several) that belongs to a rigid body
/// (`BODY` or `BODY.GROUP`): `key` is the key naming it, `role` what it
/// was meant for.
pub fn refuse_rigid_group(group: &str, key: &str, rigid: &[RigidBody], role: &str) -> Result<()> {
    for part in group.split(',').map(str::trim) {
        let body = part.split('.').next().unwrap_or(part);
        if let Some(r) = rigid.iter().find(|r| r.name == body) {
            bail!(
                "`{key}` = \"{group}\": body '{}' is rigid (body[{}].rigid = true): {role}",
                r.name,
                r.index
            );
        }
    }
    Ok(())
}

/// The bodies joined into one mesh, with what each body was before joining.
pub struct JoinedBodies {
    /// The joined mesh (groups `BODY` and `BODY.GROUP`).
    pub joined: MeshBuild,
    /// Each body's own mesh as built (translated by its offset), with its
    /// element range in `joined`.
    pub parts: Vec<(MeshBuild, BodyRange)>,
}

/// The bodies' own fibres on the joined mesh (`default`: `[fibres]`'s
/// source; `parts`: [`JoinedBodies::parts`]), or `default` itself when no
/// body has a `[body.fibres]` (the one-source path, bit for bit). Errors
/// name `body[i].fibres` and the body.
pub fn body_fibres(
    bodies: &[BodySpec],
    default: FibreSource,
    parts: &[(MeshBuild, BodyRange)],
    base_dir: &Path,
) -> Result<FibreSource> {
    if bodies.iter().all(|b| b.fibres.is_none()) {
        return Ok(default);
    }
    let n_elements = parts.last().map_or(0, |(_, r)| r.elements.end);
    let mut of_element: Vec<(usize, usize)> = (0..n_elements).map(|e| (0, e)).collect();
    let mut sources = vec![default];
    let deformable = bodies.iter().enumerate().filter(|(_, b)| !b.is_rigid());
    for ((i, b), (mb, range)) in deformable.zip(parts) {
        let Some(spec) = &b.fibres else { continue };
        let name = b.name.as_deref().unwrap_or_default();
        let mesh_spec = b.mesh.clone().unwrap_or_default();
        let source = crate::problem::fibre_source_of(Some(spec), &mesh_spec, base_dir, mb)
            .with_context(|| format!("`body[{i}].fibres` ([body.fibres] of body '{name}')"))?;
        for e in range.elements.clone() {
            of_element[e] = (sources.len(), e - range.elements.start);
        }
        sources.push(source);
    }
    Ok(FibreSource::PerElement {
        sources,
        of_element,
    })
}

/// Per-body laws for `pennate_mech::Solver::set_element_laws`: law 0 is
/// `[material]`'s, then one per body with its own `[body.material]`.
pub struct BodyLaws {
    /// The laws.
    pub laws: Vec<Arc<dyn Law>>,
    /// Per element of the joined mesh, its index into `laws`.
    pub law_of_element: Vec<usize>,
}

impl BodyLaws {
    /// Gives the solver's elements their bodies' laws.
    pub fn apply(&self, solver: &mut Solver) -> Result<(), MechError> {
        solver.set_element_laws(self.laws.clone(), self.law_of_element.clone())
    }
}

/// The bodies' own laws on the joined mesh `mb` (`default`: `[material]`'s
/// law), or `None` when no body has a `[body.material]` (one law, the
/// solver's plain path). Errors name `body[i].material.KEY` and the body.
pub fn body_laws(
    bodies: &[BodySpec],
    default: Arc<dyn Law>,
    mb: &MeshBuild,
) -> Result<Option<BodyLaws>> {
    if bodies.iter().all(|b| b.material.is_none()) {
        return Ok(None);
    }
    let mut laws = vec![default];
    let mut law_of_element = vec![0; mb.mesh.element_count()];
    for (i, b) in bodies.iter().enumerate() {
        let Some(spec) = &b.material else { continue };
        // names were checked by build_bodies
        let name = b.name.as_deref().unwrap_or_default();
        let law = spec
            .to_law_in(&format!("body[{i}].material"))
            .with_context(|| format!("[body.material] of body '{name}'"))?;
        let group = (mb.mesh.group(name))
            .ok_or_else(|| anyhow!("body[{i}] '{name}': no element group of that name"))?;
        for &e in &group.elements {
            law_of_element[e] = laws.len();
        }
        laws.push(law);
    }
    Ok(Some(BodyLaws {
        laws,
        law_of_element,
    }))
}

/// The bodies joined into one mesh (`base_dir`: mesh files' folder).
/// Refused naming `body[i].KEY`: a missing or repeated name, a name with
/// other characters, a missing mesh, a non-finite offset, bodies of
/// different interpolations (one pressure space for all).
pub fn build_bodies(bodies: &[BodySpec], base_dir: &Path) -> Result<MeshBuild> {
    Ok(join_bodies(bodies, base_dir)?.joined)
}

/// [`build_bodies`], keeping each body's own mesh and element range.
pub fn join_bodies(bodies: &[BodySpec], base_dir: &Path) -> Result<JoinedBodies> {
    let mut names: Vec<String> = Vec::new();
    let mut rigid_names: Vec<String> = Vec::new();
    let mut builds = Vec::with_capacity(bodies.len());
    for (i, b) in bodies.iter().enumerate() {
        let key = format!("body[{i}]");
        let name = b
            .name
            .clone()
            .ok_or_else(|| anyhow!("missing key `{key}.name` (the body's name)"))?;
        let ok = |c: char| c.is_ascii_alphanumeric() || c == '_' || c == '-';
        if name.is_empty() || !name.chars().all(ok) {
            bail!("`{key}.name` = \"{name}\": use letters, digits, `_` and `-` only");
        }
        if names.contains(&name) || rigid_names.contains(&name) {
            bail!("`{key}.name` = \"{name}\": another [[body]] has that name");
        }
        if b.is_rigid() {
            rigid_names.push(name);
            continue;
        }
        let spec = b
            .mesh
            .as_ref()
            .ok_or_else(|| anyhow!("missing table `[body.mesh]` of {key} ('{name}')"))?;
        let mut mb = spec
            .build(base_dir)
            .with_context(|| format!("`{key}.mesh` (body '{name}')"))?;
        let offset = b.offset.unwrap_or([0.0; 3]);
        if offset.iter().any(|v| !v.is_finite()) {
            bail!("`{key}.offset` = {offset:?} is not finite (mm)");
        }
        translate(&mut mb, offset);
        if let Some(first) = builds.first().map(|m: &MeshBuild| m.basis)
            && mb.basis != first
        {
            bail!(
                "`{key}.mesh.basis`: body '{name}' is {:?} but body '{}' is {first:?}: all \
                 bodies need one interpolation",
                mb.basis,
                names[0]
            );
        }
        names.push(name);
        builds.push(mb);
    }
    let Some(basis) = builds.first().map(|m| m.basis) else {
        bail!("no [[body]] tables");
    };
    let parts: Vec<UnionPart> = names
        .iter()
        .zip(&builds)
        .map(|(name, mb)| UnionPart {
            name,
            mesh: &mb.mesh,
            coordinates: &mb.geometry,
        })
        .collect();
    let (joined, ranges) = disjoint_union(&parts)?;
    Ok(JoinedBodies {
        joined: MeshBuild {
            mesh: joined.mesh,
            geometry: joined.coordinates,
            basis,
        },
        parts: builds.into_iter().zip(ranges).collect(),
    })
}

/// Moves every node's position values by `offset` (derivatives stay).
fn translate(mb: &mut MeshBuild, offset: [f64; 3]) {
    for node in 0..mb.mesh.node_count() {
        for (dof, c, label, _) in mb.geometry.node_parameters(node) {
            if label == ValueLabel::Value {
                mb.geometry.values_mut()[dof] += offset[c];
            }
        }
    }
}

/// A rigid body's mesh `mb` (moved by its offset) as its shape: a volume
/// mesh, or a 2-D surface mesh checked and oriented now
/// (`MeshSurface::of_surface_mesh`, `flip_normals`), so that a bad one is
/// refused before any solve; `key` = `body[i]`, `name` the body's.
fn rigid_mesh_shape(
    mb: MeshBuild,
    flip_normals: Option<bool>,
    key: &str,
    name: &str,
) -> Result<RigidShape> {
    match mb.mesh.dimension() {
        3 if flip_normals.is_some() => bail!(
            "`{key}.flip_normals`: rigid body '{name}' is a volume mesh, outward away from its \
             elements: flip_normals is for a 2-D surface mesh; remove it"
        ),
        3 => Ok(RigidShape::Mesh(Box::new(mb))),
        2 => {
            let surface =
                MeshSurface::of_surface_mesh(&mb.mesh, &mb.geometry, flip_normals == Some(true))
                    .map_err(|e| anyhow!("`{key}.mesh` (rigid body '{name}'): {e}"))?;
            Ok(RigidShape::Surface {
                mesh: Box::new(mb),
                master: MeshMaster(Arc::new(surface)),
            })
        }
        d => bail!(
            "`{key}.mesh`: rigid body '{name}' has {d}-D elements; give a volume mesh (its \
             boundary faces are the surface), a 2-D surface mesh (its elements are) or an STL \
             surface in `{key}.stl`"
        ),
    }
}

/// A rigid body's `rotation_deg` about `centre`, checked: both or neither
/// given, finite (`key` = `body[i]`, `name` the body's, for messages).
fn rigid_rotation(b: &BodySpec, key: &str, name: &str) -> Result<Option<RigidRotation>> {
    let (deg, centre) = match (b.rotation_deg, b.centre) {
        (None, None) => return Ok(None),
        (Some(_), None) => bail!(
            "missing key `{key}.centre`: rigid body '{name}' has `rotation_deg`; give the \
             centre of the rotation (mm, [x, y, z])"
        ),
        (None, Some(_)) => bail!(
            "`{key}.centre`: rigid body '{name}' has no `rotation_deg`; give the rotation or \
             remove the centre"
        ),
        (Some(d), Some(c)) => (d, c),
    };
    if deg.iter().any(|v| !v.is_finite()) {
        bail!("`{key}.rotation_deg` = {deg:?} of rigid body '{name}' is not finite (degrees)");
    }
    if centre.iter().any(|v| !v.is_finite()) {
        bail!("`{key}.centre` = {centre:?} of rigid body '{name}' is not finite (mm)");
    }
    Ok(Some(RigidRotation {
        rotation: deg.map(f64::to_radians),
        centre,
    }))
}

/// One vector of a node's parameters: its label and version.
type NodeVector = (ValueLabel, u16);

/// Turns and moves every node of `mb` as [`RigidRotation::place`] does at
/// `load` with the translation `motion`: position values are placed, each
/// derivative (a vector of the three components' parameters of one label
/// and version) is turned. A label a node holds for fewer than three
/// components cannot be turned as a vector and is left (no generator or
/// EX file of this project writes one).
fn rotate(mb: &mut MeshBuild, rotation: &RigidRotation, motion: [f64; 3], load: f64) {
    let r = rotation.matrix(load);
    let origin = rotation.place([0.0; 3], [0.0; 3], load);
    for node in 0..mb.mesh.node_count() {
        let mut vectors: Vec<(NodeVector, [Option<usize>; 3])> = Vec::new();
        for (dof, c, label, version) in mb.geometry.node_parameters(node) {
            let k = (label, version);
            match vectors.iter_mut().find(|(key, _)| *key == k) {
                Some((_, dofs)) => dofs[c] = Some(dof),
                None => {
                    let mut dofs = [None; 3];
                    dofs[c] = Some(dof);
                    vectors.push((k, dofs));
                }
            }
        }
        let values = mb.geometry.values_mut();
        for ((label, _), dofs) in vectors {
            let [Some(a), Some(b), Some(c)] = dofs else {
                continue;
            };
            let v = [values[a], values[b], values[c]];
            let turned = r.map(|row| row[0] * v[0] + row[1] * v[1] + row[2] * v[2]);
            let w = if label == ValueLabel::Value {
                // c + R(p − c) + L t = R p + (c − R c) + L t
                [0, 1, 2].map(|i| turned[i] + origin[i] + load * motion[i])
            } else {
                turned
            };
            (values[a], values[b], values[c]) = (w[0], w[1], w[2]);
        }
    }
}

/// `triangles` moved by `d` (mm).
fn translated(
    triangles: &[pennate_io::stl::Triangle],
    d: [f64; 3],
) -> Vec<pennate_io::stl::Triangle> {
    (triangles.iter())
        .map(|tri| tri.map(|v| [v[0] + d[0], v[1] + d[1], v[2] + d[2]]))
        .collect()
}
