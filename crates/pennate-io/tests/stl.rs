//! STL triangle surfaces: ASCII and binary round trips, the binary layout read
//! from bytes built here (not by the writer), and every malformed file refused
//! with the file and the line or triangle named.

use pennate_io::stl::{StlEncoding, Triangle, read_stl, write_stl};

fn triangles() -> Vec<Triangle> {
    vec![
        [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]],
        [[10.0, 0.0, 0.0], [10.0, 10.0, 0.0], [0.0, 10.0, 0.0]],
        [[0.1, -2.5, 3.25], [1e-3, 7.0, 1e5], [-4.0, 0.3, 2.0 / 3.0]],
    ]
}

#[test]
fn ascii_round_trip_is_exact_and_binary_is_float32() {
    let d = tempfile::tempdir().unwrap();
    let (a, b) = (d.path().join("a.stl"), d.path().join("b.stl"));
    write_stl(&a, "apo", &triangles(), StlEncoding::Ascii).unwrap();
    assert_eq!(read_stl(&a).unwrap(), triangles());
    let text = std::fs::read_to_string(&a).unwrap();
    assert!(
        text.starts_with(
            "solid apo\n  facet normal 0e0 0e0 1e0\n    outer loop\n      vertex 0.0 0.0 0.0\n"
        ),
        "{text}"
    );
    assert!(text.ends_with("endsolid apo\n"));
    write_stl(&b, "solid-looking name", &triangles(), StlEncoding::Binary).unwrap();
    let bytes = std::fs::read(&b).unwrap();
    assert_eq!(bytes.len(), 84 + 50 * 3);
    assert!(
        !bytes.starts_with(b"solid"),
        "a binary header must not read as text"
    );
    let back = read_stl(&b).unwrap();
    for (t, u) in back.iter().zip(triangles()) {
        for v in 0..3 {
            for c in 0..3 {
                assert_eq!(t[v][c], u[v][c] as f32 as f64);
            }
        }
    }
}

/// A binary STL built byte by byte (the layout of the format's definition),
/// with a header that begins with "solid" as some exporters write it.
fn binary(header: &[u8], count: u32, tris: &[[[f32; 3]; 3]]) -> Vec<u8> {
    let mut b = vec![b' '; 80];
    b[..header.len()].copy_from_slice(header);
    b.extend_from_slice(&count.to_le_bytes());
    for t in tris {
        for _ in 0..3 {
            b.extend_from_slice(&0f32.to_le_bytes()); // normal: unused
        }
        for c in t.iter().flatten() {
            b.extend_from_slice(&c.to_le_bytes());
        }
        b.extend_from_slice(&[7, 7]);
    }
    b
}

#[test]
fn binary_read_from_its_layout_even_with_a_solid_header() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("s.stl");
    let t = [[1.5f32, 2.0, -3.0], [4.0, 5.0, 6.0], [7.0, 8.0, 9.25]];
    std::fs::write(&p, binary(b"solid exported by a scanner tool", 1, &[t])).unwrap();
    let r = read_stl(&p).unwrap();
    assert_eq!(r.len(), 1);
    for v in 0..3 {
        for c in 0..3 {
            assert_eq!(r[0][v][c], t[v][c] as f64);
        }
    }
}

fn err_of(name: &str, bytes: &[u8]) -> String {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join(name);
    std::fs::write(&p, bytes).unwrap();
    let e = read_stl(&p).expect_err("must be refused").to_string();
    assert!(e.contains(name), "names the file: {e}");
    e
}

#[test]
fn malformed_files_are_refused_with_file_and_place() {
    let t = [[0f32, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];
    // binary: truncated (the count promises 2)
    let mut b = binary(b"x", 2, &[t, t]);
    b.truncate(b.len() - 10);
    let e = err_of("trunc.stl", &b);
    assert!(
        e.contains("states 2 triangles") && e.contains("truncated"),
        "{e}"
    );
    // binary: a NaN coordinate in the second triangle
    let mut bad = t;
    bad[2][1] = f32::NAN;
    let e = err_of("nan.stl", &binary(b"x", 2, &[t, bad]));
    assert!(e.contains("triangle 2") && e.contains("vertex 3"), "{e}");
    // binary without triangles
    let e = err_of("empty.stl", &binary(b"x", 0, &[]));
    assert!(e.contains("no triangle"), "{e}");
    // too short for anything
    let e = err_of("short.stl", b"abc");
    assert!(e.contains("not an STL file"), "{e}");

    let facet = |v: &str| {
        format!("solid s\nfacet normal 0 0 1\nouter loop\n{v}endloop\nendfacet\nendsolid s\n")
    };
    let three = "vertex 0 0 0\nvertex 1 0 0\nvertex 0 1 0\n";
    let e = err_of(
        "word.stl",
        facet("vertex 0 0 0\nvertex 1 zero 0\nvertex 0 1 0\n").as_bytes(),
    );
    assert!(e.contains(":5:") && e.contains("'zero'"), "{e}");
    let e = err_of(
        "two.stl",
        facet("vertex 0 0 0\nvertex 1 0\nvertex 0 1 0\n").as_bytes(),
    );
    assert!(e.contains(":5:") && e.contains("three numbers"), "{e}");
    let e = err_of(
        "inf.stl",
        facet("vertex 0 0 0\nvertex 1 0 0\nvertex 0 inf 0\n").as_bytes(),
    );
    assert!(e.contains(":6:") && e.contains("not finite"), "{e}");
    let e = err_of(
        "quad.stl",
        facet(&format!("{three}vertex 1 1 0\n")).as_bytes(),
    );
    assert!(e.contains(":7:") && e.contains("fourth vertex"), "{e}");
    let e = err_of("pair.stl", facet("vertex 0 0 0\nvertex 1 0 0\n").as_bytes());
    assert!(e.contains(":6:") && e.contains("after 2 vertices"), "{e}");
    let e = err_of(
        "cut.stl",
        format!("solid s\nfacet normal 0 0 1\nouter loop\n{three}").as_bytes(),
    );
    assert!(e.contains(":6:") && e.contains("truncated"), "{e}");
    let e = err_of("none.stl", b"solid s\nendsolid s\n");
    assert!(e.contains("no triangle"), "{e}");
    let e = err_of(
        "order.stl",
        b"solid s\nouter loop\nvertex 0 0 0\nendsolid s\n",
    );
    assert!(e.contains(":2:") && e.contains("'facet normal"), "{e}");
    // ASCII-looking but binary garbage after "solid"
    let mut g = b"solid x\n".to_vec();
    g.extend_from_slice(&[0xff, 0xfe, 0x00, 0x41]);
    let e = err_of("garbage.stl", &g);
    assert!(e.contains("not text"), "{e}");
}

#[test]
fn writer_refuses_non_finite_coordinates_and_writes_nothing() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("w.stl");
    let mut t = triangles();
    t[1][0][2] = f64::NAN;
    let e = write_stl(&p, "x", &t, StlEncoding::Ascii)
        .unwrap_err()
        .to_string();
    assert!(e.contains("triangle 2"), "{e}");
    assert!(!p.exists());
}
