//! EX data points: the exact text written, and a round trip through the reader.

use pennate_io::exdata::{DataPoints, PointField, read_datapoints, write_datapoints};

fn sample() -> DataPoints {
    DataPoints {
        region: "/".into(),
        coordinates: vec![[1.0, 2.0, 3.0], [-4.5, 0.125, 1e-7]],
        fields: vec![
            PointField {
                name: "fibre".into(),
                components: 3,
                values: vec![1.0, 0.0, 0.0, 0.0, 0.6, 0.8],
            },
            PointField {
                name: "fa".into(),
                components: 1,
                values: vec![0.41, 0.5],
            },
        ],
        comments: vec!["frame: scanner mm".into()],
    }
}

#[test]
fn writes_ex_version_3_datapoints() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("f.exdata");
    write_datapoints(&p, &sample()).unwrap();
    let t = std::fs::read_to_string(&p).unwrap();
    let head: Vec<&str> = t.lines().take(16).collect();
    assert_eq!(
        head,
        vec![
            "EX Version: 3",
            "! frame: scanner mm",
            "Region: /",
            "!#nodeset datapoints",
            "Define node template: datapoints1",
            "Shape. Dimension=0",
            "#Fields=3",
            "1) coordinates, coordinate, rectangular cartesian, real, #Components=3",
            " x. #Values=1 (value)",
            " y. #Values=1 (value)",
            " z. #Values=1 (value)",
            "2) fibre, field, rectangular cartesian, real, #Components=3",
            " x. #Values=1 (value)",
            " y. #Values=1 (value)",
            " z. #Values=1 (value)",
            "3) fa, field, rectangular cartesian, real, #Components=1",
        ]
    );
    assert!(t.contains("Node: 2\n -4.500000000000000e0\n"));
}

#[test]
fn round_trip_and_rejections() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("f.exdata");
    let s = sample();
    write_datapoints(&p, &s).unwrap();
    let r = read_datapoints(&p).unwrap();
    assert_eq!(r.coordinates, s.coordinates);
    assert_eq!(r.fields, s.fields);
    let mut bad = sample();
    bad.fields[1].values[0] = f64::NAN;
    let e = write_datapoints(&d.path().join("bad.exdata"), &bad)
        .unwrap_err()
        .to_string();
    assert!(e.contains("NaN"), "{e}");
    assert!(!d.path().join("bad.exdata").exists());
    std::fs::write(&p, "EX Version: 3\nRegion: /\n!#nodeset datapoints\n#Fields=1\n1) coordinates, coordinate, rectangular cartesian, real, #Components=3\n x. #Values=2 (value,d/ds1)\n y. #Values=1 (value)\n z. #Values=1 (value)\n").unwrap();
    let e = read_datapoints(&p).unwrap_err().to_string();
    assert!(e.contains(":6") && e.contains("value-only"), "{e}");
}
