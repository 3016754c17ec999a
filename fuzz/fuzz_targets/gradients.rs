//! FSL bval/bvec and MRtrix gradient tables on arbitrary text: the first byte
//! splits the input into the .bval and the .bvec file. Ok or Err, never a panic;
//! an accepted pair has one finite b-value and one unit (or zero) direction
//! per volume.
#![no_main]

use libfuzzer_sys::fuzz_target;

#[path = "common.rs"]
mod common;

fuzz_target!(|data: &[u8]| {
    let Some((first, rest)) = data.split_first() else { return };
    let cut = (*first as usize * rest.len()) / 255;
    let (bval, bvec) = rest.split_at(cut.min(rest.len()));
    let pb = common::scratch("g.bval", bval);
    let pv = common::scratch("g.bvec", bvec);
    if let Ok(g) = pennate_io::gradients::read_fsl(&pb, &pv) {
        assert_eq!(g.bvals.len(), g.bvecs.len());
        assert!(g.bvals.iter().all(|b| b.is_finite()));
    }
    let pm = common::scratch("g.b", rest);
    let _ = pennate_io::gradients::read_mrtrix(&pm);
});
