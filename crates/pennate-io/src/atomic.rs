//! Crash-safe output files: every writer in pennate goes through [`write_atomic`],
//! so a failed or interrupted write never leaves a half file behind and never
//! replaces the destination until the new content is complete.
//!
//! Every temporary file and staging folder is entered in one process-wide
//! list while it exists ([`abandon_all`] removes them: the CLI calls it on
//! SIGINT/SIGTERM), so an interrupted run leaves no `.NAME.tmpPID` behind.

use std::fs;
use std::io::{self, BufWriter, Write};
use std::path::{Path, PathBuf};
use std::sync::{Mutex, MutexGuard};

/// The temporary files and staging folders that exist now (removed on a
/// signal by [`abandon_all`]); `true` marks a folder.
static LIVE: Mutex<Vec<(PathBuf, bool)>> = Mutex::new(Vec::new());

/// The list of live temporary paths, locked. Renames into place and
/// [`abandon_all`] hold it, so a signal sees a file staged or committed,
/// never half-way.
pub(crate) fn live() -> MutexGuard<'static, Vec<(PathBuf, bool)>> {
    LIVE.lock().unwrap_or_else(|e| e.into_inner())
}

/// Creates a temporary file and enters it in the live list, both under its
/// lock (a signal cannot fall between them).
fn create_live(tmp: &Path) -> io::Result<fs::File> {
    let mut live = live();
    let file = fs::File::create(tmp)?;
    live.push((tmp.to_path_buf(), false));
    Ok(file)
}

/// Removes `tmp` from the live list (it was renamed or removed).
pub(crate) fn forget_live(live: &mut Vec<(PathBuf, bool)>, tmp: &Path) {
    live.retain(|(p, _)| p != tmp);
}

/// Renames a live temporary file into place and forgets it, under the lock.
fn rename_live(tmp: &Path, dest: &Path) -> io::Result<()> {
    let mut live = live();
    let r = fs::rename(tmp, dest);
    if r.is_ok() {
        forget_live(&mut live, tmp);
    }
    r
}

/// Removes a live temporary file (a failed or abandoned write).
fn remove_live(tmp: &Path) {
    let mut live = live();
    let _ = fs::remove_file(tmp);
    forget_live(&mut live, tmp);
}

/// Removes every temporary file and staging folder this process has open
/// (and the folder locks it holds), then keeps the list locked for good, so
/// no thread can start or commit another output: call it on SIGINT or
/// SIGTERM just before the process exits. A commit under way finishes
/// first (it holds the same lock), so a result set is either the old one or
/// the new one. Returns how many paths were removed.
pub fn abandon_all() -> usize {
    let mut live = live();
    let n = live.len();
    for (p, dir) in live.drain(..) {
        let _ = if dir {
            fs::remove_dir_all(&p)
        } else {
            fs::remove_file(&p)
        };
    }
    std::mem::forget(live);
    n
}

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
        let file = create_live(&tmp)?;
        let mut w = BufWriter::new(file);
        fill(&mut w)?;
        // The rename makes the complete file appear at once; an interrupted or
        // failed write leaves the destination untouched. No fsync: it made large
        // outputs (DTI maps, 200 MB) wait on the disk for as long as the whole
        // computation took, and protects only against a power cut, which no tool
        // in this field (DIPY, FSL, Zinc) guards against either.
        drop(w.into_inner().map_err(|e| e.into_error())?);
        rename_live(&tmp, path)
    })();
    if result.is_err() {
        remove_live(&tmp);
    }
    result
}

/// Convenience for small outputs that are already in memory.
pub fn write_atomic_bytes(path: &Path, bytes: &[u8]) -> io::Result<()> {
    write_atomic(path, |w| w.write_all(bytes))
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
        let file = create_live(&tmp)?;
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
        let r = rename_live(&self.tmp, &self.path);
        if r.is_err() {
            remove_live(&self.tmp);
        }
        r
    }
}

impl Drop for PositionalFile {
    fn drop(&mut self) {
        if self.file.take().is_some() {
            remove_live(&self.tmp);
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
    fn abandoning_removes_every_live_temporary_file() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.nii");
        let f = PositionalFile::create(&a, 8).unwrap();
        let n = live()
            .iter()
            .filter(|(p, _)| p.starts_with(dir.path()))
            .count();
        assert_eq!(n, 1);
        // what abandon_all does, without locking the list for good (other
        // tests of this process still write)
        let mut l = live();
        let mine: Vec<PathBuf> = l
            .iter()
            .filter(|(p, _)| p.starts_with(dir.path()))
            .map(|(p, _)| p.clone())
            .collect();
        for p in &mine {
            fs::remove_file(p).unwrap();
            forget_live(&mut l, p);
        }
        drop(l);
        assert_eq!(fs::read_dir(dir.path()).unwrap().count(), 0);
        drop(f);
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
