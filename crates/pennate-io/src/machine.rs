//! What the machine has: the memory available to this process, read from
//! Linux's `/proc/meminfo` (`MemAvailable`) and the cgroup limit
//! (`/sys/fs/cgroup/memory.max`, v2), so that commands can refuse a request
//! that would not fit before allocating it (issue 16 §3). Elsewhere, or when
//! neither file can be read, the answer is `None` and callers use
//! [`FALLBACK_MEMORY_BYTES`].

use std::path::Path;

/// Memory assumed when the machine cannot say (8 GiB).
pub const FALLBACK_MEMORY_BYTES: u64 = 8 << 30;

/// Memory (bytes) this process can still use: the smaller of the kernel's
/// estimate of available memory and the cgroup's remaining allowance.
pub fn available_memory_bytes() -> Option<u64> {
    let meminfo = std::fs::read_to_string("/proc/meminfo")
        .ok()
        .and_then(|s| mem_available(&s));
    let cgroup = cgroup_remaining(Path::new("/sys/fs/cgroup"));
    match (meminfo, cgroup) {
        (Some(a), Some(b)) => Some(a.min(b)),
        (a, b) => a.or(b),
    }
}

/// [`available_memory_bytes`], or [`FALLBACK_MEMORY_BYTES`] when unknown.
pub fn memory_budget_bytes() -> u64 {
    available_memory_bytes().unwrap_or(FALLBACK_MEMORY_BYTES)
}

/// `MemAvailable:  N kB` of a `/proc/meminfo` text, in bytes.
fn mem_available(meminfo: &str) -> Option<u64> {
    let line = meminfo.lines().find(|l| l.starts_with("MemAvailable:"))?;
    let kb: u64 = line.split_whitespace().nth(1)?.parse().ok()?;
    kb.checked_mul(1024)
}

/// `memory.max − memory.current` of a cgroup v2 folder; `None` for `max`
/// (no limit) or when the files are absent.
fn cgroup_remaining(dir: &Path) -> Option<u64> {
    let read = |name: &str| std::fs::read_to_string(dir.join(name)).ok();
    let max: u64 = read("memory.max")?.trim().parse().ok()?;
    let current: u64 = read("memory.current")
        .and_then(|s| s.trim().parse().ok())
        .unwrap_or(0);
    Some(max.saturating_sub(current))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn meminfo_is_read_in_bytes() {
        let text = "MemTotal:       24683532 kB\nMemFree:         8579872 kB\nMemAvailable:   22448440 kB\n";
        assert_eq!(mem_available(text), Some(22448440 * 1024));
        assert_eq!(mem_available("MemTotal: 5 kB\n"), None);
    }

    #[test]
    fn cgroup_limit_is_what_is_left() {
        let dir = std::env::temp_dir().join(format!("pennate-cgroup-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        std::fs::write(dir.join("memory.max"), "1000000\n").unwrap();
        std::fs::write(dir.join("memory.current"), "250000\n").unwrap();
        assert_eq!(cgroup_remaining(&dir), Some(750000));
        std::fs::write(dir.join("memory.max"), "max\n").unwrap();
        assert_eq!(cgroup_remaining(&dir), None);
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn this_machine_has_some_memory() {
        assert!(memory_budget_bytes() > 0);
    }
}
