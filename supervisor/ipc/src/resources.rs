//! What a run leaves in the file system: its iceoryx2 root and the
//! shared-memory objects named with its prefix, removed when it ends or,
//! for a run whose processes all died, by the next run.

use crate::lifeline::process_alive;
use crate::RunIpc;
use tracing::info;

/// Removes what a finished run leaves: its iceoryx2 root and the
/// shared-memory objects named with its prefix.
pub fn remove_run_resources(ipc: &RunIpc) {
    std::fs::remove_dir_all(&ipc.root).ok();
    if let Ok(entries) = std::fs::read_dir("/dev/shm") {
        for e in entries.flatten() {
            if e.file_name().to_string_lossy().starts_with(&ipc.prefix) {
                std::fs::remove_file(e.path()).ok();
            }
        }
    }
}

/// Cleans the resources of earlier runs whose supervisor and children are all
/// dead (a supervisor killed with SIGKILL cannot clean up after itself).
pub fn clean_stale_runs() {
    let base = std::env::temp_dir().join("imarl");
    let Ok(entries) = std::fs::read_dir(&base) else {
        return;
    };
    for e in entries.flatten() {
        let dir = e.path();
        let pid_of = |name: &str| -> Vec<u32> {
            std::fs::read_to_string(dir.join(name))
                .unwrap_or_default()
                .lines()
                .filter_map(|l| l.trim().parse().ok())
                .collect()
        };
        let supervisor = pid_of("supervisor.pid");
        if supervisor.is_empty() {
            continue;
        }
        let alive = supervisor
            .iter()
            .chain(pid_of("children.pids").iter())
            .any(|&p| process_alive(p));
        if alive {
            continue;
        }
        let run_id = e.file_name().to_string_lossy().into_owned();
        info!(run = %run_id, "cleaning a dead run's shared memory");
        remove_run_resources(&RunIpc {
            prefix: format!("imarl_{run_id}_"),
            root: dir.clone(),
            robots: 0,
            recorded: false,
            recorder_pid: None,
        });
    }
}
