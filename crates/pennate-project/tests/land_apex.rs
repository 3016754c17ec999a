//! `mesh.apex` of the land-ellipsoid generator (issue 11 §1): `capped` builds
//! the O-grid apex with the groups problem 3 needs, and bad values are refused
//! with the key named before anything is solved.

use pennate_project::ProblemFile;

/// benches/land/land_p3.toml's mesh on `elements` with `extra` mesh keys.
fn build(elements: &str, extra: &str) -> anyhow::Result<usize> {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/land/land_p3.toml"),
    )
    .unwrap();
    let line = text.lines().find(|l| l.starts_with("elements = ")).unwrap();
    let mut text = text.replace(line, &format!("elements = {elements}\n{extra}"));
    if extra.contains("basis") {
        text = text.replace("basis = \"quadratic-lagrange\"", "");
    }
    let file = ProblemFile::parse(&text)?;
    let (_, mesh) = file.build(std::path::Path::new("."))?;
    for g in ["base", "endocardium", "epicardium"] {
        assert!(!mesh.mesh.group(g).unwrap().faces.is_empty(), "{g}");
    }
    for g in ["apex_endocardium", "apex_epicardium"] {
        assert_eq!(mesh.mesh.group(g).unwrap().nodes.len(), 1, "{g}");
    }
    Ok(mesh.mesh.element_count())
}

#[test]
fn a_capped_apex_adds_the_square_block_and_bad_values_are_refused() {
    assert_eq!(build("[8, 6, 2]", "").unwrap(), 96);
    assert_eq!(build("[8, 6, 2]", "apex = \"collapsed\"").unwrap(), 96);
    // the grid's 8·6·2 elements plus a 2 × 2 square per layer
    assert_eq!(build("[8, 6, 2]", "apex = \"capped\"").unwrap(), 96 + 8);
    let err = |elements: &str, extra: &str| format!("{:#}", build(elements, extra).unwrap_err());
    let e = err("[8, 6, 2]", "apex = \"round\"");
    assert!(e.contains("mesh.apex `round`"), "{e}");
    let e = err("[6, 6, 2]", "apex = \"capped\"");
    assert!(
        e.contains("mesh.elements[0] = 6") && e.contains("multiple of 4"),
        "{e}"
    );
    let e = err("[8, 6, 2]", "apex = \"capped\"\nbasis = \"cubic-hermite\"");
    assert!(e.contains("mesh.apex"), "{e}");
}

#[test]
fn apex_is_refused_on_other_generators() {
    let text = "[mesh]\ngenerator = \"box\"\nsize = [1.0, 1.0, 1.0]\nelements = [1, 1, 1]\napex = \"capped\"\n\
                [material]\nlaw = \"neo-hookean\"\nc1 = 0.01\n[[boundary]]\nface = \"x0\"\nfix = [\"x\", \"y\", \"z\"]\n";
    let e = ProblemFile::parse(text)
        .and_then(|f| f.build(std::path::Path::new(".")).map(|_| ()))
        .unwrap_err();
    assert!(format!("{e:#}").contains("mesh.apex"), "{e:#}");
}

/// `solver.volumetric_stabilisation` (issue 11 §1, four layers): the shipped
/// four-layer file carries κ_s = 0.06 MPa into the library problem; a
/// negative or non-finite value, or one beside the penalty form, is refused
/// with the key named.
#[test]
fn the_four_layer_file_carries_its_volumetric_stabilisation_and_bad_values_are_refused() {
    let text = std::fs::read_to_string(
        std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
            .join("../../benches/land/land_p3_four_layers.toml"),
    )
    .unwrap();
    let line = text.lines().find(|l| l.starts_with("elements = ")).unwrap();
    let text = text.replace(line, "elements = [8, 6, 2]");
    let build = |t: &str| {
        ProblemFile::parse(t).and_then(|f| f.build(std::path::Path::new(".")).map(|b| b.0))
    };
    let built = build(&text).unwrap();
    assert_eq!(built.problem.volumetric_stabilisation, Some(0.06));
    let plain = text.replace("volumetric_stabilisation = 0.06", "");
    assert_eq!(
        build(&plain).unwrap().problem.volumetric_stabilisation,
        None
    );
    for bad in ["-0.01", "nan", "inf"] {
        let t = text.replace(
            "volumetric_stabilisation = 0.06",
            &format!("volumetric_stabilisation = {bad}"),
        );
        let e = format!("{:#}", build(&t).map(|_| ()).unwrap_err());
        assert!(e.contains("solver.volumetric_stabilisation"), "{bad}: {e}");
    }
    let t = text.replace(
        "[solver]\n",
        "[solver]\nincompressibility = \"penalty\"\nbulk_modulus = 1.0\n",
    );
    let e = format!("{:#}", build(&t).map(|_| ()).unwrap_err());
    assert!(
        e.contains("solver.volumetric_stabilisation") && e.contains("penalty"),
        "{e}"
    );
}
