//! EX version 3 output, laid out as cmlibs.zinc 4.x writes it
//! (`src/finite_element/export_finite_element.cpp`): nodes, then 1-D, 2-D and
//! 3-D meshes, then data points, then groups; templates defined on first use and
//! re-activated by name; values as `%22.15e`.

use std::collections::HashMap;
use std::fmt::Write as _;
use std::path::Path;
use std::sync::Arc;

use pennate_mesh::faces::face_corner_nodes;
use pennate_mesh::{
    CoordinateSystem, ElementFieldTemplate, FaceRef, Field, FieldKind, NodeFieldTemplate, PointSet,
    Region,
};

use crate::atomic::write_atomic;
use crate::format_error::{FormatError, c_exp};

type Result<T> = std::result::Result<T, FormatError>;

/// Writes `region` to `path` (atomically: the file appears complete or not at all).
pub fn write_region(path: &Path, region: &Region) -> Result<()> {
    let name = path.display().to_string();
    let text = region_text(region, &name)?;
    write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))
}

/// The EX text of `region`.
pub fn region_to_string(region: &Region) -> Result<String> {
    region_text(region, "<output>")
}

/// Writes a point set alone as an EX file of data points.
pub fn write_datapoints(path: &Path, points: &PointSet) -> Result<()> {
    let name = path.display().to_string();
    let text = datapoints_text(points, &name)?;
    write_atomic(path, |w| w.write_all(text.as_bytes())).map_err(|e| FormatError::io(path, e))
}

/// The EX text of a point set (`!#nodeset datapoints`).
pub fn datapoints_to_string(points: &PointSet) -> Result<String> {
    datapoints_text(points, "<output>")
}

pub(crate) fn datapoints_text(points: &PointSet, file: &str) -> Result<String> {
    let mut w = Writer::new(file);
    w.out.push_str("EX Version: 3\nRegion: /\n");
    w.datapoints(points)?;
    Ok(w.out)
}

fn kind_name(k: FieldKind) -> &'static str {
    match k {
        FieldKind::Coordinate => "coordinate",
        FieldKind::Anatomical => "anatomical",
        FieldKind::General => "field",
    }
}

fn cs_text(cs: CoordinateSystem) -> String {
    match cs {
        CoordinateSystem::RectangularCartesian => "rectangular cartesian".into(),
        CoordinateSystem::CylindricalPolar => "cylindrical polar".into(),
        CoordinateSystem::SphericalPolar => "spherical polar".into(),
        CoordinateSystem::ProlateSpheroidal { focus } => {
            format!("prolate spheroidal, focus={}", c_exp(focus))
        }
        CoordinateSystem::OblateSpheroidal { focus } => {
            format!("oblate spheroidal, focus={}", c_exp(focus))
        }
        CoordinateSystem::Fibre => "fibre".into(),
    }
}

const SHAPES: [&str; 3] = ["line", "line*line", "line*line*line"];

fn mesh_header(d: usize) -> String {
    if d >= 2 {
        format!(
            "!#mesh mesh{d}d, dimension={d}, face mesh=mesh{}d, nodeset=nodes\n",
            d - 1
        )
    } else {
        format!("!#mesh mesh{d}d, dimension={d}, nodeset=nodes\n")
    }
}

/// Zinc's compact identifier ranges: `1..9,19..21`, at most 10 numbers a line.
fn write_ranges(out: &mut String, ids: &[u32]) {
    let mut sorted = ids.to_vec();
    sorted.sort_unstable();
    sorted.dedup();
    let mut ranges: Vec<(u32, u32)> = Vec::new();
    for id in sorted {
        match ranges.last_mut() {
            Some(r) if r.1.checked_add(1) == Some(id) => r.1 = id,
            _ => ranges.push((id, id)),
        }
    }
    let mut columns = 0;
    for (a, b) in &ranges {
        if columns >= 10 {
            out.push_str(",\n");
            columns = 0;
        } else if columns > 0 {
            out.push(',');
        }
        let _ = write!(out, "{a}");
        columns += 1;
        if a < b {
            let _ = write!(out, "..{b}");
            columns += 1;
        }
    }
    if columns > 0 {
        out.push('\n');
    }
}

/// Whether `s` is a valid Zinc `identifiers=` list for `count` scale factors:
/// `type(id,id,…) type(…)`, element types with identifier 0.
fn valid_identifiers(s: &str, count: usize) -> bool {
    let mut n = 0usize;
    let mut rest = s.trim();
    while !rest.is_empty() {
        let Some((ty, after)) = rest.split_once('(') else {
            return false;
        };
        let ty = ty.trim();
        if !matches!(
            ty,
            "element_general"
                | "element_patch"
                | "global_general"
                | "global_patch"
                | "node_general"
                | "node_patch"
        ) {
            return false;
        }
        let Some((ids, after)) = after.split_once(')') else {
            return false;
        };
        for id in ids.split(',') {
            match id.trim().parse::<u32>() {
                Ok(v) if !(ty.starts_with("element") && v != 0) => n += 1,
                _ => return false,
            }
        }
        rest = after.trim_start();
    }
    n == count
}

fn check_name(file: &str, what: &str, name: &str, bad: &[char]) -> Result<()> {
    if name.trim().is_empty()
        || name.trim() != name
        || name.contains(|c: char| c == '\n' || c == '\r' || bad.contains(&c))
    {
        return Err(FormatError::invalid(
            file,
            format!(
                "{what} `{name}` cannot be written to an EX file (empty, padded, or contains one of {bad:?} or a line break)"
            ),
        ));
    }
    Ok(())
}

/// One scale factor set of one element as written.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct SetHeader {
    name: String,
    identifiers: String,
    count: usize,
}

/// (field index, template per component, scale factor set position per component).
type FieldLayout = (usize, Vec<Arc<ElementFieldTemplate>>, Vec<Option<usize>>);

/// The fields defined at a node with their parameter layouts.
type NodeKey = Vec<(usize, Arc<NodeFieldTemplate>)>;

/// What makes two top-dimensional elements share an element template.
#[derive(Clone, Debug, PartialEq, Eq, Hash)]
struct ElemKey {
    node_count: usize,
    /// (field index, template per component, set position per component).
    fields: Vec<FieldLayout>,
    sets: Vec<SetHeader>,
}

struct ElemLayout {
    key: ElemKey,
    /// Per set: the element-global scale factor offset and the values.
    set_values: Vec<Vec<f64>>,
    /// Per (field, component): the field-local index of the set's first factor.
    set_start: Vec<Vec<usize>>,
}

struct Writer {
    file: String,
    out: String,
    node_templates: usize,
    elem_templates: usize,
}

impl Writer {
    fn new(file: &str) -> Writer {
        Writer {
            file: file.to_string(),
            out: String::new(),
            node_templates: 0,
            elem_templates: 0,
        }
    }

    fn invalid(&self, message: impl Into<String>) -> FormatError {
        FormatError::invalid(&self.file, message)
    }

    fn value(&mut self, v: f64, what: impl FnOnce() -> String) -> Result<()> {
        if !v.is_finite() {
            return Err(self.invalid(format!(
                "{} is {v}; EX files hold finite values only",
                what()
            )));
        }
        let _ = write!(self.out, " {:>22}", c_exp(v));
        Ok(())
    }

    fn field_header(
        &mut self,
        i: usize,
        name: &str,
        kind: FieldKind,
        cs: CoordinateSystem,
        n: usize,
    ) {
        let _ = writeln!(
            self.out,
            "{i}) {name}, {}, {}, real, #Components={n}",
            kind_name(kind),
            cs_text(cs)
        );
    }

    fn datapoints(&mut self, points: &PointSet) -> Result<()> {
        if points.is_empty() {
            return Ok(());
        }
        for f in &points.fields {
            check_name(&self.file, "field name", &f.name, &[','])?;
            for c in &f.component_names {
                check_name(&self.file, "component name", c, &['.'])?;
            }
            if f.values.len() != points.len() * f.component_count() {
                return Err(self.invalid(format!(
                    "data point field `{}` has {} values for {} points of {} components",
                    f.name,
                    f.values.len(),
                    points.len(),
                    f.component_count()
                )));
            }
        }
        self.out.push_str("!#nodeset datapoints\n");
        self.node_templates += 1;
        let name = format!("node{}", self.node_templates);
        let _ = writeln!(
            self.out,
            "Define node template: {name}\nShape. Dimension=0\n#Fields={}",
            points.fields.len()
        );
        for (i, f) in points.fields.iter().enumerate() {
            self.field_header(
                i + 1,
                &f.name,
                f.kind,
                CoordinateSystem::RectangularCartesian,
                f.component_count(),
            );
            for c in &f.component_names {
                let _ = writeln!(self.out, " {c}. #Values=1 (value)");
            }
        }
        let _ = writeln!(self.out, "Node template: {name}");
        for (p, id) in points.ids.iter().enumerate() {
            let _ = writeln!(self.out, "Node: {id}");
            for f in &points.fields {
                for (c, v) in f.point(p).iter().enumerate() {
                    self.value(*v, || {
                        format!("data point {id} field `{}` component {}", f.name, c + 1)
                    })?;
                    self.out.push('\n');
                }
            }
        }
        Ok(())
    }

    fn nodes(&mut self, region: &Region) -> Result<()> {
        let mesh = &region.mesh;
        if mesh.node_count() == 0 {
            return Ok(());
        }
        self.out.push_str("!#nodeset nodes\n");
        let mut templates: Vec<(NodeKey, String)> = Vec::new();
        let mut current: Option<usize> = None;
        for n in 0..mesh.node_count() {
            let key: NodeKey = region
                .fields
                .iter()
                .enumerate()
                .filter_map(|(fi, f)| f.node_template(n).map(|t| (fi, t.clone())))
                .collect();
            let t = match templates.iter().position(|(k, _)| *k == key) {
                Some(t) => t,
                None => {
                    self.node_templates += 1;
                    let name = format!("node{}", self.node_templates);
                    let _ = writeln!(
                        self.out,
                        "Define node template: {name}\nShape. Dimension=0\n#Fields={}",
                        key.len()
                    );
                    for (i, (fi, t)) in key.iter().enumerate() {
                        let f = &region.fields[*fi];
                        self.field_header(
                            i + 1,
                            &f.name,
                            f.kind,
                            f.coordinate_system,
                            f.component_count(),
                        );
                        for (c, labels) in t.components.iter().enumerate() {
                            let total: usize = labels.iter().map(|l| l.1 as usize).sum();
                            let list: Vec<String> = labels
                                .iter()
                                .map(|(l, v)| {
                                    if *v > 1 {
                                        format!("{}({v})", l.ex_name())
                                    } else {
                                        l.ex_name().to_string()
                                    }
                                })
                                .collect();
                            let _ = writeln!(
                                self.out,
                                " {}. #Values={total} ({})",
                                f.component_names()[c],
                                list.join(",")
                            );
                        }
                    }
                    templates.push((key.clone(), name));
                    templates.len() - 1
                }
            };
            if current != Some(t) {
                let _ = writeln!(self.out, "Node template: {}", templates[t].1);
                current = Some(t);
            }
            let id = mesh.node_id(n);
            let _ = writeln!(self.out, "Node: {id}");
            for (fi, t) in &templates[t].0 {
                let f = &region.fields[*fi];
                let range = f.node_dofs(n);
                let values = &f.values()[range];
                let mut k = 0;
                for (c, labels) in t.components.iter().enumerate() {
                    let nv: usize = labels.iter().map(|l| l.1 as usize).sum();
                    if nv == 0 {
                        return Err(self.invalid(format!(
                            "field `{}` component {} has no parameters at node {id}",
                            f.name,
                            c + 1
                        )));
                    }
                    for _ in 0..nv {
                        let v = values[k];
                        k += 1;
                        self.value(v, || format!("field `{}` at node {id}", f.name))?;
                    }
                    self.out.push('\n');
                }
            }
        }
        Ok(())
    }

    /// Scale factor sets, template key and set placement of one element.
    fn element_layout(&self, region: &Region, e: usize) -> Result<ElemLayout> {
        let el = region.mesh.element(e);
        let mut key = ElemKey {
            node_count: el.nodes.len(),
            fields: Vec::new(),
            sets: Vec::new(),
        };
        let mut set_values: Vec<Vec<f64>> = Vec::new();
        let mut set_start: Vec<Vec<usize>> = Vec::new();
        for (fi, f) in region.fields.iter().enumerate() {
            let Some(def) = f.element_def(e) else {
                continue;
            };
            let mut comp_sets = Vec::with_capacity(def.templates.len());
            let mut starts = Vec::with_capacity(def.templates.len());
            let partition_ok = !def.scale_factor_sets.is_empty()
                && def.scale_factor_sets.iter().map(|s| s.count).sum::<usize>()
                    == def.scale_factors.len();
            for t in &def.templates {
                let used: Vec<usize> = t
                    .functions
                    .iter()
                    .flatten()
                    .flat_map(|term| term.scale_factors.iter().copied())
                    .collect();
                if used.is_empty() {
                    comp_sets.push(None);
                    starts.push(0);
                    continue;
                }
                let lo = *used.iter().min().expect("non-empty");
                let hi = *used.iter().max().expect("non-empty");
                if hi >= def.scale_factors.len() {
                    return Err(self.invalid(format!(
                        "element {}: field `{}` uses scale factor {} of {}",
                        el.id,
                        f.name,
                        hi + 1,
                        def.scale_factors.len()
                    )));
                }
                // the declared set holding every factor the component uses, else all
                let mut chosen = (
                    0usize,
                    def.scale_factors.len(),
                    String::new(),
                    String::new(),
                );
                if partition_ok {
                    let mut start = 0;
                    for s in &def.scale_factor_sets {
                        if lo >= start && hi < start + s.count {
                            chosen = (start, s.count, s.name.clone(), s.identifiers.clone());
                            break;
                        }
                        start += s.count;
                    }
                }
                let (start, count, name, ids) = chosen;
                let ids = if valid_identifiers(&ids, count) {
                    ids
                } else {
                    format!("element_general({})", vec!["0"; count].join(","))
                };
                let values = def.scale_factors[start..start + count].to_vec();
                for v in &values {
                    if !v.is_finite() {
                        return Err(self.invalid(format!(
                            "element {}: field `{}` has scale factor {v}",
                            el.id, f.name
                        )));
                    }
                }
                // sets with identical identifiers and values are one set (Zinc keys
                // scale factors by template, so identical templates share them)
                let pos = match key.sets.iter().zip(&set_values).position(|(h, v)| {
                    h.identifiers == ids
                        && v.len() == values.len()
                        && v.iter()
                            .zip(&values)
                            .all(|(a, b)| a.to_bits() == b.to_bits())
                }) {
                    Some(p) => p,
                    None => {
                        let taken = |n: &str| key.sets.iter().any(|h| h.name == n);
                        let plain = !name.is_empty()
                            && name
                                .chars()
                                .all(|c| c.is_ascii_alphanumeric() || c == '_' || c == '.');
                        let name = if plain && !taken(&name) {
                            name
                        } else {
                            let mut k = key.sets.len() + 1;
                            while taken(&format!("scaling{k}")) {
                                k += 1;
                            }
                            format!("scaling{k}")
                        };
                        key.sets.push(SetHeader {
                            name,
                            identifiers: ids,
                            count,
                        });
                        set_values.push(values);
                        key.sets.len() - 1
                    }
                };
                comp_sets.push(Some(pos));
                starts.push(start);
            }
            key.fields.push((fi, def.templates.clone(), comp_sets));
            set_start.push(starts);
        }
        Ok(ElemLayout {
            key,
            set_values,
            set_start,
        })
    }

    fn define_element_template(
        &mut self,
        region: &Region,
        layout: &ElemLayout,
        dim: usize,
    ) -> String {
        self.elem_templates += 1;
        let name = format!("element{}", self.elem_templates);
        let key = &layout.key;
        let _ = writeln!(
            self.out,
            "Define element template: {name}\nShape. Dimension={dim}, {}\n#Scale factor sets={}",
            SHAPES[dim - 1],
            key.sets.len()
        );
        for s in &key.sets {
            let _ = writeln!(
                self.out,
                "  {}, #Scale factors={}, identifiers=\"{}\"",
                s.name, s.count, s.identifiers
            );
        }
        let _ = writeln!(
            self.out,
            "#Nodes={}\n#Fields={}",
            key.node_count,
            key.fields.len()
        );
        let offsets: Vec<usize> = key
            .sets
            .iter()
            .scan(0usize, |acc, s| {
                let o = *acc;
                *acc += s.count;
                Some(o)
            })
            .collect();
        for (i, ((fi, templates, sets), starts)) in
            key.fields.iter().zip(&layout.set_start).enumerate()
        {
            let f: &Field = &region.fields[*fi];
            self.field_header(
                i + 1,
                &f.name,
                f.kind,
                f.coordinate_system,
                f.component_count(),
            );
            for (c, t) in templates.iter().enumerate() {
                let _ = write!(
                    self.out,
                    " {}. {}, no modify, standard node based.",
                    f.component_names()[c],
                    t.basis.ex_name()
                );
                if let Some(s) = sets[c] {
                    let _ = write!(self.out, " scale factor set={}", key.sets[s].name);
                }
                let _ = writeln!(self.out, "\n  #Nodes={}", key.node_count);
                let shift = sets[c].map(|s| offsets[s] as i64 - starts[c] as i64);
                self.template_entries(t, shift);
            }
        }
        let _ = writeln!(self.out, "Element template: {name}");
        name
    }

    /// The basis-node entries of one component template (Zinc groups consecutive
    /// functions of one basis node that take terms from the same local nodes).
    fn template_entries(&mut self, t: &ElementFieldTemplate, sf_shift: Option<i64>) {
        let funcs = t.basis.functions();
        let n = t.functions.len();
        let mut f = 0;
        while f < n {
            let nodes_of =
                |g: usize| -> Vec<usize> { t.functions[g].iter().map(|x| x.local_node).collect() };
            let first = nodes_of(f);
            let mut end = f + 1;
            while end < n && funcs[end].node == funcs[f].node && nodes_of(end) == first {
                end += 1;
            }
            if first.is_empty() {
                self.out.push_str("  0");
            } else {
                let s: Vec<String> = first.iter().map(|k| (k + 1).to_string()).collect();
                let _ = write!(self.out, "  {}", s.join("+"));
            }
            let _ = writeln!(self.out, ". #Values={}", end - f);
            self.out.push_str("   Value labels:");
            for g in f..end {
                self.out.push(' ');
                if t.functions[g].is_empty() {
                    self.out.push_str("zero");
                } else {
                    let parts: Vec<String> = t.functions[g]
                        .iter()
                        .map(|term| {
                            if term.version > 0 {
                                format!("{}({})", term.label.ex_name(), term.version + 1)
                            } else {
                                term.label.ex_name().to_string()
                            }
                        })
                        .collect();
                    self.out.push_str(&parts.join("+"));
                }
            }
            self.out.push('\n');
            if let Some(shift) = sf_shift {
                self.out.push_str("   Scale factor indices:");
                for g in f..end {
                    self.out.push(' ');
                    if t.functions[g].is_empty() {
                        self.out.push('0');
                        continue;
                    }
                    let parts: Vec<String> = t.functions[g]
                        .iter()
                        .map(|term| {
                            if term.scale_factors.is_empty() {
                                "0".to_string()
                            } else {
                                let p: Vec<String> = term
                                    .scale_factors
                                    .iter()
                                    .map(|&i| (i as i64 + shift + 1).to_string())
                                    .collect();
                                p.join("*")
                            }
                        })
                        .collect();
                    self.out.push_str(&parts.join("+"));
                }
                self.out.push('\n');
            }
            f = end;
        }
    }

    fn faces_line(&mut self, faces: &[u32]) {
        if faces.iter().all(|&f| f == 0) {
            return;
        }
        self.out.push_str(" Faces:\n");
        for &f in faces {
            if f == 0 {
                self.out.push_str(" -1");
            } else {
                let _ = write!(self.out, " {f}");
            }
        }
        self.out.push('\n');
    }

    fn lower_mesh(&mut self, d: usize, elements: &[(u32, Vec<u32>)]) {
        self.out.push_str(&mesh_header(d));
        self.elem_templates += 1;
        let name = format!("element{}", self.elem_templates);
        let _ = writeln!(
            self.out,
            "Define element template: {name}\nShape. Dimension={d}, {}\n#Scale factor sets=0\n#Nodes=0\n#Fields=0\nElement template: {name}",
            SHAPES[d - 1]
        );
        for (id, faces) in elements {
            let _ = writeln!(self.out, "Element: {id}");
            self.faces_line(faces);
        }
    }
}

pub(crate) fn region_text(region: &Region, file: &str) -> Result<String> {
    let mut w = Writer::new(file);
    let mesh = &region.mesh;
    let dim = mesh.dimension();
    let path = if region.path.is_empty() {
        "/"
    } else {
        region.path.as_str()
    };
    if !path.starts_with('/') || path.contains('\n') {
        return Err(w.invalid(format!("region path `{path}` must start with `/`")));
    }
    for f in &region.fields {
        check_name(file, "field name", &f.name, &[','])?;
        for c in f.component_names() {
            check_name(file, "component name", c, &['.'])?;
        }
    }
    for g in &mesh.groups {
        check_name(file, "group name", &g.name, &[])?;
        if region.fields.iter().any(|f| f.name == g.name) {
            return Err(w.invalid(format!("group `{}` has the name of a field", g.name)));
        }
    }
    w.out.push_str("EX Version: 3\n");
    let _ = writeln!(w.out, "Region: {path}");
    w.nodes(region)?;

    // faces: those read from files plus new face elements for group faces
    let nfaces = 2 * dim;
    let mut faces: Vec<Vec<u32>> = (0..mesh.element_count())
        .map(|e| mesh.element(e).faces.clone())
        .collect();
    for (e, f) in faces.iter().enumerate() {
        if dim == 1 && f.iter().any(|&id| id != 0) {
            return Err(w.invalid(format!(
                "1-D element {} lists faces; 1-D meshes have no face mesh",
                mesh.element(e).id
            )));
        }
        if !f.is_empty() && f.len() != nfaces {
            return Err(w.invalid(format!(
                "element {} lists {} faces; a {dim}-D element has {nfaces}",
                mesh.element(e).id,
                f.len()
            )));
        }
    }
    let mut lower: HashMap<usize, Vec<(u32, Vec<u32>)>> = HashMap::new();
    for lm in &mesh.lower {
        if lm.dimension == 0 || lm.dimension >= dim {
            return Err(w.invalid(format!(
                "a {}-D face/line mesh cannot go with a {dim}-D mesh",
                lm.dimension
            )));
        }
        let list = lower.entry(lm.dimension).or_default();
        for el in &lm.elements {
            if el.faces.len() > 2 * lm.dimension || (lm.dimension == 1 && !el.faces.is_empty()) {
                return Err(w.invalid(format!(
                    "{}-D element {} lists {} faces",
                    lm.dimension,
                    el.id,
                    el.faces.len()
                )));
            }
            list.push((el.id, el.faces.clone()));
        }
    }
    let mut group_faces: Vec<Vec<u32>> = vec![Vec::new(); mesh.groups.len()];
    if dim > 1 {
        let face_list = lower.entry(dim - 1).or_default();
        let mut next_id = face_list.iter().map(|f| f.0).max().unwrap_or(0) + 1;
        let mut by_key: HashMap<Vec<usize>, u32> = HashMap::new();
        for (gi, g) in mesh.groups.iter().enumerate() {
            for fr in &g.faces {
                let FaceRef { element, face } = *fr;
                if element >= mesh.element_count() || face as usize >= nfaces {
                    return Err(w.invalid(format!(
                        "group `{}` has face {face} of element index {element}, which does not exist",
                        g.name
                    )));
                }
                let slot = &mut faces[element];
                if slot.is_empty() {
                    slot.resize(nfaces, 0);
                }
                let id = if slot[face as usize] != 0 {
                    slot[face as usize]
                } else {
                    let corner_key = region
                        .fields
                        .iter()
                        .find_map(|f| face_corner_nodes(mesh, f, *fr))
                        .map(|mut k| {
                            k.sort_unstable();
                            k.dedup();
                            k
                        });
                    let id = match corner_key.as_ref().and_then(|k| by_key.get(k)) {
                        Some(&id) => id,
                        None => {
                            let id = next_id;
                            next_id += 1;
                            face_list.push((id, Vec::new()));
                            if let Some(k) = corner_key {
                                by_key.insert(k, id);
                            }
                            id
                        }
                    };
                    faces[element][face as usize] = id;
                    id
                };
                group_faces[gi].push(id);
            }
        }
    }
    for d in 1..dim {
        if let Some(list) = lower.get(&d)
            && !list.is_empty()
        {
            let list = list.clone();
            w.lower_mesh(d, &list);
        }
    }
    if mesh.element_count() > 0 {
        w.out.push_str(&mesh_header(dim));
        let mut templates: Vec<(ElemKey, String)> = Vec::new();
        let mut current: Option<usize> = None;
        for e in 0..mesh.element_count() {
            let layout = w.element_layout(region, e)?;
            let t = match templates.iter().position(|(k, _)| *k == layout.key) {
                Some(t) => t,
                None => {
                    let name = w.define_element_template(region, &layout, dim);
                    templates.push((layout.key.clone(), name));
                    current = Some(templates.len() - 1);
                    templates.len() - 1
                }
            };
            if current != Some(t) {
                let _ = writeln!(w.out, "Element template: {}", templates[t].1);
                current = Some(t);
            }
            let el = mesh.element(e);
            let _ = writeln!(w.out, "Element: {}", el.id);
            w.faces_line(&faces[e]);
            if !el.nodes.is_empty() {
                w.out.push_str(" Nodes:\n");
                for &n in &el.nodes {
                    let _ = write!(w.out, " {}", mesh.node_id(n));
                }
                w.out.push('\n');
            }
            if !layout.set_values.is_empty() {
                w.out.push_str(" Scale factors:\n");
                let mut k = 0;
                for values in &layout.set_values {
                    for &v in values {
                        let _ = write!(w.out, " {:>22}", c_exp(v));
                        k += 1;
                        if k % 5 == 0 {
                            w.out.push('\n');
                        }
                    }
                    if k % 5 != 0 {
                        w.out.push('\n');
                    }
                }
            }
        }
    }
    if let Some(dp) = &region.datapoints {
        w.datapoints(dp)?;
    }
    // Zinc writes groups in name order (its field manager is sorted by name)
    let mut order: Vec<usize> = (0..mesh.groups.len()).collect();
    order.sort_by(|&a, &b| mesh.groups[a].name.cmp(&mesh.groups[b].name));
    for gi in order {
        let g = &mesh.groups[gi];
        let _ = writeln!(w.out, "Group name: {}", g.name);
        if !g.nodes.is_empty() {
            w.out.push_str("!#nodeset nodes\nNode group:\n");
            let ids: Vec<u32> = g.nodes.iter().map(|&n| mesh.node_id(n)).collect();
            write_ranges(&mut w.out, &ids);
        }
        for d in 1..=dim {
            let mut ids: Vec<u32> = if d == dim {
                g.elements.iter().map(|&e| mesh.element(e).id).collect()
            } else {
                g.lower_ids
                    .iter()
                    .filter(|(ld, _)| *ld == d)
                    .flat_map(|(_, v)| v.iter().copied())
                    .collect()
            };
            if d + 1 == dim {
                ids.extend(&group_faces[gi]);
            }
            if !ids.is_empty() {
                w.out.push_str(&mesh_header(d));
                w.out.push_str("Element group:\n");
                write_ranges(&mut w.out, &ids);
            }
        }
    }
    Ok(w.out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn ranges_as_zinc_writes_them() {
        let mut s = String::new();
        write_ranges(&mut s, &[1, 2, 3, 9, 19, 20, 21]);
        assert_eq!(s, "1..3,9,19..21\n");
        let mut s = String::new();
        write_ranges(&mut s, &(1..=24).step_by(2).collect::<Vec<_>>());
        assert_eq!(s, "1,3,5,7,9,11,13,15,17,19,\n21,23\n");
    }

    #[test]
    fn identifiers_are_checked() {
        assert!(valid_identifiers("global_general(1)", 1));
        assert!(valid_identifiers("node_general(1,2) global_general(3)", 3));
        assert!(!valid_identifiers("element_general(1,2)", 2));
        assert!(valid_identifiers("element_patch(0,0)", 2));
        assert!(!valid_identifiers("element_general", 4));
        assert!(!valid_identifiers("c.Hermite*c.Hermite", 16));
    }
}
