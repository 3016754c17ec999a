//! A command's outputs written as one unit: whole or absent, never a mix of
//! an old run's files and a new one's.
//!
//! A [`ResultSet`] hands out a *staged* path for each output
//! ([`ResultSet::stage`]): the same name in a hidden staging folder beside the
//! destination (`DIR/.pennate-staging.PID.N/NAME`, so the final rename stays on
//! one file system). The command writes there with the usual writers;
//! [`ResultSet::commit`] then moves the old files of those names aside, renames
//! every staged file into place and removes the staging folder. If one rename
//! fails (a folder where a file should go, a full disk), the files already
//! renamed are taken back and the old ones restored, and the error names the
//! file. Dropped without a commit (an error, a panic), the staging folder is
//! removed and the destination is as it was; folders the set had to create
//! are removed again if they stayed empty.
//!
//! Signals: staging folders are entered in the live list of
//! [`crate::atomic`], so [`crate::atomic::abandon_all`] (the CLI calls it on
//! SIGINT/SIGTERM) removes them; a commit holds that list's lock while it
//! renames, so a signal waits for it and the folder holds the old set or the
//! new one. A SIGKILL (no handler runs) during the renames leaves the
//! staging folder with its commit journal; the next set into that folder
//! finishes the commit from it, so the folder then holds the new set whole
//! (until then, a reader can see the mix).
//!
//! Files an earlier run wrote that this one does not: a command that calls
//! [`ResultSet::replaces_previous`] leaves a manifest of its set in the
//! folder (`DIR/.pennate-set.KIND`, one relative path per line) and, at the
//! next commit of the same kind into that folder, the files the old manifest
//! lists and the new set does not write are moved aside with the replaced
//! ones (and put back if the commit fails), so `dti fit --with voxels.csv`
//! followed by a run without it leaves no old `voxels.csv` beside the new
//! maps. Only files a manifest names are ever removed, never a user's own.
//!
//! Concurrency: a set locks each destination folder ([`FolderLock`],
//! `DIR/.pennate.lock`, an advisory `flock` that the kernel releases when the
//! process dies, so a lock left by a killed run is simply taken over). A
//! second run into a locked folder is refused with the holder's process id.
//! Locks are re-entrant within one process (`pennate run` writes its stages'
//! sets into folders of the run folder it holds).
//!
//! ```
//! use pennate_io::result_set::ResultSet;
//! let dir = tempfile::tempdir().unwrap();
//! let out = dir.path().join("out");
//! let mut set = ResultSet::new();
//! let a = set.stage(&out.join("a.txt")).unwrap();
//! let b = set.stage(&out.join("b.txt")).unwrap();
//! std::fs::write(&a, "a").unwrap();
//! std::fs::write(&b, "b").unwrap();
//! assert!(!out.join("a.txt").exists()); // nothing appears before the commit
//! set.commit().unwrap();
//! assert_eq!(std::fs::read_to_string(out.join("b.txt")).unwrap(), "b");
//! assert_eq!(std::fs::read_dir(&out).unwrap().count(), 2); // no staging, no lock
//! ```

use std::fs;
use std::io::{self, Read, Write};
use std::path::{Path, PathBuf};
use std::sync::Mutex;
use std::sync::atomic::{AtomicUsize, Ordering};

use crate::FormatError;
use crate::atomic::{forget_live, live};

/// The name of the lock file a set keeps in each folder it writes into.
pub const LOCK_NAME: &str = ".pennate.lock";

/// The prefix of staging folders (`.pennate-staging.PID.N`).
const STAGING_PREFIX: &str = ".pennate-staging.";

/// Numbers staging folders within one process.
static NEXT_STAGING: AtomicUsize = AtomicUsize::new(0);

/// One command's outputs, staged and committed together (module docs).
#[derive(Debug, Default)]
pub struct ResultSet {
    /// (staged path, final path) per output, in the order staged.
    files: Vec<(PathBuf, PathBuf)>,
    /// (destination folder, its staging folder).
    staging: Vec<(PathBuf, PathBuf)>,
    /// Destination folders whose staging folder is committed whole
    /// ([`ResultSet::folder`]).
    whole: Vec<PathBuf>,
    /// Folders this set created, outermost first.
    made: Vec<PathBuf>,
    locks: Vec<FolderLock>,
    /// (folder, kind) whose previous set of that kind this one replaces.
    replaces: Vec<(PathBuf, String)>,
}

fn parent_of(path: &Path) -> PathBuf {
    match path.parent() {
        Some(d) if !d.as_os_str().is_empty() => d.to_path_buf(),
        _ => PathBuf::from("."),
    }
}

impl ResultSet {
    /// An empty set; folders are created and locked as outputs are staged.
    pub fn new() -> ResultSet {
        ResultSet::default()
    }

    /// A set whose outputs go into `dir`: creates the folder (if needed) and
    /// locks it now, before the command computes anything.
    pub fn in_folder(dir: &Path) -> crate::Result<ResultSet> {
        let mut set = ResultSet::new();
        set.prepare_folder(dir)?;
        Ok(set)
    }

    /// Creates `dir` (remembering what it made), locks it and makes its
    /// staging folder, once per folder.
    fn prepare_folder(&mut self, dir: &Path) -> crate::Result<PathBuf> {
        if let Some((_, s)) = self.staging.iter().find(|(d, _)| d == dir) {
            return Ok(s.clone());
        }
        self.create_folder(dir)?;
        self.locks.push(FolderLock::acquire(dir)?);
        remove_stale_staging(dir);
        let n = NEXT_STAGING.fetch_add(1, Ordering::Relaxed);
        let staging = dir.join(format!("{STAGING_PREFIX}{}.{n}", std::process::id()));
        {
            let mut live = live();
            fs::create_dir(&staging).map_err(|e| FormatError::io(&staging, e))?;
            live.push((staging.clone(), true));
        }
        self.staging.push((dir.to_path_buf(), staging.clone()));
        Ok(staging)
    }

    fn create_folder(&mut self, dir: &Path) -> crate::Result<()> {
        if dir.is_dir() {
            return Ok(());
        }
        let mut missing = Vec::new();
        let mut d = dir.to_path_buf();
        while !d.as_os_str().is_empty() && !d.exists() {
            missing.push(d.clone());
            if !d.pop() {
                break;
            }
        }
        fs::create_dir_all(dir).map_err(|e| {
            FormatError::invalid(
                &dir.display().to_string(),
                format!("cannot create this output folder: {e}"),
            )
        })?;
        self.made.extend(missing.into_iter().rev());
        Ok(())
    }

    /// The path to write the output `final_path` to (in the staging folder of
    /// its folder). Refuses a final path that is a folder, before any work.
    pub fn stage(&mut self, final_path: &Path) -> crate::Result<PathBuf> {
        check_not_folder(final_path)?;
        let name = final_path.file_name().ok_or_else(|| {
            FormatError::invalid(
                &final_path.display().to_string(),
                "an output path needs a file name",
            )
        })?;
        let staging = self.prepare_folder(&parent_of(final_path))?;
        let staged = staging.join(name);
        if let Some((s, _)) = self.files.iter().find(|(_, f)| f == final_path) {
            return Ok(s.clone());
        }
        self.files.push((staged.clone(), final_path.to_path_buf()));
        Ok(staged)
    }

    /// Whether `final_path` is one of this set's staged outputs.
    pub fn stages(&self, final_path: &Path) -> bool {
        self.files.iter().any(|(_, f)| f == final_path)
    }

    /// The staging folder of `dir`, for a command that writes its outputs
    /// with writers that take a folder: every file written under it
    /// (subfolders too) is committed to the same place under `dir`.
    pub fn folder(&mut self, dir: &Path) -> crate::Result<PathBuf> {
        let staging = self.prepare_folder(dir)?;
        if !self.whole.iter().any(|d| d == dir) {
            self.whole.push(dir.to_path_buf());
        }
        Ok(staging)
    }

    /// Makes this set replace the previous set of `kind` (a command name,
    /// e.g. `dti-fit`) in `dir` as a whole: files that set wrote and this
    /// one does not are removed by the commit (module docs).
    pub fn replaces_previous(&mut self, dir: &Path, kind: &str) -> crate::Result<()> {
        if kind.is_empty() || !kind.chars().all(|c| c.is_ascii_alphanumeric() || c == '-') {
            return Err(FormatError::invalid(
                kind,
                "a result-set kind is letters, digits and '-'",
            ));
        }
        self.prepare_folder(dir)?;
        let entry = (dir.to_path_buf(), kind.to_string());
        if !self.replaces.contains(&entry) {
            self.replaces.push(entry);
        }
        Ok(())
    }

    /// Stages each replaced kind's new manifest: the files of this set under
    /// its folder, relative to it.
    fn stage_manifests(&mut self) -> crate::Result<()> {
        let present = self.present();
        for (dir, kind) in self.replaces.clone() {
            let name = manifest_name(&kind);
            let mut text = format!(
                "# pennate result set `{kind}`: the files its last run wrote here; the next run of \
                 `{kind}` into this folder removes those it does not write again\n"
            );
            for (_, f) in &present {
                if let Ok(rel) = f.strip_prefix(&dir)
                    && rel != Path::new(&name)
                {
                    text.push_str(&rel.to_string_lossy());
                    text.push('\n');
                }
            }
            self.write(&dir.join(&name), text.as_bytes())?;
        }
        Ok(())
    }

    /// The files the previous manifests list that this set does not write
    /// (only plain files inside their folder), as (aside path, final path).
    fn stale(&self, present: &[(PathBuf, PathBuf)]) -> Vec<(PathBuf, PathBuf)> {
        let mut out = Vec::new();
        for (dir, kind) in &self.replaces {
            let Some(staging) = self.staging.iter().find(|(d, _)| d == dir).map(|(_, s)| s) else {
                continue;
            };
            let Ok(old) = fs::read_to_string(dir.join(manifest_name(kind))) else {
                continue;
            };
            for line in old.lines().filter(|l| !l.starts_with('#') && !l.is_empty()) {
                let rel = Path::new(line);
                let inside = rel
                    .components()
                    .all(|c| matches!(c, std::path::Component::Normal(_)));
                let f = dir.join(rel);
                let written = present.iter().any(|(_, p)| p == &f);
                let plain = fs::symlink_metadata(&f).is_ok_and(|m| m.is_file());
                if inside && plain && !written {
                    out.push((staging.join(".pennate-old").join(rel), f));
                }
            }
        }
        out
    }

    /// Every (staged, final) pair to commit:    /// Every (staged, final) pair to commit: the staged files written, and
    /// the files under whole staging folders.
    fn present(&self) -> Vec<(PathBuf, PathBuf)> {
        let mut out: Vec<(PathBuf, PathBuf)> = self
            .files
            .iter()
            .filter(|(s, _)| s.is_file())
            .cloned()
            .collect();
        for (dir, staging) in &self.staging {
            if !self.whole.contains(dir) {
                continue;
            }
            let mut found = Vec::new();
            walk_files(staging, Path::new(""), &mut found);
            found.sort();
            for rel in found {
                let pair = (staging.join(&rel), dir.join(&rel));
                if !out.contains(&pair) {
                    out.push(pair);
                }
            }
        }
        out
    }

    /// Stages the outputs `dir/NAME` for each name; returns the staged paths
    /// in the same order.
    pub fn stage_in(&mut self, dir: &Path, names: &[&str]) -> crate::Result<Vec<PathBuf>> {
        names.iter().map(|n| self.stage(&dir.join(n))).collect()
    }

    /// Writes `bytes` as the output `final_path` (staged).
    pub fn write(&mut self, final_path: &Path, bytes: &[u8]) -> crate::Result<()> {
        let staged = self.stage(final_path)?;
        crate::atomic::write_atomic_bytes(&staged, bytes)
            .map_err(|e| FormatError::io(final_path, e))
    }

    /// Renames every staged file that was written into place, all or none
    /// (module docs); staged paths never written are skipped. Returns the
    /// final paths committed, in the order staged.
    pub fn commit(mut self) -> crate::Result<Vec<PathBuf>> {
        self.stage_manifests()?;
        let mut live = live();
        let present = self.present();
        for (_, f) in &present {
            check_not_folder(f)?;
        }
        let stale = self.stale(&present);
        let result = self
            .write_journals(&present, &stale)
            .and_then(|()| self.swap_in(&present, &stale));
        for (_, s) in self.staging.drain(..) {
            let _ = fs::remove_dir_all(&s);
            forget_live(&mut live, &s);
        }
        drop(live);
        result.map(|()| present.into_iter().map(|(_, f)| f).collect())
    }

    /// Writes each staging folder's commit journal (`.pennate-commit`): the
    /// paths, relative to its folder, of the files about to be renamed in
    /// (`S`) and of the earlier set's files about to go (`X`). A process
    /// killed during the renames (SIGKILL: no handler runs) leaves it behind,
    /// and the next set into that folder finishes the commit from it
    /// ([`finish_killed_commit`]) instead of leaving a mix.
    fn write_journals(
        &self,
        present: &[(PathBuf, PathBuf)],
        stale: &[(PathBuf, PathBuf)],
    ) -> crate::Result<()> {
        for (_, staging) in &self.staging {
            let mut text = String::new();
            let old = staging.join(".pennate-old");
            for (a, _) in stale {
                if let Ok(rel) = a.strip_prefix(&old) {
                    text.push_str(&format!("X\t{}\n", rel.display()));
                }
            }
            for (st, _) in present {
                if let Ok(rel) = st.strip_prefix(staging) {
                    text.push_str(&format!("S\t{}\n", rel.display()));
                }
            }
            if text.is_empty() {
                continue;
            }
            let tmp = staging.join(".pennate-commit.tmp");
            let journal = staging.join(JOURNAL_NAME);
            fs::write(&tmp, text)
                .and_then(|()| fs::rename(&tmp, &journal))
                .map_err(|e| FormatError::io(&journal, e))?;
        }
        Ok(())
    }

    /// Moves the old files aside, the new ones in; on a failure puts the old
    /// ones back. The caller holds the live list's lock.
    fn swap_in(
        &self,
        present: &[(PathBuf, PathBuf)],
        stale: &[(PathBuf, PathBuf)],
    ) -> crate::Result<()> {
        let mut aside: Vec<(PathBuf, PathBuf)> = Vec::new();
        let mut done: Vec<&Path> = Vec::new();
        let mut outcome = Ok(());
        // an earlier run's files this set does not write go aside first
        for (old, f) in stale {
            let moved = fs::create_dir_all(parent_of(old)).and_then(|()| fs::rename(f, old));
            if let Err(e) = moved {
                outcome = Err(FormatError::io(f, e));
                break;
            }
            aside.push((old.clone(), f.clone()));
        }
        if outcome.is_ok() {
            for (staged, f) in present {
                let old = self.aside_path(staged);
                if f.exists() {
                    let moved =
                        fs::create_dir_all(parent_of(&old)).and_then(|()| fs::rename(f, &old));
                    if let Err(e) = moved {
                        outcome = Err(FormatError::io(f, e));
                        break;
                    }
                    aside.push((old, f.clone()));
                }
                let moved = fs::create_dir_all(parent_of(f)).and_then(|()| fs::rename(staged, f));
                if let Err(e) = moved {
                    outcome = Err(FormatError::io(f, e));
                    break;
                }
                done.push(f);
            }
        }
        if outcome.is_err() {
            for f in done {
                let _ = fs::remove_file(f);
            }
            for (old, f) in aside {
                let _ = fs::rename(old, f);
            }
        }
        outcome
    }
}

impl ResultSet {
    /// Where the old file a staged file replaces is kept during the commit:
    /// `.pennate-old/REL` in the same staging folder.
    fn aside_path(&self, staged: &Path) -> PathBuf {
        for (_, s) in &self.staging {
            if let Ok(rel) = staged.strip_prefix(s) {
                return s.join(".pennate-old").join(rel);
            }
        }
        parent_of(staged)
            .join(".pennate-old")
            .join(staged.file_name().unwrap_or_default())
    }
}

/// The files under `root/rel` (paths relative to `root`), skipping the
/// commit's own `.pennate-old` and temporary files still being written.
fn walk_files(root: &Path, rel: &Path, out: &mut Vec<PathBuf>) {
    let Ok(entries) = fs::read_dir(root.join(rel)) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let tmp_tail = format!(".tmp{}", std::process::id());
        let n = name.to_string_lossy();
        if name == ".pennate-old"
            || n.starts_with(JOURNAL_NAME)
            || (n.starts_with('.') && n.ends_with(&tmp_tail))
        {
            continue;
        }
        let r = rel.join(&name);
        match e.file_type() {
            Ok(t) if t.is_dir() => walk_files(root, &r, out),
            Ok(t) if t.is_file() => out.push(r),
            _ => {}
        }
    }
}

impl Drop for ResultSet {
    fn drop(&mut self) {
        {
            let mut live = live();
            for (_, s) in self.staging.drain(..) {
                let _ = fs::remove_dir_all(&s);
                forget_live(&mut live, &s);
            }
        }
        self.locks.clear();
        for d in self.made.iter().rev() {
            let _ = fs::remove_dir(d); // only if it stayed empty
        }
    }
}

/// `message` with every staged path (`DIR/.pennate-staging.PID.N/NAME`)
/// shown as the final path it stands for (`DIR/NAME`): an error raised while
/// a command writes into its staging folder then names the file the user
/// asked for, not a hidden folder that is gone by the time it is read.
pub fn final_paths_in(message: &str) -> String {
    let mut out = String::with_capacity(message.len());
    let mut rest = message;
    while let Some(i) = rest.find(STAGING_PREFIX) {
        let tail = &rest[i + STAGING_PREFIX.len()..];
        let digits = tail
            .find(|c: char| !(c.is_ascii_digit() || c == '.'))
            .unwrap_or(tail.len());
        let id = &tail[..digits];
        let well_formed = id.split('.').count() == 2 && id.split('.').all(|p| !p.is_empty());
        let sep = tail[digits..].chars().next();
        if well_formed && matches!(sep, Some('/') | Some('\\')) {
            out.push_str(&rest[..i]);
            rest = &tail[digits + 1..];
        } else {
            out.push_str(&rest[..i + STAGING_PREFIX.len()]);
            rest = tail;
        }
    }
    out.push_str(rest);
    out
}

/// The manifest's file name for a set of `kind`.
fn manifest_name(kind: &str) -> String {
    format!(".pennate-set.{kind}")
}

fn check_not_folder(path: &Path) -> crate::Result<()> {
    if path.is_dir() {
        return Err(FormatError::invalid(
            &path.display().to_string(),
            "this output is a folder, not a file; remove or rename it, or choose another output path",
        ));
    }
    Ok(())
}

/// Whether process `pid` runs (Linux: `/proc/PID`). Where `/proc` is
/// missing every process counts as running, so nothing is removed.
fn process_runs(pid: u32) -> bool {
    let proc = Path::new("/proc");
    !proc.join("self").exists() || proc.join(pid.to_string()).exists()
}

/// Removes staging folders left in `dir` by processes that no longer run
/// (killed with SIGKILL, where no cleanup runs).
fn remove_stale_staging(dir: &Path) {
    let Ok(entries) = fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let name = e.file_name();
        let Some(rest) = name.to_str().and_then(|n| n.strip_prefix(STAGING_PREFIX)) else {
            continue;
        };
        let pid = rest.split('.').next().and_then(|p| p.parse::<u32>().ok());
        if let Some(pid) = pid
            && pid != std::process::id()
            && !process_runs(pid)
        {
            finish_killed_commit(dir, &e.path());
            let _ = fs::remove_dir_all(e.path());
        }
    }
}

/// The commit journal's name inside a staging folder.
const JOURNAL_NAME: &str = ".pennate-commit";

/// Finishes the commit a killed process began in `dir` from its staging
/// folder's journal (if it has one: a process killed before its commit left
/// none, and its staged files are simply dropped). Every staged file was
/// complete before the journal was written, so rolling forward gives the new
/// set whole; each step is skipped where it was already done, so a second
/// kill during this is harmless too.
fn finish_killed_commit(dir: &Path, staging: &Path) {
    let Ok(journal) = fs::read_to_string(staging.join(JOURNAL_NAME)) else {
        return;
    };
    let old = staging.join(".pennate-old");
    let inside = |rel: &Path| {
        rel.components()
            .all(|c| matches!(c, std::path::Component::Normal(_)))
    };
    let aside = |f: &Path, rel: &Path| {
        let a = old.join(rel);
        let _ = fs::create_dir_all(parent_of(&a));
        let _ = fs::rename(f, a);
    };
    // the earlier set's files that go, then the new files in (as `swap_in`)
    for kind in ["X", "S"] {
        for line in journal.lines() {
            let Some((k, rel)) = line.split_once('\t') else {
                continue;
            };
            let rel = Path::new(rel);
            if k != kind || !inside(rel) {
                continue;
            }
            let (staged, f) = (staging.join(rel), dir.join(rel));
            match kind {
                "X" if f.is_file() => aside(&f, rel),
                "S" if staged.is_file() => {
                    if f.is_file() {
                        aside(&f, rel);
                    }
                    let _ = fs::create_dir_all(parent_of(&f));
                    let _ = fs::rename(&staged, &f);
                }
                _ => {}
            }
        }
    }
}

/// The folders this process holds locks on, with how many holders each.
static HELD: Mutex<Vec<(PathBuf, usize, Option<fs::File>)>> = Mutex::new(Vec::new());

/// An exclusive lock on an output folder (module docs): `DIR/.pennate.lock`,
/// holding the owner's process id, removed when the last holder in this
/// process drops it.
#[derive(Debug)]
pub struct FolderLock {
    key: PathBuf,
    file: PathBuf,
}

impl FolderLock {
    /// Locks `dir` (which must exist), or refuses: another process holds it.
    pub fn acquire(dir: &Path) -> crate::Result<FolderLock> {
        let key = crate::paths::resolve(dir);
        let file = dir.join(LOCK_NAME);
        let mut held = HELD.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(h) = held.iter_mut().find(|h| h.0 == key) {
            h.1 += 1;
            return Ok(FolderLock { key, file });
        }
        // made and entered in the live list under that list's lock: a signal
        // arriving between the two would otherwise leave the lock file behind
        let mut live = live();
        let handle = lock_file(dir, &file)?;
        live.push((file.clone(), false));
        drop(live);
        held.push((key.clone(), 1, Some(handle)));
        Ok(FolderLock { key, file })
    }
}

/// Opens and locks the lock file, retrying when its previous holder removed
/// it between our open and our lock (then the path names another file).
fn lock_file(dir: &Path, file: &Path) -> crate::Result<fs::File> {
    let io_err = |e| FormatError::io(file, e);
    loop {
        let mut handle = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .create(true)
            .truncate(false)
            .open(file)
            .map_err(io_err)?;
        match handle.try_lock() {
            Ok(()) => {}
            Err(fs::TryLockError::WouldBlock) => {
                let mut text = String::new();
                let _ = handle.read_to_string(&mut text);
                let who = match text.trim().parse::<u32>() {
                    Ok(pid) => format!("process {pid}"),
                    Err(_) => "another process".to_string(),
                };
                return Err(FormatError::invalid(
                    &dir.display().to_string(),
                    format!(
                        "another pennate run ({who}) is writing into this folder; wait for it \
                         to finish or choose another output folder (its lock is {})",
                        file.display()
                    ),
                ));
            }
            Err(fs::TryLockError::Error(e)) => return Err(io_err(e)),
        }
        if same_file(&handle, file) {
            handle.set_len(0).map_err(io_err)?;
            writeln!(handle, "{}", std::process::id()).map_err(io_err)?;
            return Ok(handle);
        }
    }
}

#[cfg(unix)]
fn same_file(handle: &fs::File, path: &Path) -> bool {
    use std::os::unix::fs::MetadataExt;
    match (handle.metadata(), fs::metadata(path)) {
        (Ok(a), Ok(b)) => a.dev() == b.dev() && a.ino() == b.ino(),
        _ => false,
    }
}

#[cfg(not(unix))]
fn same_file(_: &fs::File, path: &Path) -> bool {
    path.exists()
}

impl Drop for FolderLock {
    fn drop(&mut self) {
        let mut held = HELD.lock().unwrap_or_else(|e| e.into_inner());
        let Some(k) = held.iter().position(|h| h.0 == self.key) else {
            return;
        };
        held[k].1 -= 1;
        if held[k].1 == 0 {
            let (_, _, handle) = held.swap_remove(k);
            // removed while still locked, so a waiting run never locks a
            // file that is about to vanish (it re-checks the path: lock_file)
            let mut live = live();
            let _ = fs::remove_file(&self.file);
            forget_live(&mut live, &self.file);
            drop(handle);
        }
    }
}

/// Reports the error of an I/O operation on `path` with the path named.
pub fn at(path: &Path) -> impl FnOnce(io::Error) -> FormatError + '_ {
    move |e| FormatError::io(path, e)
}

/// Writes several files that belong together (a mesh, its VTU, its report)
/// as one [`ResultSet`]: their folders are created and
/// locked, every file is staged, and all replace the old files of those
/// names at once; if one fails, none is replaced and the old set stays as it
/// was. The error names the file.
pub fn write_all_or_none(files: &[(PathBuf, Vec<u8>)]) -> crate::Result<()> {
    write_set(ResultSet::new(), files)
}

/// [`write_all_or_none`] for a command whose set in `dir` varies from run to
/// run (one file per stage): the files of the previous set of `kind` that
/// this one does not write are removed with it
/// ([`ResultSet::replaces_previous`]).
pub fn write_all_or_none_replacing(
    files: &[(PathBuf, Vec<u8>)],
    dir: &Path,
    kind: &str,
) -> crate::Result<()> {
    let mut set = ResultSet::in_folder(dir)?;
    set.replaces_previous(dir, kind)?;
    write_set(set, files)
}

fn write_set(mut set: ResultSet, files: &[(PathBuf, Vec<u8>)]) -> crate::Result<()> {
    for (path, _) in files {
        set.stage(path)?; // a folder in the way is refused before any write
    }
    for (path, bytes) in files {
        set.write(path, bytes)?;
    }
    set.commit()?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_failed_file_of_a_set_keeps_the_old_set() {
        let dir = tempfile::tempdir().unwrap();
        let a = dir.path().join("a.exf");
        let bad = dir.path().join("b.vtu");
        fs::create_dir(&bad).unwrap(); // "Is a directory (os error 21)"
        let e = write_all_or_none(&[(a.clone(), b"a".to_vec()), (bad.clone(), b"b".to_vec())]);
        assert!(e.unwrap_err().to_string().contains("b.vtu"));
        assert!(!a.exists(), "the first file is not written either");
        fs::remove_dir(&bad).unwrap();
        write_all_or_none(&[(a.clone(), b"old".to_vec()), (bad.clone(), b"old".to_vec())]).unwrap();
        fs::create_dir(dir.path().join("c.txt")).unwrap();
        let e = write_all_or_none(&[
            (a.clone(), b"new".to_vec()),
            (dir.path().join("c.txt"), b"new".to_vec()),
        ]);
        assert!(e.unwrap_err().to_string().contains("c.txt"));
        assert_eq!(fs::read(&a).unwrap(), b"old", "the old set stays whole");
        let mut names: Vec<_> = fs::read_dir(dir.path())
            .unwrap()
            .map(|e| e.unwrap().file_name().into_string().unwrap())
            .collect();
        names.sort();
        assert_eq!(names, ["a.exf", "b.vtu", "c.txt"], "no temporary file left");
    }

    fn names(dir: &Path) -> Vec<String> {
        let mut v: Vec<String> = fs::read_dir(dir)
            .unwrap()
            .map(|e| e.unwrap().file_name().to_string_lossy().into_owned())
            .collect();
        v.sort();
        v
    }

    fn old_set(dir: &Path) {
        for n in ["a.txt", "b.txt", "c.txt"] {
            fs::write(dir.join(n), format!("old {n}")).unwrap();
        }
    }

    #[test]
    fn a_folder_in_the_way_is_refused_before_any_work_naming_it() {
        let d = tempfile::tempdir().unwrap();
        old_set(d.path());
        fs::create_dir(d.path().join("d.txt")).unwrap();
        let mut set = ResultSet::new();
        set.stage(&d.path().join("a.txt")).unwrap();
        let e = set.stage(&d.path().join("d.txt")).unwrap_err().to_string();
        assert!(e.contains("d.txt") && e.contains("is a folder"), "{e}");
        drop(set);
        assert_eq!(names(d.path()), ["a.txt", "b.txt", "c.txt", "d.txt"]);
    }

    #[test]
    fn a_failed_commit_keeps_the_old_set_and_leaves_no_temporary_file() {
        let d = tempfile::tempdir().unwrap();
        old_set(d.path());
        let mut set = ResultSet::in_folder(d.path()).unwrap();
        for n in ["a.txt", "b.txt", "c.txt"] {
            let p = set.stage(&d.path().join(n)).unwrap();
            fs::write(p, format!("new {n}")).unwrap();
        }
        // c.txt becomes a folder while the command computes: the commit
        // must fail on it and leave a and b as they were
        fs::remove_file(d.path().join("c.txt")).unwrap();
        fs::create_dir(d.path().join("c.txt")).unwrap();
        fs::write(d.path().join("c.txt/x"), "x").unwrap();
        let e = set.commit().unwrap_err().to_string();
        assert!(e.contains("c.txt"), "{e}");
        for n in ["a.txt", "b.txt"] {
            assert_eq!(
                fs::read_to_string(d.path().join(n)).unwrap(),
                format!("old {n}")
            );
        }
        assert_eq!(names(d.path()), ["a.txt", "b.txt", "c.txt"]);
    }

    /// A process killed (SIGKILL) halfway through its renames: the next set
    /// into the folder finishes that commit from the journal, so the folder
    /// holds the killed run's set whole (its stale file gone too), never the
    /// mix the kill left.
    #[test]
    fn a_commit_killed_midway_is_finished_by_the_next_set() {
        let d = tempfile::tempdir().unwrap();
        commit_kind(
            d.path(),
            "fit",
            &["a.txt", "b.txt", "sub/c.txt", "voxels.csv"],
        )
        .unwrap();
        let mut set = ResultSet::in_folder(d.path()).unwrap();
        set.replaces_previous(d.path(), "fit").unwrap();
        let staging = set.folder(d.path()).unwrap();
        for n in ["a.txt", "b.txt", "sub/c.txt"] {
            let p = staging.join(n);
            fs::create_dir_all(p.parent().unwrap()).unwrap();
            fs::write(p, format!("killed {n}")).unwrap();
        }
        set.stage_manifests().unwrap();
        let present = set.present();
        let stale = set.stale(&present);
        set.write_journals(&present, &stale).unwrap();
        // the kill: only a.txt was swapped in; nothing else ran
        fs::create_dir_all(staging.join(".pennate-old")).unwrap();
        fs::rename(d.path().join("a.txt"), staging.join(".pennate-old/a.txt")).unwrap();
        fs::rename(staging.join("a.txt"), d.path().join("a.txt")).unwrap();
        let dead = d.path().join(format!("{STAGING_PREFIX}999999999.0"));
        fs::rename(&staging, &dead).unwrap();
        set.staging.clear();
        drop(set);
        assert_eq!(
            fs::read_to_string(d.path().join("b.txt")).unwrap(),
            "new b.txt"
        );
        // the next set into the folder (another kind, so nothing of its own)
        commit_kind(d.path(), "track", &["t.tck"]).unwrap();
        for n in ["a.txt", "b.txt", "sub/c.txt"] {
            assert_eq!(
                fs::read_to_string(d.path().join(n)).unwrap(),
                format!("killed {n}")
            );
        }
        assert!(!d.path().join("voxels.csv").exists());
        assert!(!dead.exists());
        let manifest = fs::read_to_string(d.path().join(".pennate-set.fit")).unwrap();
        assert!(!manifest.contains("voxels.csv"), "{manifest}");
    }

    #[test]
    fn staged_paths_in_messages_read_as_the_final_paths() {
        assert_eq!(
            final_paths_in("cannot write out/.pennate-staging.123.0/FA.nii: No space left"),
            "cannot write out/FA.nii: No space left"
        );
        assert_eq!(
            final_paths_in("a/.pennate-staging.9.1/x and b/.pennate-staging.9.2/sub/y"),
            "a/x and b/sub/y"
        );
        // not a staging folder's name: left alone
        assert_eq!(
            final_paths_in("d/.pennate-staging.x/f"),
            "d/.pennate-staging.x/f"
        );
        assert_eq!(
            final_paths_in("d/.pennate-staging.1/f"),
            "d/.pennate-staging.1/f"
        );
    }

    /// Commits a set of `kind` into `dir` writing `names` ("new NAME").
    fn commit_kind(dir: &Path, kind: &str, names: &[&str]) -> crate::Result<Vec<PathBuf>> {
        let mut set = ResultSet::in_folder(dir).unwrap();
        set.replaces_previous(dir, kind)?;
        for n in names {
            let p = set.stage(&dir.join(n)).unwrap();
            fs::create_dir_all(p.parent().unwrap()).unwrap();
            fs::write(p, format!("new {n}")).unwrap();
        }
        set.commit()
    }

    #[test]
    fn files_of_the_previous_set_that_the_new_one_does_not_write_are_removed() {
        let d = tempfile::tempdir().unwrap();
        fs::write(d.path().join("mine.txt"), "a user's file").unwrap();
        commit_kind(d.path(), "fit", &["a.txt", "voxels.csv"]).unwrap();
        let manifest = fs::read_to_string(d.path().join(".pennate-set.fit")).unwrap();
        assert!(manifest.contains("\na.txt\nvoxels.csv\n"), "{manifest}");
        // another kind leaves the fit's files alone
        commit_kind(d.path(), "track", &["t.tck"]).unwrap();
        assert!(d.path().join("voxels.csv").exists());
        // the next fit without voxels.csv removes it; the user's file stays
        commit_kind(d.path(), "fit", &["a.txt"]).unwrap();
        assert_eq!(
            names(d.path()),
            [
                ".pennate-set.fit",
                ".pennate-set.track",
                "a.txt",
                "mine.txt",
                "t.tck"
            ]
        );
        // a manifest naming paths outside its folder removes nothing there
        fs::write(
            d.path().join(".pennate-set.fit"),
            "#\n../x\n/etc/passwd\nmine.txt/..\n",
        )
        .unwrap();
        commit_kind(d.path(), "fit", &["a.txt"]).unwrap();
        assert!(d.path().join("mine.txt").exists());
    }

    #[test]
    fn a_failed_commit_puts_the_previous_sets_other_files_back() {
        let d = tempfile::tempdir().unwrap();
        commit_kind(d.path(), "fit", &["a.txt", "b.txt", "voxels.csv"]).unwrap();
        let mut set = ResultSet::in_folder(d.path()).unwrap();
        set.replaces_previous(d.path(), "fit").unwrap();
        let staged: Vec<PathBuf> = ["a.txt", "b.txt"]
            .iter()
            .map(|n| set.stage(&d.path().join(n)).unwrap())
            .collect();
        fs::write(&staged[0], "newer a").unwrap();
        fs::write(&staged[1], "newer b").unwrap();
        set.stage_manifests().unwrap();
        let present = set.present();
        let stale = set.stale(&present);
        assert_eq!(stale.len(), 1, "{stale:?}");
        fs::remove_file(&staged[1]).unwrap(); // b's rename fails
        assert!(set.swap_in(&present, &stale).is_err());
        for n in ["a.txt", "b.txt", "voxels.csv"] {
            assert_eq!(
                fs::read_to_string(d.path().join(n)).unwrap(),
                format!("new {n}")
            );
        }
        assert!(set.replaces_previous(d.path(), "a/b").is_err());
    }

    #[test]
    fn a_rename_failing_midway_puts_the_old_files_back() {
        let d = tempfile::tempdir().unwrap();
        old_set(d.path());
        let mut set = ResultSet::in_folder(d.path()).unwrap();
        let staged: Vec<PathBuf> = ["a.txt", "b.txt", "c.txt"]
            .iter()
            .map(|n| set.stage(&d.path().join(n)).unwrap())
            .collect();
        for (p, n) in staged.iter().zip(["a", "b", "c"]) {
            fs::write(p, format!("new {n}")).unwrap();
        }
        // the third rename fails (its staged file has gone), after the old
        // a and b were moved aside and the new ones renamed in
        fs::remove_file(&staged[2]).unwrap();
        let present = set.files.clone();
        let e = set.swap_in(&present, &[]).unwrap_err().to_string();
        assert!(e.contains("c.txt"), "{e}");
        for n in ["a.txt", "b.txt", "c.txt"] {
            assert_eq!(
                fs::read_to_string(d.path().join(n)).unwrap(),
                format!("old {n}")
            );
        }
        drop(set);
        assert_eq!(names(d.path()), ["a.txt", "b.txt", "c.txt"]);
    }

    #[test]
    fn an_abandoned_set_leaves_the_folder_as_it_was_and_removes_folders_it_made() {
        let d = tempfile::tempdir().unwrap();
        old_set(d.path());
        let mut set = ResultSet::in_folder(d.path()).unwrap();
        let p = set.stage(&d.path().join("a.txt")).unwrap();
        fs::write(p, "new").unwrap();
        let q = set.stage(&d.path().join("new/deeper/x.txt")).unwrap();
        fs::write(q, "new").unwrap();
        drop(set);
        assert_eq!(names(d.path()), ["a.txt", "b.txt", "c.txt"]);
        assert_eq!(
            fs::read_to_string(d.path().join("a.txt")).unwrap(),
            "old a.txt"
        );
    }

    #[test]
    fn a_held_folder_is_refused_and_a_dead_holder_is_taken_over() {
        let d = tempfile::tempdir().unwrap();
        // another holder: a lock taken on its own descriptor, as another
        // process would
        let lock = d.path().join(LOCK_NAME);
        fs::write(&lock, "4242\n").unwrap();
        let other = fs::OpenOptions::new()
            .read(true)
            .write(true)
            .open(&lock)
            .unwrap();
        other.try_lock().unwrap();
        let e = ResultSet::in_folder(d.path()).unwrap_err().to_string();
        assert!(
            e.contains("process 4242") && e.contains(".pennate.lock"),
            "{e}"
        );
        // the holder died (its lock released; its file left behind)
        drop(other);
        let set = ResultSet::in_folder(d.path()).unwrap();
        let pid = fs::read_to_string(&lock).unwrap();
        assert_eq!(pid.trim(), std::process::id().to_string());
        // re-entrant within this process
        let again = ResultSet::in_folder(d.path()).unwrap();
        drop(again);
        assert!(lock.exists(), "still held by the first set");
        drop(set);
        assert!(!lock.exists());
    }

    #[test]
    fn staging_left_by_a_killed_process_is_removed() {
        let d = tempfile::tempdir().unwrap();
        // pid 0 is never a user process
        let stale = d.path().join(format!("{STAGING_PREFIX}0.3"));
        fs::create_dir(&stale).unwrap();
        fs::write(stale.join("FA.nii"), "x").unwrap();
        let mut set = ResultSet::in_folder(d.path()).unwrap();
        let p = set.stage(&d.path().join("a.txt")).unwrap();
        fs::write(p, "a").unwrap();
        set.commit().unwrap();
        assert_eq!(names(d.path()), ["a.txt"]);
    }
}
