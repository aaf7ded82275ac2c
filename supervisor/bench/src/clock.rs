//! Time that two processes agree on, and pinning a process to one core.

use anyhow::{bail, Result};

/// `CLOCK_MONOTONIC` in nanoseconds: one clock for every process of the
/// machine, so a sender's and a receiver's stamps can be subtracted.
pub fn monotonic_ns() -> u64 {
    let mut ts = libc::timespec {
        tv_sec: 0,
        tv_nsec: 0,
    };
    // SAFETY: `ts` is a valid, writable timespec; CLOCK_MONOTONIC always exists.
    unsafe { libc::clock_gettime(libc::CLOCK_MONOTONIC, &mut ts) };
    ts.tv_sec as u64 * 1_000_000_000 + ts.tv_nsec as u64
}

/// This process pinned to one core until dropped (then its old mask is back).
pub struct Pinned {
    previous: libc::cpu_set_t,
}

impl Pinned {
    /// Pins the calling process (its current thread) to `core`.
    pub fn to(core: usize) -> Result<Pinned> {
        // SAFETY: cpu_set_t is plain data; zeroed is the empty set, and both
        // calls get its exact size.
        unsafe {
            let mut previous: libc::cpu_set_t = std::mem::zeroed();
            let size = std::mem::size_of::<libc::cpu_set_t>();
            if libc::sched_getaffinity(0, size, &mut previous) != 0 {
                bail!("sched_getaffinity: {}", std::io::Error::last_os_error());
            }
            let mut only: libc::cpu_set_t = std::mem::zeroed();
            libc::CPU_SET(core, &mut only);
            if libc::sched_setaffinity(0, size, &only) != 0 {
                bail!(
                    "cannot pin to core {core}: {}",
                    std::io::Error::last_os_error()
                );
            }
            Ok(Pinned { previous })
        }
    }
}

impl Drop for Pinned {
    fn drop(&mut self) {
        // SAFETY: restores a mask the kernel gave us.
        unsafe {
            libc::sched_setaffinity(0, std::mem::size_of::<libc::cpu_set_t>(), &self.previous);
        }
    }
}
