//! The EX grammar: a state machine over the tokens of Zinc's EX reader
//! (cmlibs/zinc `src/finite_element/import_finite_element.cpp`, `EXReader::read`),
//! covering EX version 3 (`Define node template`/`Define element template`), the
//! version 2 layout (top-level `Shape.`/`#Fields`) and the legacy CMGUI/CMISS
//! format (no version line, `Value index=`, `#Derivatives=`, `Value indices:`,
//! element identifiers as `element face line` triples, scale factor sets named by
//! their basis).
//!
//! Supported: real-valued, node-based fields on line/square/cube elements with the
//! bases of `pennate_mesh::Basis`, versions, zero and summed terms, products of
//! scale factors, face/line meshes, groups, data points. Everything else (string,
//! integer and element:xi values, constant/indexed fields, time sequences, element-
//! and grid-based parameters, simplex and polygon shapes, theta modification) is
//! refused with a message naming the file and line, never skipped.

use std::collections::HashMap;
use std::sync::Arc;

use pennate_mesh::{
    Basis, CoordinateSystem, ElementFieldTemplate, FieldKind, NodeFieldTemplate, ScaleFactorSet,
    Term, ValueLabel,
};

use super::build::{Builder, CompTemplate, ElemFieldRec, FieldDecl, RawTerm, Src, TermParam};
use super::lexer::{Cursor, Result};

/// Limits that keep hostile input from allocating without bound (no real EX file
/// comes near them).
const MAX_COMPONENTS: usize = 1024;
const MAX_VERSIONS: usize = 4096;
const MAX_FIELDS_IN_HEADER: usize = 4096;

#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Domain {
    None,
    Nodes { data: bool },
    Mesh { dim: usize },
}

#[derive(Clone, Debug)]
struct NodeTemplateField {
    decl: usize,
    template: Arc<NodeFieldTemplate>,
    /// Legacy files list derivatives within versions; Zinc and pennate store
    /// versions within derivatives.
    legacy_order: bool,
}

#[derive(Clone, Debug, Default)]
struct NodeTemplate {
    name: String,
    fields: Vec<NodeTemplateField>,
}

#[derive(Clone, Debug)]
struct SetDecl {
    name: String,
    count: usize,
    identifiers: String,
    offset: usize,
}

#[derive(Clone, Debug)]
struct ElemTemplateField {
    decl: usize,
    comps: Vec<CompTemplate>,
    /// Indices into the template's scale factor sets used by this field, in
    /// field-local order.
    used_sets: Vec<usize>,
}

#[derive(Clone, Debug, Default)]
struct ElemTemplate {
    name: String,
    dim: usize,
    node_count: usize,
    sets: Vec<SetDecl>,
    fields: Vec<ElemTemplateField>,
}

/// One component as read: basis, functions (element-global scale factor
/// indices) and the scale factor set it uses.
type RawComponent = (Arc<Basis>, Vec<Vec<RawTerm>>, Option<usize>);

pub(crate) struct Parser<'a, 'b> {
    c: Cursor<'a>,
    b: &'b mut Builder,
    file: usize,
    version: u32,
    region_set: bool,
    use_data: bool,
    domain: Domain,
    group: Option<usize>,
    node_templates: Vec<NodeTemplate>,
    node_template: Option<usize>,
    elem_templates: Vec<ElemTemplate>,
    elem_template: Option<usize>,
}

fn parse_kind(s: &str) -> Option<FieldKind> {
    match s {
        "coordinate" => Some(FieldKind::Coordinate),
        "anatomical" => Some(FieldKind::Anatomical),
        "field" => Some(FieldKind::General),
        _ => None,
    }
}

fn is_int_token(s: &str) -> bool {
    !s.is_empty() && s.bytes().all(|c| c.is_ascii_digit())
}

/// Joins the pieces of `d/ds1 (2) + d/ds3` into `d/ds1(2)+d/ds3`: whitespace is
/// dropped where it touches `+` or an opening bracket, or precedes a closing one
/// (Zinc's `nexttoken` treats it the same way).
fn glue(line: &str) -> String {
    let b: Vec<char> = line.chars().collect();
    let mut out = String::with_capacity(line.len());
    let mut i = 0;
    while i < b.len() {
        if b[i].is_whitespace() {
            let mut j = i;
            while j < b.len() && b[j].is_whitespace() {
                j += 1;
            }
            let prev = out.chars().last();
            let next = b.get(j).copied();
            let glue_it = matches!(prev, Some('+') | Some('(') | Some('*'))
                || matches!(next, Some('+') | Some('(') | Some(')') | Some('*'));
            if !glue_it && !out.is_empty() && next.is_some() {
                out.push(' ');
            }
            i = j;
        } else {
            out.push(b[i]);
            i += 1;
        }
    }
    out
}

impl<'a, 'b> Parser<'a, 'b> {
    pub fn new(name: &'a str, text: &'a [u8], b: &'b mut Builder, use_data: bool) -> Self {
        let file = b.files.len();
        b.files.push(name.to_string());
        Parser {
            c: Cursor::new(name, text),
            b,
            file,
            version: 1,
            region_set: false,
            use_data,
            domain: Domain::None,
            group: None,
            node_templates: Vec::new(),
            node_template: None,
            elem_templates: Vec::new(),
            elem_template: None,
        }
    }

    pub fn run(&mut self) -> Result<()> {
        loop {
            self.c.skip_ws();
            let Some(ch) = self.c.peek() else { break };
            match ch {
                b'R' => self.read_region()?,
                b'G' => self.read_group_name()?,
                b'S' => {
                    if self.version < 3 {
                        self.c.bump();
                        self.read_shape()?;
                    } else {
                        return Err(self.c.err(
                            "`Shape.` must be inside `Define node template:` or `Define element \
                             template:` in EX version 3",
                        ));
                    }
                }
                b'!' => {
                    self.c.bump();
                    self.read_comment_or_directive()?;
                }
                b'#' => {
                    if self.version >= 3 {
                        return Err(self.c.err(
                            "`#…` headers must be inside `Define node template:` or `Define \
                             element template:` in EX version 3",
                        ));
                    }
                    self.c.bump();
                    match self.domain {
                        Domain::Mesh { .. } => self.read_element_header(false)?,
                        Domain::Nodes { .. } => self.read_node_header(false)?,
                        Domain::None => {
                            return Err(self.c.err(
                                "field header before any `Region:`, `Group name:` or `Shape.`",
                            ));
                        }
                    }
                }
                b'D' => {
                    if self.version < 3 {
                        return Err(self.c.err(format!(
                            "unexpected {} in EX version {} file (`Define … template:` needs \
                             `EX Version: 3`)",
                            self.c.found(),
                            self.version
                        )));
                    }
                    self.read_define_template()?;
                }
                b'N' => self.read_node_or_template()?,
                b'E' => self.read_element_or_version()?,
                b'T' => {
                    return Err(self.c.err(
                        "time sequences (`Time sequence:`) are not supported by pennate; \
                         export a single time",
                    ));
                }
                b'V' => {
                    return Err(self.c.err(
                        "constant or indexed field values (`Values:`) are not supported by \
                         pennate",
                    ));
                }
                _ => {
                    return Err(self.c.err(format!(
                        "unexpected {} (expected `Region:`, `Group name:`, `Node:`, \
                         `Element:`, a `!#` directive or a header)",
                        self.c.found()
                    )));
                }
            }
        }
        Ok(())
    }

    // ----- region, group, directives -------------------------------------------------

    fn set_region(&mut self, path: &str, line: usize) -> Result<()> {
        match &self.b.region_path {
            Some(p) if p != path => {
                if self.b.is_empty() {
                    self.b.region_path = Some(path.to_string());
                } else {
                    return Err(self.c.err_at(
                        line,
                        format!(
                            "a second region `{path}` after `{p}`: pennate reads one region per \
                             model; write each region to its own file"
                        ),
                    ));
                }
            }
            Some(_) => {}
            None => self.b.region_path = Some(path.to_string()),
        }
        self.region_set = true;
        self.group = None;
        self.set_nodeset(self.use_data);
        Ok(())
    }

    fn clear_templates(&mut self) {
        self.node_templates.clear();
        self.node_template = None;
        self.elem_templates.clear();
        self.elem_template = None;
    }

    fn set_nodeset(&mut self, data: bool) {
        self.domain = Domain::Nodes { data };
        self.clear_templates();
        if self.version < 3 {
            self.node_templates.push(NodeTemplate::default());
            self.node_template = Some(0);
        }
    }

    fn set_mesh(&mut self, dim: usize) {
        self.domain = Domain::Mesh { dim };
        self.clear_templates();
    }

    fn read_region(&mut self) -> Result<()> {
        let line = self.c.line();
        self.c.literal("Region :")?;
        self.c.skip_blanks();
        let path = self.c.rest_of_line().trim().to_string();
        if !path.starts_with('/') {
            return Err(self.c.err_at(
                line,
                format!("region path must start with `/`, found `{path}`"),
            ));
        }
        self.set_region(&path, line)
    }

    fn read_group_name(&mut self) -> Result<()> {
        let line = self.c.line();
        self.c.literal("Group name :")?;
        self.c.skip_blanks();
        let name = self.c.rest_of_line().trim().to_string();
        if name.is_empty() {
            return Err(self
                .c
                .err_at(line, "missing group name after `Group name:`"));
        }
        if !self.region_set {
            if self.version >= 3 {
                return Err(self.c.err_at(
                    line,
                    "`Group name:` before `Region:` in an EX version 3 file",
                ));
            }
            self.set_region("/", line)?;
        }
        if self.b.decls.iter().any(|d| d.name == name) {
            return Err(self.c.err_at(
                line,
                format!("group `{name}` has the name of a field; names must be unique"),
            ));
        }
        self.group = Some(self.b.group_index(&name));
        Ok(())
    }

    fn read_comment_or_directive(&mut self) -> Result<()> {
        let line = self.c.line();
        let nodeset = self.c.try_literal("#nodeset");
        let mesh = !nodeset && self.c.try_literal("#mesh");
        if !(nodeset || mesh) {
            self.c.rest_of_line();
            return Ok(());
        }
        if !self.region_set {
            return Err(self.c.err_at(
                line,
                "`!#nodeset`/`!#mesh` directive before `Region:` or `Group name:`",
            ));
        }
        let name = self.c.string_token(b",;=", "nodeset or mesh name")?;
        let kv = self.c.key_values(true)?;
        if nodeset {
            let data = match name.as_str() {
                "nodes" => false,
                "datapoints" => true,
                _ => self.use_data,
            };
            self.set_nodeset(data);
        } else {
            let dim = kv
                .iter()
                .find(|(k, _)| k == "dimension")
                .and_then(|(_, v)| v.parse::<usize>().ok());
            let Some(dim) = dim.filter(|d| (1..=3).contains(d)) else {
                return Err(self.c.err_at(
                    line,
                    "missing or invalid `dimension=` (1, 2 or 3) in `!#mesh` directive",
                ));
            };
            if dim == 1 && kv.iter().any(|(k, _)| k == "face mesh") {
                return Err(self.c.err_at(line, "a 1-D mesh cannot have a face mesh"));
            }
            self.set_mesh(dim);
        }
        Ok(())
    }

    fn read_element_or_version(&mut self) -> Result<()> {
        if self.c.try_literal("EX Version :") {
            let line = self.c.line();
            if self.version > 1 {
                return Err(self.c.err_at(line, "`EX Version:` given twice"));
            }
            if self.region_set {
                return Err(self
                    .c
                    .err_at(line, "`EX Version:` must come first in the file"));
            }
            let v = self.c.int("EX version number")?;
            if !(2..=3).contains(&v) {
                return Err(self.c.err_at(
                    line,
                    format!("EX Version {v} is not supported (pennate reads versions 1–3)"),
                ));
            }
            self.version = v as u32;
            return Ok(());
        }
        if self.c.try_literal("Element group :") {
            return self.read_id_ranges(false);
        }
        if self.c.try_literal("Element template :") {
            return self.read_activate_template(false);
        }
        if self.c.try_literal("Element :") {
            return self.read_element();
        }
        Err(self
            .c
            .expected("`Element:`, `Element template:`, `Element group:` or `EX Version:`"))
    }

    fn read_node_or_template(&mut self) -> Result<()> {
        if self.c.try_literal("Node group :") {
            return self.read_id_ranges(true);
        }
        if self.c.try_literal("Node template :") {
            return self.read_activate_template(true);
        }
        if self.c.try_literal("Node :") {
            return self.read_node();
        }
        Err(self
            .c
            .expected("`Node:`, `Node template:` or `Node group:`"))
    }

    // ----- templates ------------------------------------------------------------------

    fn read_define_template(&mut self) -> Result<()> {
        let line = self.c.line();
        let node = if self.c.try_literal("Define node template :") {
            true
        } else if self.c.try_literal("Define element template :") {
            false
        } else {
            return Err(self
                .c
                .expected("`Define node template:` or `Define element template:`"));
        };
        if self.group.is_some() {
            return Err(self.c.err_at(
                line,
                "templates may not be defined inside a group definition",
            ));
        }
        let name = self.c.string_token(b",", "template name")?;
        self.c.key_values(true)?;
        match (node, self.domain) {
            (true, Domain::Nodes { .. }) => {
                if self.node_templates.iter().any(|t| t.name == name) {
                    return Err(self
                        .c
                        .err_at(line, format!("node template `{name}` defined twice")));
                }
                self.c.skip_ws();
                if !self.c.try_literal("Shape.") {
                    return Err(self
                        .c
                        .expected("`Shape. Dimension=0` after `Define node template:`"));
                }
                self.c.literal(" Dimension=")?;
                let dline = self.c.line();
                let d = self.c.int("shape dimension")?;
                if d != 0 {
                    return Err(self
                        .c
                        .err_at(dline, "node templates have `Shape. Dimension=0`"));
                }
                self.c.rest_of_line();
                self.node_templates.push(NodeTemplate {
                    name,
                    fields: Vec::new(),
                });
                self.node_template = Some(self.node_templates.len() - 1);
                self.c.skip_ws();
                if !self.c.try_literal("#") {
                    return Err(self.c.expected("`#Fields=`"));
                }
                self.read_node_header(true)?;
                self.c.skip_ws();
                if self.c.peek() == Some(b'V') {
                    return Err(self
                        .c
                        .err("constant field `Values:` are not supported by pennate"));
                }
                self.node_template = None;
            }
            (false, Domain::Mesh { dim }) => {
                if self.elem_templates.iter().any(|t| t.name == name) {
                    return Err(self
                        .c
                        .err_at(line, format!("element template `{name}` defined twice")));
                }
                self.c.skip_ws();
                if !self.c.try_literal("S") {
                    return Err(self.c.expected("`Shape.` after `Define element template:`"));
                }
                let shape_dim = self.read_shape_line()?;
                if shape_dim != dim {
                    return Err(self.c.err_at(
                        line,
                        format!("shape dimension {shape_dim} does not match the {dim}-D mesh"),
                    ));
                }
                self.elem_templates.push(ElemTemplate {
                    name,
                    dim,
                    ..Default::default()
                });
                self.elem_template = Some(self.elem_templates.len() - 1);
                self.c.skip_ws();
                if !self.c.try_literal("#") {
                    return Err(self.c.expected("`#Scale factor sets=`"));
                }
                self.read_element_header(true)?;
                self.c.skip_ws();
                if self.c.peek() == Some(b'V') {
                    return Err(self
                        .c
                        .err("constant field `Values:` are not supported by pennate"));
                }
                self.elem_template = None;
            }
            (true, _) => {
                return Err(self
                    .c
                    .err_at(line, "`Define node template:` needs `!#nodeset` first"));
            }
            (false, _) => {
                return Err(self
                    .c
                    .err_at(line, "`Define element template:` needs `!#mesh` first"));
            }
        }
        Ok(())
    }

    fn read_activate_template(&mut self, node: bool) -> Result<()> {
        let line = self.c.line();
        if self.version < 3 {
            return Err(self.c.err_at(
                line,
                "`Node template:`/`Element template:` need `EX Version: 3`",
            ));
        }
        if self.group.is_some() {
            return Err(self
                .c
                .err_at(line, "templates may not be used inside a group definition"));
        }
        let name = self.c.string_token(b",", "template name")?;
        self.c.key_values(true)?;
        if node {
            self.node_template = self.node_templates.iter().position(|t| t.name == name);
            if self.node_template.is_none() {
                return Err(self.c.err_at(
                    line,
                    format!("node template `{name}` is not defined in this nodeset"),
                ));
            }
        } else {
            self.elem_template = self.elem_templates.iter().position(|t| t.name == name);
            if self.elem_template.is_none() {
                return Err(self.c.err_at(
                    line,
                    format!("element template `{name}` is not defined in this mesh"),
                ));
            }
        }
        Ok(())
    }

    /// After `S`: `hape. Dimension=N[, line*line*line]` to the end of the line.
    fn read_shape_line(&mut self) -> Result<usize> {
        self.c.literal("hape.")?;
        self.c.literal(" Dimension=")?;
        let line = self.c.line();
        let d = self.c.int("shape dimension")?;
        if !(0..=3).contains(&d) {
            return Err(self
                .c
                .err_at(line, format!("shape dimension {d} is not 0–3")));
        }
        let d = d as usize;
        self.c.skip_blanks();
        if self.c.peek() == Some(b',') {
            self.c.bump();
        }
        let desc = self.c.rest_of_line().trim().to_string();
        if d > 0 && !desc.is_empty() {
            let parts: Vec<&str> = desc.split('*').map(str::trim).collect();
            if parts.len() != d || parts.iter().any(|p| *p != "line") {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "element shape `{desc}` is not supported: pennate handles line, \
                         square and cube elements (`line*line*line`), not simplex or polygon \
                         shapes"
                    ),
                ));
            }
        }
        Ok(d)
    }

    /// Top-level `Shape.` of EX versions 1 and 2 (the `S` is consumed).
    fn read_shape(&mut self) -> Result<()> {
        let line = self.c.line();
        let d = self.read_shape_line()?;
        if !self.region_set {
            if self.version >= 2 {
                return Err(self.c.err_at(line, "`Shape.` before `Region:`"));
            }
            self.set_region("/", line)?;
        }
        if self.version < 2 {
            if d == 0 {
                if !matches!(self.domain, Domain::Nodes { .. }) {
                    self.set_nodeset(self.use_data);
                }
            } else if self.domain != (Domain::Mesh { dim: d }) {
                self.set_mesh(d);
            }
        } else if d == 0 {
            if !matches!(self.domain, Domain::Nodes { .. }) {
                return Err(self
                    .c
                    .err_at(line, "`Shape. Dimension=0` without `!#nodeset`"));
            }
        } else if self.domain != (Domain::Mesh { dim: d }) {
            return Err(self.c.err_at(
                line,
                format!("`Shape. Dimension={d}` does not match the current `!#mesh`"),
            ));
        }
        self.clear_templates();
        if d == 0 {
            self.node_templates.push(NodeTemplate::default());
            self.node_template = Some(0);
        } else {
            self.elem_templates.push(ElemTemplate {
                dim: d,
                ..Default::default()
            });
            self.elem_template = Some(0);
        }
        Ok(())
    }

    // ----- field headers --------------------------------------------------------------

    /// `N) name, kind, [coordinate system,] [value type,] #Components=K[, key=value]`.
    /// Returns the field declaration index.
    fn read_field_decl(&mut self) -> Result<(usize, usize)> {
        self.c.skip_ws();
        let line = self.c.line();
        self.c.int("field number before `)`")?;
        self.c.literal(")")?;
        self.c.skip_blanks();
        let name = self.c.until_in_line(b",").trim().to_string();
        if name.is_empty() {
            return Err(self.c.err_at(line, "missing field name"));
        }
        if !self.c.try_literal(",") {
            return Err(self
                .c
                .expected(&format!("`,` and the field type after field name `{name}`")));
        }
        self.c.skip_blanks();
        let kind_s = self.c.until_in_line(b",").trim().to_string();
        let Some(kind) = parse_kind(&kind_s) else {
            return Err(self.c.err_at(
                line,
                format!(
                    "field `{name}`: unknown field type `{kind_s}` (expected coordinate, \
                     anatomical or field)"
                ),
            ));
        };
        if !self.c.try_literal(",") {
            return Err(self
                .c
                .expected(&format!("`,` after the type of field `{name}`")));
        }
        self.c.skip_blanks();
        let mut block = self.c.until_in_line(b",").trim().to_string();
        if block == "constant" || block == "indexed" {
            return Err(self.c.err_at(
                line,
                format!("field `{name}` is {block}: constant and indexed fields are not supported"),
            ));
        }
        let lower = block.to_ascii_lowercase();
        let mut cs = None;
        match lower.as_str() {
            "rectangular cartesian" => cs = Some(CoordinateSystem::RectangularCartesian),
            "cylindrical polar" => cs = Some(CoordinateSystem::CylindricalPolar),
            "spherical polar" => cs = Some(CoordinateSystem::SphericalPolar),
            "fibre" => cs = Some(CoordinateSystem::Fibre),
            "prolate spheroidal" | "oblate spheroidal" => {
                self.c.literal(",")?;
                self.c.literal(" focus=")?;
                let focus = self.c.real("focus")?;
                cs = Some(if lower.starts_with("prolate") {
                    CoordinateSystem::ProlateSpheroidal { focus }
                } else {
                    CoordinateSystem::OblateSpheroidal { focus }
                });
                self.c.skip_blanks();
            }
            _ => {}
        }
        if cs.is_some() {
            if !self.c.try_literal(",") {
                return Err(self.c.expected(&format!(
                    "`,` after the coordinate system of field `{name}`"
                )));
            }
            self.c.skip_blanks();
            block = self.c.until_in_line(b",").trim().to_string();
        }
        match block.as_str() {
            "real" => {
                if !self.c.try_literal(",") {
                    return Err(self
                        .c
                        .expected(&format!("`, #Components=` for field `{name}`")));
                }
                self.c.skip_blanks();
                block = self.c.until_in_line(b",").trim().to_string();
            }
            "integer" | "string" | "element_xi" | "url" | "short" | "unsigned" | "double"
            | "float" | "FE_value" | "int" => {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "field `{name}` has value type `{block}`: pennate reads real-valued \
                         fields only"
                    ),
                ));
            }
            _ if self.version < 2 && cs.is_some() => {}
            _ => {
                if block.starts_with("#Components") && self.version < 2 {
                    // legacy file without coordinate system or value type
                } else {
                    return Err(self.c.err_at(
                        line,
                        format!(
                            "field `{name}`: unknown coordinate system or value type `{block}`"
                        ),
                    ));
                }
            }
        }
        let n = block
            .strip_prefix("#Components")
            .map(str::trim_start)
            .and_then(|s| s.strip_prefix('='))
            .map(str::trim)
            .and_then(|s| s.parse::<usize>().ok());
        let Some(n) = n.filter(|&n| (1..=MAX_COMPONENTS).contains(&n)) else {
            return Err(self.c.err_at(
                line,
                format!("field `{name}`: expected `#Components=N` (N ≥ 1), found `{block}`"),
            ));
        };
        let kv = self.c.key_values(true)?;
        if kv.iter().any(|(k, _)| k == "time sequence") {
            return Err(self.c.err_at(
                line,
                format!("field `{name}` is time-varying: time sequences are not supported"),
            ));
        }
        let cs = cs.unwrap_or(CoordinateSystem::RectangularCartesian);
        Ok((self.declare(&name, kind, cs, n, line)?, n))
    }

    fn declare(
        &mut self,
        name: &str,
        kind: FieldKind,
        cs: CoordinateSystem,
        n: usize,
        line: usize,
    ) -> Result<usize> {
        if let Some(i) = self.b.decls.iter().position(|d| d.name == name) {
            let d = &self.b.decls[i];
            if d.components.len() != n || d.kind != kind || d.cs != cs {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "field `{name}` is declared again with a different type, coordinate \
                         system or number of components ({n}, was {})",
                        d.components.len()
                    ),
                ));
            }
            return Ok(i);
        }
        if self.b.groups.iter().any(|g| g.name == name) {
            return Err(self
                .c
                .err_at(line, format!("field `{name}` has the name of a group")));
        }
        self.b.decls.push(FieldDecl {
            name: name.to_string(),
            kind,
            cs,
            components: (1..=n).map(|i| i.to_string()).collect(),
        });
        Ok(self.b.decls.len() - 1)
    }

    /// Component name before `.`; sets it on a new declaration, checks it on an old one.
    fn read_component_name(&mut self, decl: usize, c: usize, fresh: bool) -> Result<()> {
        self.c.skip_ws();
        let line = self.c.line();
        let name = self.c.until_in_line(b".").trim().to_string();
        if !self.c.try_literal(".") || name.is_empty() {
            return Err(self.c.err_at(
                line,
                format!(
                    "expected component {} name followed by `.` for field `{}`",
                    c + 1,
                    self.b.decls[decl].name
                ),
            ));
        }
        let d = &mut self.b.decls[decl];
        if fresh {
            d.components[c] = name;
        } else if d.components[c] != name {
            return Err(self.c.err_at(
                line,
                format!(
                    "field `{}` component {} is named `{name}` here but `{}` before",
                    d.name,
                    c + 1,
                    d.components[c]
                ),
            ));
        }
        Ok(())
    }

    /// `(value,d/ds1(2),d/ds2)` → labels with version counts.
    fn read_label_list(&mut self) -> Result<Vec<(ValueLabel, u16)>> {
        self.c.skip_blanks();
        if !self.c.try_literal("(") {
            return Err(self.c.expected("`(` and a list of value labels"));
        }
        let mut out: Vec<(ValueLabel, u16)> = Vec::new();
        loop {
            let line = self.c.line();
            let tok = self.c.until_in_line(b",()").trim().to_string();
            if out.is_empty() && tok.is_empty() && self.c.try_literal(")") {
                break;
            }
            let Some(label) = ValueLabel::from_ex_name(&tok) else {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "unknown value label `{tok}` (expected value, d/ds1, d/ds2, d2/ds1ds2, \
                         d/ds3, d2/ds1ds3, d2/ds2ds3 or d3/ds1ds2ds3)"
                    ),
                ));
            };
            let mut versions = 1usize;
            if self.c.try_literal("(") {
                let v = self.c.count("number of versions")?;
                self.c.literal(" )")?;
                if !(2..=MAX_VERSIONS).contains(&v) {
                    return Err(self.c.err_at(
                        line,
                        format!("number of versions of `{tok}` must be 2–{MAX_VERSIONS} when given, found {v}"),
                    ));
                }
                versions = v;
            }
            if out.iter().any(|(l, _)| *l == label) {
                return Err(self
                    .c
                    .err_at(line, format!("value label `{tok}` listed twice")));
            }
            out.push((label, versions as u16));
            self.c.skip_blanks();
            if self.c.try_literal(")") {
                break;
            }
            if !self.c.try_literal(",") {
                return Err(self.c.expected("`,` or `)` in the value label list"));
            }
        }
        Ok(out)
    }

    /// After `#`: `Fields=N` and the node field headers, into the current (v3) or a
    /// new (v1/2) node template.
    fn read_node_header(&mut self, in_define: bool) -> Result<()> {
        let Domain::Nodes { .. } = self.domain else {
            return Err(self.c.err("node field header outside a nodeset"));
        };
        if !in_define {
            self.clear_templates();
            self.node_templates.push(NodeTemplate::default());
            self.node_template = Some(0);
        }
        let t = self.node_template.expect("node template set");
        self.c.literal("Fields=")?;
        let line = self.c.line();
        let nf = self.c.count("number of fields")?;
        if nf > MAX_FIELDS_IN_HEADER {
            return Err(self
                .c
                .err_at(line, format!("{nf} fields in one header is too many")));
        }
        let mut fields = Vec::new();
        for _ in 0..nf {
            let fresh_before = self.b.decls.len();
            let (decl, n) = self.read_field_decl()?;
            let fresh = decl >= fresh_before;
            if fields.iter().any(|f: &NodeTemplateField| f.decl == decl) {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "field `{}` appears twice in one header",
                        self.b.decls[decl].name
                    ),
                ));
            }
            let mut comps = Vec::with_capacity(n);
            let legacy = self.version < 2;
            for c in 0..n {
                self.read_component_name(decl, c, fresh)?;
                let labels = if legacy {
                    self.c.literal(" Value index=")?;
                    self.c.int("value index")?;
                    self.c.literal(" , #Derivatives=")?;
                    let dline = self.c.line();
                    let nd = self.c.count("number of derivatives")?;
                    let mut labels = vec![(ValueLabel::Value, 1u16)];
                    if nd > 0 {
                        let list = self.read_label_list()?;
                        if list.iter().any(|l| l.1 != 1) {
                            return Err(self.c.err_at(
                                dline,
                                "per-derivative versions need EX Version 2; legacy files use \
                                 `#Versions=`",
                            ));
                        }
                        if list.iter().any(|l| l.0 == ValueLabel::Value) {
                            return Err(self.c.err_at(
                                dline,
                                "`value` must not be listed among the derivatives",
                            ));
                        }
                        if list.len() != nd {
                            return Err(self.c.err_at(
                                dline,
                                format!(
                                    "#Derivatives={nd} but {} derivative names are listed",
                                    list.len()
                                ),
                            ));
                        }
                        labels.extend(list);
                    }
                    self.c.skip_blanks();
                    if self.c.try_literal(", #Versions=") {
                        let vline = self.c.line();
                        let v = self.c.count("number of versions")?;
                        if !(1..=MAX_VERSIONS).contains(&v) {
                            return Err(self.c.err_at(vline, format!("#Versions={v} is invalid")));
                        }
                        for l in labels.iter_mut() {
                            l.1 = v as u16;
                        }
                    }
                    labels
                } else {
                    self.c.literal(" #Values=")?;
                    let vline = self.c.line();
                    let nv = self.c.count("number of values")?;
                    let labels = self.read_label_list()?;
                    let total: usize = labels.iter().map(|l| l.1 as usize).sum();
                    if total != nv {
                        return Err(self.c.err_at(
                            vline,
                            format!(
                                "#Values={nv} but the labels list {total} values for field `{}`",
                                self.b.decls[decl].name
                            ),
                        ));
                    }
                    self.c.key_values(false)?;
                    labels
                };
                comps.push(labels);
            }
            fields.push(NodeTemplateField {
                decl,
                template: Arc::new(NodeFieldTemplate { components: comps }),
                legacy_order: legacy,
            });
        }
        self.node_templates[t].fields = fields;
        Ok(())
    }

    /// After `#`: `Scale factor sets=…`, `#Nodes=`, `#Fields=` and the element field
    /// headers, into the current (v3) or a new (v1/2) element template.
    fn read_element_header(&mut self, in_define: bool) -> Result<()> {
        let Domain::Mesh { dim } = self.domain else {
            return Err(self.c.err("element field header outside a mesh"));
        };
        if !in_define {
            let Some(t) = self.elem_template else {
                return Err(self.c.err("element field header before `Shape.`"));
            };
            let shape_dim = self.elem_templates[t].dim;
            self.clear_templates();
            self.elem_templates.push(ElemTemplate {
                dim: shape_dim,
                ..Default::default()
            });
            self.elem_template = Some(0);
        }
        let t = self.elem_template.expect("element template set");
        let tdim = self.elem_templates[t].dim;
        if tdim != dim {
            return Err(self.c.err("shape dimension does not match the mesh"));
        }
        self.c.literal("Scale factor sets=")?;
        let line = self.c.line();
        let nsets = self.c.count("number of scale factor sets")?;
        if nsets > MAX_FIELDS_IN_HEADER {
            return Err(self
                .c
                .err_at(line, format!("{nsets} scale factor sets is too many")));
        }
        let mut sets: Vec<SetDecl> = Vec::new();
        let mut offset = 0usize;
        for _ in 0..nsets {
            let sline = self.c.line();
            let mut name = self.c.string_token(b",", "scale factor set name")?;
            // legacy sets are named by their basis, possibly with spaces
            name.push_str(self.c.until_in_line(b","));
            let mut name = name.trim().to_string();
            if self.version < 2 {
                match Basis::from_ex_name(&name) {
                    Some(b) => name = b.ex_name(),
                    None => {
                        return Err(self.c.err_at(
                            sline,
                            format!(
                                "legacy scale factor set `{name}` is not named by a basis \
                                 pennate knows"
                            ),
                        ));
                    }
                }
            }
            let kv = self.c.key_values(true)?;
            let count = kv
                .iter()
                .find(|(k, _)| k == "#Scale factors")
                .and_then(|(_, v)| v.parse::<usize>().ok())
                .filter(|&n| n >= 1);
            let Some(count) = count else {
                return Err(self.c.err_at(
                    sline,
                    format!("scale factor set `{name}`: expected `#Scale factors=N` with N ≥ 1"),
                ));
            };
            if count > 1 << 20 {
                return Err(self.c.err_at(
                    sline,
                    format!("{count} scale factors in one set is too many"),
                ));
            }
            // without identifiers (always so in legacy files) Zinc makes every factor
            // element_patch with identifier 0
            let identifiers = kv
                .iter()
                .find(|(k, _)| k == "identifiers")
                .map(|(_, v)| v.clone())
                .unwrap_or_else(|| format!("element_patch({})", vec!["0"; count].join(",")));
            if sets.iter().any(|s| s.name == name) {
                return Err(self
                    .c
                    .err_at(sline, format!("scale factor set `{name}` declared twice")));
            }
            sets.push(SetDecl {
                name,
                count,
                identifiers,
                offset,
            });
            offset += count;
        }
        self.c.literal(" #Nodes=")?;
        let nline = self.c.line();
        let node_count = self.c.count("number of element nodes")?;
        if node_count > 1 << 16 {
            return Err(self
                .c
                .err_at(nline, format!("{node_count} nodes per element is too many")));
        }
        self.c.literal(" #Fields=")?;
        let fline = self.c.line();
        let nf = self.c.count("number of fields")?;
        if nf > MAX_FIELDS_IN_HEADER {
            return Err(self
                .c
                .err_at(fline, format!("{nf} fields in one header is too many")));
        }
        {
            let et = &mut self.elem_templates[t];
            et.sets = sets;
            et.node_count = node_count;
            et.fields.clear();
        }
        for _ in 0..nf {
            let f = self.read_element_field(t, dim)?;
            if self.elem_templates[t]
                .fields
                .iter()
                .any(|g| g.decl == f.decl)
            {
                return Err(self.c.err_at(
                    fline,
                    format!(
                        "field `{}` appears twice in one header",
                        self.b.decls[f.decl].name
                    ),
                ));
            }
            self.elem_templates[t].fields.push(f);
        }
        Ok(())
    }

    fn read_element_field(&mut self, t: usize, dim: usize) -> Result<ElemTemplateField> {
        let fresh_before = self.b.decls.len();
        let (decl, n) = self.read_field_decl()?;
        let fresh = decl >= fresh_before;
        let fname = self.b.decls[decl].name.clone();
        // per component: basis, raw functions (element-global scale factor indices), set
        let mut raw: Vec<RawComponent> = Vec::with_capacity(n);
        let mut bases: HashMap<String, Arc<Basis>> = HashMap::new();
        for c in 0..n {
            self.read_component_name(decl, c, fresh)?;
            self.c.skip_blanks();
            let line = self.c.line();
            let bname = self.c.until_in_line(b",").trim().to_string();
            if !self.c.try_literal(",") {
                return Err(self.c.expected(&format!(
                    "`,` after the basis of field `{fname}` component {}",
                    c + 1
                )));
            }
            let basis = match bases.get(&bname) {
                Some(b) => b.clone(),
                None => {
                    let Some(b) = Basis::from_ex_name(&bname) else {
                        return Err(self.c.err_at(
                            line,
                            format!(
                                "field `{fname}`: basis `{bname}` is not supported (pennate \
                                 reads products of l./q./c.Lagrange, c.Hermite, \
                                 c.HermiteSerendipity, LagrangeHermite and HermiteLagrange)"
                            ),
                        ));
                    };
                    let b = Arc::new(b);
                    bases.insert(bname.clone(), b.clone());
                    b
                }
            };
            if basis.dimension() != dim {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "field `{fname}`: basis `{bname}` is {}-D but the elements are {dim}-D",
                        basis.dimension()
                    ),
                ));
            }
            self.c.skip_blanks();
            let modify = self.c.until_in_line(b",").trim().to_string();
            if !self.c.try_literal(",") {
                return Err(self.c.expected("`,` after the basis modify mode"));
            }
            if modify != "no modify" {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "field `{fname}`: basis modification `{modify}` (for angular \
                         coordinates) is not supported; only `no modify`"
                    ),
                ));
            }
            self.c.skip_blanks();
            let mapping = self.c.until_in_line(b".").trim().to_string();
            if !self.c.try_literal(".") {
                return Err(self.c.expected("`.` after the parameter mapping mode"));
            }
            if mapping != "standard node based" {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "field `{fname}`: `{mapping}` parameters are not supported; pennate \
                         reads `standard node based` fields"
                    ),
                ));
            }
            let kv = self.c.key_values(false)?;
            let set_name = kv
                .iter()
                .find(|(k, _)| k == "scale factor set")
                .map(|(_, v)| v.clone());
            self.c.literal(" #Nodes=")?;
            self.c.count("number of nodes of the component")?;
            if self.version >= 2 {
                self.c.key_values(true)?;
            }
            let et = &self.elem_templates[t];
            let set = if self.version >= 2 {
                match set_name {
                    Some(s) => match et.sets.iter().position(|x| x.name == s) {
                        Some(i) => Some(i),
                        None => {
                            return Err(self.c.err_at(
                                line,
                                format!("no scale factor set `{s}` in this element template"),
                            ));
                        }
                    },
                    None => None,
                }
            } else {
                let bn = basis.ex_name();
                et.sets.iter().position(|x| x.name == bn)
            };
            let (functions, used_any) = self.read_functions(t, &basis, set, &fname)?;
            // legacy files drop a basis-named set no term uses
            let set = if self.version < 2 && !used_any {
                None
            } else {
                set
            };
            raw.push((basis, functions, set));
        }
        // field-local scale factor numbering: the sets used, in order of first use
        let et = &self.elem_templates[t];
        let mut used_sets: Vec<usize> = Vec::new();
        for (_, _, s) in &raw {
            if let Some(s) = s
                && !used_sets.contains(s)
            {
                used_sets.push(*s);
            }
        }
        let mut local_offset = HashMap::new();
        let mut acc = 0usize;
        for &s in &used_sets {
            local_offset.insert(s, acc);
            acc += et.sets[s].count;
        }
        let mut comps = Vec::with_capacity(n);
        for (basis, functions, set) in raw {
            let remap = |g: usize| -> usize {
                let s = set.expect("indices only with a set");
                local_offset[&s] + (g - et.sets[s].offset)
            };
            let mut functions = functions;
            for terms in functions.iter_mut() {
                for term in terms.iter_mut() {
                    for i in term.scale_factors.iter_mut() {
                        *i = remap(*i);
                    }
                }
            }
            let all_labels = functions
                .iter()
                .flatten()
                .all(|t| matches!(t.param, TermParam::Label(..)));
            if all_labels {
                let functions = functions
                    .into_iter()
                    .map(|terms| {
                        terms
                            .into_iter()
                            .map(|t| {
                                let TermParam::Label(label, version) = t.param else {
                                    unreachable!("checked above")
                                };
                                Term {
                                    local_node: t.local_node,
                                    label,
                                    version,
                                    scale_factors: t.scale_factors,
                                }
                            })
                            .collect()
                    })
                    .collect();
                comps.push(CompTemplate::Resolved(Arc::new(ElementFieldTemplate {
                    basis,
                    functions,
                })));
            } else {
                comps.push(CompTemplate::Legacy {
                    basis,
                    functions: Arc::new(functions),
                });
            }
        }
        Ok(ElemTemplateField {
            decl,
            comps,
            used_sets,
        })
    }

    /// The per-basis-node entries of one component: `k. #Values=m`, `Value
    /// labels:`/`Value indices:`, `Scale factor indices:`. Returns the functions
    /// (scale factor indices 0-based, element-global) and whether any term is scaled.
    fn read_functions(
        &mut self,
        t: usize,
        basis: &Basis,
        set: Option<usize>,
        fname: &str,
    ) -> Result<(Vec<Vec<RawTerm>>, bool)> {
        let nfun = basis.function_count();
        let node_count = self.elem_templates[t].node_count;
        let (sf_lo, sf_n) = match set {
            Some(s) => {
                let sd = &self.elem_templates[t].sets[s];
                (sd.offset, sd.count)
            }
            None => (0, 0),
        };
        let mut functions: Vec<Vec<RawTerm>> = Vec::with_capacity(nfun);
        let mut used_any = false;
        while functions.len() < nfun {
            // local node expression: `0.`, `3.`, `2+2.`
            let line = self.c.line();
            let mut nodes: Vec<usize> = Vec::new();
            loop {
                self.c.skip_ws();
                let tok = self.c.until_in_line(b".+").trim().to_string();
                self.c.skip_blanks();
                let next = self.c.bump();
                if !is_int_token(&tok) || !matches!(next, Some(b'.' | b'+')) {
                    return Err(self.c.err_at(
                        line,
                        format!(
                            "field `{fname}`: expected a local node entry like `1.`, `0.` or \
                             `2+2.` ({} of {nfun} basis functions read), found `{tok}`",
                            functions.len()
                        ),
                    ));
                }
                let k: usize = tok.parse().unwrap_or(usize::MAX);
                if k > node_count {
                    return Err(self.c.err_at(
                        line,
                        format!(
                            "field `{fname}`: local node {k} is out of range; the element \
                             template has #Nodes={node_count}"
                        ),
                    ));
                }
                if k == 0 {
                    if !nodes.is_empty() || next != Some(b'.') {
                        return Err(self
                            .c
                            .err_at(line, "local node 0 (zero terms) must stand alone as `0.`"));
                    }
                    break;
                }
                nodes.push(k - 1);
                if next == Some(b'.') {
                    break;
                }
            }
            let terms_n = nodes.len();
            if self.version < 2 && terms_n != 1 {
                return Err(self
                    .c
                    .err_at(line, "legacy files allow exactly one node per entry"));
            }
            if !self.c.try_literal(" #Values=") {
                return Err(self.c.expected("`#Values=` after the local node entry"));
            }
            let vline = self.c.line();
            let nv = self.c.count("number of values")?;
            if nv == 0 || functions.len() + nv > nfun {
                return Err(self.c.err_at(
                    vline,
                    format!(
                        "field `{fname}`: #Values={nv} is invalid here; the basis has {nfun} \
                         functions and {} are already given",
                        functions.len()
                    ),
                ));
            }
            self.c.skip_ws();
            let kline = self.c.line();
            let word = self.c.until_in_line(b":").trim().to_string();
            if !self.c.try_literal(":") {
                return Err(self.c.err_at(
                    kline,
                    format!("expected `Value labels:` or `Value indices:`, found `{word}`"),
                ));
            }
            let mut entry: Vec<Vec<RawTerm>> = Vec::with_capacity(nv);
            match word.as_str() {
                "Value indices" => {
                    if self.version >= 2 {
                        return Err(self.c.err_at(
                            kline,
                            "`Value indices:` are legacy; EX version 2+ uses `Value labels:`",
                        ));
                    }
                    for _ in 0..nv {
                        let i = self.c.count("value index")?;
                        if i == 0 {
                            entry.push(Vec::new());
                        } else {
                            entry.push(vec![RawTerm {
                                local_node: nodes[0],
                                param: TermParam::LegacyIndex(i as u32),
                                scale_factors: Vec::new(),
                            }]);
                        }
                    }
                }
                "Value labels" => {
                    self.c.skip_blanks();
                    let text = glue(self.c.rest_of_line());
                    let toks: Vec<&str> = text.split_whitespace().collect();
                    if toks.len() != nv {
                        return Err(self.c.err_at(
                            kline,
                            format!(
                                "field `{fname}`: expected {nv} value labels, found {} (`{text}`)",
                                toks.len()
                            ),
                        ));
                    }
                    for tok in toks {
                        if terms_n == 0 || (terms_n == 1 && tok == "zero") {
                            if tok != "zero" {
                                return Err(self.c.err_at(
                                    kline,
                                    format!(
                                        "an entry with local node 0 needs the label `zero`, \
                                         found `{tok}`"
                                    ),
                                ));
                            }
                            entry.push(Vec::new());
                            continue;
                        }
                        let parts: Vec<&str> = tok.split('+').collect();
                        if parts.len() != terms_n {
                            return Err(self.c.err_at(
                                kline,
                                format!(
                                    "value label `{tok}` has {} terms but the entry names {terms_n} nodes",
                                    parts.len()
                                ),
                            ));
                        }
                        let mut terms = Vec::with_capacity(terms_n);
                        for (p, &node) in parts.iter().zip(&nodes) {
                            let (lname, version) = match p.split_once('(') {
                                Some((l, rest)) => {
                                    let v = rest
                                        .strip_suffix(')')
                                        .filter(|v| is_int_token(v))
                                        .and_then(|v| v.parse::<usize>().ok())
                                        .filter(|&v| (1..=MAX_VERSIONS).contains(&v));
                                    let Some(v) = v else {
                                        return Err(self.c.err_at(
                                            kline,
                                            format!("invalid version in value label `{p}`"),
                                        ));
                                    };
                                    (l, v)
                                }
                                None => (*p, 1),
                            };
                            let Some(label) = ValueLabel::from_ex_name(lname) else {
                                return Err(self
                                    .c
                                    .err_at(kline, format!("unknown value label `{lname}`")));
                            };
                            terms.push(RawTerm {
                                local_node: node,
                                param: TermParam::Label(label, (version - 1) as u16),
                                scale_factors: Vec::new(),
                            });
                        }
                        entry.push(terms);
                    }
                }
                _ => {
                    return Err(self.c.err_at(
                        kline,
                        format!("expected `Value labels:` or `Value indices:`, found `{word}:`"),
                    ));
                }
            }
            if sf_n > 0 || self.version < 2 {
                if !self.c.try_literal(" Scale factor indices :") {
                    return Err(self.c.expected("`Scale factor indices:`"));
                }
                let sline = self.c.line();
                self.c.skip_blanks();
                let text = glue(self.c.rest_of_line());
                let toks: Vec<&str> = text.split_whitespace().collect();
                if toks.len() != nv {
                    return Err(self.c.err_at(
                        sline,
                        format!(
                            "field `{fname}`: expected {nv} scale factor indices, found {} (`{text}`)",
                            toks.len()
                        ),
                    ));
                }
                for (tok, terms) in toks.iter().zip(entry.iter_mut()) {
                    let parts: Vec<&str> = tok.split('+').collect();
                    let limit = terms.len().max(1);
                    if parts.len() != limit {
                        return Err(self.c.err_at(
                            sline,
                            format!(
                                "scale factor indices `{tok}` have {} terms, expected {limit}",
                                parts.len()
                            ),
                        ));
                    }
                    for (k, p) in parts.iter().enumerate() {
                        let factors: Vec<&str> = p.split('*').collect();
                        let mut idx = Vec::new();
                        for f in &factors {
                            let Some(v) = Some(f)
                                .filter(|f| is_int_token(f))
                                .and_then(|f| f.parse::<usize>().ok())
                            else {
                                return Err(self.c.err_at(
                                    sline,
                                    format!("invalid scale factor index `{f}` in `{tok}`"),
                                ));
                            };
                            if v == 0 {
                                if factors.len() > 1 {
                                    return Err(self.c.err_at(
                                        sline,
                                        format!(
                                            "scale factor index 0 (unscaled) cannot be part of a \
                                             product (`{p}`)"
                                        ),
                                    ));
                                }
                                continue;
                            }
                            if v <= sf_lo || v > sf_lo + sf_n {
                                return Err(self.c.err_at(
                                    sline,
                                    format!(
                                        "scale factor index {v} is outside this component's \
                                         scale factor set (indices {}–{})",
                                        sf_lo + 1,
                                        sf_lo + sf_n
                                    ),
                                ));
                            }
                            idx.push(v - 1);
                        }
                        if self.version < 2 && idx.len() > 1 {
                            return Err(self
                                .c
                                .err_at(sline, "products of scale factors need EX Version 2"));
                        }
                        if let Some(term) = terms.get_mut(k) {
                            if !idx.is_empty() {
                                used_any = true;
                            }
                            term.scale_factors = idx;
                        }
                    }
                }
            }
            functions.extend(entry);
        }
        Ok((functions, used_any))
    }

    // ----- nodes and elements -----------------------------------------------------------

    fn read_node(&mut self) -> Result<()> {
        let line = self.c.line();
        if self.group.is_some() && self.version >= 3 {
            return Err(self.c.err_at(
                line,
                "`Node:` inside a group definition; EX version 3 lists members with `Node group:`",
            ));
        }
        let Domain::Nodes { data } = self.domain else {
            return Err(self
                .c
                .err_at(line, "`Node:` outside a nodeset (add `!#nodeset nodes`)"));
        };
        let id = self.c.count("node identifier")? as u32;
        let src = Src {
            file: self.file,
            line,
        };
        let set = if data {
            &mut self.b.datapoints
        } else {
            &mut self.b.nodes
        };
        let exists = set.lookup.contains_key(&id);
        let Some(t) = self.node_template else {
            if exists {
                self.add_to_group(true, data, id);
                return Ok(());
            }
            return Err(self.c.err_at(
                line,
                format!(
                    "node {id} is not defined: a node template or field header must come first"
                ),
            ));
        };
        let fields = self.node_templates[t].fields.clone();
        let mut values_per_field = Vec::with_capacity(fields.len());
        for f in &fields {
            let mut values = Vec::new();
            for comp in &f.template.components {
                let nv: usize = comp.iter().map(|l| l.1 as usize).sum();
                if nv == 0 {
                    return Err(self.c.err_at(
                        line,
                        format!(
                            "field `{}` has no values at node {id}",
                            self.b.decls[f.decl].name
                        ),
                    ));
                }
                let start = values.len();
                for _ in 0..nv {
                    let what = format!(
                        "a real value of field `{}` at node {id}",
                        self.b.decls[f.decl].name
                    );
                    values.push(self.c.real(&what)?);
                }
                let versions = comp.first().map(|l| l.1 as usize).unwrap_or(1);
                if f.legacy_order && versions > 1 {
                    // legacy: derivatives within versions → versions within derivatives
                    let nl = comp.len();
                    let tmp = values[start..].to_vec();
                    for d in 0..nl {
                        for v in 0..versions {
                            values[start + d * versions + v] = tmp[d + v * nl];
                        }
                    }
                }
            }
            values_per_field.push(values);
        }
        let set = if data {
            &mut self.b.datapoints
        } else {
            &mut self.b.nodes
        };
        let i = set.get_or_create(id, src);
        let rec = &mut set.recs[i];
        for (f, values) in fields.into_iter().zip(values_per_field) {
            match rec.fields.iter_mut().find(|(d, _, _)| *d == f.decl) {
                Some(slot) => *slot = (f.decl, f.template, values),
                None => rec.fields.push((f.decl, f.template, values)),
            }
        }
        self.add_to_group(true, data, id);
        Ok(())
    }

    fn element_identifier(&mut self, what: &str) -> Result<i64> {
        if self.version < 2 {
            let a = self.c.int(what)?;
            let b = self.c.int(what)?;
            let c = self.c.int(what)?;
            Ok(if a != 0 {
                a
            } else if b != 0 {
                b
            } else {
                c
            })
        } else {
            self.c.int(what)
        }
    }

    fn read_element(&mut self) -> Result<()> {
        let line = self.c.line();
        if self.group.is_some() && self.version >= 3 {
            return Err(self.c.err_at(
                line,
                "`Element:` inside a group definition; EX version 3 lists members with \
                 `Element group:`",
            ));
        }
        let Domain::Mesh { dim } = self.domain else {
            return Err(self
                .c
                .err_at(line, "`Element:` outside a mesh (add `!#mesh`)"));
        };
        let id = self.element_identifier("element identifier")?;
        if id < 0 {
            return Err(self
                .c
                .err_at(line, format!("negative element identifier {id}")));
        }
        let id = id as u32;
        let src = Src {
            file: self.file,
            line,
        };
        let exists = self.b.meshes[dim].lookup.contains_key(&id);
        let Some(t) = self.elem_template else {
            if exists {
                self.add_to_group(false, false, id);
                return Ok(());
            }
            return Err(self.c.err_at(
                line,
                format!(
                    "element {id} is not defined: an element template or header must come first"
                ),
            ));
        };
        let mut faces = None;
        if self.c.try_literal(" Faces :") {
            if dim == 1 {
                return Err(self.c.err_at(line, "1-D elements have no face mesh"));
            }
            let mut list = Vec::with_capacity(2 * dim);
            for _ in 0..2 * dim {
                let fline = self.c.line();
                let f = self.element_identifier("face identifier")?;
                let f = if self.version < 2 {
                    if f < 0 {
                        return Err(self
                            .c
                            .err_at(fline, format!("negative face identifier {f}")));
                    }
                    f as u32
                } else if f == -1 {
                    0
                } else if f == 0 {
                    return Err(self.c.err_at(
                        fline,
                        "face element identifier 0 is not supported by pennate (it marks a \
                         missing face); renumber the faces from 1",
                    ));
                } else if f < 0 {
                    return Err(self
                        .c
                        .err_at(fline, format!("negative face identifier {f}")));
                } else {
                    f as u32
                };
                list.push(f);
            }
            for &f in &list {
                if f != 0 {
                    self.b.meshes[dim - 1].get_or_create(f, src);
                }
            }
            faces = Some(list);
        }
        let node_count = self.elem_templates[t].node_count;
        let mut nodes = Vec::new();
        if node_count > 0 {
            if !self.c.try_literal(" Nodes :") {
                return Err(self
                    .c
                    .expected(&format!("`Nodes:` and {node_count} node identifiers")));
            }
            for _ in 0..node_count {
                let nline = self.c.line();
                let n = self.c.int("node identifier")?;
                if n < 0 {
                    return Err(self.c.err_at(
                        nline,
                        format!("element {id}: node identifier {n} (no node) is not supported"),
                    ));
                }
                nodes.push(n as u32);
            }
        }
        let sets = self.elem_templates[t].sets.clone();
        let mut sf_values: Vec<Vec<f64>> = Vec::with_capacity(sets.len());
        if !sets.is_empty() {
            if !self.c.try_literal(" Scale factors :") {
                return Err(self.c.expected("`Scale factors:`"));
            }
            for s in &sets {
                let mut v = Vec::new();
                for _ in 0..s.count {
                    v.push(self.c.real(&format!("scale factor of element {id}"))?);
                }
                sf_values.push(v);
            }
        }
        for &n in &nodes {
            self.b.nodes.get_or_create(n, src);
        }
        let mut field_recs = Vec::new();
        for f in &self.elem_templates[t].fields {
            let mut scale_factors = Vec::new();
            let mut out_sets = Vec::new();
            for &s in &f.used_sets {
                scale_factors.extend_from_slice(&sf_values[s]);
                out_sets.push(ScaleFactorSet {
                    name: sets[s].name.clone(),
                    identifiers: sets[s].identifiers.clone(),
                    count: sets[s].count,
                });
            }
            field_recs.push((
                f.decl,
                ElemFieldRec {
                    comps: f.comps.clone(),
                    scale_factors,
                    sets: out_sets,
                },
            ));
        }
        let mesh = &mut self.b.meshes[dim];
        let i = mesh.get_or_create(id, src);
        let rec = &mut mesh.recs[i];
        if !nodes.is_empty() {
            if !rec.nodes.is_empty() && rec.nodes != nodes {
                return Err(self.c.err_at(
                    line,
                    format!(
                        "element {id} is redefined with different nodes; pennate keeps one node \
                         list per element"
                    ),
                ));
            }
            rec.nodes = nodes;
        }
        if let Some(f) = faces {
            rec.faces = f;
        }
        rec.src = src;
        for (d, fr) in field_recs {
            match rec.fields.iter_mut().find(|(x, _)| *x == d) {
                Some(slot) => slot.1 = fr,
                None => rec.fields.push((d, fr)),
            }
        }
        self.add_to_group(false, false, id);
        Ok(())
    }

    fn add_to_group(&mut self, node: bool, data: bool, id: u32) {
        let Some(g) = self.group else { return };
        let grp = &mut self.b.groups[g];
        if node {
            if data {
                grp.datapoints.insert(id);
            } else {
                grp.nodes.insert(id);
            }
        } else if let Domain::Mesh { dim } = self.domain {
            grp.elements[dim].insert(id);
        }
    }

    /// `Node group:` / `Element group:` ranges: `1,3..7,22..150`.
    fn read_id_ranges(&mut self, node: bool) -> Result<()> {
        let line = self.c.line();
        let Some(g) = self.group else {
            return Err(self.c.err_at(
                line,
                "`Node group:`/`Element group:` outside a group (after `Group name:`)",
            ));
        };
        let domain = self.domain;
        let mut ids = Vec::new();
        loop {
            let rline = self.c.line();
            let start = self.c.int("identifier in group list")?;
            self.c.skip_ws();
            let mut stop = start;
            if self.c.try_literal("..") {
                stop = self.c.int("end of identifier range")?;
                self.c.skip_ws();
                if stop < start {
                    return Err(self
                        .c
                        .err_at(rline, format!("decreasing range {start}..{stop}")));
                }
            }
            if start < 0 {
                return Err(self.c.err_at(rline, format!("negative identifier {start}")));
            }
            for id in start..=stop {
                let id = id as u32;
                let exists = match (node, domain) {
                    (true, Domain::Nodes { data: false }) => self.b.nodes.lookup.contains_key(&id),
                    (true, Domain::Nodes { data: true }) => {
                        self.b.datapoints.lookup.contains_key(&id)
                    }
                    (false, Domain::Mesh { dim }) => self.b.meshes[dim].lookup.contains_key(&id),
                    _ => {
                        return Err(self.c.err_at(
                            line,
                            if node {
                                "`Node group:` needs `!#nodeset` first"
                            } else {
                                "`Element group:` needs `!#mesh` first"
                            },
                        ));
                    }
                };
                if !exists {
                    return Err(self.c.err_at(
                        rline,
                        format!(
                            "group `{}` lists {} {id}, which is not defined",
                            self.b.groups[g].name,
                            if node { "node" } else { "element" }
                        ),
                    ));
                }
                ids.push(id);
            }
            if !self.c.try_literal(",") {
                break;
            }
        }
        let grp = &mut self.b.groups[g];
        match domain {
            Domain::Nodes { data: false } => grp.nodes.extend(ids),
            Domain::Nodes { data: true } => grp.datapoints.extend(ids),
            Domain::Mesh { dim } => grp.elements[dim].extend(ids),
            Domain::None => {}
        }
        Ok(())
    }
}
