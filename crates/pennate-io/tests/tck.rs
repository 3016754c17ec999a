//! MRtrix .tck: header layout and a binary round trip.

use pennate_io::tck::{Tracks, read_tck, write_tck};

#[test]
fn tck_round_trip_and_header() {
    let d = tempfile::tempdir().unwrap();
    let p = d.path().join("t.tck");
    let t = Tracks {
        streamlines: vec![
            vec![[0.0, 1.0, 2.0], [0.5, 1.5, 2.5]],
            vec![[-1.0, -2.0, -3.25]],
        ],
        properties: vec![("step_size".into(), "0.5".into())],
    };
    write_tck(&p, &t).unwrap();
    let b = std::fs::read(&p).unwrap();
    let text = String::from_utf8_lossy(&b[..80]);
    assert!(
        text.starts_with("mrtrix tracks\nstep_size: 0.5\ncount: 2\ndatatype: Float32LE\nfile: . "),
        "{text}"
    );
    let r = read_tck(&p).unwrap();
    assert_eq!(r.streamlines, t.streamlines);
    assert_eq!(r.properties, t.properties);
    // data offset is 4-byte aligned and the file ends with an inf triplet
    assert_eq!(&b[b.len() - 4..], &f32::INFINITY.to_le_bytes());
    std::fs::write(&p, &b[..b.len() - 12]).unwrap();
    assert!(read_tck(&p).unwrap_err().to_string().contains("truncated"));
}

/// A `.tsf` is MRtrix's track scalar file: its header says so, its count is
/// the number of streamlines, and its Float32LE data are each streamline's
/// values ended by one NaN, the file by one infinity, from the offset the
/// header states (read here byte by byte, not by pennate's reader).
#[test]
fn track_scalars_are_written_as_mrtrix_tsf() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("length.tsf");
    let values = vec![vec![1.5, 2.5, 3.5], vec![], vec![-4.0]];
    let props = vec![("quantity".to_string(), "length_mm".to_string())];
    pennate_io::tck::write_tsf(&p, &values, &props).unwrap();
    let bytes = std::fs::read(&p).unwrap();
    let text = String::from_utf8_lossy(&bytes);
    assert!(text.starts_with("mrtrix track scalars\n"));
    assert!(text.contains("\nquantity: length_mm\n") && text.contains("\ncount: 3\n"));
    assert!(text.contains("\ndatatype: Float32LE\n"));
    let off: usize = text
        .lines()
        .find_map(|l| l.strip_prefix("file: . "))
        .unwrap()
        .trim()
        .parse()
        .unwrap();
    assert_eq!(off % 4, 0);
    let data: Vec<f32> = bytes[off..]
        .chunks_exact(4)
        .map(|c| f32::from_le_bytes([c[0], c[1], c[2], c[3]]))
        .collect();
    assert_eq!(data.len(), 3 + 1 + 1 + 1 + 1 + 1);
    assert_eq!(&data[..3], &[1.5, 2.5, 3.5]);
    assert!(data[3].is_nan() && data[4].is_nan());
    assert_eq!(data[5], -4.0);
    assert!(data[6].is_nan() && data[7] == f32::INFINITY);
    let bad = pennate_io::tck::write_tsf(&dir.path().join("bad.tsf"), &[vec![f64::NAN]], &[]);
    assert!(bad.unwrap_err().to_string().contains("bad.tsf"));
    assert!(!dir.path().join("bad.tsf").exists());
}
