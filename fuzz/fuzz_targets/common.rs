//! Shared by the fuzz targets: a scratch file per process for readers that
//! take a path (in /dev/shm where it exists, so the loop stays in memory).

use std::path::PathBuf;

/// Writes `bytes` to this process's scratch file named `name` and returns its path.
pub fn scratch(name: &str, bytes: &[u8]) -> PathBuf {
    let dir = if std::path::Path::new("/dev/shm").is_dir() {
        PathBuf::from("/dev/shm")
    } else {
        std::env::temp_dir()
    };
    let path = dir.join(format!("pennate-fuzz-{}-{name}", std::process::id()));
    std::fs::write(&path, bytes).expect("scratch file");
    path
}
