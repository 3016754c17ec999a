//! Triangle surfaces as STL files (ASCII and binary), the format segmentation
//! tools (3D Slicer, ITK-SNAP, MeshLab) export a surface in; `pennate dti
//! architecture --aponeurosis-surface` reads an aponeurosis from one.
//!
//! STL has no units and no frame: pennate reads the coordinates as scanner
//! (world) millimetres, the frame of the other aponeurosis inputs. The facet
//! normals in the file are not used (many exporters write zeros); a
//! triangle's orientation is that of its vertex order.
//!
//! **ASCII** (the first word `solid`, and a size that is not that of a binary
//! file of the count its header states):
//!
//! ```text
//! solid aponeurosis
//!   facet normal 0 0 1
//!     outer loop
//!       vertex 0 0 0
//!       vertex 10 0 0
//!       vertex 0 10 0
//!     endloop
//!   endfacet
//! endsolid aponeurosis
//! ```
//!
//! **Binary**: an 80-byte header, the triangle count (u32, little endian), then
//! per triangle 50 bytes: the normal and three vertices as float32 little
//! endian, and a 2-byte attribute (ignored). The file size must be
//! `84 + 50 × count`.
//!
//! Errors name the file and the line (ASCII) or the triangle (binary, counted
//! from 1); a file without triangles, a coordinate that is not finite, and a
//! truncated or over-long binary file are refused.
//!
//! Written by hand: the format is a few lines, and the STL crates on crates.io
//! either panic on malformed input or do not report where it is malformed.

use std::path::Path;

use crate::atomic::write_atomic;
use crate::{FormatError, Result};

/// A triangle: three vertices, mm.
pub type Triangle = [[f64; 3]; 3];

/// How [`write_stl`] encodes the file.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum StlEncoding {
    /// Text, 17 significant digits per coordinate (exact round trip).
    Ascii,
    /// Binary, float32 coordinates.
    Binary,
}

/// Reads the triangles of an ASCII or binary STL file.
pub fn read_stl(path: &Path) -> Result<Vec<Triangle>> {
    let bytes = std::fs::read(path).map_err(|e| FormatError::os(path, e))?;
    let triangles = if is_binary(&bytes) {
        read_binary(path, &bytes)?
    } else if bytes.trim_ascii_start().starts_with(b"solid") {
        let text = std::str::from_utf8(&bytes).map_err(|e| {
            FormatError::content(
                path,
                None,
                format!(
                    "begins like an ASCII STL file ('solid') but is not text (byte {}), and its size ({} bytes) is not that of a binary STL file",
                    e.valid_up_to(),
                    bytes.len()
                ),
            )
        })?;
        read_ascii(path, text)?
    } else {
        return Err(FormatError::content(
            path,
            None,
            binary_size_message(&bytes),
        ));
    };
    if triangles.is_empty() {
        return Err(FormatError::content(
            path,
            None,
            "the file holds no triangle; an aponeurosis surface needs at least one",
        ));
    }
    Ok(triangles)
}

/// A binary file: its size is exactly that its stated count implies.
fn is_binary(bytes: &[u8]) -> bool {
    bytes.len() >= 84 && {
        let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as u64;
        bytes.len() as u64 == 84 + 50 * n
    }
}

fn binary_size_message(bytes: &[u8]) -> String {
    if bytes.len() < 84 {
        return format!(
            "not an STL file: it does not begin with 'solid' (ASCII) and at {} bytes is shorter than a binary STL header (84 bytes)",
            bytes.len()
        );
    }
    let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as u64;
    let expected = 84 + 50 * n;
    let whole = (bytes.len() as u64).saturating_sub(84) / 50;
    format!(
        "binary STL header states {n} triangles ({expected} bytes) but the file has {} bytes ({whole} whole triangles): truncated or not an STL file; re-export it",
        bytes.len()
    )
}

fn read_binary(path: &Path, bytes: &[u8]) -> Result<Vec<Triangle>> {
    let n = u32::from_le_bytes(bytes[80..84].try_into().unwrap()) as usize;
    let f32_at = |at: usize| f32::from_le_bytes(bytes[at..at + 4].try_into().unwrap()) as f64;
    let mut out = Vec::with_capacity(n);
    for t in 0..n {
        let base = 84 + 50 * t + 12; // skip the normal
        let tri: Triangle =
            std::array::from_fn(|v| std::array::from_fn(|c| f32_at(base + 12 * v + 4 * c)));
        if let Some(v) = tri.iter().position(|p| !p.iter().all(|x| x.is_finite())) {
            return Err(FormatError::content(
                path,
                None,
                format!(
                    "triangle {} (of {n}), vertex {}: coordinates {:?} are not finite",
                    t + 1,
                    v + 1,
                    tri[v]
                ),
            ));
        }
        out.push(tri);
    }
    Ok(out)
}

/// Where the ASCII parser is inside a facet.
#[derive(Clone, Copy, PartialEq)]
enum State {
    /// Between facets (after `solid` or `endfacet`).
    Outside,
    /// After `facet normal …`.
    Facet,
    /// After `outer loop`, with this many vertices read.
    Loop(usize),
    /// After `endloop`.
    LoopDone,
    /// After `endsolid`.
    Done,
}

fn read_ascii(path: &Path, text: &str) -> Result<Vec<Triangle>> {
    let mut out = Vec::new();
    let mut state = None;
    let mut tri: Triangle = [[0.0; 3]; 3];
    let mut last = 0;
    for (i, line) in text.lines().enumerate() {
        let ln = i + 1;
        let words: Vec<&str> = line.split_whitespace().collect();
        let Some(&key) = words.first() else {
            continue;
        };
        last = ln;
        let err = |m: String| FormatError::content(path, Some(ln), m);
        let Some(s) = state else {
            if key != "solid" {
                return Err(err(format!("expected 'solid NAME', found '{key}'")));
            }
            state = Some(State::Outside);
            continue;
        };
        state = Some(match (s, key) {
            (State::Outside, "facet") => State::Facet,
            (State::Outside, "endsolid") => State::Done,
            (State::Facet, "outer") => State::Loop(0),
            (State::Loop(k), "vertex") if k < 3 => {
                tri[k] = vertex(&words).map_err(err)?;
                State::Loop(k + 1)
            }
            (State::Loop(3), "endloop") => State::LoopDone,
            (State::Loop(k), "endloop") => {
                return Err(err(format!(
                    "'endloop' after {k} vertices; a facet has exactly 3"
                )));
            }
            (State::Loop(_), "vertex") => {
                return Err(err(
                    "a fourth vertex in one facet; STL facets are triangles".into(),
                ));
            }
            (State::LoopDone, "endfacet") => {
                out.push(tri);
                State::Outside
            }
            (State::Done, _) => {
                return Err(err(format!(
                    "'{key}' after 'endsolid'; one solid per file is read"
                )));
            }
            (s, _) => {
                return Err(err(format!("expected {}, found '{key}'", expected(s))));
            }
        });
    }
    match state {
        Some(State::Done) => Ok(out),
        None => Err(FormatError::content(path, None, "the file is empty")),
        Some(s) => Err(FormatError::content(
            path,
            Some(last),
            format!(
                "the file ends inside the solid (expected {}); truncated?",
                expected(s)
            ),
        )),
    }
}

fn expected(s: State) -> &'static str {
    match s {
        State::Outside => "'facet normal nx ny nz' or 'endsolid'",
        State::Facet => "'outer loop'",
        State::Loop(k) if k < 3 => "'vertex x y z'",
        State::Loop(_) => "'endloop'",
        State::LoopDone => "'endfacet'",
        State::Done => "the end of the file",
    }
}

/// `vertex x y z` → the point.
fn vertex(words: &[&str]) -> std::result::Result<[f64; 3], String> {
    if words.len() != 4 {
        return Err(format!(
            "expected 'vertex x y z' (three numbers), found {} value(s)",
            words.len() - 1
        ));
    }
    let mut p = [0.0; 3];
    for c in 0..3 {
        let w = words[c + 1];
        let v: f64 = w
            .parse()
            .map_err(|_| format!("vertex coordinate '{w}' is not a number"))?;
        if !v.is_finite() {
            return Err(format!("vertex coordinate '{w}' is not finite"));
        }
        p[c] = v;
    }
    Ok(p)
}

/// The unit normal of a triangle by its vertex order (zero for a degenerate
/// one), as written in the facet records.
fn facet_normal(t: &Triangle) -> [f64; 3] {
    let (a, b) = (
        [t[1][0] - t[0][0], t[1][1] - t[0][1], t[1][2] - t[0][2]],
        [t[2][0] - t[0][0], t[2][1] - t[0][1], t[2][2] - t[0][2]],
    );
    let n = [
        a[1] * b[2] - a[2] * b[1],
        a[2] * b[0] - a[0] * b[2],
        a[0] * b[1] - a[1] * b[0],
    ];
    let l = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
    if l > 0.0 { n.map(|x| x / l) } else { [0.0; 3] }
}

/// Writes triangles (mm) as an STL file named `solid name` (ASCII) or with
/// `name` in the header (binary).
pub fn write_stl(
    path: &Path,
    name: &str,
    triangles: &[Triangle],
    encoding: StlEncoding,
) -> Result<()> {
    if let Some(t) = triangles
        .iter()
        .position(|t| !t.iter().flatten().all(|x| x.is_finite()))
    {
        return Err(FormatError::content(
            path,
            None,
            format!("triangle {} has a coordinate that is not finite", t + 1),
        ));
    }
    let bytes = match encoding {
        StlEncoding::Ascii => ascii_bytes(name, triangles).into_bytes(),
        StlEncoding::Binary => binary_bytes(path, name, triangles)?,
    };
    write_atomic(path, |w| w.write_all(&bytes)).map_err(|e| FormatError::os(path, e))
}

fn ascii_bytes(name: &str, triangles: &[Triangle]) -> String {
    use std::fmt::Write;
    let mut s = format!("solid {name}\n");
    for t in triangles {
        let n = facet_normal(t);
        let _ = writeln!(s, "  facet normal {:e} {:e} {:e}", n[0], n[1], n[2]);
        s.push_str("    outer loop\n");
        for p in t {
            let _ = writeln!(s, "      vertex {:?} {:?} {:?}", p[0], p[1], p[2]);
        }
        s.push_str("    endloop\n  endfacet\n");
    }
    let _ = writeln!(s, "endsolid {name}");
    s
}

fn binary_bytes(path: &Path, name: &str, triangles: &[Triangle]) -> Result<Vec<u8>> {
    let count = u32::try_from(triangles.len()).map_err(|_| {
        FormatError::content(path, None, "more than 2³² triangles for a binary STL file")
    })?;
    let mut b = Vec::with_capacity(84 + 50 * triangles.len());
    let mut header = [b' '; 80];
    for (h, c) in header.iter_mut().zip(name.bytes()) {
        *h = c;
    }
    // A binary header must not begin with "solid" (readers would take it for text).
    if header.starts_with(b"solid") {
        header[0] = b'_';
    }
    b.extend_from_slice(&header);
    b.extend_from_slice(&count.to_le_bytes());
    for t in triangles {
        for c in facet_normal(t).iter().chain(t.iter().flatten()) {
            b.extend_from_slice(&(*c as f32).to_le_bytes());
        }
        b.extend_from_slice(&[0, 0]);
    }
    Ok(b)
}
