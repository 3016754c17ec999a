//! Crash-safe output files: every writer in pennate goes through [`write_atomic`],
//! so a failed or interrupted write never leaves a half file behind and never
//! replaces the destination until the new content is complete.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};

/// Writes a file by streaming into a temporary file in the same directory and
/// renaming it over `path` once `fill` has succeeded and the data is flushed.
///
/// On any error the temporary file is removed and `path` is left untouched.
pub fn write_atomic<F>(path: &Path, fill: F) -> io::Result<()>
where
    F: FnOnce(&mut dyn Write) -> io::Result<()>,
{
    let tmp = temporary_name(path)?;
    let result = (|| {
        let file = fs::File::create(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        // The rename makes the complete file appear at once; an interrupted or
        // failed write leaves the destination untouched. No fsync: it made large
        // outputs (DTI maps, 200 MB) wait on the disk for as long as the whole
        // computation took, and protects only against a power cut, which no tool
        // in this field (DIPY, FSL, Zinc) guards against either.
        drop(w.into_inner().map_err(|e| e.into_error())?);
        fs::rename(&tmp, path)
    })();
    if result.is_err() {
        let _ = fs::remove_file(&tmp);
    }
    result
}

/// Convenience for small outputs that are already in memory.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
}

/// Writes several files that belong together (a mesh, its VTU, its report),
/// each atomically; if one fails, the ones this call already wrote are removed
/// again, so a run leaves all its outputs or none. The error names the file.
pub fn write_all_or_none(files: &[(PathBuf, Vec<u8>)]) -> crate::Result<()> {
    for (k, (path, bytes)) in files.iter().enumerate() {
        if let Err(e) = write_atomic_bytes(path, bytes) {
            for (p, _) in &files[..k] {
                let _ = fs::remove_file(p);
            }
            return Err(crate::FormatError::io(path, e));
        }
    }
    Ok(())
}

/// An output file written in pieces at known offsets (several threads may
/// write at once: `pwrite`), into a temporary file beside `path` that
/// [`PositionalFile::commit`] renames over it. Dropped without a commit, the
/// temporary file is removed and `path` is left untouched.
#[derive(Debug)]
pub struct PositionalFile {
    path: PathBuf,
    tmp: PathBuf,
    file: Option<fs::File>,
}

impl PositionalFile {
    /// Creates the temporary file with `len` bytes (zeros, sparse).
    pub fn create(path: &Path, len: u64) -> io::Result<PositionalFile> {
        let tmp = temporary_name(path)?;
        let file = fs::File::create(&tmp)?;
        let f = PositionalFile {
            path: path.to_path_buf(),
            tmp,
            file: Some(file),
        };
        f.handle().set_len(len)?;
        Ok(f)
    }

    fn handle(&self) -> &fs::File {
        self.file.as_ref().expect("open until committed")
    }

    /// Writes `bytes` at `offset`.
    pub fn write_at(&self, offset: u64, bytes: &[u8]) -> io::Result<()> {
        #[cfg(unix)]
        {
            use std::os::unix::fs::FileExt;
            self.handle().write_all_at(bytes, offset)
        }
        #[cfg(windows)]
        {
            use std::os::windows::fs::FileExt;
            let mut done = 0;
            while done < bytes.len() {
                done += self
                    .handle()
                    .seek_write(&bytes[done..], offset + done as u64)?;
            }
            Ok(())
        }
    }

    /// The destination path.
    pub fn path(&self) -> &Path {
        &self.path
    }

    /// Closes the file and renames it over the destination.
    pub fn commit(mut self) -> io::Result<()> {
        drop(self.file.take());
        fs::rename(&self.tmp, &self.path)
    }
}

impl Drop for PositionalFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            let _ = fs::remove_file(&self.tmp);
        }
    }
}

/// The temporary name of an output: `.NAME.tmpPID` in the same folder.
fn temporary_name(path: &Path) -> io::Result<PathBuf> {
    let dir = match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    };
    let name = path.file_name().ok_or_else(|| {
        io::Error::new(io::ErrorKind::InvalidInput, "output path has no file name")
    })?;
    let mut tmp_name = std::ffi::OsString::from(".");
    tmp_name.push(name);
    tmp_name.push(format!(".tmp{}", std::process::id()));
    Ok(dir.join(tmp_name))
}

/// Commits a set of [`PositionalFile`]s; if one rename fails, those this call
/// already renamed are removed again and the rest dropped (their temporary
/// files removed), so the set appears whole or not at all. The error names
/// the file.
pub fn commit_all(files: Vec<PositionalFile>) -> crate::Result<()> {
    let mut done: Vec<PathBuf> = Vec::new();
    let mut files = files.into_iter();
    while let Some(f) = files.next() {
        let path = f.path().to_path_buf();
        if let Err(e) = f.commit() {
            for p in &done {
                let _ = fs::remove_file(p);
            }
            drop(files);
            return Err(crate::FormatError::io(&path, e));
        }
        done.push(path);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn failed_write_leaves_no_file_and_keeps_old_content() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("out.txt");
        write_atomic_bytes(&p, b"old").unwrap();
        let err = write_atomic(&p, |w| {
            w.write_all(b"partial")?;
            Err(io::Error::other("boom"))
        });
        assert!(err.is_err());
        assert_eq!(fs::read(&p).unwrap(), b"old");
        let leftovers: Vec<_> = fs::read_dir(dir.path()).unwrap().collect();
        assert_eq!(leftovers.len(), 1, "temporary file must be removed");
    }

    #[test]
    fn a_failed_file_of_a_set_removes_the_others() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.exf");
        let bad = dir.path().join("missing/b.vtu");
        let e = write_all_or_none(&[(a.clone(), b"a".to_vec()), (bad, b"b".to_vec())]);
        assert!(e.unwrap_err().to_string().contains("b.vtu"));
        assert!(!a.exists(), "the first file is removed again");
        write_all_or_none(&[(a.clone(), b"a".to_vec())]).unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"a");
    }

    #[test]
    fn positional_files_appear_on_commit_only() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.nii");
        let f = PositionalFile::create(&a, 8).unwrap();
        f.write_at(4, b"wxyz").unwrap();
        f.write_at(0, b"ab").unwrap();
        assert!(!a.exists());
        commit_all(vec![f]).unwrap();
        assert_eq!(fs::read(&a).unwrap(), b"ab\0\0wxyz");
        // dropped without a commit: nothing appears, nothing is left
        let b = dir.path().join("b.nii");
        drop(PositionalFile::create(&b, 4).unwrap());
        assert!(!b.exists());
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 1);
    }
}
