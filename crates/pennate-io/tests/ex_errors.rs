//! Malformed EX input: every error names the file and the line at fault and says
//! what was expected; nothing panics.

use pennate_io::ex;
use pennate_mesh::Region;
use pennate_mesh::generate::{BoxBasis, generate_box};

/// A valid one-element tricubic Hermite file as pennate writes it.
fn valid() -> String {
    let g = generate_box([2.0, 1.0, 1.0], [1, 1, 1], BoxBasis::CubicHermite);
    let r = Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    };
    ex::region_to_string(&r).unwrap()
}

/// Replaces the first `from` (which must exist) and returns the text and the
/// 1-based line where it was.
fn mutate(text: &str, from: &str, to: &str) -> (String, usize) {
    let at = text
        .find(from)
        .unwrap_or_else(|| panic!("`{from}` not in the file"));
    let line = text[..at].matches('\n').count() + 1;
    (
        format!("{}{}{}", &text[..at], to, &text[at + from.len()..]),
        line,
    )
}

fn error_of(name: &str, text: &str) -> String {
    match ex::read_str(name, text) {
        Ok(_) => panic!("{name}: accepted malformed input"),
        Err(e) => e.to_string(),
    }
}

fn expect_error(from: &str, to: &str, needle: &str) {
    expect_error_at(from, to, needle, 0);
}

/// As [`expect_error`], the fault being `offset` lines below the mutation.
fn expect_error_at(from: &str, to: &str, needle: &str, offset: usize) {
    let (text, line) = mutate(&valid(), from, to);
    let line = line + offset;
    let msg = error_of("muscle.exf", &text);
    let prefix = format!("muscle.exf:{line}: ");
    assert!(
        msg.starts_with(&prefix),
        "`{msg}` should start with `{prefix}`"
    );
    assert!(msg.contains(needle), "`{msg}` should mention `{needle}`");
}

#[test]
fn misspelt_values_in_element_template_names_line_and_expectation() {
    expect_error(
        "  1. #Values=",
        "  1. #Valus=",
        "expected `#Values=` after the local node entry, found `#Valus=",
    );
}

#[test]
fn misspelt_values_in_node_template() {
    expect_error(
        " x. #Values=",
        " x. #Valus=",
        "expected `#Values=`, found `#Valus=",
    );
}

#[test]
fn nan_and_inf_values_are_errors() {
    expect_error_at(
        "Node: 2\n",
        "Node: 2\n  nan",
        "NaN and infinite values are not allowed",
        1,
    );
    let v = valid();
    let (text, _) = mutate(&v, "Node: 3\n", "Node: 3\n inf ");
    assert!(error_of("t.exf", &text).contains("`inf`"));
    let (text, _) = mutate(&v, "Node: 3\n", "Node: 3\n 1e999 ");
    assert!(error_of("t.exf", &text).contains("out of the range"));
}

#[test]
fn non_numeric_node_value() {
    expect_error_at(
        "Node: 4\n",
        "Node: 4\n  zero",
        "expected a real value of field `coordinates` at node 4, found `zero`",
        1,
    );
}

#[test]
fn truncated_file_reports_end_of_file() {
    let v = valid();
    let cut = v.find("Node: 5").unwrap() + 20;
    let msg = error_of("cut.exf", &v[..cut]);
    assert!(msg.starts_with("cut.exf:"), "{msg}");
    assert!(msg.contains("found end of file"), "{msg}");
}

#[test]
fn unknown_basis_and_unsupported_shape() {
    expect_error(
        " x. c.Hermite*c.Hermite*c.Hermite,",
        " x. c.Hermit*c.Hermite*c.Hermite,",
        "basis `c.Hermit*c.Hermite*c.Hermite` is not supported",
    );
    expect_error(
        "Shape. Dimension=3, line*line*line",
        "Shape. Dimension=3, simplex(2;3)*simplex*simplex",
        "not simplex or polygon",
    );
}

#[test]
fn local_node_out_of_range() {
    expect_error(
        "  8. #Values=",
        "  9. #Values=",
        "local node 9 is out of range; the element template has #Nodes=8",
    );
}

#[test]
fn wrong_number_of_value_labels() {
    expect_error(
        "   Value labels: value d/ds1",
        "   Value labels: value",
        "value labels, found",
    );
}

#[test]
fn unknown_value_label() {
    expect_error(
        "   Value labels: value d/ds1",
        "   Value labels: value d/ds4",
        "unknown value label `d/ds4`",
    );
}

#[test]
fn element_node_missing_parameter_is_reported_at_the_element() {
    // node 1 loses its derivatives: the element needs them
    let v = valid();
    let defs = "Define node template: node1";
    assert!(v.contains(defs));
    let (text, _) = mutate(&v, "Element: 1\n", "Element: 1\n");
    let nodes_hdr = text.find("Node template: node1\n").unwrap();
    let text = format!(
        "{}Define node template: nodeX\nShape. Dimension=0\n#Fields=1\n1) coordinates, coordinate, rectangular cartesian, real, #Components=3\n x. #Values=1 (value)\n y. #Values=1 (value)\n z. #Values=1 (value)\nNode template: nodeX\nNode: 1\n 0\n 0\n 0\n{}",
        &text[..nodes_hdr],
        &text[nodes_hdr..]
    );
    // node 1 is then redefined with all parameters, so this is still valid
    ex::read_str("ok.exf", &text).unwrap();
    // but define node 99 with values only and point the element at it
    let (text, _) = mutate(&text, " Nodes:\n 1 ", " Nodes:\n 99 ");
    let text = text.replacen("Node: 1\n 0\n 0\n 0\n", "Node: 99\n 0\n 0\n 0\n", 1);
    let msg = error_of("e.exf", &text);
    let at = text.find("!#mesh mesh3d").unwrap();
    let at = at + text[at..].find("Element: 1\n").unwrap();
    let el_line = text[..at].matches('\n').count() + 1;
    assert!(msg.starts_with(&format!("e.exf:{el_line}: ")), "{msg}");
    assert!(msg.contains("node 99 parameter d/ds1"), "{msg}");
}

#[test]
fn group_listing_undefined_node() {
    let g = generate_box([1.0, 1.0, 1.0], [1, 1, 1], BoxBasis::LinearLagrange);
    let r = Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    };
    let text = ex::region_to_string(&r).unwrap();
    let (text, line) = mutate(&text, "Node group:\n1,3,5,7", "Node group:\n1,3,5,70");
    let msg = error_of("g.exf", &text);
    assert!(msg.starts_with(&format!("g.exf:{}: ", line + 1)), "{msg}");
    assert!(msg.contains("node 70, which is not defined"), "{msg}");
}

#[test]
fn garbage_token_and_second_region() {
    let (text, line) = mutate(&valid(), "Node: 3\n", "Nodes: 3\n");
    let msg = error_of("x.exf", &text);
    assert!(msg.starts_with(&format!("x.exf:{line}: ")), "{msg}");
    assert!(msg.contains("expected `Node:`"), "{msg}");
    let v = valid();
    let text = format!("{v}Region: /other\n!#nodeset nodes\n");
    assert!(error_of("r.exf", &text).contains("a second region `/other`"));
    let msg = error_of("b.exf", "EX Version: 3\nRegion: /\n%%%\n");
    assert!(msg.starts_with("b.exf:3: unexpected `%%%`"), "{msg}");
}

#[test]
fn unsupported_value_types_and_time_sequences() {
    let (text, _) = mutate(
        &valid(),
        "coordinate, rectangular cartesian, real",
        "coordinate, rectangular cartesian, string",
    );
    assert!(error_of("s.exf", &text).contains("reads real-valued fields only"));
    let msg = error_of(
        "t.exf",
        "EX Version: 3\nRegion: /\nTime sequence: t1, size=2\n 0 1\n",
    );
    assert!(msg.starts_with("t.exf:3: time sequences"), "{msg}");
}

#[test]
fn legacy_derivative_count_mismatch() {
    let text = " Group name: g\n #Fields=1\n 1) coordinates, coordinate, rectangular cartesian, #Components=1\n   x.  Value index=1, #Derivatives=2 (d/ds1)\n Node: 1\n 0 1\n";
    let msg = error_of("l.exnode", text);
    assert!(
        msg.starts_with("l.exnode:4: #Derivatives=2 but 1 derivative names"),
        "{msg}"
    );
}

#[test]
fn scale_factor_index_outside_the_set() {
    let r = ex::read_str("ok.exf", &valid()).unwrap();
    let mut g = generate_box([1.0, 1.0, 1.0], [1, 1, 1], BoxBasis::CubicHermite);
    let _ = &r;
    pennate_mesh::scale::normalise_scale_factors(
        &g.mesh,
        &mut g.coordinates,
        pennate_mesh::ScaleFactorMode::ArcLength,
        2,
    )
    .unwrap();
    let text = ex::region_to_string(&Region {
        path: "/".into(),
        mesh: g.mesh,
        fields: vec![g.coordinates],
        datapoints: None,
    })
    .unwrap();
    let at = text.find("   Scale factor indices: ").unwrap();
    let line = text[..at].matches('\n').count() + 1;
    let bad = format!(
        "{}   Scale factor indices: 9999{}",
        &text[..at],
        &text[at + 25 + 1..]
    );
    let msg = error_of("sf.exf", &bad);
    assert!(msg.starts_with(&format!("sf.exf:{line}: ")), "{msg}");
    assert!(msg.contains("scale factor index 9999 is outside"), "{msg}");
}
