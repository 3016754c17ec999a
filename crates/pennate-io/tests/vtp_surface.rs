//! VTK XML PolyData surfaces: triangles of Polys and Strips (strip orientation
//! as VTK keeps it), several pieces, the choice of reader by extension, and
//! every malformed file refused with the file, the line and the element named.
//! The files are written here as text, not by a pennate writer.

use pennate_io::stl::{StlEncoding, read_stl, write_stl};
use pennate_io::vtp_surface::{read_triangle_surface, read_vtp_triangles};

/// A VTKFile around the given pieces.
fn vtk(pieces: &str) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"LittleEndian\">\n<PolyData>\n{pieces}</PolyData>\n</VTKFile>\n"
    )
}

/// A piece with the given points, and Polys / Strips as (connectivity, offsets).
fn piece(
    points: &str,
    n: usize,
    polys: Option<(&str, &str, usize)>,
    strips: Option<(&str, &str, usize)>,
) -> String {
    let section = |tag: &str, c: Option<(&str, &str, usize)>| match c {
        None => String::new(),
        Some((conn, off, _)) => format!(
            "<{tag}>\n<DataArray type=\"Int64\" Name=\"connectivity\" format=\"ascii\">{conn}</DataArray>\n<DataArray type=\"Int64\" Name=\"offsets\" format=\"ascii\">{off}</DataArray>\n</{tag}>\n"
        ),
    };
    format!(
        "<Piece NumberOfPoints=\"{n}\" NumberOfPolys=\"{}\" NumberOfStrips=\"{}\">\n<Points>\n<DataArray type=\"Float64\" NumberOfComponents=\"3\" format=\"ascii\">{points}</DataArray>\n</Points>\n{}{}</Piece>\n",
        polys.map_or(0, |p| p.2),
        strips.map_or(0, |p| p.2),
        section("Polys", polys),
        section("Strips", strips),
    )
}

const SQUARE: &str = "0 0 0  10 0 0  10 10 0  0 10 0";

fn normal(t: &[[f64; 3]; 3]) -> [f64; 3] {
    let (a, b) = (
        [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]],
        [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]],
    );
    [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ]
}

#[test]
fn polys_strips_and_pieces_give_their_triangles() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("square.vtp");
    std::fs::write(
        &p,
        vtk(&piece(SQUARE, 4, Some(("0 1 2  0 2 3", "3 6", 2)), None)),
    )
    .unwrap();
    let t = read_vtp_triangles(&p).unwrap();
    assert_eq!(
        t,
        vec![
            [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0]],
            [[0.0, 0.0, 0.0], [10.0, 10.0, 0.0], [0.0, 10.0, 0.0]],
        ]
    );

    // a strip 0-1-3-2 over the same square: (0,1,3), then (1,3,2) with its
    // first two points swapped to (3,1,2) — both facing +z, as VTK keeps a
    // strip's orientation
    let strip = piece(SQUARE, 4, None, Some(("0 1 3 2", "4", 1)));
    std::fs::write(&p, vtk(&strip)).unwrap();
    let t = read_vtp_triangles(&p).unwrap();
    assert_eq!(t.len(), 2);
    assert_eq!(t[0], [[0.0, 0.0, 0.0], [10.0, 0.0, 0.0], [0.0, 10.0, 0.0]]);
    assert_eq!(
        t[1],
        [[0.0, 10.0, 0.0], [10.0, 0.0, 0.0], [10.0, 10.0, 0.0]]
    );
    for tri in &t {
        assert!(normal(tri)[2] > 0.0, "{tri:?} faces +z");
    }

    // two pieces (indices are per piece) and polys beside strips in one piece
    let lifted = "0 0 5  10 0 5  10 10 5  0 10 5";
    let both = piece(lifted, 4, Some(("0 1 2", "3", 1)), Some(("0 2 3", "3", 1)));
    std::fs::write(
        &p,
        vtk(&format!(
            "{}{both}",
            piece(SQUARE, 4, Some(("0 1 2", "3", 1)), None)
        )),
    )
    .unwrap();
    let t = read_vtp_triangles(&p).unwrap();
    assert_eq!(t.len(), 3);
    assert_eq!(t[1], [[0.0, 0.0, 5.0], [10.0, 0.0, 5.0], [10.0, 10.0, 5.0]]);
    assert_eq!(t[2], [[0.0, 0.0, 5.0], [10.0, 10.0, 5.0], [0.0, 10.0, 5.0]]);
}

#[test]
fn the_reader_is_chosen_by_the_extension() {
    let d = tempfile::tempdir().unwrap();
    let vtp = d.path().join("a.VTP");
    std::fs::write(&vtp, vtk(&piece(SQUARE, 4, Some(("0 1 2", "3", 1)), None))).unwrap();
    assert_eq!(read_triangle_surface(&vtp).unwrap().len(), 1);
    let stl = d.path().join("a.stl");
    let tri = vec![[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]]];
    write_stl(&stl, "a", &tri, StlEncoding::Ascii).unwrap();
    assert_eq!(
        read_triangle_surface(&stl).unwrap(),
        read_stl(&stl).unwrap()
    );
    let other = d.path().join("a.ply");
    std::fs::write(&other, "ply\n").unwrap();
    let e = read_triangle_surface(&other).unwrap_err().to_string();
    assert!(
        e.contains("a.ply") && e.contains(".stl") && e.contains(".vtp"),
        "{e}"
    );
}

#[test]
fn malformed_files_are_refused_naming_the_file_line_and_element() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("bad.vtp");
    let refuse = |text: &str, expect: &[&str]| {
        std::fs::write(&p, text).unwrap();
        let e = read_vtp_triangles(&p).unwrap_err().to_string();
        assert!(e.contains("bad.vtp"), "{e}");
        for x in expect {
            assert!(e.contains(x), "'{x}' missing from: {e}");
        }
    };
    let good_polys = Some(("0 1 2", "3", 1));
    // not XML, not PolyData
    refuse(
        "<VTKFile type=\"PolyData\"><PolyData>",
        &["not well-formed XML"],
    );
    refuse(
        "<VTKFile type=\"UnstructuredGrid\"></VTKFile>",
        &["bad.vtp:1:", "not a VTK PolyData file"],
    );
    refuse("<VTKFile type=\"PolyData\"></VTKFile>", &["no <PolyData>"]);
    // no triangles: no piece, or only an empty piece
    refuse(&vtk(""), &["no triangle"]);
    refuse(&vtk(&piece(SQUARE, 4, None, None)), &["no triangle"]);
    // points: count, components, values, non-finite, text in a binary array
    refuse(
        &vtk(&piece(SQUARE, 5, good_polys, None)),
        &["bad.vtp:6:", "<DataArray>", "holds 12 values; expected 15"],
    );
    refuse(
        &vtk(&piece("0 0 0 1 0 x 0 1 0", 3, good_polys, None)),
        &["<DataArray>", "value 5 ('x') is not a number"],
    );
    refuse(
        &vtk(&piece("0 0 0 1 0 nan 0 1 0", 3, good_polys, None)),
        &["point 1 has a coordinate that is not finite"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, good_polys, None)
            .replace("NumberOfComponents=\"3\"", "NumberOfComponents=\"2\"")),
        &["NumberOfComponents=\"2\"; expected 3"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, good_polys, None)
            .replace("format=\"ascii\">0 0 0", "format=\"binary\">0 0 0")),
        &["<DataArray>", "base64 data shorter than its byte count"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, good_polys, None)
            .replace("NumberOfPoints=\"4\"", "NumberOfPoints=\"four\"")),
        &["<Piece>", "NumberOfPoints=\"four\" is not a whole number"],
    );
    // cells: quads, bad offsets, out-of-range index, missing arrays, short strips
    refuse(
        &vtk(&piece(SQUARE, 4, Some(("0 1 2 3", "4", 1)), None)),
        &["<Polys>", "polygon 0 has 4 points", "Triangulate"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, Some(("0 1 2 0 2 3", "4 3", 2)), None)),
        &["<DataArray>", "offset of cell 1 is 3"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, Some(("0 1 2 0 2 3", "3", 1)), None)),
        &["the last offset is 3 but the connectivity holds 6 indices"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, Some(("0 1 2 0 2 3", "3 6", 1)), None)),
        &["holds 2 values; expected 1"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, Some(("0 1 4", "3", 1)), None)),
        &["index 2 refers to point 4 of a piece of 4 points"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, Some(("0 -1 2", "3", 1)), None)),
        &["value 1 ('-1') is not a point index"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, good_polys, None).replace("Name=\"offsets\"", "Name=\"offset\"")),
        &["<Polys>", "has no <DataArray Name=\"offsets\">"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, None, Some(("0 1", "2", 1)))),
        &["<Strips>", "strip 0 has 2 points"],
    );
    refuse(
        &vtk(&piece(SQUARE, 4, good_polys, None)
            .replace("<Polys>", "<Polis>")
            .replace("</Polys>", "</Polis>")),
        &[
            "<Piece>",
            "NumberOfPolys=\"1\" but the piece has no <Polys>",
        ],
    );
}

/// One run of VTK binary data: the byte count (UInt32 or UInt64) then the
/// values, in the given byte order (as vtkXMLWriter writes it).
fn run(values: &[u8], header_u64: bool, little: bool) -> Vec<u8> {
    let n = values.len() as u64;
    let mut out = match (header_u64, little) {
        (true, true) => n.to_le_bytes().to_vec(),
        (true, false) => n.to_be_bytes().to_vec(),
        (false, true) => (n as u32).to_le_bytes().to_vec(),
        (false, false) => (n as u32).to_be_bytes().to_vec(),
    };
    out.extend_from_slice(values);
    out
}

fn b64(b: &[u8]) -> String {
    use base64::Engine as _;
    base64::engine::general_purpose::STANDARD.encode(b)
}

/// The square of SQUARE as Float32 points and Int32 cells, in the byte order.
fn square_arrays(little: bool) -> (Vec<u8>, Vec<u8>, Vec<u8>) {
    let f: Vec<u8> = [0.0f32, 0., 0., 10., 0., 0., 10., 10., 0., 0., 10., 0.]
        .iter()
        .flat_map(|x| {
            if little {
                x.to_le_bytes()
            } else {
                x.to_be_bytes()
            }
        })
        .collect();
    let i = |v: &[i32]| -> Vec<u8> {
        v.iter()
            .flat_map(|x| {
                if little {
                    x.to_le_bytes()
                } else {
                    x.to_be_bytes()
                }
            })
            .collect()
    };
    (f, i(&[0, 1, 2, 0, 2, 3]), i(&[3, 6]))
}

/// Inline base64 (`format="binary"`) and appended data (base64 and raw), with
/// UInt32 and UInt64 headers, in both byte orders: the same two triangles as
/// the ASCII square; compressed data and bad offsets are refused by name.
#[test]
fn binary_and_appended_arrays_give_the_ascii_triangles() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("square.vtp");
    std::fs::write(
        &p,
        vtk(&piece(SQUARE, 4, Some(("0 1 2  0 2 3", "3 6", 2)), None)),
    )
    .unwrap();
    let expect = read_vtp_triangles(&p).unwrap();
    let head = |little: bool, u64h: bool| {
        format!(
            "<?xml version=\"1.0\"?>\n<VTKFile type=\"PolyData\" version=\"1.0\" byte_order=\"{}\" header_type=\"{}\">\n<PolyData>\n<Piece NumberOfPoints=\"4\" NumberOfPolys=\"2\">\n",
            if little { "LittleEndian" } else { "BigEndian" },
            if u64h { "UInt64" } else { "UInt32" }
        )
    };
    let arrays = |fmt: &str, offs: [usize; 3]| {
        let a = |ty: &str, extra: &str, k: usize| {
            format!(
                "<DataArray type=\"{ty}\"{extra} format=\"{fmt}\" offset=\"{}\"/>\n",
                offs[k]
            )
        };
        format!(
            "<Points>\n{}</Points>\n<Polys>\n{}{}</Polys>\n</Piece>\n</PolyData>\n",
            a("Float32", " NumberOfComponents=\"3\"", 0),
            a("Int32", " Name=\"connectivity\"", 1),
            a("Int32", " Name=\"offsets\"", 2)
        )
    };
    for little in [true, false] {
        for u64h in [true, false] {
            let (pts, conn, offs) = square_arrays(little);
            let runs = [
                run(&pts, u64h, little),
                run(&conn, u64h, little),
                run(&offs, u64h, little),
            ];
            // inline base64
            let inline = |ty: &str, extra: &str, r: &[u8]| {
                format!(
                    "<DataArray type=\"{ty}\"{extra} format=\"binary\">\n  {}\n</DataArray>\n",
                    b64(r)
                )
            };
            let text = format!(
                "{}<Points>\n{}</Points>\n<Polys>\n{}{}</Polys>\n</Piece>\n</PolyData>\n</VTKFile>\n",
                head(little, u64h),
                inline("Float32", " NumberOfComponents=\"3\"", &runs[0]),
                inline("Int32", " Name=\"connectivity\"", &runs[1]),
                inline("Int32", " Name=\"offsets\"", &runs[2])
            );
            std::fs::write(&p, text).unwrap();
            assert_eq!(
                read_vtp_triangles(&p).unwrap(),
                expect,
                "binary {little} {u64h}"
            );
            // appended base64: each run encoded on its own, offsets in characters
            let enc: Vec<String> = runs.iter().map(|r| b64(r)).collect();
            let o = [0, enc[0].len(), enc[0].len() + enc[1].len()];
            let text = format!(
                "{}{}<AppendedData encoding=\"base64\">\n   _{}\n</AppendedData>\n</VTKFile>\n",
                head(little, u64h),
                arrays("appended", o),
                enc.concat()
            );
            std::fs::write(&p, text).unwrap();
            assert_eq!(
                read_vtp_triangles(&p).unwrap(),
                expect,
                "base64 {little} {u64h}"
            );
            // appended raw: offsets in bytes
            let o = [0, runs[0].len(), runs[0].len() + runs[1].len()];
            let mut bytes = format!(
                "{}{}<AppendedData encoding=\"raw\">\n   _",
                head(little, u64h),
                arrays("appended", o)
            )
            .into_bytes();
            bytes.extend(runs.concat());
            bytes.extend_from_slice(b"\n</AppendedData>\n</VTKFile>\n");
            std::fs::write(&p, &bytes).unwrap();
            assert_eq!(
                read_vtp_triangles(&p).unwrap(),
                expect,
                "raw {little} {u64h}"
            );
        }
    }
    // refused: compressed data, an offset past the block, no <AppendedData>
    let (pts, conn, offs) = square_arrays(true);
    let runs = [
        run(&pts, true, true),
        run(&conn, true, true),
        run(&offs, true, true),
    ];
    let enc: Vec<String> = runs.iter().map(|r| b64(r)).collect();
    let good = format!(
        "{}{}<AppendedData encoding=\"base64\">\n_{}\n</AppendedData>\n</VTKFile>\n",
        head(true, true),
        arrays("appended", [0, enc[0].len(), enc[0].len() + enc[1].len()]),
        enc.concat()
    );
    let refuse = |text: String, words: &[&str]| {
        std::fs::write(&p, text).unwrap();
        let e = read_vtp_triangles(&p).unwrap_err().to_string();
        for w in words {
            assert!(
                e.contains(w) && e.contains("square.vtp"),
                "'{w}' missing from: {e}"
            );
        }
    };
    refuse(
        good.replace(
            "header_type=\"UInt64\"",
            "header_type=\"UInt64\" compressor=\"vtkZLibDataCompressor\"",
        ),
        &[
            "square.vtp:6:",
            "compressed binary data is not read",
            "Compressor Type None",
        ],
    );
    refuse(
        good.replace("offset=\"0\"", "offset=\"9999\""),
        &["offset past the appended data"],
    );
    let cut = good.find("<AppendedData").unwrap();
    refuse(
        format!("{}</VTKFile>\n", &good[..cut]),
        &["has no <AppendedData>"],
    );
    refuse(
        good.replace("encoding=\"base64\"", "encoding=\"hex\""),
        &["encoding=\"hex\" is not read"],
    );
    refuse(
        good.replace("<AppendedData encoding=\"base64\">", "<AppendedData>"),
        &["has no encoding attribute"],
    );
    // a UInt64 header whose 12 characters decode to 7 bytes (padding), and
    // a byte count of u64::MAX: refused, not a slice or an overflow panic
    let first = format!("_{}", enc[0]);
    refuse(
        good.replace(&first, "_AAAAAAAAAA=="),
        &["base64 data shorter than its header"],
    );
    refuse(
        good.replace(&first, "_//////////8="),
        &["base64 data shorter than its byte count 18446744073709551615"],
    );
}
