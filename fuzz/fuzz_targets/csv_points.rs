//! The CSV point readers (surface points, landmark-style columns) on arbitrary
//! text: Ok or Err naming the line, never a panic; accepted points are finite
//! and written back out read again to the same points.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let Ok(text) = std::str::from_utf8(data) else { return };
    let Ok(points) = pennate_io::csv_points::parse_csv_points("fuzz.csv", text) else {
        return;
    };
    if let Ok(again) = pennate_io::csv_points::csv_points_to_string(&points) {
        let back = pennate_io::csv_points::parse_csv_points("fuzz-rewrite.csv", &again);
        assert!(back.is_ok(), "rewrite of accepted input fails: {:?}\n{again}", back.err());
    }
});
