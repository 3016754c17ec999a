//! Hostile and damaged EX input: limits that keep allocations bounded, identifier
//! overflow, and a deterministic sweep of truncations and byte flips of real files —
//! the reader must answer Ok or Err, never panic, and stay fast. (`fuzz/` runs
//! libFuzzer on the same entry point; no crashing input has been found so far —
//! any future one is added here.)

use std::time::Instant;

use pennate_io::ex;

const HEAD: &str = "EX Version: 3\nRegion: /\n!#nodeset nodes\nDefine node template: n\nShape. Dimension=0\n#Fields=1\n";

fn err(text: &str) -> String {
    match ex::read_str("h.exf", text) {
        Ok(_) => panic!("accepted: {text}"),
        Err(e) => e.to_string(),
    }
}

#[test]
fn huge_counts_are_refused_before_allocating() {
    let e = err(&format!(
        "{HEAD}1) c, field, rectangular cartesian, real, #Components=100000000\n"
    ));
    assert!(e.contains("#Components=N"), "{e}");
    let e = err(&format!(
        "{HEAD}1) c, field, rectangular cartesian, real, #Components=1\n 1. #Values=99999 (value(99999))\n"
    ));
    assert!(e.contains("number of versions"), "{e}");
    let e = err(
        "EX Version: 3\nRegion: /\n!#mesh mesh3d, dimension=3, face mesh=mesh2d, nodeset=nodes\nDefine element template: e\nShape. Dimension=3, line*line*line\n#Scale factor sets=1\n s, #Scale factors=1000000000\n",
    );
    assert!(e.contains("too many"), "{e}");
    let e = err(
        "EX Version: 3\nRegion: /\n!#mesh mesh3d, dimension=3, face mesh=mesh2d, nodeset=nodes\nDefine element template: e\nShape. Dimension=3, line*line*line\n#Scale factor sets=0\n#Nodes=999999999\n",
    );
    assert!(e.contains("too many"), "{e}");
}

#[test]
fn identifier_overflow_and_wide_ranges_are_errors() {
    let node = format!(
        "{HEAD}1) c, field, rectangular cartesian, real, #Components=1\n 1. #Values=1 (value)\nNode template: n\nNode: 1\n 0\n"
    );
    let e = err(&format!("{node}Node: 99999999999\n"));
    assert!(e.contains("out of range"), "{e}");
    let t = Instant::now();
    let e = err(&format!(
        "{node}Group name: g\n!#nodeset nodes\nNode group:\n1..2147483647\n"
    ));
    assert!(e.contains("node 2, which is not defined"), "{e}");
    assert!(t.elapsed().as_secs_f64() < 1.0);
    let e = err(&format!(
        "{node}Group name: g\n!#nodeset nodes\nNode group:\n5..1\n"
    ));
    assert!(e.contains("decreasing range"), "{e}");
}

#[test]
fn empty_and_binary_input() {
    let r = ex::read_bytes("empty.exf", b"").unwrap();
    assert_eq!(r.mesh.node_count(), 0);
    assert!(ex::read_bytes("bin.exf", &[0u8, 255, 254, 10, 13, 0, 1]).is_err());
    assert!(ex::read_bytes("bom.exf", "\u{feff}EX Version: 3\n".as_bytes()).is_err());
    // a NUL byte in a region path is just text: read, written back, read again
    let r = ex::read_bytes("nul.exf", b"Region: /a\0b\n").unwrap();
    let text = ex::region_to_string(&r).unwrap();
    assert_eq!(ex::read_str("nul2.exf", &text).unwrap().path, r.path);
}

/// Every 53rd truncation and a spread of byte substitutions of real files.
#[test]
fn truncations_and_byte_flips_never_panic() {
    let dir = std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut files = vec![];
    for name in [
        "legacy_hermite_versions.exnode",
        "legacy_hermite_versions.exelem",
        "legacy_hermite_versions.zinc.exf",
        "ex2_hermite_lagrange_group.exf",
    ] {
        files.push(std::fs::read(dir.join(name)).unwrap());
    }
    let t = Instant::now();
    let mut seed = 0x9e3779b97f4a7c15u64;
    let mut cases = 0usize;
    for bytes in &files {
        for cut in (0..bytes.len()).step_by(53) {
            let _ = ex::read_bytes("cut.exf", &bytes[..cut]);
            cases += 1;
        }
        for _ in 0..300 {
            seed = seed
                .wrapping_mul(6364136223846793005)
                .wrapping_add(1442695040888963407);
            let mut b = bytes.clone();
            let at = (seed >> 17) as usize % b.len();
            let repl = b"0123456789.+-*()=:,# \nezNV"[(seed >> 50) as usize % 26];
            b[at] = repl;
            let _ = ex::read_bytes("flip.exf", &b);
            cases += 1;
        }
    }
    assert!(cases > 1000);
    assert!(
        t.elapsed().as_secs_f64() < 30.0,
        "{cases} damaged inputs took {:?}",
        t.elapsed()
    );
}
