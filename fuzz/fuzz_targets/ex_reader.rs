//! The EX reader on arbitrary bytes: it must return Ok or Err, never panic, and
//! whatever it accepts must write back out and read again.
#![no_main]

use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    // a leading byte chooses the default nodeset (.exdata files read data points)
    let (datapoints, bytes) = match data.split_first() {
        Some((b, rest)) => (b & 1 == 1, rest),
        None => (false, data),
    };
    let mut reader = pennate_io::ex::ExReader::new();
    if reader.read_bytes("fuzz.exf", bytes, datapoints).is_err() {
        return;
    }
    let Ok(region) = reader.finish() else { return };
    // accepted input must be writable (or refused with an error) and re-readable
    if let Ok(text) = pennate_io::ex::region_to_string(&region) {
        let again = pennate_io::ex::read_str("fuzz-rewrite.exf", &text);
        assert!(again.is_ok(), "rewrite of accepted input fails: {:?}\n{text}", again.err());
    }
});
