//! The three TOML files a user writes (problem, calibration, subject), chosen
//! by the first byte, on arbitrary text: parsed and checked key by key as the
//! commands do before any work (the law, the weights, the noise, the options,
//! the input files). Ok or Err, never a panic.
#![no_main]

use std::path::Path;

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((first, bytes)) = data.split_first() else { return };
    let Ok(text) = std::str::from_utf8(bytes) else { return };
    match first % 3 {
        0 => {
            if let Ok(p) = pennate_project::ProblemFile::parse(text) {
                let _ = p.material.to_law();
                let _ = p.output.resolution();
                let _ = p.input_files(Path::new("fuzz.toml"));
            }
        }
        1 => {
            let path = common::scratch("calib.toml", bytes);
            if let Ok(c) = pennate_project::CalibrationFile::read(&path) {
                let _ = c.check_weights();
                let _ = c.noise();
                let _ = c.options();
                let _ = c.interval_options();
                let _ = c.input_files(&path);
            }
        }
        _ => {
            let path = common::scratch("subject.toml", bytes);
            let _ = pennate_project::SubjectFile::read(&path);
        }
    }
});
