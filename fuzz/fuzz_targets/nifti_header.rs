//! The NIfTI-1/2 reader on arbitrary bytes (plain, or gzip when the first
//! byte is odd): Ok or Err, never a panic or an allocation abort, whatever the
//! header claims about dimensions, datatype, offset and scaling.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((first, bytes)) = data.split_first() else { return };
    let path = if first & 1 == 1 {
        use std::io::Write;
        let mut gz = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        gz.write_all(bytes).unwrap();
        common::scratch("v.nii.gz", &gz.finish().unwrap())
    } else {
        common::scratch("v.nii", bytes)
    };
    if let Ok(v) = pennate_io::nifti::read_volume(&path) {
        // what is accepted is consistent: one value per voxel and frame
        assert_eq!(v.data.len(), v.dims.iter().product::<usize>());
    }
});
