//! Children do not outlive their supervisor: they ask the kernel for SIGTERM
//! when the parent dies (Linux `PR_SET_PDEATHSIG`) and check the parent is
//! still the supervisor, in case it died before that call.

/// Ties this process to its parent `supervisor_pid`; returns false when the
/// supervisor is already gone (the caller exits).
pub fn tie_to_parent(supervisor_pid: u32) -> bool {
    #[cfg(target_os = "linux")]
    unsafe {
        libc::prctl(libc::PR_SET_PDEATHSIG, libc::SIGTERM);
    }
    parent_alive(supervisor_pid)
}

/// Whether the supervisor is still our parent.
pub fn parent_alive(supervisor_pid: u32) -> bool {
    // SAFETY: getppid has no preconditions.
    unsafe { libc::getppid() as u32 == supervisor_pid }
}

/// Whether a process exists and is not a zombie (a dead child nobody reaped
/// yet holds no shared memory).
pub fn process_alive(pid: u32) -> bool {
    // SAFETY: signal 0 only checks for existence and permission.
    let exists = unsafe { libc::kill(pid as libc::pid_t, 0) == 0 };
    exists
        && std::fs::read_to_string(format!("/proc/{pid}/stat"))
            .map(|s| {
                // The state follows the parenthesised command name.
                s.rsplit(')')
                    .next()
                    .and_then(|rest| rest.split_whitespace().next())
                    != Some("Z")
            })
            .unwrap_or(true)
}
