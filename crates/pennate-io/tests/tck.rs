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
