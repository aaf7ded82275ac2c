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
    Topic::Camera(robot).to_string()
}

/// Calls to robot `i`'s agent, sim → agent i (pub-sub).
pub fn call(robot: usize) -> String {
    Topic::Call(robot).to_string()
}

/// Wakes robot `i`'s agent (event): sim calls, teammates' batches it waits for.
pub fn wake(robot: usize) -> String {
    Topic::Wake(robot).to_string()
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

/// A service of a run, typed: every name above is one of these, written by
/// [`std::fmt::Display`] and read back by [`std::str::FromStr`] in this one
/// place, so nothing else formats or parses service names.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord)]
pub enum Topic {
    /// [`FRAME`].
    Frame,
    /// [`REPORT`].
    Report,
    /// [`SIM_WAKE`].
    SimWake,
    /// [`SIGHTINGS`].
    Sightings,
    /// [`POLICY_UPDATE`].
    PolicyUpdate,
    /// [`POLICY_SNAPSHOT`].
    PolicySnapshot,
    /// [`CONTROL`].
    Control,
    /// [`STATUS`].
    Status,
    /// [`TRUTH`].
    Truth,
    /// [`RECORDER_PROGRESS`].
    RecorderProgress,
    /// [`TAPE`].
    Tape,
    /// [`camera`] of a robot.
    Camera(usize),
    /// [`call`] of a robot.
    Call(usize),
    /// [`wake`] of a robot.
    Wake(usize),
}

impl Topic {
    /// The services that belong to no robot.
    pub const FIXED: [Topic; 11] = [
        Topic::Frame,
        Topic::Report,
        Topic::SimWake,
        Topic::Sightings,
        Topic::PolicyUpdate,
        Topic::PolicySnapshot,
        Topic::Control,
        Topic::Status,
        Topic::Truth,
        Topic::RecorderProgress,
        Topic::Tape,
    ];

    /// The name of a service that belongs to no robot.
    pub fn fixed_name(self) -> Option<&'static str> {
        Some(match self {
            Topic::Frame => FRAME,
            Topic::Report => REPORT,
            Topic::SimWake => SIM_WAKE,
            Topic::Sightings => SIGHTINGS,
            Topic::PolicyUpdate => POLICY_UPDATE,
            Topic::PolicySnapshot => POLICY_SNAPSHOT,
            Topic::Control => CONTROL,
            Topic::Status => STATUS,
            Topic::Truth => TRUTH,
            Topic::RecorderProgress => RECORDER_PROGRESS,
            Topic::Tape => TAPE,
            Topic::Camera(_) | Topic::Call(_) | Topic::Wake(_) => return None,
        })
    }

    /// The robot a per-robot service belongs to.
    pub fn robot(self) -> Option<usize> {
        match self {
            Topic::Camera(r) | Topic::Call(r) | Topic::Wake(r) => Some(r),
            _ => None,
        }
    }
}

/// Robot services are named `imarl/robot/{r}/{service}`.
const ROBOT_PREFIX: &str = "imarl/robot/";

impl std::fmt::Display for Topic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match *self {
            Topic::Camera(r) => write!(f, "{ROBOT_PREFIX}{r}/camera"),
            Topic::Call(r) => write!(f, "{ROBOT_PREFIX}{r}/call"),
            Topic::Wake(r) => write!(f, "{ROBOT_PREFIX}{r}/wake"),
            fixed => f.write_str(fixed.fixed_name().unwrap_or_default()),
        }
    }
}

/// A name that is no service of a run.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct UnknownTopic(pub String);

impl std::fmt::Display for UnknownTopic {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{:?} is no imarl service", self.0)
    }
}

impl std::error::Error for UnknownTopic {}

impl std::str::FromStr for Topic {
    type Err = UnknownTopic;

    fn from_str(name: &str) -> Result<Topic, UnknownTopic> {
        if let Some(topic) = Topic::FIXED
            .into_iter()
            .find(|t| t.fixed_name() == Some(name))
        {
            return Ok(topic);
        }
        let unknown = || UnknownTopic(name.to_string());
        let (robot, service) = name
            .strip_prefix(ROBOT_PREFIX)
            .and_then(|rest| rest.split_once('/'))
            .ok_or_else(unknown)?;
        // Digits only: `+1` or ` 1` would parse but are not names we write.
        if robot.is_empty() || !robot.bytes().all(|b| b.is_ascii_digit()) {
            return Err(unknown());
        }
        let r: usize = robot.parse().map_err(|_| unknown())?;
        match service {
            "camera" => Ok(Topic::Camera(r)),
            "call" => Ok(Topic::Call(r)),
            "wake" => Ok(Topic::Wake(r)),
            _ => Err(unknown()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_topic_reads_back_from_its_name() {
        let robots = (0..3).flat_map(|r| [Topic::Camera(r), Topic::Call(r), Topic::Wake(r)]);
        for topic in Topic::FIXED.into_iter().chain(robots) {
            assert_eq!(topic.to_string().parse::<Topic>(), Ok(topic), "{topic}");
        }
        assert_eq!(Topic::Camera(2).to_string(), camera(2));
        assert_eq!(Topic::Call(2).to_string(), call(2));
        assert_eq!(Topic::Wake(2).to_string(), wake(2));
        for name in [
            "imarl/x",
            "imarl/robot/1",
            "imarl/robot/+1/call",
            "imarl/robot//call",
            "imarl/robot/1/eyes",
            "",
        ] {
            assert!(name.parse::<Topic>().is_err(), "{name}");
        }
    }
}
