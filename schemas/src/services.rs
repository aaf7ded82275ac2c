//! Every service name of a run, in one place. A run's prefix and root (set in
//! its iceoryx2 config) isolate it, so names need no run id.

/// World frame, sim → agents and viewers (pub-sub, history = window).
pub const FRAME: &str = "imarl/frame";
/// Agent reports, agents → sim (pub-sub).
pub const REPORT: &str = "imarl/sim/report";
/// Wakes the simulator (event): reports arrived, or a control message.
pub const SIM_WAKE: &str = "imarl/sim/wake";
/// Shared human sightings, agent → agents (pub-sub).
pub const SIGHTINGS: &str = "imarl/sightings";
/// Policy updates, agent → agents and supervisor (pub-sub).
pub const POLICY_UPDATE: &str = "imarl/policy/update";
/// The team's policy snapshot, supervisor → agents (pub-sub, history 1).
pub const POLICY_SNAPSHOT: &str = "imarl/policy/theta";
/// Control, supervisor → sim (pub-sub).
pub const CONTROL: &str = "imarl/control";
/// Simulator status, sim → supervisor and viewers (pub-sub, history 1).
pub const STATUS: &str = "imarl/status";

/// Robot `i`'s camera, sim → agent i (pub-sub).
pub fn camera(robot: usize) -> String {
    format!("imarl/robot/{robot}/camera")
}

/// Calls to robot `i`'s agent, sim → agent i (pub-sub).
pub fn call(robot: usize) -> String {
    format!("imarl/robot/{robot}/call")
}

/// Wakes robot `i`'s agent (event): sim calls, teammates' batches it waits for.
pub fn wake(robot: usize) -> String {
    format!("imarl/robot/{robot}/wake")
}

/// Name of the service attribute holding the schema version.
pub const SCHEMA_ATTRIBUTE: &str = "imarl.schema";

/// The simulator's ground truth for viewers and recorders, sim → viewers
/// (pub-sub, no notification). EVALUATION SIDE ONLY: no agent subscribes to it.
pub const TRUTH: &str = "imarl/viewer/truth";

/// The recorder's progress, recorder → simulator (pub-sub, history 1, no
/// notification): the back-pressure that keeps an idle-priority recorder lossless.
pub const RECORDER_PROGRESS: &str = "imarl/recorder/progress";

/// Tapes, sim → recorders (pub-sub, no history, no notification): what the
/// simulator publishes, 16 lockstep ticks per sample. EVALUATION SIDE ONLY.
pub const TAPE: &str = "imarl/recorder/tape";
