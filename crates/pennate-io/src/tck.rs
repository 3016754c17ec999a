//! MRtrix track files (`.tck`): a text header (`mrtrix tracks`, key: value lines,
//! `END`) then float32 little-endian x y z triplets in scanner millimetres, each
//! streamline ended by a NaN triplet and the file by an infinity triplet. This is
//! what MRtrix's `tckgen` writes and nibabel's `nibabel.streamlines.load` reads.

use std::path::Path;

use crate::atomic::write_atomic;
use crate::{FormatError, Result};

/// Streamlines in scanner mm plus free-form header entries (key, value).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Tracks {
    /// Streamlines, each a list of points in scanner mm.
    pub streamlines: Vec<Vec<[f64; 3]>>,
    /// Extra header lines (e.g. `("step_size", "0.5")`), written as `key: value`.
    pub properties: Vec<(String, String)>,
}

/// Writes a `.tck` file (Float32LE).
pub fn write_tck(path: &Path, t: &Tracks) -> Result<()> {
    if t.streamlines
        .iter()
        .flatten()
        .flatten()
        .any(|v| !v.is_finite())
    {
        return Err(FormatError::content(
            path,
            None,
            "a streamline point is not finite",
        ));
    }
    check_properties(path, &t.properties)?;
    let head = header("mrtrix tracks", &t.properties, t.streamlines.len());
    write_atomic(path, |w| {
        w.write_all(head.as_bytes())?;
        let mut buf = Vec::with_capacity(1 << 16);
        for s in &t.streamlines {
            for p in s {
                for c in p {
                    buf.extend_from_slice(&(*c as f32).to_le_bytes());
                }
            }
            for _ in 0..3 {
                buf.extend_from_slice(&f32::NAN.to_le_bytes());
            }
            if buf.len() > 1 << 15 {
                w.write_all(&buf)?;
                buf.clear();
            }
        }
        for _ in 0..3 {
            buf.extend_from_slice(&f32::INFINITY.to_le_bytes());
        }
        w.write_all(&buf)
    })
    .map_err(|e| FormatError::os(path, e))
}

/// The text header of a `.tck` or `.tsf` file: `magic`, the entries, the
/// count and datatype, and the data offset, padded with NULs to a multiple of
/// four bytes.
fn header(magic: &str, properties: &[(String, String)], count: usize) -> String {
    let mut head = format!("{magic}\n");
    for (k, v) in properties {
        head += &format!("{k}: {v}\n");
    }
    head += &format!("count: {count}\n");
    head += "datatype: Float32LE\n";
    // The data offset is written in the header itself; pad the number so the
    // header length does not depend on it.
    let fixed = head.len() + "file: . ".len() + 10 + "\nEND\n".len();
    let offset = fixed.div_ceil(4) * 4;
    head += &format!("file: . {offset:010}\nEND\n");
    while head.len() < offset {
        head.push('\0');
    }
    head
}

/// Checks header entries that would break the `key: value` header.
fn check_properties(path: &Path, properties: &[(String, String)]) -> Result<()> {
    for (k, v) in properties {
        if k.contains(':') || k.contains('\n') || v.contains('\n') || k == "END" {
            return Err(FormatError::content(
                path,
                None,
                format!("header entry '{k}' cannot be written"),
            ));
        }
    }
    Ok(())
}

/// Writes an MRtrix track scalar file (`.tsf`, Float32LE): one value per
/// point of each streamline of the matching `.tck` (same order, same point
/// counts), each streamline's values ended by a NaN and the file by an
/// infinity — what `tcksample` writes and `mrview` colours tracks by. A value
/// constant along a tract (its length, its pennation) is repeated on its
/// points.
pub fn write_tsf(path: &Path, scalars: &[Vec<f64>], properties: &[(String, String)]) -> Result<()> {
    if scalars.iter().flatten().any(|v| !v.is_finite()) {
        return Err(FormatError::content(
            path,
            None,
            "a track scalar is not finite",
        ));
    }
    check_properties(path, properties)?;
    let head = header("mrtrix track scalars", properties, scalars.len());
    write_atomic(path, |w| {
        w.write_all(head.as_bytes())?;
        let mut buf = Vec::with_capacity(1 << 16);
        for s in scalars {
            for v in s {
                buf.extend_from_slice(&(*v as f32).to_le_bytes());
            }
            buf.extend_from_slice(&f32::NAN.to_le_bytes());
            if buf.len() > 1 << 15 {
                w.write_all(&buf)?;
                buf.clear();
            }
        }
        buf.extend_from_slice(&f32::INFINITY.to_le_bytes());
        w.write_all(&buf)
    })
    .map_err(|e| FormatError::os(path, e))
}

/// Reads a `.tck` file (Float32/Float64, either byte order).
pub fn read_tck(path: &Path) -> Result<Tracks> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::os(path, e))?;
    let err = |m: String| FormatError::content(path, None, m);
    if !bytes.starts_with(b"mrtrix tracks") {
        return Err(err(
            "not an MRtrix track file (first line is not 'mrtrix tracks')".into(),
        ));
    }
    let mut pos = 0;
    let mut props = Vec::new();
    let mut offset = None;
    let mut dtype = None;
    let mut first = true;
    loop {
        let end = bytes[pos..]
            .iter()
            .position(|&b| b == b'\n')
            .ok_or_else(|| err("header has no END line".into()))?;
        let line = String::from_utf8_lossy(&bytes[pos..pos + end])
            .trim()
            .to_string();
        pos += end + 1;
        if first {
            first = false;
            continue;
        }
        if line == "END" {
            break;
        }
        let (k, v) = line
            .split_once(':')
            .ok_or_else(|| err(format!("header line '{line}' is not 'key: value'")))?;
        let (k, v) = (k.trim().to_string(), v.trim().to_string());
        match k.as_str() {
            "file" => {
                let off = v
                    .split_whitespace()
                    .nth(1)
                    .and_then(|s| s.parse::<usize>().ok());
                offset =
                    Some(off.ok_or_else(|| {
                        err(format!("cannot read the data offset from 'file: {v}'"))
                    })?);
            }
            "datatype" => dtype = Some(v.clone()),
            "count" => {}
            _ => props.push((k, v)),
        }
    }
    let offset = offset.ok_or_else(|| err("header lacks 'file: . OFFSET'".into()))?;
    let dtype = dtype.ok_or_else(|| err("header lacks 'datatype'".into()))?;
    let (size, le) = match dtype.as_str() {
        "Float32LE" => (4, true),
        "Float32BE" => (4, false),
        "Float64LE" => (8, true),
        "Float64BE" => (8, false),
        d => return Err(err(format!("unsupported datatype '{d}'"))),
    };
    if offset > bytes.len() {
        return Err(err("data offset is past the end of the file".into()));
    }
    let vals: Vec<f64> = bytes[offset..]
        .chunks_exact(size)
        .map(|c| match (size, le) {
            (4, true) => f32::from_le_bytes(c.try_into().unwrap()) as f64,
            (4, false) => f32::from_be_bytes(c.try_into().unwrap()) as f64,
            (8, true) => f64::from_le_bytes(c.try_into().unwrap()),
            _ => f64::from_be_bytes(c.try_into().unwrap()),
        })
        .collect();
    let mut streamlines = Vec::new();
    let mut cur = Vec::new();
    let mut ended = false;
    for p in vals.chunks_exact(3) {
        if p.iter().all(|v| v.is_infinite()) {
            ended = true;
            break;
        }
        if p.iter().all(|v| v.is_nan()) {
            streamlines.push(std::mem::take(&mut cur));
        } else {
            cur.push([p[0], p[1], p[2]]);
        }
    }
    if !ended {
        return Err(err(
            "file is truncated (no terminating infinity triplet)".into()
        ));
    }
    Ok(Tracks {
        streamlines,
        properties: props,
    })
}
