//! `read_volume_stored`: the samples kept in the stored type give, sample by
//! sample, the `f64` that `read_volume` returns, to the bit — every stored type,
//! with and without `scl_slope`/`scl_inter`, plain and gzipped, either byte
//! order; the same refusals as `read_volume`.

use nalgebra::Matrix4;
use pennate_io::nifti::{
    Samples, StoredSamples, StoredType, StoredVolume, WriteOptions, read_volume,
    read_volume_stored, write_volume,
};

fn affine() -> Matrix4<f64> {
    Matrix4::new(
        2.0, 0.0, 0.0, -20.0, //
        0.0, 2.0, 0.0, 11.5, //
        0.0, 0.0, 2.5, 3.0, //
        0.0, 0.0, 0.0, 1.0,
    )
}

/// The variant `read_volume_stored` must keep for each stored type.
fn kept_as(t: StoredType, s: &StoredSamples) -> bool {
    matches!(
        (t, s),
        (StoredType::U8, StoredSamples::U8(_))
            | (StoredType::I16, StoredSamples::I16(_))
            | (StoredType::U16, StoredSamples::U16(_))
            | (StoredType::F32, StoredSamples::F32(_))
            | (StoredType::F64, StoredSamples::F64(_))
            | (StoredType::I32, StoredSamples::F64(_))
    )
}

fn assert_same_values(p: &std::path::Path, what: &str) -> StoredVolume {
    let v = read_volume(p).unwrap();
    let s = read_volume_stored(p).unwrap();
    assert_eq!(s.dims, v.dims, "{what}");
    assert_eq!(s.samples.len(), v.data.len(), "{what}");
    assert_eq!(s.affine, v.affine, "{what}");
    assert_eq!(s.voxel_size, v.voxel_size, "{what}");
    assert_eq!(s.header, v.header, "{what}");
    assert!(
        kept_as(v.header.stored_type, &s.samples),
        "{what}: {:?}",
        v.header.stored_type
    );
    for (i, &x) in v.data.iter().enumerate() {
        assert_eq!(s.value(i).to_bits(), x.to_bits(), "{what}: sample {i}");
    }
    s
}

#[test]
fn stored_samples_give_read_volumes_values_to_the_bit() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [7, 5, 3, 4];
    let n: usize = dims.iter().product();
    let u8s: Vec<u8> = (0..n).map(|i| (i * 7 % 256) as u8).collect();
    let i16s: Vec<i16> = (0..n).map(|i| (i as i32 * 97 - 20000) as i16).collect();
    let u16s: Vec<u16> = (0..n).map(|i| (i * 151 % 65536) as u16).collect();
    let i32s: Vec<i32> = (0..n).map(|i| i as i32 * 100_003 - 7).collect();
    let f32s: Vec<f32> = (0..n).map(|i| i as f32 * 0.3 - 11.0).collect();
    let f64s: Vec<f64> = (0..n).map(|i| (i as f64).sqrt() * 1e-3 + 1e-9).collect();
    let cases: Vec<(&str, Samples)> = vec![
        ("u8", Samples::U8(&u8s)),
        ("i16", Samples::I16(&i16s)),
        ("u16", Samples::U16(&u16s)),
        ("i32", Samples::I32(&i32s)),
        ("f32", Samples::F32(&f32s)),
        ("f64", Samples::F64(&f64s)),
    ];
    let mut scaled_seen = 0;
    for (name, samples) in cases {
        // slope 0 = unset (no scaling); 0.1 and -3.3 are not exact in binary
        for (slope, inter) in [(1.0f32, 0.0f32), (0.1, -3.3), (0.0, 7.0), (2.0, 0.0)] {
            for ext in ["nii", "nii.gz"] {
                let p = dir.path().join(format!("{name}_{slope}_{inter}.{ext}"));
                let mut o = WriteOptions::new(affine());
                o.scl_slope = slope;
                o.scl_inter = inter;
                write_volume(&p, dims, samples, &o).unwrap();
                let s = assert_same_values(&p, &format!("{name} {slope} {inter} {ext}"));
                scaled_seen += s.scaled() as usize;
            }
        }
    }
    // the scaled cases kept their scaling to apply (i32 had it applied)
    assert_eq!(scaled_seen, 5 * 2 * 2, "scaled stored volumes");
}

#[test]
fn big_endian_int16_is_kept_in_native_order() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [5, 4, 3, 2];
    let n: usize = dims.iter().product();
    let samples: Vec<i16> = (0..n).map(|i| i as i16 * 37 - 900).collect();
    let mut o = WriteOptions::new(affine());
    o.scl_slope = 0.25;
    o.scl_inter = -2.0;
    let le = dir.path().join("le.nii");
    write_volume(&le, dims, Samples::I16(&samples), &o).unwrap();
    let mut b = std::fs::read(&le).unwrap();
    // swap the header fields read here and the samples (nifti1.h offsets)
    for (at, w, count) in [
        (0, 4, 1),
        (40, 2, 8),
        (70, 2, 2),
        (76, 4, 8),
        (108, 4, 3),
        (252, 2, 2),
        (256, 4, 6),
        (280, 4, 12),
        (352, 2, n),
    ] {
        for k in 0..count {
            b[at + k * w..at + (k + 1) * w].reverse();
        }
    }
    let be = dir.path().join("be.nii");
    std::fs::write(&be, &b).unwrap();
    let s = assert_same_values(&be, "big endian");
    assert!(!s.header.little_endian);
    match &s.samples {
        StoredSamples::I16(v) => assert_eq!(v, &samples),
        other => panic!("not kept as int16: {other:?}"),
    }
    assert_eq!((s.slope, s.inter), (0.25, -2.0));
}

#[test]
fn a_truncated_file_is_refused_as_read_volume_refuses_it() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [8, 8, 4, 3];
    let n: usize = dims.iter().product();
    let samples: Vec<i16> = (0..n).map(|i| i as i16).collect();
    let p = dir.path().join("full.nii");
    write_volume(
        &p,
        dims,
        Samples::I16(&samples),
        &WriteOptions::new(affine()),
    )
    .unwrap();
    let b = std::fs::read(&p).unwrap();
    let cut = dir.path().join("cut.nii");
    std::fs::write(&cut, &b[..b.len() - 101]).unwrap();
    let a = read_volume(&cut).unwrap_err().to_string();
    let s = read_volume_stored(&cut).unwrap_err().to_string();
    assert_eq!(a, s);
    assert!(s.contains("cut.nii"), "{s}");
}

#[test]
fn an_f64_volume_is_held_without_scaling() {
    let dims = [2, 2, 1, 2];
    let data: Vec<f64> = vec![1.5, -2.0, 3.25, 1e300, 0.0, -0.0, 7.0, f64::NAN];
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("v.nii");
    write_volume(&p, dims, Samples::F64(&data), &WriteOptions::new(affine())).unwrap();
    let s = StoredVolume::from_volume(read_volume(&p).unwrap());
    assert!(!s.scaled());
    assert_eq!(s.voxels(), 4);
    for (i, &x) in data.iter().enumerate() {
        assert_eq!(s.value(i).to_bits(), x.to_bits(), "sample {i}");
    }
}

/// The `.nii.gz` of `raw` (a whole `.nii`'s bytes) in `members` gzip members.
fn gzip_members(raw: &[u8], members: usize) -> Vec<u8> {
    use std::io::Write;
    let cut = raw.len() / members;
    let mut out = Vec::new();
    for m in 0..members {
        let end = if m + 1 == members {
            raw.len()
        } else {
            (m + 1) * cut
        };
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::new(6));
        e.write_all(&raw[m * cut..end]).unwrap();
        out.extend(e.finish().unwrap());
    }
    out
}

/// `raw` with `ext` bytes of extension between header and data: the
/// extender says one extension follows and `vox_offset` moves past it
/// (`vox_offset` need not be a multiple of the sample size: 353 is read).
fn with_extension(raw: &[u8], ext: usize) -> Vec<u8> {
    let mut b = raw[..352].to_vec();
    b[348] = 1;
    b.extend((0..ext).map(|k| (k * 13 % 251) as u8));
    b[108..112].copy_from_slice(&((352 + ext) as f32).to_le_bytes());
    b.extend(&raw[352..]);
    b
}

/// A `.nii.gz` read by `read_volume_stored` — inflated straight into the
/// stored type when it is one member in this machine's byte order, else
/// streamed — gives the samples written and `read_volume`'s values, for every
/// kept type, after extensions of any length, with bytes after the data, in
/// several members; a file whose data stops short is refused with
/// `read_volume`'s error.
#[test]
fn gzipped_samples_inflated_in_place_are_the_samples_written() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [9, 7, 5, 3];
    let n: usize = dims.iter().product();
    let u8s: Vec<u8> = (0..n).map(|i| (i * 7 % 256) as u8).collect();
    let i16s: Vec<i16> = (0..n).map(|i| (i as i32 * 97 - 20000) as i16).collect();
    let u16s: Vec<u16> = (0..n).map(|i| (i * 151 % 65536) as u16).collect();
    let f32s: Vec<f32> = (0..n).map(|i| i as f32 * 0.3 - 11.0).collect();
    let f64s: Vec<f64> = (0..n).map(|i| (i as f64).sqrt() * 1e-3 + 1e-9).collect();
    let cases: Vec<(&str, Samples, usize)> = vec![
        ("u8", Samples::U8(&u8s), 1),
        ("i16", Samples::I16(&i16s), 2),
        ("u16", Samples::U16(&u16s), 2),
        ("f32", Samples::F32(&f32s), 4),
        ("f64", Samples::F64(&f64s), 8),
    ];
    for (name, samples, size) in cases {
        let plain = dir.path().join(format!("{name}.nii"));
        write_volume(&plain, dims, samples, &WriteOptions::new(affine())).unwrap();
        let raw = std::fs::read(&plain).unwrap();
        let mut trailing = raw.clone();
        trailing.extend([0xAB; 37]);
        let variants: Vec<(&str, Vec<u8>)> = vec![
            ("plain", gzip_members(&raw, 1)),
            ("extension 16", gzip_members(&with_extension(&raw, 16), 1)),
            ("extension 1", gzip_members(&with_extension(&raw, 1), 1)),
            (
                "extension 4000",
                gzip_members(&with_extension(&raw, 4000), 1),
            ),
            ("bytes after the data", gzip_members(&trailing, 1)),
            ("three members", gzip_members(&raw, 3)),
        ];
        for (what, gz) in variants {
            let p = dir.path().join(format!("{name} {what}.nii.gz"));
            std::fs::write(&p, gz).unwrap();
            let s = assert_same_values(&p, &format!("{name} {what}"));
            let bytes: Vec<u8> = match &s.samples {
                StoredSamples::U8(v) => v.clone(),
                StoredSamples::I16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                StoredSamples::U16(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                StoredSamples::F32(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
                StoredSamples::F64(v) => v.iter().flat_map(|x| x.to_le_bytes()).collect(),
            };
            assert!(bytes == raw[352..352 + n * size], "{name} {what}: samples");
        }
        // the data stops 3 samples short, in a valid one-member stream
        let p = dir.path().join(format!("{name} short.nii.gz"));
        std::fs::write(&p, gzip_members(&raw[..raw.len() - 3 * size], 1)).unwrap();
        let a = read_volume(&p).unwrap_err().to_string();
        let s = read_volume_stored(&p).unwrap_err().to_string();
        assert_eq!(a, s, "{name} short");
        assert!(
            s.contains("short.nii.gz") && s.contains("does not match"),
            "{s}"
        );
        // nothing but the header and part of the extensions
        let p = dir.path().join(format!("{name} header only.nii.gz"));
        std::fs::write(&p, gzip_members(&with_extension(&raw, 64)[..380], 1)).unwrap();
        let a = read_volume(&p).unwrap_err().to_string();
        let s = read_volume_stored(&p).unwrap_err().to_string();
        assert_eq!(a, s, "{name} header only");
    }
}
