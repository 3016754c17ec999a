//! # pennate-io
//!
//! File formats, and nothing but file formats: Zinc/CMGUI EX files (new and legacy),
//! VTK XML files for ParaView, CSV point clouds, NIfTI-1 images, DICOM diffusion
//! tags and gradient tables. This crate turns bytes into the types of
//! `pennate-mesh` (and plain image/array types) and back. It must not contain
//! algorithms — no fitting, no mechanics, no tensor estimation — and every writer
//! goes through [`atomic::write_atomic`] so no half file is ever left behind.

pub mod atomic;
pub mod dicom;
pub mod exdata;
pub mod gradients;
pub mod nifti;
pub mod tck;
pub mod vtk_poly;

use std::path::{Path, PathBuf};

/// An error reading or writing a file: names the file and, for text formats, the
/// 1-based line, and says what was wrong and how to fix it.
#[derive(Debug, thiserror::Error)]
pub enum FormatError {
    /// The operating system refused (missing file, permissions, full disk).
    #[error("{}: {source}", path.display())]
    Os {
        path: PathBuf,
        #[source]
        source: std::io::Error,
    },
    /// The content does not follow the format.
    #[error("{}{}: {message}", path.display(), line.map(|l| format!(":{l}")).unwrap_or_default())]
    Content {
        path: PathBuf,
        line: Option<usize>,
        message: String,
    },
}

impl FormatError {
    /// A content error at `path` (and optionally a 1-based `line`).
    pub fn content(path: &Path, line: Option<usize>, message: impl Into<String>) -> Self {
        FormatError::Content {
            path: path.to_path_buf(),
            line,
            message: message.into(),
        }
    }

    /// An operating-system error at `path`.
    pub fn os(path: &Path, source: std::io::Error) -> Self {
        FormatError::Os {
            path: path.to_path_buf(),
            source,
        }
    }
}

/// Result type of this crate.
pub type Result<T> = std::result::Result<T, FormatError>;
