//! The janitor: removes the iceoryx2 resources a process left half-made
//! because it was killed while creating them.
//!
//! iceoryx2 0.10 creates a shared-memory object write-only and empty, sizes
//! it, initialises it, then makes it readable; a service's static config is
//! written locked (owner-writable) and made read-only when complete. A
//! process killed in between leaves a file nobody completes, and whoever
//! opens it next waits: for an empty shared-memory object forever
//! (`MappingSizeIsZero` is retried without a timeout, `iceoryx2-cal`
//! `posix_shared_memory.rs`), which hung the supervisor's dead-node cleanup
//! and the simulator when an agent was killed during its start. The janitor
//! removes such a file, and the waiting open sees "does not exist" and
//! carries on.
//!
//! A creator holds the file open until it is complete, so a file half-made
//! for [`HALF_MADE_AFTER`] that no process holds open has a dead creator. Age
//! alone is not enough: on a loaded machine a live creator can be
//! descheduled for longer than that (an idle-priority recorder beside busy
//! cores, for seconds), and removing its file under it leaves it holding a
//! nameless object its peers never find, a connection that silently never
//! delivers.
//!
//! It runs on its own thread of the supervisor, so it works even while the
//! supervisor's main thread is the one stuck in such an open.

use crate::RunIpc;
use std::collections::{HashMap, HashSet};
use std::os::unix::fs::PermissionsExt;
use std::path::{Path, PathBuf};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::Arc;
use std::thread::JoinHandle;
use std::time::{Duration, Instant};
use tracing::warn;

/// How long a file must stay half-made before it counts as abandoned.
pub const HALF_MADE_AFTER: Duration = Duration::from_secs(1);

/// How often the janitor looks (a directory listing of a few hundred names).
const PERIOD: Duration = Duration::from_millis(250);

/// The janitor thread of one run; stops when dropped.
pub struct Janitor {
    stop: Arc<AtomicBool>,
    removed: Arc<AtomicU64>,
    thread: Option<JoinHandle<()>>,
}

impl Janitor {
    /// Starts watching the run's shared memory and service directory.
    pub fn start(ipc: &RunIpc) -> Janitor {
        let stop = Arc::new(AtomicBool::new(false));
        let removed = Arc::new(AtomicU64::new(0));
        let ipc = ipc.clone();
        let thread = {
            let (stop, removed) = (stop.clone(), removed.clone());
            std::thread::Builder::new()
                .name("janitor".into())
                .spawn(move || {
                    let mut seen = HashMap::new();
                    while !stop.load(Ordering::Relaxed) {
                        let n = sweep(&ipc, &mut seen, Instant::now());
                        removed.fetch_add(n, Ordering::Relaxed);
                        std::thread::park_timeout(PERIOD);
                    }
                })
                .ok()
        };
        Janitor {
            stop,
            removed,
            thread,
        }
    }

    /// Files removed so far.
    pub fn removed(&self) -> u64 {
        self.removed.load(Ordering::Relaxed)
    }
}

impl Drop for Janitor {
    fn drop(&mut self) {
        self.stop.store(true, Ordering::Relaxed);
        if let Some(t) = self.thread.take() {
            t.thread().unpark();
            t.join().ok();
        }
    }
}

/// One look: remembers when each half-made file was first seen and removes
/// those half-made for [`HALF_MADE_AFTER`] that no process holds open.
/// Returns how many it removed.
pub fn sweep(ipc: &RunIpc, seen: &mut HashMap<PathBuf, Instant>, now: Instant) -> u64 {
    let half_made = half_made_files(ipc);
    seen.retain(|path, _| half_made.contains(path));
    let old: Vec<PathBuf> = half_made
        .into_iter()
        .filter(|path| {
            now.duration_since(*seen.entry(path.clone()).or_insert(now)) >= HALF_MADE_AFTER
        })
        .collect();
    if old.is_empty() {
        return 0;
    }
    // Rare (a creator killed mid-creation), so the scan of every process's
    // open files runs only then.
    let held = files_held_open();
    let mut removed = 0;
    for path in old {
        let real = std::fs::canonicalize(&path).unwrap_or_else(|_| path.clone());
        if held.contains(&real) {
            continue;
        }
        if std::fs::remove_file(&path).is_ok() {
            warn!(file = %path.display(), "removed an iceoryx2 resource its dead creator left half-made");
            seen.remove(&path);
            removed += 1;
        }
    }
    removed
}

/// Every file some process of this machine holds open (that we may look at).
fn files_held_open() -> HashSet<PathBuf> {
    let mut held = HashSet::new();
    let Ok(procs) = std::fs::read_dir("/proc") else {
        return held;
    };
    for p in procs.flatten() {
        if !p
            .file_name()
            .to_string_lossy()
            .bytes()
            .all(|b| b.is_ascii_digit())
        {
            continue;
        }
        let Ok(fds) = std::fs::read_dir(p.path().join("fd")) else {
            continue;
        };
        held.extend(
            fds.flatten()
                .filter_map(|fd| std::fs::read_link(fd.path()).ok()),
        );
    }
    held
}

/// The run's files that are still being created (or never will be).
fn half_made_files(ipc: &RunIpc) -> Vec<PathBuf> {
    let mut out = Vec::new();
    // Shared memory: empty, or not yet readable by its owner.
    list(Path::new("/dev/shm"), &mut out, |name, len, mode| {
        name.starts_with(&ipc.prefix) && (len == 0 || mode & 0o400 == 0)
    });
    // Static configs: still locked (owner-writable; complete ones are read-only).
    list(&ipc.root.join("services"), &mut out, |_, _, mode| {
        mode & 0o200 != 0
    });
    out
}

fn list(dir: &Path, out: &mut Vec<PathBuf>, half_made: impl Fn(&str, u64, u32) -> bool) {
    let Ok(entries) = std::fs::read_dir(dir) else {
        return;
    };
    for e in entries.flatten() {
        let Ok(meta) = e.metadata() else { continue };
        let name = e.file_name();
        if meta.is_file()
            && half_made(
                &name.to_string_lossy(),
                meta.len(),
                meta.permissions().mode(),
            )
        {
            out.push(e.path());
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_file_left_half_made_is_removed_only_after_it_stayed_so() {
        let ipc = RunIpc::fresh(&format!("janitor{}", std::process::id()), 1);
        let services = ipc.root.join("services");
        std::fs::create_dir_all(&services).unwrap();
        let shm_empty = PathBuf::from(format!("/dev/shm/{}a.connection", ipc.prefix));
        let shm_ready = PathBuf::from(format!("/dev/shm/{}b.connection", ipc.prefix));
        let shm_held = PathBuf::from(format!("/dev/shm/{}e.connection", ipc.prefix));
        let locked = services.join("c.service");
        let complete = services.join("d.service");
        std::fs::write(&shm_empty, b"").unwrap();
        // A live creator, however slow, still holds its file open.
        let creator = std::fs::File::create(&shm_held).unwrap();
        std::fs::write(&shm_ready, b"ready").unwrap();
        std::fs::write(&locked, b"{").unwrap();
        std::fs::write(&complete, b"{}").unwrap();
        let mode = |p: &Path, m: u32| {
            std::fs::set_permissions(p, std::fs::Permissions::from_mode(m)).unwrap()
        };
        mode(&shm_ready, 0o600);
        mode(&locked, 0o600);
        mode(&complete, 0o400);
        let mut seen = HashMap::new();
        let t0 = Instant::now();
        assert_eq!(
            sweep(&ipc, &mut seen, t0),
            0,
            "just seen: maybe a live creator"
        );
        assert_eq!(sweep(&ipc, &mut seen, t0 + HALF_MADE_AFTER / 2), 0);
        assert_eq!(sweep(&ipc, &mut seen, t0 + HALF_MADE_AFTER), 2);
        assert!(!shm_empty.exists() && !locked.exists());
        assert!(shm_ready.exists() && complete.exists());
        assert!(shm_held.exists(), "its creator still holds it");
        drop(creator);
        assert_eq!(sweep(&ipc, &mut seen, t0 + 2 * HALF_MADE_AFTER), 1);
        assert!(!shm_held.exists(), "its creator is gone");
        crate::resources::remove_run_resources(&ipc);
        assert!(!shm_ready.exists());
    }
}
