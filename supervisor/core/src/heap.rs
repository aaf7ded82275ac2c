//! Heap tuning for the RNN baseline. A learning step allocates and frees
//! megabytes of activations and gradients; glibc's defaults hand that memory
//! back to the kernel (`brk` down) and fault it in again on the next step,
//! which made 57 % of an RNN training run system time (`strace -c`: 2 110
//! `brk` calls in 5 iterations). Keeping freed memory in the process makes
//! the same run 2.3× faster with the same W.

/// Keeps freed heap memory for reuse instead of returning it to the kernel.
/// Only processes that run the RNN call it: the others stay small.
pub fn keep_freed_memory() {
    #[cfg(all(target_os = "linux", target_env = "gnu"))]
    // SAFETY: mallopt only changes glibc's allocation parameters; it is
    // called before the allocations it tunes, and any value is memory-safe.
    unsafe {
        libc::mallopt(libc::M_TRIM_THRESHOLD, 512 << 20);
        libc::mallopt(libc::M_TOP_PAD, 64 << 20);
        libc::mallopt(libc::M_MMAP_THRESHOLD, 32 << 20);
    }
}
