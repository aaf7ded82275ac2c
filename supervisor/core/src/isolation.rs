//! A run's iceoryx2 isolation as plain data: every process of the run uses
//! the same prefix (names in /dev/shm) and root (nodes, services, locks), so
//! two runs never see each other. The ports that use it are `imarl-ipc`'s.

use serde::{Deserialize, Serialize};
use std::path::PathBuf;

/// A run's iceoryx2 isolation: every process of the run uses the same prefix
/// (names in /dev/shm) and root (nodes, services, locks), so two runs never see
/// each other.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct RunIpc {
    /// File-name prefix of the run's shared-memory objects.
    pub prefix: String,
    /// Directory of the run's iceoryx2 node and service files.
    pub root: PathBuf,
    /// How many robots the run's services must hold.
    pub robots: usize,
    /// The run is recorded: its services keep `imarl_ipc::RECORD_BUFFER` samples for
    /// the recorder, and the simulator never runs more than `watch::gate::LAG`
    /// ticks ahead of it, so a lockstep run (tens of thousands of ticks a
    /// second) loses nothing.
    #[serde(default)]
    pub recorded: bool,
    /// The process of a recorded run's recorder, which the simulator waits
    /// for while it lives (`watch::gate`).
    #[serde(default)]
    pub recorder_pid: Option<u32>,
}

impl RunIpc {
    /// A fresh, unique isolation for a run with `robots` robots.
    pub fn fresh(run_id: &str, robots: usize) -> Self {
        RunIpc {
            prefix: format!("imarl_{run_id}_"),
            root: std::env::temp_dir().join("imarl").join(run_id),
            robots,
            recorded: false,
            recorder_pid: None,
        }
    }
}
