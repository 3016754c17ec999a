//! NIfTI-1 images (`.nii`, `.nii.gz`): 3D and 4D volumes of any common stored type,
//! read into `f64` samples with `scl_slope`/`scl_inter` applied ([`read_volume`])
//! or kept in the stored type with the scaling to apply per sample
//! ([`read_volume_stored`], for large 4-D images), the qform/sform affine kept;
//! written from `u8`, RGB, integer or float samples.
//!
//! Reading uses the `nifti` crate for the header (byte order, fields) and
//! libdeflate (whole file) or flate2 on zlib-rs (streaming) for gzip
//! (`gunzip.rs` says which when). Written by hand, and why:
//! - the data: the crate reads the whole raw block and converts it through an
//!   `ndarray` and a per-element rescaler. Here the samples are decoded,
//!   converted to `f64` and scaled chunk by chunk on other threads while the
//!   stream is still being inflated, so a `.nii.gz` costs about its inflate
//!   time (a 40 MB DWI: 0.13 s instead of 0.22 s). Extensions are skipped to
//!   `vox_offset`, as nibabel does;
//! - the writer: the crate's writer opens the destination path itself, so it can
//!   not go through [`write_atomic`] (no half files), and it needs an `ndarray`.
//!   The 348-byte header is serialised here field by field (NIfTI-1 standard,
//!   `nifti1.h`), with the crate's `set_sform`/`set_qform` computing the quaternion.
//!
//! Sample order is the file's: `i` fastest, then `j`, `k`, then the volume index
//! `t` (Fortran order). `sample(i, j, k, t) = data[i + nx*(j + ny*(k + nz*t))]`.

use std::io::{Read, Write};
use std::path::Path;

use nalgebra::{Matrix3, Matrix4};
use nifti::NiftiType;

use crate::atomic::write_atomic;
use crate::{FormatError, Result};

/// Stored data type of a NIfTI file (the `datatype` header field).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StoredType {
    /// uint8 (2).
    U8,
    /// int8 (256).
    I8,
    /// int16 (4).
    I16,
    /// uint16 (512).
    U16,
    /// int32 (8).
    I32,
    /// uint32 (768).
    U32,
    /// int64 (1024).
    I64,
    /// uint64 (1280).
    U64,
    /// float32 (16).
    F32,
    /// float64 (64).
    F64,
    /// Three `u8` per voxel (`NIFTI_TYPE_RGB24`), for colour maps.
    Rgb24,
}

impl StoredType {
    fn code(self) -> i16 {
        match self {
            StoredType::U8 => 2,
            StoredType::I16 => 4,
            StoredType::I32 => 8,
            StoredType::F32 => 16,
            StoredType::F64 => 64,
            StoredType::Rgb24 => 128,
            StoredType::I8 => 256,
            StoredType::U16 => 512,
            StoredType::U32 => 768,
            StoredType::I64 => 1024,
            StoredType::U64 => 1280,
        }
    }

    /// Bytes of one sample (one voxel for RGB).
    pub fn size(self) -> usize {
        match self {
            StoredType::U8 | StoredType::I8 => 1,
            StoredType::I16 | StoredType::U16 => 2,
            StoredType::Rgb24 => 3,
            StoredType::I32 | StoredType::U32 | StoredType::F32 => 4,
            StoredType::I64 | StoredType::U64 | StoredType::F64 => 8,
        }
    }

    /// Name as nibabel prints it.
    pub fn name(self) -> &'static str {
        match self {
            StoredType::U8 => "uint8",
            StoredType::I8 => "int8",
            StoredType::I16 => "int16",
            StoredType::U16 => "uint16",
            StoredType::I32 => "int32",
            StoredType::U32 => "uint32",
            StoredType::I64 => "int64",
            StoredType::U64 => "uint64",
            StoredType::F32 => "float32",
            StoredType::F64 => "float64",
            StoredType::Rgb24 => "rgb24",
        }
    }

    fn from_nifti(t: NiftiType) -> Option<Self> {
        Some(match t {
            NiftiType::Uint8 => StoredType::U8,
            NiftiType::Int8 => StoredType::I8,
            NiftiType::Int16 => StoredType::I16,
            NiftiType::Uint16 => StoredType::U16,
            NiftiType::Int32 => StoredType::I32,
            NiftiType::Uint32 => StoredType::U32,
            NiftiType::Int64 => StoredType::I64,
            NiftiType::Uint64 => StoredType::U64,
            NiftiType::Float32 => StoredType::F32,
            NiftiType::Float64 => StoredType::F64,
            NiftiType::Rgb24 => StoredType::Rgb24,
            _ => return None,
        })
    }
}

/// Which header fields gave the affine (nibabel's `get_best_affine` order).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum AffineSource {
    /// `sform_code > 0`: the `srow_*` rows.
    Sform,
    /// `qform_code > 0` (and no sform): quaternion, offsets and `pixdim`.
    Qform,
    /// Neither code set: voxel sizes only, centred (as nibabel's base affine).
    Pixdim,
}

/// Header facts a user may want to see in a QA report.
#[derive(Debug, Clone, PartialEq)]
pub struct HeaderFacts {
    /// The stored sample type.
    pub stored_type: StoredType,
    /// The slope and intercept actually applied (1 and 0 when unset/zero/NaN).
    pub scl_slope: f64,
    /// Intercept applied to the stored values (see `scl_slope`).
    pub scl_inter: f64,
    /// `qform_code` of the header (0 = none, 1 = scanner, …).
    pub qform_code: i16,
    /// `sform_code` of the header.
    pub sform_code: i16,
    /// Which of sform, qform or pixdim gave the affine.
    pub affine_source: AffineSource,
    /// `descrip` header field.
    pub description: String,
    /// Byte order of the file.
    pub little_endian: bool,
}

/// A 3D or 4D image with `f64` samples (stored type converted, scaling applied).
#[derive(Debug, Clone)]
pub struct Volume {
    /// `[nx, ny, nz, nt]`; `nt = 1` for a 3D image.
    pub dims: [usize; 4],
    /// Samples in file order (`i` fastest, `t` slowest), length `nx*ny*nz*nt`.
    pub data: Vec<f64>,
    /// Voxel index (i, j, k) → scanner millimetres.
    pub affine: Matrix4<f64>,
    /// `pixdim[1..4]` in mm.
    pub voxel_size: [f64; 3],
    /// What the header says, for reports.
    pub header: HeaderFacts,
}

impl Volume {
    /// Voxels per volume, `nx*ny*nz`.
    pub fn voxels(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// One 3D volume (`t`) as a slice.
    pub fn frame(&self, t: usize) -> &[f64] {
        let n = self.voxels();
        &self.data[t * n..(t + 1) * n]
    }
}

/// Samples in the type the file stores them in (native byte order, no
/// scaling applied), as [`read_volume_stored`] keeps them.
#[derive(Debug, Clone)]
pub enum StoredSamples {
    /// uint8.
    U8(Vec<u8>),
    /// int16.
    I16(Vec<i16>),
    /// uint16.
    U16(Vec<u16>),
    /// float32.
    F32(Vec<f32>),
    /// float64 (also every other stored type, converted and scaled on reading).
    F64(Vec<f64>),
}

impl Default for StoredSamples {
    fn default() -> Self {
        StoredSamples::F64(Vec::new())
    }
}

impl StoredSamples {
    /// Number of samples.
    pub fn len(&self) -> usize {
        match self {
            StoredSamples::U8(v) => v.len(),
            StoredSamples::I16(v) => v.len(),
            StoredSamples::U16(v) => v.len(),
            StoredSamples::F32(v) => v.len(),
            StoredSamples::F64(v) => v.len(),
        }
    }

    /// No samples.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// A 3D or 4D image with its samples as stored ([`read_volume_stored`]);
/// `value(i)` gives what [`Volume::data`]`[i]` would hold, to the bit.
#[derive(Debug, Clone)]
pub struct StoredVolume {
    /// `[nx, ny, nz, nt]`; `nt = 1` for a 3D image.
    pub dims: [usize; 4],
    /// Samples in file order (`i` fastest, `t` slowest), length `nx*ny*nz*nt`.
    pub samples: StoredSamples,
    /// Slope still to apply to `samples` (1 when none, or already applied).
    pub slope: f64,
    /// Intercept still to apply to `samples` (0 when none, or already applied).
    pub inter: f64,
    /// Voxel index (i, j, k) → scanner millimetres.
    pub affine: Matrix4<f64>,
    /// `pixdim[1..4]` in mm.
    pub voxel_size: [f64; 3],
    /// What the header says, for reports (its `scl_*` are those of the file).
    pub header: HeaderFacts,
}

impl StoredVolume {
    /// Voxels per volume, `nx*ny*nz`.
    pub fn voxels(&self) -> usize {
        self.dims[0] * self.dims[1] * self.dims[2]
    }

    /// Whether `slope`/`inter` change the samples (else `value` is a plain
    /// widening).
    pub fn scaled(&self) -> bool {
        self.slope != 1.0 || self.inter != 0.0
    }

    /// Sample `i` (file order) in `f64` with the scaling applied: the value
    /// [`read_volume`] would hold there, to the bit (`x as f64`, then
    /// `x * slope + inter` when scaled — its operations in its order).
    pub fn value(&self, i: usize) -> f64 {
        let x = match &self.samples {
            StoredSamples::U8(v) => v[i] as f64,
            StoredSamples::I16(v) => v[i] as f64,
            StoredSamples::U16(v) => v[i] as f64,
            StoredSamples::F32(v) => v[i] as f64,
            StoredSamples::F64(v) => v[i],
        };
        if self.scaled() {
            x * self.slope + self.inter
        } else {
            x
        }
    }

    /// An `f64` volume (a DICOM series, a synthetic image) held as stored
    /// samples, without a copy.
    pub fn from_volume(v: Volume) -> StoredVolume {
        StoredVolume {
            dims: v.dims,
            samples: StoredSamples::F64(v.data),
            slope: 1.0,
            inter: 0.0,
            affine: v.affine,
            voxel_size: v.voxel_size,
            header: v.header,
        }
    }
}

/// Reads a NIfTI-1 image (`.nii` or `.nii.gz`, single file), converting every
/// sample to `f64` and applying `scl_slope`/`scl_inter` when set (a slope of 0 or
/// NaN means "unset", as the standard and nibabel say).
pub fn read_volume(path: &Path) -> Result<Volume> {
    let (data, p) = read_nifti(path, open_gz_stream, read_samples)?;
    Ok(Volume {
        dims: p.dims,
        data,
        affine: p.affine,
        voxel_size: p.voxel_size,
        header: p.header,
    })
}

/// Reads a NIfTI-1 image as [`read_volume`] does (same checks, same errors)
/// but keeps the samples in their stored type when it is uint8, int16,
/// uint16, float32 or float64, with `scl_slope`/`scl_inter` left to apply per
/// sample ([`StoredVolume::value`]): a 4-D int16 DWI then takes 2 bytes a
/// sample in memory instead of 8 (issue 15 §4: the f64 copy and its page
/// faults were a quarter of `dti fit`'s CPU). Other stored types are converted
/// to `f64` with the scaling applied, as [`read_volume`] does.
pub fn read_volume_stored(path: &Path) -> Result<StoredVolume> {
    let (samples, p) = read_nifti(path, open_gz_stored, read_stored_samples)?;
    let header = p.header;
    // already applied when the samples were widened to f64 here
    let (slope, inter) = match (&samples, header.stored_type) {
        (StoredSamples::F64(_), t) if t != StoredType::F64 => (1.0, 0.0),
        _ => (header.scl_slope, header.scl_inter),
    };
    Ok(StoredVolume {
        dims: p.dims,
        samples,
        slope,
        inter,
        affine: p.affine,
        voxel_size: p.voxel_size,
        header,
    })
}

/// What [`read_nifti`] reads besides the samples.
struct VolumeParts {
    dims: [usize; 4],
    affine: Matrix4<f64>,
    voxel_size: [f64; 3],
    header: HeaderFacts,
}

/// The sample reader of [`read_nifti`]: `n` samples of type `t` from the
/// stream, with the number of bytes read.
type ReadData<D> =
    fn(&mut (dyn Read + Send), usize, StoredType, bool, f64, f64) -> std::io::Result<(D, usize)>;

/// What [`read_nifti`] reads from: the file as a stream, or (a whole-buffer
/// inflated `.nii.gz`) its header bytes as a stream and its data already in
/// place.
enum Input<D> {
    /// Header, extensions and data, in file order.
    Stream(Box<dyn Read + Send>),
    /// The file's bytes up to `vox_offset` (or fewer, for a short file) and
    /// its samples with the number of data bytes they hold, at most those the
    /// header announces (a short file: fewer).
    Decoded(std::io::Cursor<Vec<u8>>, D, usize),
}

/// A `.nii.gz` for [`read_volume`]: whole-buffer libdeflate when safe, else
/// streaming (crate::gunzip).
fn open_gz_stream<D>(path: &Path, file: std::fs::File) -> Result<Input<D>> {
    let stream = crate::gunzip::gz_reader(file).map_err(|e| FormatError::os(path, e))?;
    Ok(Input::Stream(stream))
}

/// A `.nii.gz` for [`read_volume_stored`]: inflated by libdeflate straight
/// into the vector of its stored type when [`decode_stored_whole`] can,
/// else as [`open_gz_stream`] reads it (from the bytes already read). The
/// vector is made and faulted in on a second thread while the file is read
/// ([`prepare_stored`]).
fn open_gz_stored(path: &Path, mut file: std::fs::File) -> Result<Input<StoredSamples>> {
    let os = |e| FormatError::os(path, e);
    let len = file.metadata().map_err(os)?.len();
    let prepare = |head: &[u8], isize| prepare_stored(head, len, isize);
    let Some((compressed, prepared)) =
        crate::gunzip::read_for_whole_with(&mut file, prepare).map_err(os)?
    else {
        return Ok(Input::Stream(crate::gunzip::streaming_file(file)));
    };
    if let Some(decoded) = decode_stored_whole(&compressed, prepared) {
        return Ok(decoded);
    }
    Ok(Input::Stream(crate::gunzip::whole_or_streaming(compressed)))
}

/// The stored type, sample count and data offset of a `.nii.gz` whose
/// samples [`decode_stored_whole`] inflates in place, from its first
/// compressed bytes `gz` (the whole file or its start); `None` for anything
/// else (another type or byte order, a header that does not parse).
fn stored_layout(gz: &[u8]) -> Option<(StoredType, usize, usize)> {
    let mut head = [0u8; 348];
    if read_full(&mut flate2::read::GzDecoder::new(gz), &mut head).ok()? < 348 {
        return None;
    }
    let h = nifti::NiftiHeader::from_reader(&head[..]).ok()?;
    let native = if cfg!(target_endian = "little") {
        nifti::Endianness::Little
    } else {
        nifti::Endianness::Big
    };
    let dim = h.dim().ok()?;
    if h.endianness != native || dim.is_empty() || dim.len() > 4 {
        return None;
    }
    let n = dim
        .iter()
        .try_fold(1usize, |a, &d| a.checked_mul(d as usize))?;
    let offset = usize::try_from(data_offset(&h)).ok()?;
    let t = StoredType::from_nifti(h.data_type().ok()?)?;
    Some((t, n, offset))
}

/// The vector a `.nii.gz` of `gz_len` bytes and trailer ISIZE `isize` will
/// be inflated into by [`decoded_at`], zeroed and faulted in
/// ([`crate::gunzip::prefaulted_zeroed_vec`]), its type read from the
/// header in the file's first bytes `head`; `None` when that file is not
/// inflated in place, or the header is not within `head`.
fn prepare_stored(head: &[u8], gz_len: u64, isize: u64) -> Option<StoredSamples> {
    use crate::gunzip::{prefaulted_zeroed_vec as zeroed, whole_len};
    let (t, n, offset) = stored_layout(head)?;
    // only when the trailer agrees with the header: a truncated or corrupt
    // file's ISIZE is any number up to the whole-read limit, and faulting
    // that much in would cost real memory before the same error
    let expected = (n as u64)
        .checked_mul(t.size() as u64)?
        .checked_add(offset as u64)?;
    if isize != expected {
        return None;
    }
    Some(match t {
        StoredType::U8 => StoredSamples::U8(zeroed(whole_len::<u8>(gz_len, isize)?)?),
        StoredType::I16 => StoredSamples::I16(zeroed(whole_len::<i16>(gz_len, isize)?)?),
        StoredType::U16 => StoredSamples::U16(zeroed(whole_len::<u16>(gz_len, isize)?)?),
        StoredType::F32 => StoredSamples::F32(zeroed(whole_len::<f32>(gz_len, isize)?)?),
        StoredType::F64 => StoredSamples::F64(zeroed(whole_len::<f64>(gz_len, isize)?)?),
        _ => return None,
    })
}

/// The samples of a one-member `.nii.gz` (`gz`, read whole) inflated into a
/// vector of their stored type (uint8, int16, uint16, float32, float64, in
/// the machine's byte order) — `prepared` when it is one of that type — and
/// moved down over the header to their place, as [`read_stored_samples`]
/// would give them; `None` for anything else (another type or byte order, a
/// header that does not parse, a multi-member or corrupt stream), which
/// [`read_nifti`] then streams and judges.
fn decode_stored_whole(gz: &[u8], prepared: Option<StoredSamples>) -> Option<Input<StoredSamples>> {
    use StoredSamples as S;
    let (t, n, offset) = stored_layout(gz)?;
    // the prepared vector when it is of this type, and the variant to wrap in
    macro_rules! at {
        ($v:ident) => {
            decoded_at(
                gz,
                offset,
                n,
                match prepared {
                    Some(S::$v(v)) => Some(v),
                    _ => None,
                },
                S::$v,
            )?
        };
    }
    Some(match t {
        StoredType::U8 => at!(U8),
        StoredType::I16 => at!(I16),
        StoredType::U16 => at!(U16),
        StoredType::F32 => at!(F32),
        StoredType::F64 => at!(F64),
        _ => return None,
    })
}

/// Where a single-file NIfTI-1's samples start: `vox_offset`, at least 352
/// (the header and the 4-byte extender), as the `nifti` crate also reads it;
/// the one rule the streamed and the in-place reads share.
fn data_offset(h: &nifti::NiftiHeader) -> u64 {
    (h.vox_offset as u64).max(352)
}

/// `gz` inflated into a vector of `T`, its first `offset` bytes (the header
/// and extensions) taken out and the next `n` samples moved down to the
/// vector's start (`copy_within`: no second array, no new pages).
fn decoded_at<T: crate::gunzip::Plain>(
    gz: &[u8],
    offset: usize,
    n: usize,
    prepared: Option<Vec<T>>,
    wrap: fn(Vec<T>) -> StoredSamples,
) -> Option<Input<StoredSamples>> {
    let (mut v, got) = crate::gunzip::inflate_whole_into::<T>(gz, prepared)?;
    let bytes = crate::gunzip::as_bytes_mut(&mut v);
    // fallible: a corrupt vox_offset must not abort on a second large copy
    let mut head = Vec::new();
    head.try_reserve_exact(got.min(offset)).ok()?;
    head.extend_from_slice(&bytes[..got.min(offset)]);
    let size = std::mem::size_of::<T>();
    let data_bytes = got.saturating_sub(offset).min(n.checked_mul(size)?);
    bytes.copy_within(offset.min(got)..offset.min(got) + data_bytes, 0);
    v.truncate(data_bytes / size);
    Some(Input::Decoded(
        std::io::Cursor::new(head),
        wrap(v),
        data_bytes,
    ))
}

/// Header checks, the data block through `read_data` (or as `open_gz`
/// decoded it), the gzip trailer and the affine: what [`read_volume`] and
/// [`read_volume_stored`] share.
fn read_nifti<D: Default>(
    path: &Path,
    open_gz: fn(&Path, std::fs::File) -> Result<Input<D>>,
    read_data: ReadData<D>,
) -> Result<(D, VolumeParts)> {
    let name = path.to_string_lossy();
    if !(name.ends_with(".nii") || name.ends_with(".nii.gz")) {
        return Err(FormatError::content(
            path,
            None,
            "not a NIfTI-1 single file: the name must end in .nii or .nii.gz",
        ));
    }
    if !path.exists() {
        return Err(FormatError::os(
            path,
            std::io::Error::new(std::io::ErrorKind::NotFound, "file not found"),
        ));
    }
    check_magic(path)?;
    let file = std::fs::File::open(path).map_err(|e| FormatError::os(path, e))?;
    let input = if name.ends_with(".gz") {
        open_gz(path, file)?
    } else {
        Input::Stream(Box::new(std::io::BufReader::with_capacity(1 << 16, file)))
    };
    let (mut stream, mut decoded): (Box<dyn Read + Send>, _) = match input {
        Input::Stream(s) => (s, None),
        Input::Decoded(head, data, got) => (Box::new(head), Some((data, got))),
    };
    let h = nifti::NiftiHeader::from_reader(&mut stream)
        .map_err(|e| FormatError::content(path, None, format!("cannot read NIfTI-1: {e}")))?;
    let dim = h
        .dim()
        .map_err(|e| FormatError::content(path, None, format!("bad dim field: {e}")))?;
    if dim.is_empty() || dim.len() > 4 {
        return Err(FormatError::content(
            path,
            None,
            format!(
                "{}-dimensional image: only 2D, 3D and 4D are supported (dim = {:?})",
                dim.len(),
                dim
            ),
        ));
    }
    let mut dims = [1usize; 4];
    for (d, v) in dims.iter_mut().zip(dim) {
        *d = *v as usize;
    }
    let nifti_type = h
        .data_type()
        .map_err(|e| FormatError::content(path, None, format!("bad datatype field: {e}")))?;
    let stored_type = StoredType::from_nifti(nifti_type).ok_or_else(|| {
        FormatError::content(
            path,
            None,
            format!(
                "stored type {nifti_type:?} is not supported (use uint8, int16, uint16, int32, float32 or float64)"
            ),
        )
    })?;
    if stored_type == StoredType::Rgb24 {
        return Err(FormatError::content(
            path,
            None,
            "RGB24 images can be written but not read as scalar volumes",
        ));
    }
    let (slope, inter) = applied_scaling(h.scl_slope, h.scl_inter);
    let little = h.endianness == nifti::Endianness::Little;
    // the 4-byte extender and any extensions lie between the header and
    // the data
    let skip = data_offset(&h) - 348;
    let size_mismatch = |got: u64, n: u128| {
        FormatError::content(
            path,
            None,
            format!(
                "data size {got} bytes does not match the header ({n} samples of {} bytes)",
                stored_type.size()
            ),
        )
    };
    // The header alone must not decide a huge allocation: the data it
    // announces must fit in the file (gzip: at most 1032 bytes out per byte
    // in, deflate's limit) before 8 bytes a sample are reserved.
    let n_wide = dims.iter().map(|&d| d as u128).product::<u128>();
    let bytes_wide = n_wide * stored_type.size() as u128;
    let file_len = std::fs::metadata(path).map(|m| m.len()).unwrap_or(u64::MAX) as u128;
    let room = if name.ends_with(".gz") {
        file_len * 1032 + (1 << 20)
    } else {
        file_len.saturating_sub(skip as u128 + 348)
    };
    if bytes_wide > room || usize::try_from(n_wide.saturating_mul(8)).is_err() {
        return Err(FormatError::content(
            path,
            None,
            format!(
                "data size does not match the header: it announces {bytes_wide} bytes \
                 ({n_wide} samples of {} bytes) but the file holds at most {room}; the \
                 header's dim or datatype is corrupt, or the file is truncated",
                stored_type.size()
            ),
        ));
    }
    let n = n_wide as usize;
    let skipped = std::io::copy(&mut (&mut stream).take(skip), &mut std::io::sink())
        .map_err(|e| FormatError::content(path, None, format!("cannot read NIfTI-1: {e}")))?;
    let (data, got) = if skipped < skip {
        (D::default(), 0)
    } else if let Some(d) = decoded.take() {
        d
    } else {
        read_data(&mut stream, n, stored_type, little, slope, inter).map_err(|e| {
            FormatError::content(path, None, format!("cannot read NIfTI-1 data: {e}"))
        })?
    };
    if got as u128 != bytes_wide {
        return Err(size_mismatch(got as u64, n_wide));
    }
    // read to the end, so that gzip checks its CRC and length trailer (a
    // corrupt stream can inflate without error up to there)
    std::io::copy(&mut stream, &mut std::io::sink())
        .map_err(|e| FormatError::content(path, None, format!("cannot read NIfTI-1 data: {e}")))?;
    let (affine, affine_source) = best_affine(path, &h)?;
    let voxel_size = [h.pixdim[1] as f64, h.pixdim[2] as f64, h.pixdim[3] as f64];
    let description = String::from_utf8_lossy(&h.descrip)
        .trim_end_matches('\0')
        .to_string();
    let parts = VolumeParts {
        dims,
        affine,
        voxel_size,
        header: HeaderFacts {
            stored_type,
            scl_slope: slope,
            scl_inter: inter,
            qform_code: h.qform_code,
            sform_code: h.sform_code,
            affine_source,
            description,
            little_endian: little,
        },
    };
    Ok((data, parts))
}

/// Rejects NIfTI-2 and non-NIfTI files with a clear message before the crate
/// tries to interpret them.
fn check_magic(path: &Path) -> Result<()> {
    let file = std::fs::File::open(path).map_err(|e| FormatError::os(path, e))?;
    let mut head = [0u8; 348];
    let gz = path.to_string_lossy().ends_with(".gz");
    let got = if gz {
        read_full(&mut flate2::read::GzDecoder::new(file), &mut head)
    } else {
        read_full(&mut std::io::BufReader::new(file), &mut head)
    }
    .map_err(|e| FormatError::content(path, None, format!("cannot read the header: {e}")))?;
    if got < 348 {
        return Err(FormatError::content(
            path,
            None,
            format!("file too short for a NIfTI-1 header ({got} bytes < 348)"),
        ));
    }
    let sizeof_le = i32::from_le_bytes(head[0..4].try_into().unwrap());
    let sizeof_be = i32::from_be_bytes(head[0..4].try_into().unwrap());
    if sizeof_le == 540 || sizeof_be == 540 {
        return Err(FormatError::content(
            path,
            None,
            "this is a NIfTI-2 file; only NIfTI-1 is supported (convert with nibabel: nib.Nifti1Image(img.dataobj, img.affine))",
        ));
    }
    if sizeof_le != 348 && sizeof_be != 348 {
        return Err(FormatError::content(
            path,
            None,
            "not a NIfTI-1 file (sizeof_hdr is not 348)",
        ));
    }
    if &head[344..347] != b"n+1" {
        return Err(FormatError::content(
            path,
            None,
            "not a single-file NIfTI-1 image (magic is not \"n+1\"); .hdr/.img pairs are not supported",
        ));
    }
    check_dims(path, &head, sizeof_le == 348)
}

/// The header's `dim` read in the byte order `sizeof_hdr` gives (the NIfTI-1
/// rule; the `nifti` crate guesses the order from `dim[0]`, so `dim[0] = 9`
/// came out byte-swapped as 2304 and `dim[1] = 0` was blamed on `dim[0]`):
/// `dim[0]` must be 1–7 and each used size at least 1 (issue 16 §4).
fn check_dims(path: &Path, head: &[u8; 348], little: bool) -> Result<()> {
    let dim: Vec<i16> = (0..8)
        .map(|k| {
            let b = [head[40 + 2 * k], head[41 + 2 * k]];
            if little {
                i16::from_le_bytes(b)
            } else {
                i16::from_be_bytes(b)
            }
        })
        .collect();
    let bad = |m: String| Err(FormatError::content(path, None, m));
    if !(1..=7).contains(&dim[0]) {
        return bad(format!(
            "header dim[0] = {}: the number of dimensions must be 1 to 7 (dim = {:?})",
            dim[0], dim
        ));
    }
    for k in 1..=dim[0] as usize {
        if dim[k] < 1 {
            return bad(format!(
                "header dim[{k}] = {}: every image size must be at least 1 (dim = {:?}); the header is corrupt",
                dim[k], dim
            ));
        }
    }
    Ok(())
}

fn read_full(r: &mut dyn Read, buf: &mut [u8]) -> std::io::Result<usize> {
    let mut got = 0;
    while got < buf.len() {
        let k = r.read(&mut buf[got..])?;
        if k == 0 {
            break;
        }
        got += k;
    }
    Ok(got)
}

/// The slope/intercept to apply: the standard says a slope of 0 means no scaling;
/// nibabel also treats NaN/inf as unset.
fn applied_scaling(slope: f32, inter: f32) -> (f64, f64) {
    if slope == 0.0 || !slope.is_finite() {
        (1.0, 0.0)
    } else {
        let inter = if inter.is_finite() { inter as f64 } else { 0.0 };
        (slope as f64, inter)
    }
}

/// Reads `n` samples from `r` and converts them to `f64`, returning them with
/// the number of bytes read (less than `n · size` if the stream ended early).
fn read_samples(
    r: &mut (dyn Read + Send),
    n: usize,
    t: StoredType,
    little: bool,
    slope: f64,
    inter: f64,
) -> std::io::Result<(Vec<f64>, usize)> {
    read_pipelined(r, n, t.size(), &|o: &mut [f64], b: &[u8]| {
        convert_into(o, b, t, little, slope, inter)
    })
}

/// As [`read_samples`], but uint8, int16, uint16, float32 and float64 samples
/// are kept in their type (native byte order, no scaling); the other types
/// are converted to `f64` with the scaling applied.
fn read_stored_samples(
    r: &mut (dyn Read + Send),
    n: usize,
    t: StoredType,
    little: bool,
    slope: f64,
    inter: f64,
) -> std::io::Result<(StoredSamples, usize)> {
    macro_rules! keep {
        ($variant:ident, $ty:ty, $n:expr) => {{
            let (v, got) = read_pipelined(r, n, $n, &|o: &mut [$ty], b: &[u8]| {
                for (x, c) in o.iter_mut().zip(b.chunks_exact($n)) {
                    let c: [u8; $n] = c.try_into().unwrap();
                    *x = if little {
                        <$ty>::from_le_bytes(c)
                    } else {
                        <$ty>::from_be_bytes(c)
                    };
                }
            })?;
            Ok((StoredSamples::$variant(v), got))
        }};
    }
    match t {
        StoredType::U8 => keep!(U8, u8, 1),
        StoredType::I16 => keep!(I16, i16, 2),
        StoredType::U16 => keep!(U16, u16, 2),
        StoredType::F32 => keep!(F32, f32, 4),
        StoredType::F64 => keep!(F64, f64, 8),
        _ => read_samples(r, n, t, little, slope, inter).map(|(v, g)| (StoredSamples::F64(v), g)),
    }
}

/// Reads `n` samples of `size` bytes from `r` into a new vector through
/// `convert(out_run, bytes)`, returning them with the number of bytes read
/// (less than `n · size` if the stream ended early).
///
/// Decompression (gzip) is sequential; the conversion and the page faults of
/// the output run on the other threads, one chunk behind, so reading a
/// `.nii.gz` costs about its inflate time alone.
fn read_pipelined<T: Copy + Default + Send>(
    r: &mut (dyn Read + Send),
    n: usize,
    size: usize,
    convert: &(dyn Fn(&mut [T], &[u8]) + Sync),
) -> std::io::Result<(Vec<T>, usize)> {
    const CHUNK: usize = 1 << 18;
    let mut out = vec![T::default(); n];
    let mut got_total = 0;
    let (give_back, free) = std::sync::mpsc::channel::<Vec<u8>>();
    let mut result = Ok(());
    rayon::scope(|s| {
        let free = free; // moved in: a Receiver is Send but not Sync
        let mut rest: &mut [T] = &mut out;
        while !rest.is_empty() {
            let take = rest.len().min(CHUNK);
            // a buffer the converters have finished with, else a new one (never
            // wait for one: with one thread the converters run only at the end)
            let mut buf = free.try_recv().unwrap_or_default();
            buf.resize(take * size, 0);
            let got = match read_full(r, &mut buf) {
                Ok(g) => g,
                Err(e) => {
                    result = Err(e);
                    break;
                }
            };
            got_total += got;
            let (head, tail) = std::mem::take(&mut rest).split_at_mut(take);
            rest = tail;
            let whole = got / size;
            let give_back = give_back.clone();
            s.spawn(move |_| {
                convert(&mut head[..whole], &buf[..whole * size]);
                let _ = give_back.send(buf);
            });
            if got < take * size {
                break;
            }
        }
    });
    result.map(|()| (out, got_total))
}

/// Decodes, converts and scales one run of samples (`o.len()` of them).
fn convert_into(o: &mut [f64], r: &[u8], t: StoredType, little: bool, slope: f64, inter: f64) {
    let scale = slope != 1.0 || inter != 0.0;
    macro_rules! conv {
        ($ty:ty, $n:expr) => {
            for (x, c) in o.iter_mut().zip(r.chunks_exact($n)) {
                let b: [u8; $n] = c.try_into().unwrap();
                *x = if little {
                    <$ty>::from_le_bytes(b)
                } else {
                    <$ty>::from_be_bytes(b)
                } as f64;
            }
        };
    }
    match t {
        StoredType::U8 => o.iter_mut().zip(r).for_each(|(x, &v)| *x = v as f64),
        StoredType::I8 => o.iter_mut().zip(r).for_each(|(x, &v)| *x = v as i8 as f64),
        StoredType::I16 => conv!(i16, 2),
        StoredType::U16 => conv!(u16, 2),
        StoredType::I32 => conv!(i32, 4),
        StoredType::U32 => conv!(u32, 4),
        StoredType::I64 => conv!(i64, 8),
        StoredType::U64 => conv!(u64, 8),
        StoredType::F32 => conv!(f32, 4),
        StoredType::F64 => conv!(f64, 8),
        StoredType::Rgb24 => unreachable!("rejected by read_volume"),
    }
    if scale {
        for x in o.iter_mut() {
            *x = *x * slope + inter;
        }
    }
}

fn best_affine(path: &Path, h: &nifti::NiftiHeader) -> Result<(Matrix4<f64>, AffineSource)> {
    if h.sform_code > 0 {
        let a: Matrix4<f64> = h.sform_affine();
        if a.iter().all(|v| v.is_finite()) && a.fixed_view::<3, 3>(0, 0).determinant() != 0.0 {
            return Ok((a, AffineSource::Sform));
        }
        return Err(FormatError::content(
            path,
            None,
            "sform_code > 0 but the srow_x/y/z rows are singular or not finite; fix the header (e.g. nibabel img.set_sform(None, code=0))",
        ));
    }
    if h.qform_code > 0 {
        // The nifti crate panics on negative pixdim or qfac other than ±1; check
        // first. The standard says qfac = 0 is to be read as 1.
        if h.pixdim[1..4]
            .iter()
            .any(|&p| p.is_nan() || p <= 0.0 || !p.is_finite())
        {
            return Err(FormatError::content(
                path,
                None,
                format!(
                    "qform_code > 0 but the voxel sizes pixdim[1..4] = {:?} are not all positive",
                    &h.pixdim[1..4]
                ),
            ));
        }
        // ... and on a quaternion whose b² + c² + d² exceeds 1 (beyond the
        // crate's 3 f32 epsilons, as nibabel refuses it): check that too
        let (qb, qc, qd) = (h.quatern_b as f64, h.quatern_c as f64, h.quatern_d as f64);
        let norm2 = qb * qb + qc * qc + qd * qd;
        if !(norm2.is_finite() && 1.0 - norm2 >= -3.0 * f32::EPSILON as f64) {
            return Err(FormatError::content(
                path,
                None,
                format!(
                    "qform_code > 0 but quatern_b/c/d = ({qb}, {qc}, {qd}) is not the vector part of a unit \
                     quaternion (b² + c² + d² = {norm2} > 1); fix the header (e.g. nibabel img.set_qform(affine))"
                ),
            ));
        }
        let mut hh = h.clone();
        if (hh.pixdim[0].abs() - 1.0).abs() > 1e-6 {
            hh.pixdim[0] = 1.0;
        }
        let a: Matrix4<f64> = hh.qform_affine();
        return Ok((a, AffineSource::Qform));
    }
    // nibabel's base affine: diag(-dx, dy, dz) centred on the volume.
    let d: Vec<f64> = (1..4).map(|i| h.pixdim[i].abs().max(0.0) as f64).collect();
    let d: Vec<f64> = d.iter().map(|&v| if v > 0.0 { v } else { 1.0 }).collect();
    let n: Vec<f64> = (1..4).map(|i| h.dim[i].max(1) as f64).collect();
    let mut a = Matrix4::identity();
    a[(0, 0)] = -d[0];
    a[(1, 1)] = d[1];
    a[(2, 2)] = d[2];
    a[(0, 3)] = (n[0] - 1.0) / 2.0 * d[0];
    a[(1, 3)] = -(n[1] - 1.0) / 2.0 * d[1];
    a[(2, 3)] = -(n[2] - 1.0) / 2.0 * d[2];
    Ok((a, AffineSource::Pixdim))
}

/// Sample values to write, borrowed, in file order.
#[derive(Debug, Clone, Copy)]
pub enum Samples<'a> {
    /// Written as uint8.
    U8(&'a [u8]),
    /// Written as int16.
    I16(&'a [i16]),
    /// Written as uint16.
    U16(&'a [u16]),
    /// Written as int32.
    I32(&'a [i32]),
    /// Written as float32.
    F32(&'a [f32]),
    /// Written as float64.
    F64(&'a [f64]),
    /// Interleaved R, G, B per voxel (3 bytes a voxel).
    Rgb24(&'a [u8]),
}

impl Samples<'_> {
    fn stored_type(&self) -> StoredType {
        match self {
            Samples::U8(_) => StoredType::U8,
            Samples::I16(_) => StoredType::I16,
            Samples::U16(_) => StoredType::U16,
            Samples::I32(_) => StoredType::I32,
            Samples::F32(_) => StoredType::F32,
            Samples::F64(_) => StoredType::F64,
            Samples::Rgb24(_) => StoredType::Rgb24,
        }
    }

    fn len(&self) -> usize {
        match self {
            Samples::U8(d) => d.len(),
            Samples::I16(d) => d.len(),
            Samples::U16(d) => d.len(),
            Samples::I32(d) => d.len(),
            Samples::F32(d) => d.len(),
            Samples::F64(d) => d.len(),
            Samples::Rgb24(d) => d.len() / 3,
        }
    }

    fn write_le(&self, w: &mut dyn Write) -> std::io::Result<()> {
        // Little-endian on every platform pennate runs on; convert in chunks so
        // a 100 MB map is not copied whole.
        macro_rules! put {
            ($d:expr, $n:expr) => {{
                let mut buf = Vec::with_capacity(WRITE_RUN * $n);
                for chunk in $d.chunks(WRITE_RUN) {
                    buf.clear();
                    for v in chunk {
                        buf.extend_from_slice(&v.to_le_bytes());
                    }
                    w.write_all(&buf)?;
                }
                Ok(())
            }};
        }
        match self {
            Samples::U8(d) | Samples::Rgb24(d) => w.write_all(d),
            Samples::I16(d) => put!(d, 2),
            Samples::U16(d) => put!(d, 2),
            Samples::I32(d) => put!(d, 4),
            Samples::F32(d) => put!(d, 4),
            Samples::F64(d) => put!(d, 8),
        }
    }
}

/// Samples per write of [`write_volume`] for types it converts (uint8 and
/// RGB24 go in one write): a `.nii.gz` [`SlabWriter`] feeds its encoder in
/// the same writes, so that the bytes are the same.
const WRITE_RUN: usize = 8192;

/// What to write besides the samples.
#[derive(Debug, Clone)]
pub struct WriteOptions {
    /// Voxel → scanner mm (written into sform and qform).
    pub affine: Matrix4<f64>,
    /// qform/sform codes (1 = scanner, 2 = aligned); the input's codes are kept
    /// by callers so viewers treat the outputs like the input.
    pub qform_code: i16,
    /// `sform_code` (see `qform_code`).
    pub sform_code: i16,
    /// `descrip`, at most 79 bytes (longer text is cut).
    pub description: String,
    /// `scl_slope`, `scl_inter` written into the header (1, 0 for none).
    pub scl_slope: f32,
    /// `scl_inter` (see `scl_slope`).
    pub scl_inter: f32,
    /// NIfTI intent code (e.g. 1005 symmetric matrix, 1007 vector, 2001 label);
    /// 0 for none.
    pub intent_code: i16,
    /// `intent_name`, at most 15 bytes.
    pub intent_name: String,
}

impl WriteOptions {
    /// Scanner-frame codes, no scaling, no intent.
    pub fn new(affine: Matrix4<f64>) -> Self {
        WriteOptions {
            affine,
            qform_code: 1,
            sform_code: 1,
            description: String::new(),
            scl_slope: 1.0,
            scl_inter: 0.0,
            intent_code: 0,
            intent_name: String::new(),
        }
    }
}

/// Writes a 3D (`dims[3] == 1`) or 4D NIfTI-1 image; `.nii.gz` names are gzipped
/// (fast compression level). Goes through [`write_atomic`].
pub fn write_volume(
    path: &Path,
    dims: [usize; 4],
    samples: Samples<'_>,
    opt: &WriteOptions,
) -> Result<()> {
    let n: usize = dims.iter().product();
    if samples.len() != n {
        return Err(FormatError::content(
            path,
            None,
            format!(
                "internal: {} samples for an image of {:?} ({} voxels)",
                samples.len(),
                dims,
                n
            ),
        ));
    }
    if dims.iter().any(|&d| d == 0 || d > i16::MAX as usize) {
        return Err(FormatError::content(
            path,
            None,
            format!("dimensions {dims:?} cannot be stored in NIfTI-1 (1..=32767)"),
        ));
    }
    let header = header_bytes(dims, samples.stored_type(), opt);
    let gz = path.to_string_lossy().ends_with(".gz");
    write_atomic(path, |w| {
        if gz {
            let mut enc = flate2::write::GzEncoder::new(w, flate2::Compression::fast());
            enc.write_all(&header)?;
            samples.write_le(&mut enc)?;
            enc.finish()?;
            Ok(())
        } else {
            w.write_all(&header)?;
            samples.write_le(w)
        }
    })
    .map_err(|e| FormatError::os(path, e))
}

/// A NIfTI-1 image written slab by slab while its samples are computed
/// (`pennate dti fit` writes each slice as soon as it is fitted): the header
/// first, then [`SlabWriter::write`] puts runs of voxels of one component at
/// their place, from any thread. The bytes are those [`write_volume`] writes
/// for the same samples — for a `.nii.gz` name too, gzipped in file order as
/// the runs arrive ([`crate::gz_stream::OrderedGz`]) — and the file appears at
/// [`crate::atomic::commit_all`] of what [`SlabWriter::finish`] returns. In an
/// uncompressed file, parts never written read as zero; a `.nii.gz` with parts
/// missing is an error at [`SlabWriter::finish`].
#[derive(Debug)]
pub struct SlabWriter {
    target: SlabTarget,
    voxels: usize,
    components: usize,
    stored: StoredType,
}

/// Where a [`SlabWriter`]'s bytes go.
#[derive(Debug)]
enum SlabTarget {
    /// `.nii`: written in place (`pwrite`).
    Plain(crate::atomic::PositionalFile),
    /// `.nii.gz`: compressed in file order (boxed: its locks and buffers
    /// are much larger than a file handle).
    Gzip {
        path: std::path::PathBuf,
        gz: Box<crate::gz_stream::OrderedGz>,
    },
}

/// The stored types a [`SlabWriter`] writes.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum SlabType {
    /// float32.
    F32,
    /// uint8.
    U8,
    /// RGB24 (3 bytes per voxel).
    Rgb24,
}

impl SlabWriter {
    /// Creates `path` (`.nii`, or `.nii.gz` for a gzipped file at
    /// [`write_volume`]'s level) for a `dims` image.
    pub fn create(
        path: &Path,
        dims: [usize; 4],
        stored: SlabType,
        opt: &WriteOptions,
    ) -> Result<SlabWriter> {
        let stored = match stored {
            SlabType::F32 => StoredType::F32,
            SlabType::U8 => StoredType::U8,
            SlabType::Rgb24 => StoredType::Rgb24,
        };
        if dims.iter().any(|&d| d == 0 || d > i16::MAX as usize) {
            return Err(FormatError::content(
                path,
                None,
                format!("internal: a slab writer needs 1..=32767 voxels per axis (dims {dims:?})"),
            ));
        }
        let n: usize = dims.iter().product();
        let header = header_bytes(dims, stored, opt);
        let len = (header.len() + n * stored.size()) as u64;
        let os = |e| FormatError::os(path, e);
        let target = if path.to_string_lossy().ends_with(".gz") {
            // write_volume's writes: the header, then runs of WRITE_RUN float32
            // samples, or all the uint8 / RGB24 bytes at once
            let writes = crate::gz_stream::Writes {
                first: header.len(),
                then: match stored {
                    StoredType::U8 | StoredType::Rgb24 => usize::MAX,
                    t => WRITE_RUN * t.size(),
                },
            };
            let gz =
                crate::gz_stream::OrderedGz::create(path, len, flate2::Compression::fast(), writes)
                    .map_err(os)?;
            gz.put(0, header).map_err(os)?;
            SlabTarget::Gzip {
                path: path.to_path_buf(),
                gz: Box::new(gz),
            }
        } else {
            let file = crate::atomic::PositionalFile::create(path, len).map_err(os)?;
            file.write_at(0, &header).map_err(os)?;
            SlabTarget::Plain(file)
        };
        Ok(SlabWriter {
            target,
            voxels: dims[0] * dims[1] * dims[2],
            components: dims[3],
            stored,
        })
    }

    fn path(&self) -> &Path {
        match &self.target {
            SlabTarget::Plain(f) => f.path(),
            SlabTarget::Gzip { path, .. } => path,
        }
    }

    /// Writes `bytes` (little-endian samples of the stored type) of component
    /// `component` starting at voxel `first_voxel`.
    pub fn write(&self, component: usize, first_voxel: usize, bytes: &[u8]) -> Result<()> {
        let size = self.stored.size();
        if component >= self.components
            || !bytes.len().is_multiple_of(size)
            || first_voxel + bytes.len() / size > self.voxels
        {
            return Err(FormatError::content(
                self.path(),
                None,
                format!(
                    "internal: slab of {} bytes at component {component}, voxel {first_voxel}",
                    bytes.len()
                ),
            ));
        }
        let offset = 352 + ((component * self.voxels + first_voxel) * size) as u64;
        match &self.target {
            SlabTarget::Plain(f) => f.write_at(offset, bytes),
            SlabTarget::Gzip { gz, .. } => gz.put(offset, bytes.to_vec()),
        }
        .map_err(|e| FormatError::os(self.path(), e))
    }

    /// [`SlabWriter::write`] of float32 values: `values` in the file's byte
    /// order (little-endian, as [`write_volume`] writes), into `scratch`
    /// (reused between calls, so a slice costs no allocation).
    pub fn write_f32(
        &self,
        component: usize,
        first_voxel: usize,
        values: &[f32],
        scratch: &mut Vec<u8>,
    ) -> Result<()> {
        scratch.clear();
        scratch.resize(4 * values.len(), 0);
        // chunk by chunk, not `extend` per value: the loop becomes a copy
        for (b, x) in scratch.chunks_exact_mut(4).zip(values) {
            b.copy_from_slice(&x.to_le_bytes());
        }
        self.write(component, first_voxel, scratch)
    }

    /// The temporary file, for [`crate::atomic::commit_all`]: a `.nii.gz`'s
    /// stream is ended here, and refused (its temporary file removed) if a
    /// part of the image was never written.
    pub fn finish(self) -> Result<crate::atomic::PositionalFile> {
        match self.target {
            SlabTarget::Plain(f) => Ok(f),
            SlabTarget::Gzip { path, gz } => gz.finish().map_err(|e| FormatError::os(&path, e)),
        }
    }
}

/// The 348-byte header plus the 4-byte "no extension" flag (`vox_offset` 352).
fn header_bytes(dims: [usize; 4], t: StoredType, opt: &WriteOptions) -> Vec<u8> {
    let mut h = nifti::NiftiHeader::default();
    let a = &opt.affine;
    h.set_sform(a, nifti::XForm::ScannerAnat);
    h.set_qform(a, nifti::XForm::ScannerAnat);
    let m3: Matrix3<f64> = a.fixed_view::<3, 3>(0, 0).into_owned();
    let zooms: Vec<f64> = (0..3).map(|c| m3.column(c).norm()).collect();

    let mut b = vec![0u8; 352];
    let put_i32 = |b: &mut Vec<u8>, o: usize, v: i32| b[o..o + 4].copy_from_slice(&v.to_le_bytes());
    let put_i16 = |b: &mut Vec<u8>, o: usize, v: i16| b[o..o + 2].copy_from_slice(&v.to_le_bytes());
    let put_f32 = |b: &mut Vec<u8>, o: usize, v: f32| b[o..o + 4].copy_from_slice(&v.to_le_bytes());
    put_i32(&mut b, 0, 348);
    b[38] = b'r';
    let ndim = if dims[3] > 1 { 4 } else { 3 };
    put_i16(&mut b, 40, ndim);
    for (i, d) in dims.iter().enumerate() {
        put_i16(&mut b, 42 + 2 * i, *d as i16);
    }
    for i in 4..7 {
        put_i16(&mut b, 42 + 2 * i, 1);
    }
    put_i16(&mut b, 68, opt.intent_code);
    put_i16(&mut b, 70, t.code());
    put_i16(&mut b, 72, (t.size() * 8) as i16);
    put_f32(&mut b, 76, h.pixdim[0]); // qfac from set_qform
    for (i, z) in zooms.iter().enumerate() {
        put_f32(&mut b, 80 + 4 * i, *z as f32);
    }
    put_f32(&mut b, 92, 1.0);
    put_f32(&mut b, 108, 352.0);
    put_f32(&mut b, 112, opt.scl_slope);
    put_f32(&mut b, 116, opt.scl_inter);
    b[123] = 2 | 8; // mm, s
    let d = opt.description.as_bytes();
    let dn = d.len().min(79);
    b[148..148 + dn].copy_from_slice(&d[..dn]);
    put_i16(&mut b, 252, opt.qform_code);
    put_i16(&mut b, 254, opt.sform_code);
    put_f32(&mut b, 256, h.quatern_b);
    put_f32(&mut b, 260, h.quatern_c);
    put_f32(&mut b, 264, h.quatern_d);
    put_f32(&mut b, 268, h.quatern_x);
    put_f32(&mut b, 272, h.quatern_y);
    put_f32(&mut b, 276, h.quatern_z);
    for c in 0..4 {
        put_f32(&mut b, 280 + 4 * c, h.srow_x[c]);
        put_f32(&mut b, 296 + 4 * c, h.srow_y[c]);
        put_f32(&mut b, 312 + 4 * c, h.srow_z[c]);
    }
    let nm = opt.intent_name.as_bytes();
    let nn = nm.len().min(15);
    b[328..328 + nn].copy_from_slice(&nm[..nn]);
    b[344..348].copy_from_slice(b"n+1\0");
    // bytes 348..352: extension flag, all zero = no extensions.
    b
}

#[cfg(test)]
mod header_dim_tests {
    use super::*;

    /// A written 3D image whose header dims are then corrupted: each is
    /// named as it is, not byte-swapped or blamed on another field.
    #[test]
    fn corrupt_dims_are_named_as_they_are() {
        let dir = std::env::temp_dir().join(format!("pennate-dims-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let path = dir.join("a.nii");
        let data = vec![1.0f64; 2 * 3 * 4];
        write_volume(
            &path,
            [2, 3, 4, 1],
            Samples::F64(&data),
            &WriteOptions::new(Matrix4::identity()),
        )
        .unwrap();
        let good = std::fs::read(&path).unwrap();
        assert!(read_volume(&path).is_ok());
        for (offset, value, words) in [
            (40, 9i16, "dim[0] = 9"),
            (42, 0, "dim[1] = 0"),
            (44, -3, "dim[2] = -3"),
            (40, 0, "dim[0] = 0"),
        ] {
            let mut b = good.clone();
            b[offset..offset + 2].copy_from_slice(&value.to_le_bytes());
            std::fs::write(&path, &b).unwrap();
            let e = read_volume(&path).unwrap_err().to_string();
            assert!(e.contains(words) && e.contains("a.nii"), "{words}: {e}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}

#[cfg(test)]
mod in_place_tests {
    use super::*;
    use std::io::Write;

    fn gz(raw: &[u8]) -> Vec<u8> {
        let mut e = flate2::write::GzEncoder::new(Vec::new(), flate2::Compression::new(6));
        e.write_all(raw).unwrap();
        e.finish().unwrap()
    }

    /// Which `.nii.gz` files take the in-place inflate: one member of a kept
    /// type in this machine's byte order does (the samples at the vector's
    /// start, the header bytes kept for the header parse); int32, a
    /// multi-member stream and a corrupt one do not (they are streamed, and
    /// `tests/nifti_stored.rs` checks what they give).
    #[test]
    fn only_one_member_of_a_kept_type_is_inflated_in_place() {
        let dir = tempfile::tempdir().unwrap();
        let dims = [4, 3, 2, 2];
        let i16s: Vec<i16> = (0..48).map(|i| i * 301 - 7000).collect();
        let i32s: Vec<i32> = (0..48).map(|i| i * 301 - 7000).collect();
        let o = WriteOptions::new(Matrix4::identity());
        let (a, b) = (dir.path().join("a.nii"), dir.path().join("b.nii"));
        write_volume(&a, dims, Samples::I16(&i16s), &o).unwrap();
        write_volume(&b, dims, Samples::I32(&i32s), &o).unwrap();
        let (a, b) = (std::fs::read(&a).unwrap(), std::fs::read(&b).unwrap());
        match decode_stored_whole(&gz(&a), None) {
            Some(Input::Decoded(head, StoredSamples::I16(v), got)) => {
                assert_eq!(v, i16s);
                assert_eq!(got, 96);
                assert_eq!(head.get_ref()[..], a[..352]);
            }
            _ => panic!("one int16 member is not inflated in place"),
        }
        assert!(decode_stored_whole(&gz(&b), None).is_none(), "int32");
        let mut two = gz(&a[..200]);
        two.extend(gz(&a[200..]));
        assert!(decode_stored_whole(&two, None).is_none(), "two members");
        let mut corrupt = gz(&a);
        let k = corrupt.len() - 8;
        corrupt[k] ^= 1;
        assert!(decode_stored_whole(&corrupt, None).is_none(), "wrong CRC");
    }

    /// The vector made from the file's first compressed bytes (on the
    /// second thread while the rest is read) is the one the samples are
    /// inflated into; one of another type or length is not used, and the
    /// samples are the same either way; a head without the whole header, or
    /// of a type not kept, prepares nothing.
    #[test]
    fn a_vector_prepared_from_the_first_bytes_is_the_one_inflated_into() {
        use crate::gunzip::{HEAD_BYTES, whole_len};
        let dir = tempfile::tempdir().unwrap();
        let dims = [40, 30, 20, 3];
        let i16s: Vec<i16> = (0..72_000)
            .map(|i| ((i * 7919) % 65_521 - 32_000) as i16)
            .collect();
        let i32s: Vec<i32> = (0..48).collect();
        let o = WriteOptions::new(Matrix4::identity());
        let (a, b) = (dir.path().join("a.nii"), dir.path().join("b.nii"));
        write_volume(&a, dims, Samples::I16(&i16s), &o).unwrap();
        write_volume(&b, [4, 3, 2, 2], Samples::I32(&i32s), &o).unwrap();
        let (a, b) = (
            gz(&std::fs::read(&a).unwrap()),
            gz(&std::fs::read(&b).unwrap()),
        );
        assert!(
            a.len() > HEAD_BYTES,
            "the test file must be longer than the head"
        );
        let isize = u32::from_le_bytes(a[a.len() - 4..].try_into().unwrap()) as u64;
        let prepared = prepare_stored(&a[..HEAD_BYTES], a.len() as u64, isize);
        let Some(StoredSamples::I16(v)) = prepared else {
            panic!("no int16 vector prepared");
        };
        assert_eq!(v.len(), whole_len::<i16>(a.len() as u64, isize).unwrap());
        assert!(v.iter().all(|&x| x == 0));
        let ptr = v.as_ptr();
        match decode_stored_whole(&a, Some(StoredSamples::I16(v))) {
            Some(Input::Decoded(_, StoredSamples::I16(got), _)) => {
                assert_eq!(got, i16s);
                assert_eq!(got.as_ptr(), ptr, "the prepared vector was not used");
            }
            _ => panic!("not inflated in place with a prepared vector"),
        }
        for other in [
            StoredSamples::U8(vec![0; 10]),
            StoredSamples::I16(vec![0; 10]),
        ] {
            match decode_stored_whole(&a, Some(other)) {
                Some(Input::Decoded(_, StoredSamples::I16(got), _)) => assert_eq!(got, i16s),
                _ => panic!("not inflated in place beside an unfit vector"),
            }
        }
        assert!(
            prepare_stored(&a[..20], a.len() as u64, isize).is_none(),
            "short head"
        );
        // a trailer that disagrees with the header (a truncated or corrupt
        // file) gets no buffer faulted in
        for wrong in [isize - 2, isize + 2, 1 << 29] {
            assert!(
                prepare_stored(&a[..HEAD_BYTES], a.len() as u64, wrong).is_none(),
                "ISIZE {wrong} against the header's {isize}"
            );
        }
        let isize_b = u32::from_le_bytes(b[b.len() - 4..].try_into().unwrap()) as u64;
        assert!(
            prepare_stored(&b, b.len() as u64, isize_b).is_none(),
            "int32"
        );
    }

    /// Every kept type takes the in-place path, with its data at 352 and at
    /// an odd offset (353: the samples are moved down unaligned), and gives
    /// the samples written.
    #[test]
    fn every_kept_type_is_inflated_in_place_at_any_offset() {
        let dir = tempfile::tempdir().unwrap();
        let dims = [4, 3, 2, 2];
        let u8s: Vec<u8> = (0..48).map(|i| (i * 5) as u8).collect();
        let i16s: Vec<i16> = (0..48).map(|i| i * 301 - 7000).collect();
        let u16s: Vec<u16> = (0..48).map(|i| i * 1301).collect();
        let f32s: Vec<f32> = (0..48).map(|i| i as f32 * 0.37 - 3.0).collect();
        let f64s: Vec<f64> = (0..48).map(|i| i as f64 * 0.37e-3 - 3.0).collect();
        let o = WriteOptions::new(Matrix4::identity());
        let cases: [(&str, Samples); 5] = [
            ("u8", Samples::U8(&u8s)),
            ("i16", Samples::I16(&i16s)),
            ("u16", Samples::U16(&u16s)),
            ("f32", Samples::F32(&f32s)),
            ("f64", Samples::F64(&f64s)),
        ];
        for (name, samples) in cases {
            let path = dir.path().join(format!("{name}.nii"));
            write_volume(&path, dims, samples, &o).unwrap();
            let at_352 = std::fs::read(&path).unwrap();
            // vox_offset (float32 at byte 108) 353, one byte more before the data
            let mut at_353 = at_352.clone();
            at_353[108..112].copy_from_slice(&353f32.to_le_bytes());
            at_353.insert(352, 0);
            for (offset, bytes) in [(352, &at_352), (353, &at_353)] {
                let Some(Input::Decoded(_, got, n)) = decode_stored_whole(&gz(bytes), None) else {
                    panic!("{name} at {offset}: not inflated in place");
                };
                let same = match got {
                    StoredSamples::U8(v) => v == u8s,
                    StoredSamples::I16(v) => v == i16s,
                    StoredSamples::U16(v) => v == u16s,
                    StoredSamples::F32(v) => v == f32s,
                    StoredSamples::F64(v) => v == f64s,
                };
                assert!(same, "{name} at {offset}: other samples");
                assert_eq!(n, bytes.len() - offset, "{name} at {offset}");
            }
        }
    }
}
