//! `[[body]]`: several bodies in one problem, each its own mesh (a generator
//! or a mesh file, the keys of `[mesh]`) placed by a translation, joined into
//! one mesh by `pennate_mesh::union::disjoint_union` (no node shared), their
//! groups named `BODY.GROUP` and each body a group `BODY`. Boundary conditions
//! and contact pairs name those groups; a `[[contact]]` with `surface =
//! "body"` presses a slave face group of one body against the boundary faces
//! of another (both deformable, `pennate_mech::BodyPair`). All bodies share
//! `[material]` and `[fibres]` (the solver holds one law).

use std::path::Path;

use anyhow::{Context, Result, anyhow, bail};
use pennate_mesh::ValueLabel;
use pennate_mesh::union::{UnionPart, disjoint_union};
use serde::{Deserialize, Serialize};

use crate::problem::{MeshBuild, MeshSpec};

/// `[[body]]`: one body.
#[derive(Clone, Debug, Default, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct BodySpec {
    /// `name`: the body's name (required; letters, digits, `_`, `-`), the
    /// prefix of its groups.
    pub name: Option<String>,
    /// `[body.mesh]`: the body's mesh, the keys of `[mesh]` (required).
    pub mesh: Option<MeshSpec>,
    /// `offset`: translation of the body's mesh (mm, default [0, 0, 0]).
    pub offset: Option<[f64; 3]>,
}

/// The bodies joined into one mesh (`base_dir`: mesh files' folder).
/// Refused naming `body[i].KEY`: a missing or repeated name, a name with
/// other characters, a missing mesh, a non-finite offset, bodies of
/// different interpolations (one pressure space for all).
pub fn build_bodies(bodies: &[BodySpec], base_dir: &Path) -> Result<MeshBuild> {
    let mut names: Vec<String> = Vec::new();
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
        if names.contains(&name) {
            bail!("`{key}.name` = \"{name}\": another [[body]] has that name");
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
    let (joined, _) = disjoint_union(&parts)?;
    Ok(MeshBuild {
        mesh: joined.mesh,
        geometry: joined.coordinates,
        basis,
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
