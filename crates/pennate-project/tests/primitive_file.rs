//! The primitive calibration file documented in docs/calibration-file.md
//! parses, and its problem file builds (the bipennate fibre expression
//! included); bad subjects are refused naming the key.

use pennate_project::{PrimitiveFile, ProblemFile};

fn block(after: &str) -> String {
    let doc = include_str!("../../../docs/calibration-file.md");
    let start = doc
        .find(after)
        .unwrap_or_else(|| panic!("no `{after}` in the doc"));
    let rest = &doc[start..];
    let open = rest.find("```toml\n").unwrap() + "```toml\n".len();
    let close = rest[open..].find("```").unwrap();
    rest[open..open + close].to_string()
}

#[test]
fn the_documented_example_parses_and_its_primitive_builds() {
    let f: PrimitiveFile = toml::from_str(&block("`primitive.toml`:")).unwrap();
    assert_eq!(f.subject.len(), 2);
    assert_eq!(f.subject[0].forces, vec![1.5, 4.1, 8.5, 15.5]);
    assert_eq!(f.parameter().name, "a11");
    let p = ProblemFile::parse(&block("`primitive-problem.toml`, the primitive")).unwrap();
    let (built, mb) = p.build(std::path::Path::new(".")).unwrap();
    assert_eq!(mb.mesh.element_count(), 6);
    assert_eq!(built.problem.law.parameter_by_name("k11"), Some(0.1));
}

#[test]
fn subjects_without_matching_stages_are_refused_naming_the_key() {
    let d = tempfile::tempdir().unwrap();
    let text = block("`primitive.toml`:");
    let path = d.path().join("primitive.toml");
    std::fs::write(&path, &text).unwrap();
    let f = PrimitiveFile::read(&path).unwrap();
    let e = format!("{:#}", f.stage_files(0, &path).unwrap_err());
    assert!(
        e.contains("subject[0] (`subject 1`)") && e.contains("0 stages"),
        "{e}"
    );
    let bad = text.replace("[1.5, 4.1, 8.5, 15.5]", "[1.5, 0.0]");
    std::fs::write(&path, bad).unwrap();
    let f = PrimitiveFile::read(&path).unwrap();
    let e = format!("{:#}", f.stage_files(0, &path).unwrap_err());
    assert!(e.contains("subject[0] (`subject 1`).forces[1] = 0"), "{e}");
    std::fs::write(&path, "problem = \"p.toml\"\n").unwrap();
    let e = format!("{:#}", PrimitiveFile::read(&path).unwrap_err());
    assert!(e.contains("no [[subject]]"), "{e}");
}
