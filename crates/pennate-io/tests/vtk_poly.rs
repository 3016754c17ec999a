//! VTP point clouds and polylines: structure of the XML.

use pennate_io::vtk_poly::{PointArray, PolyData, write_vtp};

#[test]
fn point_cloud_and_polylines() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("c.vtp");
    let pd = PolyData {
        points: vec![[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]],
        lines: vec![],
        point_data: vec![
            PointArray {
                name: "fibre".into(),
                components: 3,
                values: vec![1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0],
            },
            PointArray {
                name: "fa".into(),
                components: 1,
                values: vec![0.1, 0.2, 0.3],
            },
        ],
        comment: "frame: scanner mm".into(),
    };
    write_vtp(&p, &pd).unwrap();
    let t = std::fs::read_to_string(&p).unwrap();
    assert!(t.contains("<!-- frame: scanner mm -->"));
    assert!(t.contains("NumberOfPoints=\"3\" NumberOfVerts=\"3\" NumberOfLines=\"0\""));
    assert!(t.contains("<PointData Vectors=\"fibre\" Scalars=\"fa\">"));
    let l = PolyData {
        lines: vec![vec![0, 1, 2], vec![2, 0]],
        point_data: vec![],
        ..pd.clone()
    };
    write_vtp(&p, &l).unwrap();
    let t = std::fs::read_to_string(&p).unwrap();
    assert!(t.contains("NumberOfVerts=\"0\" NumberOfLines=\"2\""));
    assert!(t.contains("Name=\"offsets\" format=\"ascii\">\n3 5 \n"));
    let bad = PolyData {
        lines: vec![vec![0, 7]],
        ..pd
    };
    assert!(write_vtp(&d.path().join("bad.vtp"), &bad).is_err());
    assert!(!d.path().join("bad.vtp").exists());
}

/// Triangles written as 3-point polylines, the file's `Lines` then renamed
/// `Polys` (same byte length, so appended offsets stay right): what
/// `vtp_surface` reads back is what was written, bit for bit, in every encoding.
#[test]
fn every_encoding_reads_back_bit_for_bit_through_the_surface_reader() {
    use pennate_io::vtk_poly::{VtpEncoding, vtp_bytes, write_vtp_encoded};
    use pennate_io::vtp_surface::read_vtp_triangles;
    let d = tempfile::tempdir().unwrap();
    let points = vec![
        [0.1, -0.0, 1e-300],
        [std::f64::consts::PI, 2.5e12, -7.25],
        [1.0 / 3.0, f64::MAX, f64::MIN_POSITIVE],
        [12.0, 13.0, 14.0],
    ];
    let pd = PolyData {
        points: points.clone(),
        lines: vec![vec![0, 1, 2], vec![2, 3, 0]],
        point_data: vec![PointArray {
            name: "curvature_per_m".into(),
            components: 1,
            values: vec![0.5, 1.5, 2.5, 3.5],
        }],
        comment: "test".into(),
    };
    let ascii = std::fs::read({
        let p = d.path().join("a.vtp");
        write_vtp(&p, &pd).unwrap();
        p
    })
    .unwrap();
    assert_eq!(ascii, vtp_bytes(&d.path().join("a.vtp"), &pd).unwrap());
    for (enc, name) in [
        (VtpEncoding::Ascii, "ascii"),
        (VtpEncoding::Base64, "base64"),
        (VtpEncoding::Raw, "raw"),
    ] {
        let p = d.path().join(format!("{name}.vtp"));
        write_vtp_encoded(&p, &pd, enc).unwrap();
        let bytes = std::fs::read(&p).unwrap();
        if enc == VtpEncoding::Ascii {
            assert_eq!(bytes, ascii, "write_vtp is the ascii encoding");
        } else {
            let text = String::from_utf8_lossy(&bytes);
            assert!(text.contains(&format!("<AppendedData encoding=\"{name}\">\n_")));
            assert!(text.contains(
                "Name=\"Points\" NumberOfComponents=\"3\" format=\"appended\" offset=\""
            ));
        }
        let renamed = replace_bytes(
            &replace_bytes(&bytes, b"<Lines>", b"<Polys>"),
            b"</Lines>",
            b"</Polys>",
        );
        let renamed = replace_bytes(
            &replace_bytes(&renamed, b"NumberOfLines=\"2\"", b"NumberOfPolys=\"2\""),
            b"NumberOfPolys=\"0\">",
            b"NumberOfLines=\"0\">",
        );
        let q = d.path().join(format!("{name}-polys.vtp"));
        std::fs::write(&q, &renamed).unwrap();
        let t = read_vtp_triangles(&q).unwrap();
        let expect = [
            [points[0], points[1], points[2]],
            [points[2], points[3], points[0]],
        ];
        assert_eq!(t.len(), 2, "{name}");
        for (a, b) in t.iter().zip(&expect) {
            for (p, q) in a.iter().zip(b) {
                for (x, y) in p.iter().zip(q) {
                    assert_eq!(x.to_bits(), y.to_bits(), "{name}: {x} vs {y}");
                }
            }
        }
    }
}

fn replace_bytes(hay: &[u8], from: &[u8], to: &[u8]) -> Vec<u8> {
    assert_eq!(from.len(), to.len());
    let mut out = hay.to_vec();
    let k = hay
        .windows(from.len())
        .position(|w| w == from)
        .unwrap_or_else(|| panic!("{} not found", String::from_utf8_lossy(from)));
    out[k..k + from.len()].copy_from_slice(to);
    out
}
