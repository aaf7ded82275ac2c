//! What crosses between the run's host and a robot host, read from the run's
//! channel table (`imarl_ipc::channels`) so that no second list of services
//! can drift from it: exactly what a remote agent reads and writes.

use imarl_ipc::channels::{self, Channel, Kind};
use imarl_ipc::Qos;
use imarl_schemas::{services, Topic};

/// Which way a stream flows.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Direction {
    /// From the run (simulator, supervisor, local agents) to a robot host.
    ToHost,
    /// From a robot host to the run.
    ToRun,
}

impl Direction {
    /// The other way.
    pub fn reverse(self) -> Direction {
        match self {
            Direction::ToHost => Direction::ToRun,
            Direction::ToRun => Direction::ToHost,
        }
    }
}

/// One publish-subscribe service that crosses, one way.
#[derive(Debug, Clone)]
pub struct SampleRoute {
    /// The iceoryx2 service name (also the key's tail).
    pub topic: String,
    /// Its message type.
    pub kind: Kind,
    /// Its QoS on both hosts (the same service, opened the same way).
    pub qos: Qos,
}

/// Everything that crosses one way for a host that runs the agents of `remote`.
#[derive(Debug, Clone)]
pub struct Routes {
    /// Services whose samples cross, in the order a relay drains them: the
    /// order their writers publish them in within one tick (policy, then
    /// sightings, then what the simulator publishes, then reports), so a
    /// reader woken on the other side finds what it wakes for.
    pub samples: Vec<SampleRoute>,
    /// Event services whose notifications cross (after the samples in a
    /// batch's route indices, `wire`).
    pub events: Vec<String>,
}

/// Whether a robot runs on the host.
fn on_host(remote: &[usize], topic: &str) -> bool {
    topic
        .parse::<Topic>()
        .ok()
        .and_then(Topic::robot)
        .is_some_and(|r| remote.contains(&r))
}

/// The direction(s) a channel of the run crosses in, for a host running
/// the agents of `remote`: `None` for what stays home (status, truth, the
/// other robots' calls and cameras).
fn crossing(channel: &Channel, remote: &[usize]) -> &'static [Direction] {
    use Direction::*;
    match channel.kind {
        Kind::Frame | Kind::PolicySnapshot => &[ToHost],
        Kind::Camera | Kind::Call if on_host(remote, &channel.topic) => &[ToHost],
        Kind::Camera | Kind::Call => &[],
        Kind::Report => &[ToRun],
        // The host supervisor declares its own dead agents down, as the
        // run's supervisor does for its children.
        Kind::Control => &[ToRun],
        Kind::Sightings | Kind::PolicyUpdate => &[ToHost, ToRun],
        Kind::Status | Kind::Truth => &[],
    }
}

/// Drain order: see [`Routes::samples`].
fn drain_rank(kind: Kind) -> u8 {
    match kind {
        Kind::PolicySnapshot => 0,
        Kind::PolicyUpdate => 1,
        Kind::Sightings => 2,
        Kind::Frame => 3,
        Kind::Camera => 4,
        Kind::Call => 5,
        Kind::Report => 6,
        Kind::Control => 7,
        Kind::Status | Kind::Truth => 8,
    }
}

/// What crosses in `direction` for a run of `robots` robots whose agents
/// `remote` run on the host.
pub fn routes(robots: usize, remote: &[usize], direction: Direction) -> Routes {
    // Both sides index records by this list: the same on both, whatever
    // order each was given the robots in.
    let mut remote = remote.to_vec();
    remote.sort_unstable();
    let remote = remote.as_slice();
    let mut samples: Vec<SampleRoute> = channels::of_run(robots)
        .into_iter()
        .filter(|c| crossing(c, remote).contains(&direction))
        .map(|c| SampleRoute {
            topic: c.topic,
            kind: c.kind,
            qos: c.qos,
        })
        .collect();
    samples.sort_by_key(|s| drain_rank(s.kind));
    // A call wakes its agent; a report wakes the simulator; a batch wakes the
    // deciders it was shared for, wherever they run.
    let events = match direction {
        Direction::ToHost => remote.iter().map(|&r| services::wake(r)).collect(),
        Direction::ToRun => std::iter::once(services::SIM_WAKE.to_string())
            .chain(
                (0..robots)
                    .filter(|r| !remote.contains(r))
                    .map(services::wake),
            )
            .collect(),
    };
    Routes { samples, events }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn topics(r: &Routes) -> Vec<&str> {
        r.samples.iter().map(|s| s.topic.as_str()).collect()
    }

    #[test]
    fn a_remote_robot_gets_its_own_calls_and_camera_and_the_shared_services() {
        let to_host = routes(3, &[1], Direction::ToHost);
        let t = topics(&to_host);
        assert_eq!(
            t,
            [
                services::POLICY_SNAPSHOT,
                services::POLICY_UPDATE,
                services::SIGHTINGS,
                services::FRAME,
                "imarl/robot/1/camera",
                "imarl/robot/1/call",
            ]
        );
        assert_eq!(to_host.events, ["imarl/robot/1/wake"]);
        let to_run = routes(3, &[1], Direction::ToRun);
        assert_eq!(
            topics(&to_run),
            [
                services::POLICY_UPDATE,
                services::SIGHTINGS,
                services::REPORT,
                services::CONTROL
            ]
        );
        assert_eq!(
            to_run.events,
            [
                services::SIM_WAKE,
                "imarl/robot/0/wake",
                "imarl/robot/2/wake"
            ]
        );
    }

    #[test]
    fn status_truth_and_other_robots_services_stay_home() {
        for direction in [Direction::ToHost, Direction::ToRun] {
            let r = routes(4, &[0, 2], direction);
            for t in topics(&r) {
                assert!(
                    ![services::STATUS, services::TRUTH].contains(&t),
                    "{t} crosses"
                );
                assert!(!t.contains("/1/") && !t.contains("/3/"), "{t} crosses");
            }
        }
    }
}
