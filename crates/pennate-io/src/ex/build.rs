//! What the EX reader collects from one or more files before anything is built
//! (nodes, elements and groups by identifier, field declarations, element field
//! templates with scale factors), and the conversion of it into a
//! [`pennate_mesh::Region`].
//!
//! Building at the end, not while reading, is what lets an `.exelem` be read
//! before or after its `.exnode`, nodes be merged from several files, and legacy
//! `Value indices:` be resolved against each node's own derivative list.

use std::collections::{BTreeSet, HashMap};
use std::sync::Arc;

use pennate_mesh::{
    Basis, CoordinateSystem, Element, ElementFieldDef, ElementFieldTemplate, FaceRef, Field,
    FieldKind, LowerMesh, Mesh, NodeFieldTemplate, PointField, PointSet, Region, ScaleFactorSet,
    Term, ValueLabel,
};

use crate::format_error::FormatError;

pub(crate) type Result<T> = std::result::Result<T, FormatError>;

/// Where something was read: file index (into [`Builder::files`]) and line.
#[derive(Clone, Copy, Debug, Default)]
pub(crate) struct Src {
    pub file: usize,
    pub line: usize,
}

#[derive(Clone, Debug)]
pub(crate) struct FieldDecl {
    pub name: String,
    pub kind: FieldKind,
    pub cs: CoordinateSystem,
    pub components: Vec<String>,
}

/// One node (or data point) and the fields defined at it.
#[derive(Clone, Debug)]
pub(crate) struct NodeRec {
    pub id: u32,
    /// (field declaration, parameter layout, values in EX order).
    pub fields: Vec<(usize, Arc<NodeFieldTemplate>, Vec<f64>)>,
    pub src: Src,
}

#[derive(Clone, Debug, Default)]
pub(crate) struct Nodeset {
    pub recs: Vec<NodeRec>,
    pub lookup: HashMap<u32, usize>,
}

impl Nodeset {
    pub fn get_or_create(&mut self, id: u32, src: Src) -> usize {
        if let Some(&i) = self.lookup.get(&id) {
            return i;
        }
        self.recs.push(NodeRec {
            id,
            fields: Vec::new(),
            src,
        });
        self.lookup.insert(id, self.recs.len() - 1);
        self.recs.len() - 1
    }
}

/// A nodal parameter named by a term of a legacy template: either a label with a
/// version, or a legacy 1-based index into the node's component values that can
/// only be resolved against each node's derivative list.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) enum TermParam {
    Label(ValueLabel, u16),
    LegacyIndex(u32),
}

#[derive(Clone, Debug, PartialEq, Eq, Hash)]
pub(crate) struct RawTerm {
    pub local_node: usize,
    pub param: TermParam,
    /// Field-local 0-based scale factor indices.
    pub scale_factors: Vec<usize>,
}

/// A component template as read; resolved to an [`ElementFieldTemplate`] at once
/// when it uses only labels.
#[derive(Clone, Debug)]
pub(crate) enum CompTemplate {
    Resolved(Arc<ElementFieldTemplate>),
    Legacy {
        basis: Arc<Basis>,
        functions: Arc<Vec<Vec<RawTerm>>>,
    },
}

#[derive(Clone, Debug)]
pub(crate) struct ElemFieldRec {
    pub comps: Vec<CompTemplate>,
    pub scale_factors: Vec<f64>,
    pub sets: Vec<ScaleFactorSet>,
}

#[derive(Clone, Debug)]
pub(crate) struct ElemRec {
    pub id: u32,
    /// Global node identifiers of the element's local nodes.
    pub nodes: Vec<u32>,
    /// Face element identifiers per local face, 0 where none.
    pub faces: Vec<u32>,
    pub fields: Vec<(usize, ElemFieldRec)>,
    pub src: Src,
}

#[derive(Clone, Debug, Default)]
pub(crate) struct MeshRec {
    pub recs: Vec<ElemRec>,
    pub lookup: HashMap<u32, usize>,
}

impl MeshRec {
    pub fn get_or_create(&mut self, id: u32, src: Src) -> usize {
        if let Some(&i) = self.lookup.get(&id) {
            return i;
        }
        self.recs.push(ElemRec {
            id,
            nodes: Vec::new(),
            faces: Vec::new(),
            fields: Vec::new(),
            src,
        });
        self.lookup.insert(id, self.recs.len() - 1);
        self.recs.len() - 1
    }
}

#[derive(Clone, Debug, Default)]
pub(crate) struct GroupRec {
    pub name: String,
    pub nodes: BTreeSet<u32>,
    pub datapoints: BTreeSet<u32>,
    /// Element identifiers per mesh dimension (index 1..=3).
    pub elements: [BTreeSet<u32>; 4],
}

/// Everything read so far, across files.
#[derive(Debug, Default)]
pub(crate) struct Builder {
    pub files: Vec<String>,
    pub region_path: Option<String>,
    pub decls: Vec<FieldDecl>,
    pub nodes: Nodeset,
    pub datapoints: Nodeset,
    /// Meshes by dimension (index 1..=3).
    pub meshes: [MeshRec; 4],
    pub groups: Vec<GroupRec>,
}

impl Builder {
    pub fn is_empty(&self) -> bool {
        self.decls.is_empty()
            && self.nodes.recs.is_empty()
            && self.datapoints.recs.is_empty()
            && self.meshes.iter().all(|m| m.recs.is_empty())
            && self.groups.is_empty()
    }

    pub fn group_index(&mut self, name: &str) -> usize {
        if let Some(i) = self.groups.iter().position(|g| g.name == name) {
            return i;
        }
        self.groups.push(GroupRec {
            name: name.to_string(),
            ..Default::default()
        });
        self.groups.len() - 1
    }

    fn err(&self, src: Src, message: impl Into<String>) -> FormatError {
        let file = self
            .files
            .get(src.file)
            .map(String::as_str)
            .unwrap_or("<input>");
        FormatError::syntax(file, src.line, message)
    }

    /// Builds the region: the highest-dimensional mesh with elements becomes the
    /// region's mesh, lower ones its face/line meshes.
    pub fn build(mut self) -> Result<Region> {
        // Zinc keeps nodes and elements in identifier order whatever the file order
        for set in [&mut self.nodes, &mut self.datapoints] {
            set.recs.sort_by_key(|r| r.id);
            set.lookup = set
                .recs
                .iter()
                .enumerate()
                .map(|(i, r)| (r.id, i))
                .collect();
        }
        for m in self.meshes.iter_mut() {
            m.recs.sort_by_key(|r| r.id);
            m.lookup = m.recs.iter().enumerate().map(|(i, r)| (r.id, i)).collect();
        }
        let top = (1..=3).rev().find(|&d| !self.meshes[d].recs.is_empty());
        let dim = top.unwrap_or(3);
        let mut mesh = Mesh::new(dim);
        let mut node_index: HashMap<u32, usize> = HashMap::new();
        for rec in &self.nodes.recs {
            let i = mesh
                .add_node(rec.id)
                .map_err(|e| self.err(rec.src, e.to_string()))?;
            node_index.insert(rec.id, i);
        }
        // fields used on nodes or top-dimensional elements, in declaration order
        let mut used = vec![false; self.decls.len()];
        for rec in &self.nodes.recs {
            for (d, _, _) in &rec.fields {
                used[*d] = true;
            }
        }
        if let Some(t) = top {
            for rec in &self.meshes[t].recs {
                for (d, _) in &rec.fields {
                    used[*d] = true;
                }
            }
        }
        for d in (1..dim).rev() {
            if let Some(rec) = self.meshes[d].recs.iter().find(|r| !r.fields.is_empty()) {
                let decl = &self.decls[rec.fields[0].0];
                return Err(self.err(
                    rec.src,
                    format!(
                        "field `{}` is defined on {d}-D element {}, but pennate keeps fields \
                         only on the highest-dimensional ({dim}-D) mesh; define it on the \
                         {dim}-D elements instead",
                        decl.name, rec.id
                    ),
                ));
            }
        }
        let mut field_of_decl: Vec<Option<usize>> = vec![None; self.decls.len()];
        let mut fields: Vec<Field> = Vec::new();
        for (d, decl) in self.decls.iter().enumerate() {
            if used[d] {
                let names: Vec<&str> = decl.components.iter().map(String::as_str).collect();
                field_of_decl[d] = Some(fields.len());
                fields.push(Field::new(&decl.name, decl.kind, decl.cs, &names));
            }
        }
        for (n, rec) in self.nodes.recs.iter().enumerate() {
            for (d, t, values) in &rec.fields {
                let f = &mut fields[field_of_decl[*d].expect("used field")];
                f.define_node(n, t.clone());
                let range = f.node_dofs(n);
                f.values_mut()[range].copy_from_slice(values);
            }
        }
        if let Some(t) = top {
            let mut template_cache: HashMap<ElementFieldTemplate, Arc<ElementFieldTemplate>> =
                HashMap::new();
            for rec in &self.meshes[t].recs {
                let nodes: Vec<usize> = rec.nodes.iter().map(|id| node_index[id]).collect();
                let e = mesh
                    .add_element(rec.id, nodes)
                    .map_err(|err| self.err(rec.src, err.to_string()))?;
                mesh.element_mut(e).faces = rec.faces.clone();
                for (d, fr) in &rec.fields {
                    let fi = field_of_decl[*d].expect("used field");
                    let templates = fr
                        .comps
                        .iter()
                        .enumerate()
                        .map(|(c, ct)| {
                            self.resolve(ct, rec, *d, c, &node_index, &mut template_cache)
                        })
                        .collect::<Result<Vec<_>>>()?;
                    let def = ElementFieldDef {
                        templates,
                        scale_factors: fr.scale_factors.clone(),
                        scale_factor_sets: fr.sets.clone(),
                    };
                    fields[fi]
                        .define_element(&mesh, e, def)
                        .map_err(|err| self.err(rec.src, err.to_string()))?;
                }
            }
        }
        for d in (1..dim).rev() {
            if self.meshes[d].recs.is_empty() {
                continue;
            }
            let mut lower = LowerMesh {
                dimension: d,
                elements: Vec::new(),
            };
            for rec in &self.meshes[d].recs {
                lower.elements.push(Element {
                    id: rec.id,
                    nodes: rec.nodes.iter().map(|id| node_index[id]).collect(),
                    faces: rec.faces.clone(),
                });
            }
            mesh.lower.push(lower);
        }
        // groups; faces of the top mesh are also given as element faces
        let mut face_parents: HashMap<u32, FaceRef> = HashMap::new();
        if dim > 1 {
            for e in 0..mesh.element_count() {
                for (k, &f) in mesh.element(e).faces.iter().enumerate() {
                    if f != 0 {
                        face_parents.entry(f).or_insert(FaceRef {
                            element: e,
                            face: k as u8,
                        });
                    }
                }
            }
        }
        for g in &self.groups {
            // Data point membership is not part of pennate's model (PointSet has no
            // groups): a group of data points only, as every legacy .exdata file
            // has, is not kept; a mixed group keeps its nodes and elements.
            let has_mesh_members = !g.nodes.is_empty() || g.elements.iter().any(|e| !e.is_empty());
            if !g.datapoints.is_empty() && !has_mesh_members {
                continue;
            }
            let grp = mesh.group_mut(&g.name);
            grp.nodes = g.nodes.iter().map(|id| node_index[id]).collect();
            grp.nodes.sort_unstable();
            for d in 1..=3usize {
                if g.elements[d].is_empty() {
                    continue;
                }
                if d == dim {
                    continue;
                }
                grp.lower_ids
                    .push((d, g.elements[d].iter().copied().collect()));
                if d + 1 == dim {
                    let mut faces: Vec<FaceRef> = g.elements[d]
                        .iter()
                        .filter_map(|id| face_parents.get(id).copied())
                        .collect();
                    faces.sort_unstable();
                    grp.faces = faces;
                }
            }
            let lookup: HashMap<u32, usize> = (0..mesh.element_count())
                .map(|e| (mesh.element(e).id, e))
                .collect();
            let grp = mesh.group_mut(&g.name);
            grp.elements = g.elements[dim].iter().map(|id| lookup[id]).collect();
            grp.elements.sort_unstable();
        }
        let datapoints = self.build_datapoints()?;
        Ok(Region {
            path: self.region_path.clone().unwrap_or_else(|| "/".to_string()),
            mesh,
            fields,
            datapoints,
        })
    }

    fn resolve(
        &self,
        ct: &CompTemplate,
        rec: &ElemRec,
        decl: usize,
        component: usize,
        node_index: &HashMap<u32, usize>,
        cache: &mut HashMap<ElementFieldTemplate, Arc<ElementFieldTemplate>>,
    ) -> Result<Arc<ElementFieldTemplate>> {
        let (basis, functions) = match ct {
            CompTemplate::Resolved(t) => return Ok(t.clone()),
            CompTemplate::Legacy { basis, functions } => (basis, functions),
        };
        let mut out = Vec::with_capacity(functions.len());
        for terms in functions.iter() {
            let mut fterms = Vec::with_capacity(terms.len());
            for t in terms {
                let (label, version) = match t.param {
                    TermParam::Label(l, v) => (l, v),
                    TermParam::LegacyIndex(i) => {
                        let nid = *rec.nodes.get(t.local_node).ok_or_else(|| {
                            self.err(
                                rec.src,
                                format!(
                                    "element {}: template refers to local node {} but the \
                                     element lists {} nodes",
                                    rec.id,
                                    t.local_node + 1,
                                    rec.nodes.len()
                                ),
                            )
                        })?;
                        self.legacy_label(rec, decl, component, nid, i, node_index)?
                    }
                };
                fterms.push(Term {
                    local_node: t.local_node,
                    label,
                    version,
                    scale_factors: t.scale_factors.clone(),
                });
            }
            out.push(fterms);
        }
        let t = ElementFieldTemplate {
            basis: basis.clone(),
            functions: out,
        };
        Ok(cache
            .entry(t.clone())
            .or_insert_with(|| Arc::new(t))
            .clone())
    }

    /// Resolves a legacy `Value indices:` entry (1-based position in the node's
    /// component values, derivatives within versions as CMISS wrote them).
    fn legacy_label(
        &self,
        rec: &ElemRec,
        decl: usize,
        component: usize,
        node_id: u32,
        index: u32,
        _node_index: &HashMap<u32, usize>,
    ) -> Result<(ValueLabel, u16)> {
        let name = &self.decls[decl].name;
        let node = self
            .nodes
            .lookup
            .get(&node_id)
            .map(|&i| &self.nodes.recs[i])
            .and_then(|n| n.fields.iter().find(|(d, _, _)| *d == decl));
        let Some((_, t, _)) = node else {
            return Err(self.err(
                rec.src,
                format!(
                    "element {}: field `{name}` is not defined at node {node_id}, which the \
                     element uses",
                    rec.id
                ),
            ));
        };
        let labels = &t.components[component];
        let nl = labels.len();
        let versions = labels.first().map(|l| l.1).unwrap_or(1);
        let k = index as usize - 1;
        if nl == 0 || labels.iter().any(|l| l.1 != versions) || k >= nl * versions as usize {
            return Err(self.err(
                rec.src,
                format!(
                    "element {}: field `{name}` component {} uses value index {index} of node \
                     {node_id}, which has {} values",
                    rec.id,
                    component + 1,
                    t.components[component]
                        .iter()
                        .map(|l| l.1 as usize)
                        .sum::<usize>()
                ),
            ));
        }
        Ok((labels[k % nl].0, (k / nl) as u16))
    }

    fn build_datapoints(&self) -> Result<Option<PointSet>> {
        if self.datapoints.recs.is_empty() {
            return Ok(None);
        }
        let recs = &self.datapoints.recs;
        let mut set = PointSet {
            ids: recs.iter().map(|r| r.id).collect(),
            fields: Vec::new(),
        };
        for (d, decl) in self.decls.iter().enumerate() {
            let defined: Vec<Option<&Vec<f64>>> = recs
                .iter()
                .map(|r| {
                    r.fields
                        .iter()
                        .find(|(fd, _, _)| *fd == d)
                        .map(|(_, _, v)| v)
                })
                .collect();
            if defined.iter().all(Option::is_none) {
                continue;
            }
            let nc = decl.components.len();
            let mut values = Vec::with_capacity(recs.len() * nc);
            for (r, v) in recs.iter().zip(&defined) {
                let Some(v) = v else {
                    return Err(self.err(
                        r.src,
                        format!(
                            "data point {} lacks field `{}`, which other data points have; \
                             pennate needs every data point field on every point",
                            r.id, decl.name
                        ),
                    ));
                };
                let t = &r
                    .fields
                    .iter()
                    .find(|(fd, _, _)| *fd == d)
                    .expect("defined")
                    .1;
                if t.components
                    .iter()
                    .any(|c| c.len() != 1 || c[0] != (ValueLabel::Value, 1))
                {
                    return Err(self.err(
                        r.src,
                        format!(
                            "data point {}: field `{}` has derivatives or versions; data point \
                             fields must hold one value per component",
                            r.id, decl.name
                        ),
                    ));
                }
                values.extend_from_slice(v);
            }
            set.fields.push(PointField {
                name: decl.name.clone(),
                kind: decl.kind,
                component_names: decl.components.clone(),
                values,
            });
        }
        Ok(Some(set))
    }
}
