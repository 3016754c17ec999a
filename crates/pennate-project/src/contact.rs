//! `[[contact]]` of the problem file: a slave face group of the body against a
//! rigid analytic surface (plane, cylinder, sphere) or the boundary faces of a
//! rigid mesh read from an EX file, its keys checked with the
//! key named, translated into [`pennate_mech::ContactPair`]
//! (docs/problem-file.md lists every key with its unit and default).

use std::path::Path;
use std::sync::Arc;

use anyhow::{Context, Result, anyhow, bail};
use pennate_mech::{
    BodyPair, ContactMethod, ContactPair, MeshMaster, MeshSurface, RigidSurface, TriangleMaster,
    TriangleSurface,
};
use pennate_mesh::{FaceRef, Field, Mesh};
use serde::{Deserialize, Serialize};

use crate::problem::face_group;

/// Default gap tolerance (mm): 1 µm, far below imaging resolution.
pub const DEFAULT_CONTACT_TOLERANCE: f64 = 1e-3;
/// Default augmented-Lagrangian updates per load increment.
pub const DEFAULT_MAX_UPDATES: usize = 25;

/// `[[contact]]`: one contact pair.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct ContactSpec {
    /// `name`: the pair's name in messages and result.json (default `contact[i]`).
    pub name: Option<String>,
    /// `face`: the slave face group (`a,b` joins groups).
    pub face: Option<String>,
    /// `surface`: "plane", "cylinder" or "sphere".
    pub surface: Option<String>,
    /// `point`: a point of the plane, or of the cylinder's axis (mm).
    pub point: Option<[f64; 3]>,
    /// `normal`: the plane's normal towards the body (normalised).
    pub normal: Option<[f64; 3]>,
    /// `axis`: the cylinder's axis direction (normalised).
    pub axis: Option<[f64; 3]>,
    /// `centre`: the sphere's centre (mm).
    pub centre: Option<[f64; 3]>,
    /// `radius`: cylinder or sphere radius (mm).
    pub radius: Option<f64>,
    /// `motion`: rigid translation of the surface at full load (mm, default 0).
    pub motion: Option<[f64; 3]>,
    /// `penalty`: ε (MPa/mm), pressure per unit penetration (required).
    pub penalty: Option<f64>,
    /// `method`: "augmented-lagrangian" (default) or "penalty".
    pub method: Option<String>,
    /// `tolerance`: largest gap (either sign) left at a pressed point by the
    /// augmented Lagrangian, and
    /// largest overlap allowed at the start (mm, default 1e-3).
    pub tolerance: Option<f64>,
    /// `max_updates`: augmented-Lagrangian updates per increment (default 25).
    pub max_updates: Option<usize>,
    /// `quadrature`: Gauss points per direction on each slave face, 1–10
    /// (default: the volume rule's).
    pub quadrature: Option<usize>,
    /// `mesh`: with `surface = "mesh"`, the rigid master's EX mesh file
    /// (relative to the problem file).
    pub mesh: Option<String>,
    /// `master_faces`: with `surface = "mesh"`, the master mesh's face group
    /// (`a,b` joins groups; default: every boundary face of the master mesh).
    pub master_faces: Option<String>,
    /// `stl`: with `surface = "stl"`, the rigid master as a closed,
    /// outward-oriented triangle surface in an STL file (mm, relative to the
    /// problem file).
    pub stl: Option<String>,
    /// `master_body`: with `surface = "body"`, the [[body]] pressed on.
    pub master_body: Option<String>,
    /// `reach`: with `surface = "body"`, how far (mm, in the reference
    /// state) a slave face may be from a master face for the pair's tangent
    /// blocks to be reserved (default: the largest face size of the pair,
    /// [`pennate_mech::BodyPair::reach`]).
    pub reach: Option<f64>,
}

fn finite3(v: Option<[f64; 3]>, key: &str, what: &str) -> Result<[f64; 3]> {
    let v = v.ok_or_else(|| anyhow!("missing key `{key}` ({what}, [x, y, z])"))?;
    if v.iter().any(|x| !x.is_finite()) {
        bail!("`{key}` = {v:?} is not finite: give three finite numbers");
    }
    Ok(v)
}

fn unit(v: Option<[f64; 3]>, key: &str, what: &str) -> Result<[f64; 3]> {
    let v = finite3(v, key, what)?;
    let l = (v[0] * v[0] + v[1] * v[1] + v[2] * v[2]).sqrt();
    if !(l > 0.0) {
        bail!("`{key}` = {v:?} is the zero vector: give a direction");
    }
    Ok([v[0] / l, v[1] / l, v[2] / l])
}

fn radius(v: Option<f64>, key: &str) -> Result<f64> {
    let r = v.ok_or_else(|| anyhow!("missing key `{key}` (mm)"))?;
    if !(r.is_finite() && r > 0.0) {
        bail!("`{key}` = {r} must be a finite positive length (mm)");
    }
    Ok(r)
}

impl ContactSpec {
    /// The keys given, by their file names, for the surface-belonging check.
    fn given(&self) -> Vec<&'static str> {
        [
            ("point", self.point.is_some()),
            ("normal", self.normal.is_some()),
            ("axis", self.axis.is_some()),
            ("centre", self.centre.is_some()),
            ("radius", self.radius.is_some()),
            ("mesh", self.mesh.is_some()),
            ("master_faces", self.master_faces.is_some()),
            ("stl", self.stl.is_some()),
            ("master_body", self.master_body.is_some()),
            ("reach", self.reach.is_some()),
        ]
        .iter()
        .filter(|(_, on)| *on)
        .map(|(k, _)| *k)
        .collect()
    }

    /// The rigid surface (`key` = `contact[i]` for messages; a master mesh
    /// file relative to `base_dir`).
    fn surface(&self, key: &str, base_dir: &Path) -> Result<RigidSurface> {
        let kind = self.surface.as_deref().ok_or_else(|| {
            anyhow!(
                "missing key `{key}.surface` (\"plane\", \"cylinder\", \"sphere\", \"mesh\", \"stl\" \
                 or \"body\")"
            )
        })?;
        let used: &[&str] = match kind {
            "plane" => &["point", "normal"],
            "cylinder" => &["point", "axis", "radius"],
            "sphere" => &["centre", "radius"],
            "mesh" => &["mesh", "master_faces"],
            "stl" => &["stl"],
            "body" => bail!("`{key}.surface` = \"body\" is a pair between bodies, built apart"),
            other => bail!(
                "`{key}.surface` = \"{other}\": expected \"plane\", \"cylinder\", \"sphere\", \"mesh\", \
                 \"stl\" or \"body\""
            ),
        };
        if let Some(k) = self.given().into_iter().find(|k| !used.contains(k)) {
            bail!(
                "`{key}.{k}` is not a key of a {kind} (its keys: {}): remove it",
                used.join(", ")
            );
        }
        let k = |name: &str| format!("{key}.{name}");
        if kind == "mesh" {
            return self.mesh_surface(key, base_dir);
        }
        if kind == "stl" {
            return self.stl_surface(key, base_dir);
        }
        Ok(match kind {
            "plane" => RigidSurface::Plane {
                point: finite3(self.point, &k("point"), "a point of the plane, mm")?,
                normal: unit(self.normal, &k("normal"), "normal towards the body")?,
            },
            "cylinder" => RigidSurface::Cylinder {
                point: finite3(self.point, &k("point"), "a point of the axis, mm")?,
                axis: unit(self.axis, &k("axis"), "axis direction")?,
                radius: radius(self.radius, &k("radius"))?,
            },
            _ => RigidSurface::Sphere {
                centre: finite3(self.centre, &k("centre"), "centre, mm")?,
                radius: radius(self.radius, &k("radius"))?,
            },
        })
    }

    /// `surface = "stl"`: the triangles read, checked to be a closed,
    /// outward-oriented surface, the search tree built.
    fn stl_surface(&self, key: &str, base_dir: &Path) -> Result<RigidSurface> {
        let file = self.stl.as_deref().ok_or_else(|| {
            anyhow!("missing key `{key}.stl` (the rigid master's triangle surface, an STL file)")
        })?;
        let path = base_dir.join(file);
        let triangles = pennate_io::stl::read_stl(&path)
            .with_context(|| format!("`{key}.stl` = \"{file}\""))?;
        let surface = TriangleSurface::new(&triangles)
            .map_err(|e| anyhow!("`{key}.stl` = \"{file}\" ({}): {e}", path.display()))?;
        Ok(RigidSurface::Triangles(TriangleMaster(Arc::new(surface))))
    }

    /// `surface = "mesh"`: the master mesh read, its face group checked to be
    /// boundary faces (a surface), the search tree built.
    fn mesh_surface(&self, key: &str, base_dir: &Path) -> Result<RigidSurface> {
        let file = self
            .mesh
            .as_deref()
            .ok_or_else(|| anyhow!("missing key `{key}.mesh` (the rigid master's EX mesh file)"))?;
        let path = base_dir.join(file);
        let region = pennate_io::ex::read_mesh(&path)
            .with_context(|| format!("`{key}.mesh` = \"{file}\""))?;
        let geometry = region
            .coordinates()
            .ok_or_else(|| anyhow!("`{key}.mesh`: {} has no coordinate field", path.display()))?;
        if region.mesh.dimension() != 3 {
            bail!(
                "`{key}.mesh`: {} has {}-D elements; give a volume mesh of the bone, whose \
                 boundary faces are the master surface",
                path.display(),
                region.mesh.dimension()
            );
        }
        let faces = match self.master_faces.as_deref() {
            Some(g) => face_group(&region.mesh, g, &format!("{key}.master_faces"))?,
            None => pennate_mesh::external_faces(&region.mesh, geometry),
        };
        let surface = MeshSurface::new(&region.mesh, geometry, &faces).map_err(|e| {
            let which = if self.master_faces.is_some() {
                "master_faces"
            } else {
                "mesh"
            };
            anyhow!("`{key}.{which}`: {e}")
        })?;
        Ok(RigidSurface::Mesh(MeshMaster(Arc::new(surface))))
    }

    fn method(&self, key: &str) -> Result<ContactMethod> {
        let updates = self.max_updates.unwrap_or(DEFAULT_MAX_UPDATES);
        match self.method.as_deref() {
            None | Some("augmented-lagrangian") => {
                if updates == 0 || updates > 1000 {
                    bail!("`{key}.max_updates` = {updates}: expected 1–1000");
                }
                Ok(ContactMethod::AugmentedLagrangian {
                    max_updates: updates,
                })
            }
            Some("penalty") => {
                if self.max_updates.is_some() {
                    bail!("`{key}.max_updates` does nothing with method = \"penalty\": remove it");
                }
                Ok(ContactMethod::Penalty)
            }
            Some(other) => bail!(
                "`{key}.method` = \"{other}\": expected \"augmented-lagrangian\" or \"penalty\""
            ),
        }
    }

    /// The library's pair, every key checked; `index` is the pair's place in
    /// the file (its default name `contact[index]`).
    pub fn to_pair(&self, index: usize, mesh: &Mesh, base_dir: &Path) -> Result<ContactPair> {
        let key = format!("contact[{index}]");
        let (faces, penalty, tolerance) = self.slave_and_scalars(&key, mesh)?;
        let motion = match self.motion {
            None => [0.0; 3],
            m => finite3(m, &format!("{key}.motion"), "mm")?,
        };
        Ok(ContactPair {
            name: self.name.clone().unwrap_or(key.clone()),
            faces,
            surface: self.surface(&key, base_dir)?,
            motion,
            penalty,
            method: self.method(&key)?,
            tolerance,
            quadrature: self.quadrature,
        })
    }

    /// The slave faces, the penalty (MPa/mm) and the tolerance (mm), checked.
    fn slave_and_scalars(&self, key: &str, mesh: &Mesh) -> Result<(Vec<FaceRef>, f64, f64)> {
        let face = self
            .face
            .as_deref()
            .ok_or_else(|| anyhow!("missing key `{key}.face` (the slave face group)"))?;
        let faces = face_group(mesh, face, &format!("{key}.face"))?;
        let penalty = self.penalty.ok_or_else(|| {
            anyhow!("missing key `{key}.penalty` (MPa/mm: pressure per mm of penetration)")
        })?;
        if !(penalty.is_finite() && penalty > 0.0) {
            bail!("`{key}.penalty` = {penalty} must be a finite positive number (MPa/mm)");
        }
        let tolerance = self.tolerance.unwrap_or(DEFAULT_CONTACT_TOLERANCE);
        if !(tolerance.is_finite() && tolerance > 0.0) {
            bail!("`{key}.tolerance` = {tolerance} must be a finite positive length (mm)");
        }
        if let Some(q) = self.quadrature
            && !(1..=10).contains(&q)
        {
            bail!("`{key}.quadrature` = {q}: expected 1–10 Gauss points per direction");
        }
        Ok((faces, penalty, tolerance))
    }

    /// Whether the pair is between two bodies (`surface = "body"`).
    pub fn is_body_pair(&self) -> bool {
        self.surface.as_deref() == Some("body")
    }

    /// `surface = "body"` with a rigid `master_body` ([`crate::body::RigidBody`]):
    /// a rigid pair whose master is the body's surface (the boundary faces of
    /// its mesh or `master_faces` of it, or its triangles), moving with the
    /// body's `motion`. Refused naming the key: keys of an analytic surface
    /// or a master file, the pair's own `motion` (the body's moves it).
    pub fn to_rigid_body_pair(
        &self,
        index: usize,
        mesh: &Mesh,
        master: &crate::body::RigidBody,
    ) -> Result<ContactPair> {
        let key = format!("contact[{index}]");
        if let Some(k) = self
            .given()
            .into_iter()
            .find(|k| !["master_body", "master_faces"].contains(k))
        {
            bail!(
                "`{key}.{k}` is not a key of a pair on a body (its keys: master_body, master_faces): remove it"
            );
        }
        if self.motion.is_some() {
            bail!(
                "`{key}.motion`: rigid body '{}' moves by its own `body[{}].motion`: remove the pair's",
                master.name,
                master.index
            );
        }
        let (faces, penalty, tolerance) = self.slave_and_scalars(&key, mesh)?;
        Ok(ContactPair {
            name: self.name.clone().unwrap_or(key.clone()),
            faces,
            surface: master.master_surface(self.master_faces.as_deref(), &key)?,
            motion: master.motion,
            penalty,
            method: self.method(&key)?,
            tolerance,
            quadrature: self.quadrature,
        })
    }

    /// `surface = "body"`: the pair between the body of the slave faces and
    /// `master_body` (one of `bodies`), whose master faces are `master_faces`
    /// (default: every boundary face of the master body). Refused naming the
    /// key: no [[body]] tables, a master body that is not one of them, a
    /// missing group, keys of a rigid surface, `motion` (the master moves
    /// with its body).
    pub fn to_body_pair(
        &self,
        index: usize,
        mesh: &Mesh,
        geometry: &Field,
        bodies: &[String],
    ) -> Result<BodyPair> {
        let key = format!("contact[{index}]");
        if bodies.is_empty() {
            bail!(
                "`{key}.surface` = \"body\" presses one [[body]] on another: add [[body]] tables"
            );
        }
        if let Some(k) = self
            .given()
            .into_iter()
            .find(|k| !["master_body", "master_faces", "reach"].contains(k))
        {
            bail!(
                "`{key}.{k}` is not a key of a body pair (its keys: master_body, master_faces, \
                 reach): remove it"
            );
        }
        if let Some(r) = self.reach
            && !(r.is_finite() && r >= 0.0)
        {
            bail!("`{key}.reach` = {r} must be a finite length ≥ 0 (mm)");
        }
        if self.motion.is_some() {
            bail!(
                "`{key}.motion` is for rigid surfaces: a master body moves with its own solution"
            );
        }
        let (slave, penalty, tolerance) = self.slave_and_scalars(&key, mesh)?;
        let master_body = self.master_body.clone().ok_or_else(|| {
            anyhow!(
                "missing key `{key}.master_body` (the body pressed on: {})",
                bodies.join(", ")
            )
        })?;
        if !bodies.contains(&master_body) {
            bail!(
                "`{key}.master_body` = \"{master_body}\": no [[body]] of that name (bodies: {})",
                bodies.join(", ")
            );
        }
        let own: std::collections::HashSet<usize> = mesh
            .group(&master_body)
            .map(|g| g.elements.iter().copied().collect())
            .unwrap_or_default();
        let master = match self.master_faces.as_deref() {
            Some(g) => {
                let faces = face_group(mesh, g, &format!("{key}.master_faces"))?;
                if let Some(f) = faces.iter().find(|f| !own.contains(&f.element)) {
                    bail!(
                        "`{key}.master_faces` = \"{g}\": element {} is not in body '{master_body}'",
                        mesh.element(f.element).id
                    );
                }
                faces
            }
            None => pennate_mesh::external_faces(mesh, geometry)
                .into_iter()
                .filter(|f| own.contains(&f.element))
                .collect(),
        };
        let slave_element = slave[0].element;
        let slave_body = bodies
            .iter()
            .find(|b| {
                mesh.group(b)
                    .is_some_and(|g| g.elements.contains(&slave_element))
            })
            .cloned()
            .unwrap_or_else(|| "slave".into());
        Ok(BodyPair {
            name: self.name.clone().unwrap_or(key.clone()),
            slave_body,
            master_body,
            slave,
            master,
            penalty,
            method: self.method(&key)?,
            tolerance,
            quadrature: self.quadrature,
            reach: self.reach,
        })
    }
}
