//! NIfTI-1 reading and writing: every stored type with scaling, gzip, affines,
//! the header checks, and the real small_64D file (opt-in shared tests).

use nalgebra::Matrix4;
use pennate_io::nifti::{
    AffineSource, Samples, StoredType, WriteOptions, read_volume, write_volume,
};

fn oblique() -> Matrix4<f64> {
    Matrix4::new(
        0.0, -2.0, 0.0, 20.0, //
        -1.94, 0.0, -0.487, 25.171, //
        -0.487, 0.0, 1.94, 12.32, //
        0.0, 0.0, 0.0, 1.0,
    )
}

#[test]
fn every_stored_type_round_trips_with_scaling() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [3, 2, 2, 2];
    let n: i32 = 24;
    let u8s: Vec<u8> = (0..n).map(|i| (i * 10) as u8).collect();
    let i16s: Vec<i16> = (0..n).map(|i| i as i16 * 100 - 1000).collect();
    let u16s: Vec<u16> = (0..n).map(|i| i as u16 * 2000).collect();
    let i32s: Vec<i32> = (0..n).map(|i| i * 100_000 - 7).collect();
    let f32s: Vec<f32> = (0..n).map(|i| i as f32 * 0.25 - 1.0).collect();
    let f64s: Vec<f64> = (0..n).map(|i| i as f64 * 1e-3 + 1e-9).collect();
    let cases: Vec<(&str, Samples, Vec<f64>, StoredType)> = vec![
        (
            "u8.nii",
            Samples::U8(&u8s),
            u8s.iter().map(|&v| v as f64).collect(),
            StoredType::U8,
        ),
        (
            "i16.nii.gz",
            Samples::I16(&i16s),
            i16s.iter().map(|&v| v as f64).collect(),
            StoredType::I16,
        ),
        (
            "u16.nii",
            Samples::U16(&u16s),
            u16s.iter().map(|&v| v as f64).collect(),
            StoredType::U16,
        ),
        (
            "i32.nii.gz",
            Samples::I32(&i32s),
            i32s.iter().map(|&v| v as f64).collect(),
            StoredType::I32,
        ),
        (
            "f32.nii",
            Samples::F32(&f32s),
            f32s.iter().map(|&v| v as f64).collect(),
            StoredType::F32,
        ),
        (
            "f64.nii.gz",
            Samples::F64(&f64s),
            f64s.clone(),
            StoredType::F64,
        ),
    ];
    for (name, samples, raw, t) in cases {
        for (slope, inter) in [(1.0f32, 0.0f32), (0.5, 3.0), (0.0, 7.0)] {
            let p = dir.path().join(format!("s{slope}_{name}"));
            let mut o = WriteOptions::new(oblique());
            o.scl_slope = slope;
            o.scl_inter = inter;
            write_volume(&p, dims, samples, &o).unwrap();
            let v = read_volume(&p).unwrap();
            assert_eq!(v.dims, dims);
            assert_eq!(v.header.stored_type, t);
            // slope 0 means "no scaling" (NIfTI standard)
            let (s, i) = if slope == 0.0 {
                (1.0, 0.0)
            } else {
                (slope as f64, inter as f64)
            };
            for (a, b) in v.data.iter().zip(&raw) {
                assert_eq!(*a, b * s + i, "{name} slope {slope}");
            }
            assert_eq!(v.header.affine_source, AffineSource::Sform);
            assert!((v.affine - oblique()).abs().max() < 1e-5, "{name}: affine");
            assert!((v.voxel_size[0] - 2.0).abs() < 1e-3 && (v.voxel_size[1] - 2.0).abs() < 1e-6);
        }
    }
}

#[test]
fn qform_is_used_when_there_is_no_sform_and_agrees_with_it() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("q.nii");
    let mut o = WriteOptions::new(oblique());
    o.sform_code = 0;
    write_volume(&p, [2, 2, 2, 1], Samples::U8(&[1; 8]), &o).unwrap();
    let v = read_volume(&p).unwrap();
    assert_eq!(v.header.affine_source, AffineSource::Qform);
    assert!((v.affine - oblique()).abs().max() < 1e-4, "{}", v.affine);
    let mut o = WriteOptions::new(Matrix4::new_nonuniform_scaling(&nalgebra::Vector3::new(
        1.5, 1.5, 5.0,
    )));
    o.sform_code = 0;
    o.qform_code = 0;
    write_volume(&p, [2, 2, 2, 1], Samples::U8(&[1; 8]), &o).unwrap();
    let v = read_volume(&p).unwrap();
    assert_eq!(v.header.affine_source, AffineSource::Pixdim);
    assert_eq!(v.affine[(0, 0)], -1.5);
}

#[test]
fn bad_files_are_rejected_with_a_reason() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("x.nii");
    std::fs::write(&p, b"not an image").unwrap();
    let e = read_volume(&p).unwrap_err().to_string();
    assert!(e.contains("x.nii") && e.contains("too short"), "{e}");
    let mut h = vec![0u8; 600];
    h[0..4].copy_from_slice(&540i32.to_le_bytes());
    std::fs::write(&p, &h).unwrap();
    let e = read_volume(&p).unwrap_err().to_string();
    assert!(e.contains("NIfTI-2"), "{e}");
    let e = read_volume(&dir.path().join("missing.nii"))
        .unwrap_err()
        .to_string();
    assert!(e.contains("missing.nii"), "{e}");
    let e = read_volume(&dir.path().join("a.img"))
        .unwrap_err()
        .to_string();
    assert!(e.contains(".nii"), "{e}");
    // truncated data
    write_volume(
        &p,
        [4, 4, 4, 2],
        Samples::F32(&[1.0; 128]),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    let b = std::fs::read(&p).unwrap();
    std::fs::write(&p, &b[..b.len() - 10]).unwrap();
    assert!(read_volume(&p).is_err());
}

#[cfg(feature = "shared-tests")]
#[test]
fn small_64d_header_facts() {
    let s = std::env::var_os("PENNATE_SHARED")
        .map(std::path::PathBuf::from)
        .unwrap_or_else(|| {
            std::path::PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared")
        });
    let p = s.join("data/dti/small_64D.nii");
    assert!(
        p.exists(),
        "shared-tests: {} missing (set PENNATE_SHARED)",
        p.display()
    );
    let v = read_volume(&p).unwrap();
    assert_eq!(v.dims, [10, 10, 10, 65]);
    assert_eq!(v.header.stored_type, StoredType::I16);
    assert_eq!((v.header.qform_code, v.header.sform_code), (1, 1));
    assert_eq!((v.header.scl_slope, v.header.scl_inter), (1.0, 0.0));
    assert!((v.affine - oblique()).abs().max() < 1e-3, "{}", v.affine);
    let det = v.affine.fixed_view::<3, 3>(0, 0).determinant();
    assert!((det + 8.0).abs() < 1e-3);
    let max = v.data.iter().copied().fold(0.0, f64::max);
    assert_eq!(max, 1675.0);
}

/// A volume of several read chunks (the reader converts chunk by chunk while
/// it decompresses), plain and gzipped, with an extension before the data,
/// and a truncated gzip stream.
#[test]
fn large_volume_with_extension_plain_and_gzipped() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [64, 64, 20, 7]; // 573 440 samples: three chunks of 2^18
    let n: usize = dims.iter().product();
    let samples: Vec<i16> = (0..n).map(|i| ((i * 7919) % 65_521) as i16).collect();
    let want: Vec<f64> = samples.iter().map(|&v| v as f64 * 0.5 + 3.0).collect();
    let mut o = WriteOptions::new(oblique());
    o.scl_slope = 0.5;
    o.scl_inter = 3.0;
    let plain = dir.path().join("big.nii");
    write_volume(&plain, dims, Samples::I16(&samples), &o).unwrap();
    let v = read_volume(&plain).unwrap();
    assert_eq!(v.dims, dims);
    assert!(v.data == want, "plain samples differ");

    // insert a 16-byte extension: extender [1,0,0,0], esize 16, ecode 6
    // (comment), 8 bytes of text; vox_offset 352 -> 368
    let bytes = std::fs::read(&plain).unwrap();
    let mut ext = bytes[..348].to_vec();
    ext[108..112].copy_from_slice(&368f32.to_le_bytes());
    ext.extend_from_slice(&[1, 0, 0, 0]);
    ext.extend_from_slice(&16i32.to_le_bytes());
    ext.extend_from_slice(&6i32.to_le_bytes());
    ext.extend_from_slice(b"pennate\0");
    ext.extend_from_slice(&bytes[352..]);
    let with_ext = dir.path().join("ext.nii");
    std::fs::write(&with_ext, &ext).unwrap();
    let v = read_volume(&with_ext).unwrap();
    assert!(v.data == want, "samples after an extension differ");

    let gz = dir.path().join("ext.nii.gz");
    let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
    std::io::Write::write_all(&mut enc, &ext).unwrap();
    let z = enc.finish().unwrap();
    std::fs::write(&gz, &z).unwrap();
    let v = read_volume(&gz).unwrap();
    assert!(v.data == want, "gzipped samples differ");

    // a gzip stream cut short: named, and no panic
    std::fs::write(&gz, &z[..z.len() / 2]).unwrap();
    let e = read_volume(&gz).unwrap_err().to_string();
    assert!(e.contains("ext.nii.gz"), "{e}");
    // data shorter than the header says
    std::fs::write(&with_ext, &ext[..ext.len() - 1000]).unwrap();
    let e = read_volume(&with_ext).unwrap_err().to_string();
    assert!(e.contains("does not match the header"), "{e}");
}

/// Headers that announce more data than the file can hold are refused before
/// any allocation; a gzip stream whose CRC is wrong is refused; bgzip-style
/// multi-member streams read whole; a vox_offset below 352 means 352.
#[test]
fn corrupt_headers_checksums_and_gzip_members() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [8, 8, 4, 3];
    let n: usize = dims.iter().product();
    let samples: Vec<f32> = (0..n).map(|i| i as f32 * 0.5).collect();
    let p = dir.path().join("a.nii");
    write_volume(
        &p,
        dims,
        Samples::F32(&samples),
        &WriteOptions::new(oblique()),
    )
    .unwrap();
    let bytes = std::fs::read(&p).unwrap();

    // dim[1..4] = 30000 each: 2.7e13 samples, never allocated
    let mut huge = bytes.clone();
    for d in 1..4 {
        huge[40 + 2 * d..42 + 2 * d].copy_from_slice(&30000i16.to_le_bytes());
    }
    let ph = dir.path().join("huge.nii");
    std::fs::write(&ph, &huge).unwrap();
    let e = read_volume(&ph).unwrap_err().to_string();
    assert!(
        e.contains("huge.nii") && e.contains("does not match the header"),
        "{e}"
    );
    let gz = |raw: &[u8]| {
        let mut enc = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::fast());
        std::io::Write::write_all(&mut enc, raw).unwrap();
        enc.finish().unwrap()
    };
    let phz = dir.path().join("huge.nii.gz");
    std::fs::write(&phz, gz(&huge)).unwrap();
    let e = read_volume(&phz).unwrap_err().to_string();
    assert!(e.contains("does not match the header"), "{e}");

    // a wrong CRC in the gzip trailer (the data itself inflates fine)
    let mut z = gz(&bytes);
    let at = z.len() - 8;
    z[at] ^= 0xff;
    let pz = dir.path().join("crc.nii.gz");
    std::fs::write(&pz, &z).unwrap();
    let e = read_volume(&pz).unwrap_err().to_string();
    assert!(e.contains("crc.nii.gz"), "{e}");

    // two gzip members, split inside the data
    let mut two = gz(&bytes[..1000]);
    two.extend_from_slice(&gz(&bytes[1000..]));
    let pm = dir.path().join("members.nii.gz");
    std::fs::write(&pm, &two).unwrap();
    let v = read_volume(&pm).unwrap();
    assert!(v.data.iter().zip(&samples).all(|(a, b)| *a == *b as f64));

    // vox_offset 0 (as some writers leave it): data at 352
    let mut low = bytes.clone();
    low[108..112].copy_from_slice(&0f32.to_le_bytes());
    let pl = dir.path().join("low.nii");
    std::fs::write(&pl, &low).unwrap();
    let v = read_volume(&pl).unwrap();
    assert!(v.data.iter().zip(&samples).all(|(a, b)| *a == *b as f64));
}

/// A big-endian file (every numeric header field and sample byte-swapped from
/// a little-endian one) reads to the same samples, scaling and affine.
#[test]
fn big_endian_file_reads_like_little_endian() {
    let dir = tempfile::tempdir().unwrap();
    let dims = [5, 4, 3, 2];
    let n: usize = dims.iter().product();
    let samples: Vec<i16> = (0..n).map(|i| i as i16 * 37 - 900).collect();
    let mut o = WriteOptions::new(oblique());
    o.scl_slope = 0.25;
    o.scl_inter = -2.0;
    let le = dir.path().join("le.nii");
    write_volume(&le, dims, Samples::I16(&samples), &o).unwrap();
    let a = read_volume(&le).unwrap();
    let mut b = std::fs::read(&le).unwrap();
    // NIfTI-1 header layout (nifti1.h): (offset, field width, count)
    let fields: [(usize, usize, usize); 16] = [
        (0, 4, 1),    // sizeof_hdr
        (32, 4, 1),   // extents
        (36, 2, 1),   // session_error
        (40, 2, 8),   // dim
        (56, 4, 3),   // intent_p1..3
        (68, 2, 4),   // intent_code, datatype, bitpix, slice_start
        (76, 4, 8),   // pixdim
        (108, 4, 3),  // vox_offset, scl_slope, scl_inter
        (120, 2, 1),  // slice_end
        (124, 4, 4),  // cal_max, cal_min, slice_duration, toffset
        (140, 4, 2),  // glmax, glmin
        (252, 2, 2),  // qform_code, sform_code
        (256, 4, 6),  // quatern_b..d, qoffset_x..z
        (280, 4, 12), // srow_x, srow_y, srow_z
        (348, 4, 0),  // (extender bytes are not numbers)
        (352, 2, n),  // the int16 samples
    ];
    for (at, w, count) in fields {
        for k in 0..count {
            b[at + k * w..at + (k + 1) * w].reverse();
        }
    }
    let be = dir.path().join("be.nii");
    std::fs::write(&be, &b).unwrap();
    let v = read_volume(&be).unwrap();
    assert!(!v.header.little_endian);
    assert_eq!(v.dims, dims);
    assert_eq!((v.header.scl_slope, v.header.scl_inter), (0.25, -2.0));
    assert!(v.data == a.data, "samples differ");
    assert!((v.affine - a.affine).abs().max() < 1e-12, "{}", v.affine);
}

/// A file written slab by slab (any order, as `dti fit`'s workers do) is byte
/// for byte the file `write_volume` writes for the same samples, for every
/// type the slab writer knows, `.nii` and `.nii.gz`; a bad slab is refused
/// and nothing appears without the commit; a `.nii.gz` with a slab missing
/// is refused at `finish` and leaves no file.
#[test]
fn slab_written_files_equal_write_volume_files() {
    use pennate_io::atomic::commit_all;
    use pennate_io::nifti::{SlabType, SlabWriter};
    let dir = tempfile::tempdir().unwrap();
    let dims3 = [5usize, 4, 3];
    let n = 60;
    let mut o = WriteOptions::new(oblique());
    o.description = "slab test".into();
    o.intent_code = 1005;
    let f32s: Vec<f32> = (0..2 * n).map(|i| i as f32 * 0.37 - 3.0).collect();
    let u8s: Vec<u8> = (0..n).map(|i| (i % 7) as u8).collect();
    let rgb: Vec<u8> = (0..3 * n).map(|i| (i * 5 % 251) as u8).collect();
    for (kind, comps, bytes, samples) in [
        (
            SlabType::F32,
            2,
            f32s.iter()
                .flat_map(|x| x.to_le_bytes())
                .collect::<Vec<u8>>(),
            Samples::F32(&f32s),
        ),
        (SlabType::U8, 1, u8s.clone(), Samples::U8(&u8s)),
        (SlabType::Rgb24, 1, rgb.clone(), Samples::Rgb24(&rgb)),
    ] {
        for ext in ["nii", "nii.gz"] {
            let dims = [dims3[0], dims3[1], dims3[2], comps];
            let whole = dir.path().join(format!("whole{comps}{kind:?}.{ext}"));
            write_volume(&whole, dims, samples, &o).unwrap();
            let slab = dir.path().join(format!("slab{comps}{kind:?}.{ext}"));
            let w = SlabWriter::create(&slab, dims, kind, &o).unwrap();
            let size = bytes.len() / (n * comps);
            let slice = 20; // voxels per slice
            for z in [2usize, 0, 1] {
                for c in 0..comps {
                    let at = (c * n + z * slice) * size;
                    w.write(c, z * slice, &bytes[at..at + slice * size])
                        .unwrap();
                }
            }
            assert!(
                w.write(comps, 0, &bytes[..size]).is_err(),
                "component out of range"
            );
            assert!(
                w.write(0, n - 1, &bytes[..2 * size]).is_err(),
                "past the end"
            );
            assert!(!slab.exists(), "nothing before the commit");
            commit_all(vec![w.finish().unwrap()]).unwrap();
            assert_eq!(
                std::fs::read(&slab).unwrap(),
                std::fs::read(&whole).unwrap(),
                "{kind:?} {ext}"
            );
        }
    }
    // a gzipped map with its last slice never written
    let part = dir.path().join("part.nii.gz");
    let w = SlabWriter::create(&part, [5, 4, 3, 1], SlabType::U8, &o).unwrap();
    w.write(0, 0, &u8s[..40]).unwrap();
    let e = w.finish().unwrap_err().to_string();
    assert!(e.contains("part.nii.gz") && e.contains("incomplete"), "{e}");
    assert!(!part.exists());
    let left: Vec<_> = std::fs::read_dir(dir.path())
        .unwrap()
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with('.'))
        .collect();
    assert!(left.is_empty(), "no temporary file left: {left:?}");
}

/// Found by the `nifti_header` fuzz target: a qform quaternion whose
/// b² + c² + d² exceeds 1 made the nifti crate panic inside `read_volume`;
/// it is refused naming the fields (as nibabel refuses it), and one within
/// rounding of 1 is still read.
#[test]
fn a_qform_quaternion_longer_than_one_is_refused_not_a_panic() {
    let dir = tempfile::tempdir().unwrap();
    let p = dir.path().join("q.nii");
    let mut o = WriteOptions::new(oblique());
    o.sform_code = 0;
    write_volume(&p, [2, 2, 2, 1], Samples::U8(&[1; 8]), &o).unwrap();
    let good = std::fs::read(&p).unwrap();
    // quatern_b, _c, _d are the f32s at bytes 256, 260, 264 of a NIfTI-1 header
    let with_bcd = |b: f32, c: f32, d: f32| {
        let mut bytes = good.clone();
        for (k, v) in [b, c, d].iter().enumerate() {
            bytes[256 + 4 * k..260 + 4 * k].copy_from_slice(&v.to_le_bytes());
        }
        std::fs::write(&p, &bytes).unwrap();
        read_volume(&p)
    };
    let e = with_bcd(2.0, 0.5, 0.0).unwrap_err().to_string();
    assert!(
        e.contains("q.nii") && e.contains("quatern_b/c/d") && e.contains("unit"),
        "{e}"
    );
    assert!(with_bcd(f32::NAN, 0.0, 0.0).is_err());
    // a 180° rotation about x written with rounding: b = 1 + 1 ulp
    let v = with_bcd(1.0 + f32::EPSILON, 0.0, 0.0).unwrap();
    assert_eq!(v.header.affine_source, AffineSource::Qform);
}
