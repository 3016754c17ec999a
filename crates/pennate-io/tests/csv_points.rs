//! CSV point clouds: header, weights, exact round trip, errors with line numbers.

use pennate_io::csv_points::{
    CsvPoints, csv_points_to_string, parse_csv_points, read_csv_points, write_csv_points,
};

#[test]
fn reads_points_with_and_without_weights() {
    let p = parse_csv_points("a.csv", "x,y,z\n1,2,3\n\n# comment\n-4.5, 5e-3 ,6\n").unwrap();
    assert_eq!(p.points, vec![[1.0, 2.0, 3.0], [-4.5, 0.005, 6.0]]);
    assert_eq!(p.weights, None);
    let p = parse_csv_points(
        "b.csv",
        "\u{feff}X, Y, Z, Weight\r\n0,0,0,0.5\r\n1,1,1,2\r\n",
    )
    .unwrap();
    assert_eq!(p.weights, Some(vec![0.5, 2.0]));
    let s = p.to_point_set();
    assert_eq!(s.ids, vec![1, 2]);
    assert_eq!(s.field("weight").unwrap().values, vec![0.5, 2.0]);
    assert_eq!(s.coordinates().unwrap()[1], [1.0, 1.0, 1.0]);
}

#[test]
fn write_read_is_exact() {
    let p = CsvPoints {
        points: vec![
            [0.1, 1.0 / 3.0, -2e-300],
            [12345.678, f64::MIN_POSITIVE, 7.0],
        ],
        weights: Some(vec![1.0, 0.25]),
    };
    let dir = tempfile::tempdir().unwrap();
    let path = dir.path().join("p.csv");
    write_csv_points(&path, &p).unwrap();
    assert_eq!(read_csv_points(&path).unwrap(), p);
    let text = csv_points_to_string(&CsvPoints {
        points: vec![[1.0, 2.0, 3.0]],
        weights: None,
    })
    .unwrap();
    assert_eq!(text, "x,y,z\n1,2,3\n");
}

fn err(text: &str) -> String {
    parse_csv_points("pts.csv", text).unwrap_err().to_string()
}

#[test]
fn errors_name_file_line_and_column() {
    assert_eq!(
        err("x,y,z\n1,2,3\n1,2\n"),
        "pts.csv:3: 2 columns, expected 3 (x,y,z)"
    );
    assert_eq!(
        err("x,y,z\n1,2,3\n1,2,3,4\n"),
        "pts.csv:3: 4 columns, expected 3 (x,y,z)"
    );
    assert_eq!(
        err("x,y,z\n\n1,abc,3\n"),
        "pts.csv:3: column 2 (y): `abc` is not a number"
    );
    assert_eq!(
        err("x,y,z\n1,2,NaN\n"),
        "pts.csv:2: column 3 (z): `NaN` — NaN and infinite values are not allowed"
    );
    assert!(err("x,y,z,weight\n1,2,3,inf\n").starts_with("pts.csv:2: column 4 (weight)"));
    assert!(err("x,y,z,weight\n1,2,3,-1\n").contains("negative"));
    assert!(err("1,2,3\n").starts_with("pts.csv:1: expected the header"));
    assert!(err("1,2,3\n").contains("add `x,y,z`"));
    assert!(err("a,b\n").starts_with("pts.csv:1: expected the header"));
    assert!(err("").contains("empty file"));
}

#[test]
fn missing_file_is_an_io_error_naming_it() {
    let e = read_csv_points(std::path::Path::new("/nonexistent/pts.csv")).unwrap_err();
    assert!(e.to_string().starts_with("/nonexistent/pts.csv: "), "{e}");
}
