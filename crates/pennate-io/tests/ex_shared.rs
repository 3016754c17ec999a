//! The EX reader against real Zinc output in `../shared/data/geometry` (cmlibs.zinc
//! 4.2.1 / scaffoldmaker 0.21): node and element counts, coordinates at element + ξ
//! and 4×4×4-Gauss volumes as the dataset's README lists them (Zinc-evaluated to
//! 10 significant digits), and EX → pennate → EX → pennate round trips.
#![cfg(feature = "shared-tests")]

use std::path::PathBuf;

use pennate_io::ex;
use pennate_mesh::Region;
use pennate_mesh::geometry::mesh_volume;

mod common;
use common::assert_regions_identical;

fn shared() -> PathBuf {
    let dir = match std::env::var_os("PENNATE_SHARED") {
        Some(p) => PathBuf::from(p),
        None => PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared"),
    };
    assert!(
        dir.join("data/geometry").is_dir(),
        "shared data not found at {} (set PENNATE_SHARED)",
        dir.display()
    );
    dir.join("data/geometry")
}

fn read(names: &[&str]) -> Region {
    let paths: Vec<PathBuf> = names.iter().map(|n| shared().join(n)).collect();
    ex::read_files(&paths).unwrap_or_else(|e| panic!("{e}"))
}

/// Element id + ξ rows of an `element_id,xi1,xi2,xi3` file.
fn xi_points(name: &str) -> Vec<(u32, [f64; 3])> {
    let text = std::fs::read_to_string(shared().join(name)).unwrap();
    text.lines()
        .skip(1)
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let v: Vec<&str> = l.split(',').collect();
            (
                v[0].trim().parse().unwrap(),
                [v[1], v[2], v[3]].map(|s| s.trim().parse().unwrap()),
            )
        })
        .collect()
}

fn eval(r: &Region, element_id: u32, xi: [f64; 3]) -> [f64; 3] {
    let e = r.mesh.element_index(element_id).expect("element exists");
    let v = r
        .coordinates()
        .unwrap()
        .evaluate(e, &xi, 0)
        .expect("defined")
        .value;
    [v[0], v[1], v[2]]
}

fn assert_close(got: [f64; 3], want: [f64; 3], what: &str) {
    for c in 0..3 {
        let tol = 1e-9 * want[c].abs().max(1e-9);
        assert!(
            (got[c] - want[c]).abs() <= tol,
            "{what}: component {c}: got {}, want {} (rel 1e-9)",
            got[c],
            want[c]
        );
    }
}

fn assert_volume(r: &Region, want: f64) {
    let v = mesh_volume(&r.mesh, r.coordinates().unwrap(), 4);
    assert!(
        (v - want).abs() <= 1e-9 * want,
        "volume {v} mm³, want {want} (rel 1e-9)"
    );
}

fn lower_count(r: &Region, d: usize) -> usize {
    r.mesh
        .lower
        .iter()
        .filter(|l| l.dimension == d)
        .map(|l| l.elements.len())
        .sum()
}

fn round_trip(r: &Region) {
    let text = ex::region_to_string(r).unwrap();
    let back = ex::read_str("round-trip.exf", &text).unwrap_or_else(|e| panic!("{e}\n{text}"));
    assert_regions_identical(r, &back, 0.0);
    // and once more: the written text is a fixed point
    let text2 = ex::region_to_string(&back).unwrap();
    assert_eq!(text, text2, "second write differs from the first");
}

#[test]
fn box_tricubic_hermite_matches_readme() {
    let r = read(&["box_2x1x1_tricubic_hermite.exf"]);
    assert_eq!(r.mesh.node_count(), 12);
    assert_eq!(r.mesh.element_count(), 2);
    let want = [
        [0.0, 0.0, 0.0],
        [20.0, 20.0, 20.0],
        [5.0, 10.0, 15.0],
        [30.0, 10.0, 10.0],
        [40.0, 0.0, 6.0],
    ];
    for ((e, xi), w) in xi_points("box_xi_points.csv").into_iter().zip(want) {
        // affine map: x = 20 (e − 1 + ξ1), y = 20 ξ2, z = 20 ξ3
        let exact = [20.0 * (e as f64 - 1.0 + xi[0]), 20.0 * xi[1], 20.0 * xi[2]];
        assert_close(exact, w, "README table vs closed form");
        assert_close(eval(&r, e, xi), w, &format!("box element {e} ξ {xi:?}"));
    }
    assert_volume(&r, 16000.0);
    round_trip(&r);
}

#[test]
fn fusiform_muscle_matches_zinc() {
    let r = read(&["musclefusiform1_brachioradialis_4along.exf"]);
    assert_eq!(r.mesh.node_count(), 85);
    assert_eq!(r.mesh.element_count(), 48);
    let want = [
        [2.003227005, -1.357111436, 0.8389430851],
        [3.867694667, 1.524953765, 38.68731551],
        [0.2378391629, 6.618876963, 54.07591502],
        [13.79085039, 3.375209119, 189.9847044],
        [29.4987126, 26.99175812, 300.1435445],
    ];
    for ((e, xi), w) in xi_points("musclefusiform_xi_points.csv")
        .into_iter()
        .zip(want)
    {
        assert_close(eval(&r, e, xi), w, &format!("muscle element {e} ξ {xi:?}"));
    }
    assert_volume(&r, 50117.22804);
    round_trip(&r);
}

#[test]
fn ellipsoid_with_faces_lines_and_groups_matches_zinc() {
    let r = read(&["ellipsoid_4x4x6_8x8x25mm.exf"]);
    assert_eq!(r.mesh.node_count(), 87);
    assert_eq!(r.mesh.element_count(), 56);
    assert_eq!(lower_count(&r, 2), 188);
    assert_eq!(lower_count(&r, 1), 218);
    assert_close(
        eval(&r, 1, [0.5; 3]),
        [-2.350131646, -2.350130781, -18.03691386],
        "ellipsoid element 1 centroid",
    );
    assert_close(
        eval(&r, 56, [0.5; 3]),
        [2.350131646, 2.350130781, 18.03691386],
        "ellipsoid element 56 centroid",
    );
    assert_volume(&r, 6735.766437);
    let shell = r.mesh.group("shell").expect("group shell");
    assert!(shell.elements.is_empty());
    assert!(
        !shell.faces.is_empty(),
        "shell faces resolved to element faces"
    );
    let names = r.mesh.group_names();
    for g in [
        "bottom",
        "box",
        "core",
        "front",
        "left",
        "right",
        "shell",
        "top",
        "transition",
    ] {
        assert!(names.contains(&g), "group {g} missing from {names:?}");
    }
    round_trip(&r);
}

#[test]
fn legacy_exnode_exelem_pair_reads_into_one_region() {
    let r = read(&["cube.exnode", "cube.exelem"]);
    assert_eq!(r.mesh.node_count(), 8);
    assert_eq!(r.mesh.element_count(), 1);
    assert_close(eval(&r, 1, [0.5; 3]), [5.0, 2.5, 1.0], "cube centroid");
    assert_volume(&r, 100.0);
    let g = r.mesh.group("cube").expect("legacy group");
    assert_eq!(g.nodes.len(), 8);
    assert_eq!(g.elements.len(), 1);
    // the elements file may come first
    let r2 = read(&["cube.exelem", "cube.exnode"]);
    assert_close(
        eval(&r2, 1, [0.25, 0.5, 0.75]),
        [2.5, 2.5, 1.5],
        "cube, files swapped",
    );
    round_trip(&r);
}
