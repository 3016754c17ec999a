//! `pennate solve` with `[[contact]]`: a block lifted by a rigid plane through
//! the CLI (exact force, no penetration, in result.json), and bad pairs
//! refused before the solve, naming the key and the pair.

mod common;
use common::*;

const BLOCK: &str = r#"
[mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [1, 1, 2]
basis = "linear-lagrange"
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "x0"
fix = ["x"]
[[boundary]]
face = "y0"
fix = ["y"]
[[boundary]]
face = "z1"
fix = ["z"]
[solver]
load_steps = 2
[[contact]]
name = "floor"
face = "z0"
surface = "plane"
point = [0.0, 0.0, 0.0]
normal = [0.0, 0.0, 2.0]
motion = [0.0, 0.0, 0.2]
penalty = 1.0
tolerance = 1e-9
[output]
dir = "out"
"#;

fn write(text: &str) -> (tempfile::TempDir, std::path::PathBuf) {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("problem.toml");
    std::fs::write(&p, text).unwrap();
    (dir, p)
}

#[test]
fn block_lifted_by_a_plane_reports_the_exact_contact_force() {
    let (dir, p) = write(BLOCK);
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    assert!(
        err.contains("contact floor (augmented-lagrangian plane)"),
        "{err}"
    );
    let r = read_json(&dir.path().join("out/result.json"));
    let c = &r["contact"][0];
    assert_eq!(c["name"], "floor");
    // incompressible neo-Hookean, λ = 0.8: |P| A₀ = 2 c1 (λ⁻² − λ) · 1 mm²
    let exact = 0.02 * (0.8f64.powi(-2) - 0.8);
    let fz = c["force_N"][2].as_f64().unwrap();
    assert!((fz - exact).abs() < 1e-8 * exact, "{fz} vs {exact}");
    assert!(c["max_penetration_mm"].as_f64().unwrap() < 1e-9);
    let area = c["contact_area_mm2"].as_f64().unwrap();
    assert!((area - 1.0 / 0.8).abs() < 1e-8, "{area}");
    assert_eq!(
        (c["method"].as_str(), c["relaxation"].as_str()),
        (Some("augmented-lagrangian"), Some("aitken"))
    );
}

/// result.json names each pair's method and the relaxation its multiplier
/// updates used: the `[solver]` key's value for an augmented-Lagrangian
/// pair, null for a penalty pair (no updates); the key with no such pair
/// is refused before the solve, naming it, and nothing is written.
#[test]
fn result_json_records_each_pair_s_method_and_relaxation() {
    let plain = BLOCK.replace("[solver]\n", "[solver]\ncontact_relaxation = \"none\"\n");
    let (dir, p) = write(&plain);
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    let c = &read_json(&dir.path().join("out/result.json"))["contact"][0];
    assert_eq!(
        (c["method"].as_str(), c["relaxation"].as_str()),
        (Some("augmented-lagrangian"), Some("none"))
    );
    let penalty = BLOCK.replace("penalty = 1.0\n", "penalty = 1.0\nmethod = \"penalty\"\n");
    let (dir, p) = write(&penalty);
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    let c = &read_json(&dir.path().join("out/result.json"))["contact"][0];
    assert_eq!(c["method"], "penalty");
    assert!(c["relaxation"].is_null(), "{c}");
    let refused = penalty.replace("[solver]\n", "[solver]\ncontact_relaxation = \"aitken\"\n");
    let (dir, p) = write(&refused);
    let e = fails(&["solve", s(&p)]);
    assert!(e.contains("solver.contact_relaxation = `aitken`"), "{e}");
    assert!(e.contains("remove solver.contact_relaxation"), "{e}");
    assert!(!dir.path().join("out").exists());
}

#[test]
fn a_problem_without_contact_writes_no_contact_key() {
    let text = BLOCK
        .split("[[contact]]")
        .next()
        .unwrap()
        .replace("[[boundary]]\nface = \"z1\"\nfix = [\"z\"]", "[[boundary]]\nface = \"z1\"\nfix = [\"z\"]\n[[boundary]]\nface = \"z0\"\ndisplacement = { z = 0.2 }")
        + "[output]\ndir = \"out\"\n";
    let (dir, p) = write(&text);
    ok(&["solve", s(&p), "-q"]);
    let r = read_json(&dir.path().join("out/result.json"));
    assert!(r.get("contact").is_none());
}

#[test]
fn bad_contact_pairs_are_refused_naming_the_key_and_the_pair() {
    let cases = [
        (
            BLOCK.replace("face = \"z0\"\nsurface", "face = \"bottom\"\nsurface"),
            vec!["contact[0].face", "bottom"],
        ),
        (
            BLOCK.replace("point = [0.0, 0.0, 0.0]", "point = [0.0, nan, 0.0]"),
            vec!["contact[0].point", "not finite"],
        ),
        (
            BLOCK.replace("normal = [0.0, 0.0, 2.0]", "normal = [0.0, 0.0, 0.0]"),
            vec!["contact[0].normal", "zero vector"],
        ),
        (
            BLOCK.replace(
                "normal = [0.0, 0.0, 2.0]",
                "normal = [0.0, 0.0, 1.0]\nradius = 3.0",
            ),
            vec!["contact[0].radius", "not a key of a plane"],
        ),
        (
            BLOCK.replace("surface = \"plane\"", "surface = \"torus\""),
            vec!["contact[0].surface", "torus"],
        ),
        (
            BLOCK.replace("penalty = 1.0", "penalty = -1.0"),
            vec!["contact[0].penalty"],
        ),
        (
            BLOCK.replace("penalty = 1.0\n", ""),
            vec!["contact[0].penalty", "MPa/mm"],
        ),
        (
            BLOCK.replace("point = [0.0, 0.0, 0.0]", "point = [0.0, 0.0, 0.25]"),
            vec![
                "[[contact]] 0",
                "'floor'",
                "overlaps the plane by 2.5000e-1 mm",
            ],
        ),
        (
            BLOCK.replace(
                "tolerance = 1e-9",
                "tolerance = 1e-9\nmethod = \"penalty\"\nmax_updates = 3",
            ),
            vec!["contact[0].max_updates", "does nothing"],
        ),
    ];
    for (text, needles) in cases {
        let (dir, p) = write(&text);
        let e = fails(&["solve", s(&p)]);
        for n in needles {
            assert!(e.contains(n), "expected `{n}` in: {e}");
        }
        assert!(
            !dir.path().join("out").exists(),
            "a refused problem wrote out/"
        );
    }
}

/// The deformed EX and VTU carry `contact_gap` (mm) and `contact_pressure`
/// (MPa) with a component named by the pair: in the uniform state the
/// pressure at every slave node is the Cauchy pressure |P|λ, 0 elsewhere, and
/// the gap 0 on the slave face (augmented Lagrangian) and 0.8 mm at the top.
#[test]
fn deformed_files_carry_the_contact_gap_and_pressure_fields() {
    let (dir, p) = write(BLOCK);
    ok(&["solve", s(&p), "-q"]);
    let out = dir.path().join("out");
    let region = pennate_io::ex::read_file(&out.join("deformed.exf")).unwrap();
    let field = |n: &str| region.fields.iter().find(|f| f.name == n).unwrap();
    let (gap, pressure) = (field("contact_gap"), field("contact_pressure"));
    assert_eq!(pressure.component_names(), ["floor"]);
    let reference = field("reference_coordinates");
    let cauchy = 0.02 * (0.8f64.powi(-2) - 0.8) * 0.8;
    let value = |f: &pennate_mesh::Field, node, c| {
        f.node_value(node, c, pennate_mesh::ValueLabel::Value, 0)
            .unwrap()
    };
    let mut slave = 0;
    for node in (0..region.mesh.node_count()).filter(|&n| gap.is_defined_at_node(n)) {
        let (z0, g, pn) = (
            value(reference, node, 2),
            value(gap, node, 0),
            value(pressure, node, 0),
        );
        if z0 == 0.0 {
            slave += 1;
            assert!(
                (pn - cauchy).abs() < 1e-7 * cauchy,
                "pressure {pn} vs {cauchy}"
            );
            assert!(g.abs() < 1e-9, "gap {g}");
        } else {
            assert_eq!(pn, 0.0);
            assert!(g > 0.0, "gap {g} off the slave face");
        }
    }
    assert_eq!(slave, 4);
    let vtu = std::fs::read_to_string(out.join("deformed.vtu")).unwrap();
    for name in ["contact_gap", "contact_pressure"] {
        assert!(
            vtu.contains(&format!("Name=\"{name}\"")),
            "{name} not in the VTU"
        );
    }
}

/// With an `[activation]` history each state of result.json has the contact
/// section (force, largest penetration, area per pair) and each state's
/// files the contact fields.
#[test]
fn a_sequence_reports_contact_per_state() {
    let text = BLOCK.replace(
        "[solver]",
        "[fibres]\ndirection = [1.0, 0.0, 0.0]\n[active]\nmodel = \"hill\"\nsigma_max = 0.01\noptimal_stretch = 1.0\n[activation]\nwaveform = \"twitch\"\npeak_time = 0.05\nduration = 0.1\nsteps = 2\n[solver]",
    );
    let (dir, p) = write(&text);
    ok(&["solve", s(&p), "-q"]);
    let out = dir.path().join("out");
    let r = read_json(&out.join("result.json"));
    let states = r["states"].as_array().unwrap();
    assert_eq!(states.len(), 3);
    for st in states {
        let c = &st["contact"][0];
        assert_eq!(c["name"], "floor");
        assert!(c["force_N"][2].as_f64().unwrap() > 0.0, "{st}");
        assert!(c["max_penetration_mm"].as_f64().unwrap() < 1e-8, "{st}");
        assert!(c["contact_area_mm2"].as_f64().unwrap() > 0.9, "{st}");
    }
    let ex = std::fs::read_to_string(out.join("state_0001.exf")).unwrap();
    assert!(ex.contains("contact_pressure"));
}

/// Writes a rigid slab [−1, 2]² × [−1, 0] mm (3 × 3 × 1 trilinear elements)
/// as `floor.exf` in `dir`: its top face group z1 is the plane z = 0.
fn write_floor(dir: &std::path::Path) {
    use pennate_mesh::generate::{BoxBasis, generate_box};
    let mut g = generate_box([3.0, 3.0, 1.0], [3, 3, 1], BoxBasis::LinearLagrange);
    g.coordinates
        .values_mut()
        .iter_mut()
        .for_each(|v| *v -= 1.0);
    // a face between elements 0 and 1: inside the slab, not a surface of it
    let mut inner = g.mesh.group("z1").unwrap().clone();
    inner.name = "inner".into();
    inner.faces = vec![pennate_mesh::FaceRef::new(0, 0, 1)];
    inner.nodes.clear();
    inner.elements.clear();
    inner.lower_ids.clear();
    g.mesh.groups.push(inner);
    let region = pennate_mesh::Region {
        path: "/".into(),
        mesh: g.mesh.clone(),
        fields: vec![g.coordinates.clone()],
        datapoints: None,
    };
    pennate_io::ex::write_region(&dir.join("floor.exf"), &region).unwrap();
}

/// `surface = "mesh"`: the floor given as a mesh's face group gives the
/// analytic plane's exact force; a group of interior faces (not a surface),
/// a missing group, a missing file and a stray key are refused naming
/// `contact[0].KEY`, before any output.
#[test]
fn a_mesh_master_reproduces_the_plane_and_bad_masters_are_refused() {
    let mesh_block = BLOCK.replace(
        "surface = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 2.0]",
        "surface = \"mesh\"\nmesh = \"floor.exf\"\nmaster_faces = \"z1\"",
    );
    let (dir, p) = write(&mesh_block);
    write_floor(dir.path());
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    assert!(
        err.contains("contact floor (augmented-lagrangian mesh)"),
        "{err}"
    );
    let r = read_json(&dir.path().join("out/result.json"));
    let exact = 0.02 * (0.8f64.powi(-2) - 0.8);
    let fz = r["contact"][0]["force_N"][2].as_f64().unwrap();
    assert!((fz - exact).abs() < 1e-8 * exact, "{fz} vs {exact}");
    assert_eq!(r["contact"][0]["surface"], "mesh");
    let cases = [
        (
            mesh_block.replace("master_faces = \"z1\"", "master_faces = \"inner\""),
            vec![
                "contact[0].master_faces",
                "not on the boundary of the master mesh",
            ],
        ),
        (
            mesh_block.replace("master_faces = \"z1\"", "master_faces = \"top\""),
            vec!["contact[0].master_faces", "no group `top`"],
        ),
        (
            mesh_block.replace("floor.exf", "nowhere.exf"),
            vec!["contact[0].mesh", "nowhere.exf"],
        ),
        (
            mesh_block.replace(
                "master_faces = \"z1\"",
                "master_faces = \"z1\"\nradius = 2.0",
            ),
            vec!["contact[0].radius", "not a key of a mesh"],
        ),
        (
            mesh_block.replace("mesh = \"floor.exf\"\n", ""),
            vec!["contact[0].mesh", "missing"],
        ),
    ];
    for (text, needles) in cases {
        let (dir, p) = write(&text);
        write_floor(dir.path());
        let e = fails(&["solve", s(&p)]);
        for n in needles {
            assert!(e.contains(n), "expected `{n}` in: {e}");
        }
        assert!(
            !dir.path().join("out").exists(),
            "a refused problem wrote out/"
        );
    }
}

/// Muscle on bone with the bone as a mesh (benches/contact): the stretched
/// spindle against the tibia given as the outer faces of a half shell of
/// tricubic Lagrange elements agrees with the analytic cylinder (force within
/// 1e-4 relative; measured 2e-6), and the contact force balances the end
/// reactions (< 1e-9 N) with the volume kept (< 1e-9) and no penetration
/// beyond the tolerance (1e-3 mm).
#[test]
fn the_meshed_tibia_presses_the_muscle_like_the_analytic_one() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/contact");
    let dir = tempfile::tempdir().unwrap();
    let solve = |name: &str| {
        let out = dir.path().join(name);
        ok(&[
            "solve",
            s(&root.join(format!("{name}.toml"))),
            "-q",
            "--out",
            s(&out),
        ]);
        read_json(&out.join("result.json"))
    };
    let (analytic, meshed) = (solve("spindle_on_bone"), solve("spindle_on_meshed_bone"));
    let force = |r: &serde_json::Value, c: usize| r["contact"][0]["force_N"][c].as_f64().unwrap();
    let rel = (force(&meshed, 0) / force(&analytic, 0) - 1.0).abs();
    assert!(
        rel < 1e-4,
        "meshed {} vs analytic {}",
        force(&meshed, 0),
        force(&analytic, 0)
    );
    assert!(
        force(&meshed, 0) < -0.01,
        "the bone pushes the muscle towards −x"
    );
    for c in 0..3 {
        let reactions: f64 = (0..2)
            .map(|k| meshed["probes"][k]["force"][c].as_f64().unwrap())
            .sum();
        let balance = reactions + force(&meshed, c);
        assert!(
            balance.abs() < 1e-9,
            "component {c}: balance {balance:.3e} N"
        );
    }
    let dv = meshed["volume"]["relative_change"].as_f64().unwrap();
    assert!(dv.abs() < 1e-9, "volume change {dv:.3e}");
    let depth = meshed["contact"][0]["max_penetration_mm"].as_f64().unwrap();
    assert!(depth < 1e-3, "penetration {depth:.3e} mm");
}

/// Two `[[body]]` blocks, 3 × 3 on 2 × 2 elements, the upper pressed 0.1 mm
/// onto the lower through a `surface = "body"` pair.
const TWO_BODIES: &str = r#"
[[body]]
name = "lower"
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [2, 2, 1]
basis = "linear-lagrange"
[[body]]
name = "upper"
offset = [0.0, 0.0, 1.0]
[body.mesh]
generator = "box"
size = [1.0, 1.0, 1.0]
elements = [3, 3, 1]
basis = "linear-lagrange"
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "lower.z0"
fix = ["z"]
[[boundary]]
face = "lower.x0,upper.x0"
fix = ["x"]
[[boundary]]
face = "lower.y0,upper.y0"
fix = ["y"]
[[boundary]]
face = "upper.z1"
displacement = { z = -0.1 }
[solver]
load_steps = 2
[[contact]]
name = "interface"
face = "upper.z0"
surface = "body"
master_body = "lower"
master_faces = "lower.z1"
penalty = 10.0
tolerance = 1e-9
[output]
dir = "out"
"#;

/// Two `[[body]]` blocks (3 × 3 on 2 × 2 elements) pressed together by 0.1
/// mm with a `surface = "body"` pair: `result.json` reports the pair (the
/// bodies, the exact uniform-state force 2 c1 (λ⁻² − λ) at λ = 0.95),
/// result.json's `bodies` each body's volume (kept), `deformed.exf` carries
/// both bodies' groups and the nodal contact pressure
/// uniform on the slave face; an unknown master body is refused before any
/// output is written.
#[test]
fn two_bodies_pressed_together_report_the_exact_force() {
    let text = TWO_BODIES;
    let (dir, p) = write(text);
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    assert!(
        err.contains("contact interface (augmented-lagrangian body 'upper' on body 'lower')"),
        "{err}"
    );
    let r = read_json(&dir.path().join("out/result.json"));
    let c = &r["contact"][0];
    assert_eq!(
        (c["surface"].as_str(), c["slave_body"].as_str()),
        (Some("body"), Some("upper"))
    );
    assert_eq!(c["master_body"], "lower");
    // a pair between bodies keeps the plain update (solver.contact_relaxation
    // is refused in a problem with only such pairs)
    assert_eq!(
        (c["method"].as_str(), c["relaxation"].as_str()),
        (Some("augmented-lagrangian"), Some("none"))
    );
    let exact = 0.02 * (0.95f64.powi(-2) - 0.95);
    let fz = c["force_N"][2].as_f64().unwrap();
    assert!((fz / exact - 1.0).abs() < 1e-7, "{fz} vs {exact}");
    // per body: elements and the volume kept (incompressible)
    let bodies = r["bodies"].as_array().unwrap();
    assert_eq!(bodies.len(), 2);
    for (b, (name, n)) in bodies.iter().zip([("lower", 4), ("upper", 9)]) {
        assert_eq!(
            (b["name"].as_str(), b["elements"].as_u64()),
            (Some(name), Some(n))
        );
        let v0 = b["volume"]["reference_mm3"].as_f64().unwrap();
        let dv = b["volume"]["relative_change"].as_f64().unwrap();
        assert!(
            (v0 - 1.0).abs() < 1e-12 && dv.abs() < 1e-10,
            "{name}: {v0} {dv}"
        );
        assert_eq!(b["law"], "neo-hookean");
    }
    // the supports of the two bodies balance through the contact: each
    // carries the contact force, in opposite directions
    let support = |i: usize| bodies[i]["support_reaction_N"][2].as_f64().unwrap();
    assert!(
        (support(0).abs() / exact - 1.0).abs() < 1e-7 && (support(0) + support(1)).abs() < 1e-9,
        "lower {} upper {} contact {exact}",
        support(0),
        support(1)
    );
    let region = pennate_io::ex::read_file(&dir.path().join("out/deformed.exf")).unwrap();
    for g in ["lower", "upper", "lower.z1", "upper.z0"] {
        assert!(region.mesh.group(g).is_some(), "no group {g}");
    }
    let pressure = region
        .fields
        .iter()
        .find(|f| f.name == "contact_pressure")
        .unwrap();
    let cauchy = exact * 0.95;
    let slave_nodes = region.mesh.group("upper.z0").unwrap().nodes.clone();
    assert_eq!(slave_nodes.len(), 16);
    for node in slave_nodes {
        let pn = pressure
            .node_value(node, 0, pennate_mesh::ValueLabel::Value, 0)
            .unwrap();
        assert!(
            (pn / cauchy - 1.0).abs() < 3.2e-6,
            "node {node}: {pn} vs {cauchy}"
        );
    }
    // each body alone, as its own region: its elements, its groups without
    // the body prefix, the same fields; the upper one carries the pressure
    let files: Vec<&str> = (r["files"].as_array().unwrap().iter())
        .map(|f| f.as_str().unwrap())
        .collect();
    for (name, elements, nodes) in [("lower", 4, 18), ("upper", 9, 32)] {
        let path = dir.path().join(format!("out/deformed.{name}.exf"));
        assert!(
            files
                .iter()
                .any(|f| f.ends_with(&format!("deformed.{name}.exf"))),
            "{files:?}"
        );
        assert!(
            dir.path()
                .join(format!("out/deformed.{name}.vtu"))
                .is_file()
        );
        let part = pennate_io::ex::read_file(&path).unwrap();
        assert_eq!(
            (part.mesh.element_count(), part.mesh.node_count()),
            (elements, nodes),
            "{name}"
        );
        for g in ["z0", "z1", "x0"] {
            assert!(part.mesh.group(g).is_some(), "{name}: no group {g}");
        }
        assert!(part.mesh.group("lower.z1").is_none());
        let names: Vec<&str> = part.fields.iter().map(|f| f.name.as_str()).collect();
        let whole: Vec<&str> = region.fields.iter().map(|f| f.name.as_str()).collect();
        assert_eq!(names, whole, "{name}");
    }
    let upper = pennate_io::ex::read_file(&dir.path().join("out/deformed.upper.exf")).unwrap();
    let pressure = (upper.fields.iter())
        .find(|f| f.name == "contact_pressure")
        .unwrap();
    for &node in &upper.mesh.group("z0").unwrap().nodes {
        let pn = pressure
            .node_value(node, 0, pennate_mesh::ValueLabel::Value, 0)
            .unwrap();
        assert!(
            (pn / cauchy - 1.0).abs() < 3.2e-6,
            "upper node {node}: {pn}"
        );
    }
    let (dir2, p2) = write(&text.replace("master_body = \"lower\"", "master_body = \"tibia\""));
    let e = fails(&["solve", s(&p2)]);
    assert!(
        e.contains("`contact[0].master_body` = \"tibia\": no [[body]] of that name"),
        "{e}"
    );
    assert!(!dir2.path().join("out").exists());
}

/// Two unit cubes side by side, not touching, each pulled by 0.01 N along x:
/// the soft one on `[material]` (c1 = 0.01 MPa), the stiff one with its own
/// `[body.material]` (c1 = 1 MPa). result.json's `bodies` gives each its law
/// and its support reaction, −0.01 N along x (the support balances the pull).
#[test]
fn each_body_reports_its_own_law_and_support_reaction() {
    let body = |name: &str, offset: &str, material: &str| {
        format!(
            "[[body]]\nname = \"{name}\"\noffset = {offset}\n[body.mesh]\ngenerator = \"box\"\n\
             size = [1.0, 1.0, 1.0]\nelements = [2, 1, 1]\nbasis = \"linear-lagrange\"\n{material}\n"
        )
    };
    let text = format!(
        "{}{}{}",
        body("soft", "[0.0, 0.0, 0.0]", ""),
        body(
            "stiff",
            "[0.0, 2.0, 0.0]",
            "[body.material]\nlaw = \"neo-hookean\"\nc1 = 1.0\n"
        ),
        r#"
[material]
law = "neo-hookean"
c1 = 0.01
[[boundary]]
face = "soft.x0,stiff.x0"
fix = ["x"]
[[boundary]]
face = "soft.y0,stiff.y0"
fix = ["y"]
[[boundary]]
face = "soft.z0,stiff.z0"
fix = ["z"]
# one table per body: a force on "soft.x1,stiff.x1" is the total on both
[[boundary]]
face = "soft.x1"
force = [0.01, 0.0, 0.0]
[[boundary]]
face = "stiff.x1"
force = [0.01, 0.0, 0.0]
[solver]
load_steps = 4
[output]
dir = "out"
"#
    );
    let (dir, p) = write(&text);
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    let r = read_json(&dir.path().join("out/result.json"));
    let bodies = r["bodies"].as_array().unwrap();
    for (b, (name, c1)) in bodies.iter().zip([("soft", 0.01), ("stiff", 1.0)]) {
        assert_eq!(b["name"], name);
        assert_eq!(b["law"], "neo-hookean");
        assert_eq!(b["parameters"]["c1"].as_f64(), Some(c1), "{name}");
        let f = &b["support_reaction_N"];
        let f: Vec<f64> = (0..3).map(|c| f[c].as_f64().unwrap()).collect();
        assert!(
            (f[0] + 0.01).abs() < 1e-9 && f[1].abs() < 1e-9 && f[2].abs() < 1e-9,
            "{name}: {f:?}"
        );
    }
}

/// The two pressed blocks as a sequence (`[activation]`, a Hill twitch along
/// x in both): every state of result.json has `bodies` (each body's volume
/// kept, its support reaction) and the pair; the bodies' supports balance
/// through the contact in every state (< 1e-9 N) and each carries the
/// contact force.
#[test]
fn a_two_body_sequence_reports_each_body_per_state() {
    let text = TWO_BODIES.replace(
        "[solver]",
        "[fibres]\ndirection = [1.0, 0.0, 0.0]\n[active]\nmodel = \"hill\"\nsigma_max = 0.01\noptimal_stretch = 1.0\n[activation]\nwaveform = \"twitch\"\npeak_time = 0.05\nduration = 0.1\nsteps = 2\n[solver]",
    );
    let (dir, p) = write(&text);
    ok(&["solve", s(&p), "-q"]);
    let out = dir.path().join("out");
    let r = read_json(&out.join("result.json"));
    // each body's own state files and collection
    for body in ["lower", "upper"] {
        for k in 0..3 {
            for ext in ["exf", "vtu"] {
                let f = out.join(format!("state_{k:04}.{body}.{ext}"));
                assert!(f.is_file(), "{}", f.display());
            }
        }
        let pvd = std::fs::read_to_string(out.join(format!("series.{body}.pvd"))).unwrap();
        assert!(pvd.contains(&format!("state_0002.{body}.vtu")), "{pvd}");
    }
    // a run again into the same folder replaces them (none left stale)
    let stale = out.join("state_0007.upper.exf");
    std::fs::write(&stale, "old").unwrap();
    ok(&["solve", s(&p), "-q"]);
    assert!(!stale.exists());
    let states = r["states"].as_array().unwrap();
    assert_eq!(states.len(), 3);
    for st in states {
        let bodies = st["bodies"].as_array().expect("bodies in every state");
        let names: Vec<&str> = bodies.iter().map(|b| b["name"].as_str().unwrap()).collect();
        assert_eq!(names, ["lower", "upper"], "{st}");
        for b in bodies {
            let dv = b["volume"]["relative_change"].as_f64().unwrap();
            assert!(dv.abs() < 1e-9, "{b}");
        }
        let support = |i: usize| bodies[i]["support_reaction_N"][2].as_f64().unwrap();
        let fz = st["contact"][0]["force_N"][2].as_f64().unwrap();
        assert!(fz.abs() > 1e-4, "{st}");
        assert!(
            (support(0) + support(1)).abs() < 1e-9
                && (support(0).abs() / fz.abs() - 1.0).abs() < 1e-6,
            "lower {} upper {} contact {fz}",
            support(0),
            support(1)
        );
    }
}

/// The meshed tibia as a rigid `[[body]]` (benches/contact/
/// spindle_on_rigid_tibia_body.toml) against the same tibia as a rigid
/// master of `[[contact]]` (spindle_on_meshed_bone.toml): the same contact
/// force to the last digit; the tibia in `bodies` with the contact force on
/// it, which balances the muscle's support reaction; its moved mesh written
/// as deformed.tibia.exf/.vtu, every node 1.5 mm along −x.
#[test]
fn a_rigid_tibia_body_presses_like_the_rigid_master_and_reports_its_force() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/contact");
    let dir = tempfile::tempdir().unwrap();
    let solve = |name: &str| {
        let out = dir.path().join(name);
        ok(&[
            "solve",
            s(&root.join(format!("{name}.toml"))),
            "-q",
            "--out",
            s(&out),
        ]);
        (read_json(&out.join("result.json")), out)
    };
    let (old, _) = solve("spindle_on_meshed_bone");
    let (new, out) = solve("spindle_on_rigid_tibia_body");
    assert_eq!(old["contact"][0]["force_N"], new["contact"][0]["force_N"]);
    assert_eq!(
        old["contact"][0]["contact_area_mm2"],
        new["contact"][0]["contact_area_mm2"]
    );
    let bodies = new["bodies"].as_array().unwrap();
    assert_eq!(bodies.len(), 2);
    assert_eq!(bodies[0]["name"], "muscle");
    let tibia = &bodies[1];
    assert_eq!(tibia["name"], "tibia");
    assert_eq!(tibia["rigid"], true);
    assert_eq!(tibia["displacement_mm"][0].as_f64(), Some(-1.5));
    for c in 0..3 {
        let on_tibia = tibia["contact_force_N"][c].as_f64().unwrap();
        let on_muscle = new["contact"][0]["force_N"][c].as_f64().unwrap();
        assert_eq!(on_tibia, -on_muscle);
        let support = bodies[0]["support_reaction_N"][c].as_f64().unwrap();
        assert!(
            (support - on_tibia).abs() < 1e-9,
            "component {c}: muscle's supports {support}, contact on the tibia {on_tibia}"
        );
    }
    let files: Vec<String> = serde_json::from_value(new["files"].clone()).unwrap_or_default();
    let moved = out.join("deformed.tibia.exf");
    assert!(out.join("deformed.tibia.vtu").is_file());
    assert!(
        files.iter().any(|f| f.ends_with("deformed.tibia.exf")),
        "files: {files:?}"
    );
    // the paths listed are the files written: every one exists, and every
    // file in the folder is listed (result.json lists the others; the
    // output set's hidden marker is no output)
    let mut listed: Vec<std::path::PathBuf> = files.iter().map(std::path::PathBuf::from).collect();
    listed.push(out.join("result.json"));
    listed.sort();
    listed.dedup();
    let mut written: Vec<std::path::PathBuf> = std::fs::read_dir(&out)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| !p.file_name().unwrap().to_string_lossy().starts_with('.'))
        .collect();
    written.sort();
    assert_eq!(listed, written);
    let reference = pennate_io::ex::read_mesh(&root.join("tibia_shell.exf")).unwrap();
    let moved = pennate_io::ex::read_mesh(&moved).unwrap();
    let (r, m) = (
        reference.coordinates().unwrap(),
        moved.coordinates().unwrap(),
    );
    assert_eq!(r.values().len(), m.values().len());
    for node in 0..reference.mesh.node_count() {
        for (dof, c, label, _) in r.node_parameters(node) {
            let shift = if c == 0 && label == pennate_mesh::ValueLabel::Value {
                -1.5
            } else {
                0.0
            };
            assert!((m.values()[dof] - r.values()[dof] - shift).abs() < 1e-9);
        }
    }
    // a rigid body as the slave is refused before any output
    let (_d, path) = write(
        &std::fs::read_to_string(root.join("spindle_on_rigid_tibia_body.toml"))
            .unwrap()
            .replace(
                "file = \"tibia_shell.exf\"",
                &format!("file = {:?}", s(&root.join("tibia_shell.exf"))),
            )
            .replace("face = \"muscle.surface\"", "face = \"tibia.y1\""),
    );
    let err = fails(&["solve", s(&path), "-q"]);
    assert!(
        err.contains("contact[0].face") && err.contains("'tibia'"),
        "{err}"
    );
    assert!(
        !path
            .parent()
            .unwrap()
            .join("out-on-rigid-tibia-body")
            .exists()
    );
}

/// `compare-fibres` solves without contact: a problem with `[[contact]]` is
/// refused before anything is written, not compared without its floor.
#[test]
fn compare_fibres_refuses_a_problem_with_contact_and_writes_nothing() {
    let (dir, p) = write(BLOCK);
    let out = dir.path().join("cmp");
    let (success, _, err) = outcome(&["compare-fibres", s(&p), "--out", s(&out)]);
    assert!(!success, "compare-fibres accepted a contact problem");
    assert!(
        err.contains("compare-fibres does not solve contact") && err.contains("[[contact]]"),
        "{err}"
    );
    assert!(!out.exists());
}

/// The upper body of [`TWO_BODIES`] read from an EX file that numbers its
/// nodes from 101 and its elements from 501: `deformed.upper.exf` numbers
/// them so again (the joined `deformed.exf` keeps one numbering, 1..), and
/// the solution is the generated body's bit for bit.
#[test]
fn a_body_read_from_ex_keeps_its_own_node_and_element_identifiers() {
    use pennate_mesh::generate::{BoxBasis, generate_box};
    let g = generate_box([1.0, 1.0, 1.0], [3, 3, 1], BoxBasis::LinearLagrange);
    let mut mesh = pennate_mesh::Mesh::new(3);
    for n in 0..g.mesh.node_count() {
        mesh.add_node(101 + n as u32).unwrap();
    }
    for (e, el) in g.mesh.elements().iter().enumerate() {
        mesh.add_element(501 + e as u32, el.nodes.clone()).unwrap();
    }
    mesh.groups = g.mesh.groups.clone();
    let region = pennate_mesh::Region {
        path: "/".into(),
        mesh,
        fields: vec![g.coordinates.clone()],
        datapoints: None,
    };
    let (dir, p) = write(TWO_BODIES);
    pennate_io::ex::write_region(&dir.path().join("upper.exf"), &region).unwrap();
    let generated = "[body.mesh]\ngenerator = \"box\"\nsize = [1.0, 1.0, 1.0]\nelements = [3, 3, 1]\n\
                     basis = \"linear-lagrange\"\n[material]";
    assert!(TWO_BODIES.contains(generated));
    let from_file = TWO_BODIES.replace(
        generated,
        "[body.mesh]\nfile = \"upper.exf\"\nbasis = \"linear-lagrange\"\n[material]",
    );
    let q = dir.path().join("from_file.toml");
    std::fs::write(&q, from_file.replace("dir = \"out\"", "dir = \"out_file\"")).unwrap();
    for problem in [&p, &q] {
        let (success, _, err) = outcome(&["solve", s(problem), "--quiet"]);
        assert!(success, "{err}");
    }
    let upper = |out: &str| {
        pennate_io::ex::read_file(&dir.path().join(format!("{out}/deformed.upper.exf"))).unwrap()
    };
    let (plain, numbered) = (upper("out"), upper("out_file"));
    let ids: Vec<u32> = (101..133).collect();
    assert_eq!(numbered.mesh.node_ids(), &ids[..]);
    let elements: Vec<u32> = numbered.mesh.elements().iter().map(|e| e.id).collect();
    assert_eq!(elements, (501..510).collect::<Vec<u32>>());
    assert_eq!(plain.mesh.node_id(0), 1);
    // the same deformed body, the same groups, only numbered otherwise
    assert_eq!(plain.fields[0].values(), numbered.fields[0].values());
    for g in ["z0", "z1", "x0"] {
        let (a, b) = (
            plain.mesh.group(g).unwrap(),
            numbered.mesh.group(g).unwrap(),
        );
        assert_eq!((&a.nodes, &a.faces), (&b.nodes, &b.faces), "{g}");
    }
    let joined = pennate_io::ex::read_file(&dir.path().join("out_file/deformed.exf")).unwrap();
    let n = joined.mesh.node_count() as u32;
    assert_eq!(joined.mesh.node_ids(), &(1..=n).collect::<Vec<u32>>()[..]);
    let force = |out: &str| {
        read_json(&dir.path().join(format!("{out}/result.json")))["contact"][0]["force_N"].clone()
    };
    assert_eq!(force("out"), force("out_file"));
}

/// The rigid tibia of `spindle_on_rigid_tibia_body.toml` turned 0.3° about
/// its own axis (y, through (16.5, ·, 20) mm): result.json's tibia entry
/// gives back the file's `rotation_deg` and `centre` exactly, and the
/// contact force is the unturned one's within the shell's interpolation
/// (measured 1.5e-6 relative; the same turn about the origin instead moves
/// the force by 12 %).
#[test]
fn a_rigid_body_turned_about_its_axis_reports_the_rotation_as_given() {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../benches/contact");
    let text = std::fs::read_to_string(root.join("spindle_on_rigid_tibia_body.toml"))
        .unwrap()
        .replace(
            "file = \"tibia_shell.exf\"",
            &format!("file = {:?}", s(&root.join("tibia_shell.exf"))),
        );
    let turned = text.replace(
        "motion = [-1.5, 0.0, 0.0]",
        "motion = [-1.5, 0.0, 0.0]\nrotation_deg = [0.0, 0.3, 0.0]\ncentre = [16.5, 0.0, 20.0]",
    );
    assert_ne!(turned, text);
    let (dir, plain) = write(&text);
    let rotated = dir.path().join("turned.toml");
    std::fs::write(&rotated, turned).unwrap();
    let solve = |p: &std::path::Path, out: &str| {
        let out = dir.path().join(out);
        ok(&["solve", s(p), "-q", "--out", s(&out)]);
        read_json(&out.join("result.json"))
    };
    let (a, b) = (solve(&plain, "plain"), solve(&rotated, "turned"));
    let tibia = &b["bodies"][1];
    assert_eq!(tibia["name"], "tibia");
    assert_eq!(tibia["rotation_deg"], serde_json::json!([0.0, 0.3, 0.0]));
    assert_eq!(
        tibia["rotation_centre_mm"],
        serde_json::json!([16.5, 0.0, 20.0])
    );
    assert!(a["bodies"][1].get("rotation_deg").is_none());
    let force = |r: &serde_json::Value| r["contact"][0]["force_N"][0].as_f64().unwrap();
    let (fa, fb) = (force(&a), force(&b));
    assert!(fa.abs() > 1e-6, "the tibia presses: {fa}");
    assert!(
        (fb / fa - 1.0).abs() < 1e-4,
        "turned {fb} N, unturned {fa} N"
    );
}

/// The plane z = 0 as a rigid 2-D surface mesh (3 × 3 bilinear elements
/// over [−1, 2]², element ids 11.., normal +z along x_ξ1 × x_ξ2) lifts the
/// block 0.2 mm through `pennate solve`: the exact force 2c₁(λ⁻² − λ) at
/// λ = 0.8, the body's moved geometry written as 2-D `deformed.bone.exf`
/// (every node +0.2 mm in z, the file's element ids) and `.vtu`, and
/// result.json's `files` plus result.json are the folder.
#[test]
fn a_2d_surface_mesh_body_lifts_the_block_and_is_written_moved() {
    use pennate_mesh::{
        Basis, Basis1D, ElementFieldDef, ElementFieldTemplate, Field, Mesh, NodeFieldTemplate,
        Region, ValueLabel,
    };
    use std::sync::Arc;
    let mut mesh = Mesh::new(2);
    let mut field = Field::coordinates(3);
    let nt = Arc::new(NodeFieldTemplate::uniform(3, &[ValueLabel::Value]));
    for j in 0..4 {
        for i in 0..4 {
            let n = mesh.add_node(1 + i + 4 * j).unwrap();
            field.define_node(n, nt.clone());
            field.set_node_value(n, 0, ValueLabel::Value, 0, i as f64 - 1.0);
            field.set_node_value(n, 1, ValueLabel::Value, 0, j as f64 - 1.0);
            field.set_node_value(n, 2, ValueLabel::Value, 0, 0.0);
        }
    }
    let eft = Arc::new(ElementFieldTemplate::standard(Arc::new(Basis::uniform(
        Basis1D::LinearLagrange,
        2,
    ))));
    for j in 0..3 {
        for i in 0..3 {
            let nodes = vec![
                i + 4 * j,
                i + 1 + 4 * j,
                i + 4 * (j + 1),
                i + 1 + 4 * (j + 1),
            ];
            let e = mesh.add_element(11 + (i + 3 * j) as u32, nodes).unwrap();
            field
                .define_element(&mesh, e, ElementFieldDef::uniform(eft.clone(), 3))
                .unwrap();
        }
    }
    let plane = Region {
        path: "/".into(),
        mesh,
        fields: vec![field],
        datapoints: None,
    };
    let (dir, _) = write("");
    pennate_io::ex::write_region(&dir.path().join("plane.exf"), &plane).unwrap();
    let text = BLOCK
        .replace(
            "[mesh]\ngenerator",
            "[[body]]\nname = \"block\"\n[body.mesh]\ngenerator",
        )
        .replace("face = \"x0\"", "face = \"block.x0\"")
        .replace("face = \"y0\"", "face = \"block.y0\"")
        .replace("face = \"z1\"", "face = \"block.z1\"")
        .replace(
            "face = \"z0\"\nsurface = \"plane\"\npoint = [0.0, 0.0, 0.0]\nnormal = [0.0, 0.0, 2.0]\nmotion = [0.0, 0.0, 0.2]",
            "face = \"block.z0\"\nsurface = \"body\"\nmaster_body = \"bone\"",
        )
        + "[[body]]\nname = \"bone\"\nrigid = true\nmotion = [0.0, 0.0, 0.2]\n[body.mesh]\nfile = \"plane.exf\"\n";
    let p = dir.path().join("problem.toml");
    std::fs::write(&p, text).unwrap();
    let (success, _, err) = outcome(&["solve", s(&p)]);
    assert!(success, "{err}");
    let out = dir.path().join("out");
    let r = read_json(&out.join("result.json"));
    let exact = 0.02 * (0.8f64.powi(-2) - 0.8);
    let fz = r["contact"][0]["force_N"][2].as_f64().unwrap();
    assert!((fz - exact).abs() < 1e-8 * exact, "{fz} vs {exact}");
    let moved = pennate_io::ex::read_mesh(&out.join("deformed.bone.exf")).unwrap();
    assert_eq!(moved.mesh.dimension(), 2);
    assert_eq!(moved.mesh.element(0).id, 11);
    let (g0, g1) = (&plane.fields[0], moved.coordinates().unwrap());
    for n in 0..plane.mesh.node_count() {
        let m = moved.mesh.node_index(plane.mesh.node_id(n)).unwrap();
        for c in 0..3 {
            let (a, b) = (
                g0.node_value(n, c, ValueLabel::Value, 0).unwrap(),
                g1.node_value(m, c, ValueLabel::Value, 0).unwrap(),
            );
            let want = a + if c == 2 { 0.2 } else { 0.0 };
            assert!((b - want).abs() < 1e-12, "node {n} {c}: {b} {want}");
        }
    }
    assert!(out.join("deformed.bone.vtu").is_file());
    let mut listed: Vec<String> = (r["files"].as_array().unwrap().iter())
        .map(|f| {
            let f = std::path::PathBuf::from(f.as_str().unwrap());
            f.file_name().unwrap().to_string_lossy().into_owned()
        })
        .chain(["result.json".to_string()])
        .collect();
    listed.sort();
    // the result set's own marker (`.pennate-set.solve`) is not a result
    let mut present: Vec<String> = (std::fs::read_dir(&out).unwrap())
        .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
        .filter(|f| !f.starts_with('.'))
        .collect();
    present.sort();
    assert_eq!(listed, present);
}
