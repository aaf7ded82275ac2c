//! Every publish-subscribe service of a run, as recording channels: its
//! topic (the iceoryx2 service name), its message type and its QoS.

use crate::{qos, Qos};
use imarl_schemas::{services, Topic};

/// The message type of a channel.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Kind {
    /// [`imarl_schemas::Frame`].
    Frame,
    /// [`imarl_schemas::Camera`].
    Camera,
    /// [`imarl_schemas::AgentCall`].
    Call,
    /// [`imarl_schemas::AgentReport`].
    Report,
    /// [`imarl_schemas::SightingBatch`].
    Sightings,
    /// [`imarl_schemas::PolicyUpdateMsg`].
    PolicyUpdate,
    /// [`imarl_schemas::PolicySnapshot`].
    PolicySnapshot,
    /// [`imarl_schemas::Control`].
    Control,
    /// [`imarl_schemas::Status`].
    Status,
    /// [`imarl_schemas::Truth`] (EVALUATION SIDE).
    Truth,
}

/// Runs `$body` with `$t` bound to the Rust type of a [`Kind`].
#[macro_export]
#[doc(hidden)]
macro_rules! with_wire_type {
    ($kind:expr, $t:ident => $body:expr) => {{
        use $crate::channels::Kind as K;
        match $kind {
            K::Frame => {
                type $t = imarl_schemas::Frame;
                $body
            }
            K::Camera => {
                type $t = imarl_schemas::Camera;
                $body
            }
            K::Call => {
                type $t = imarl_schemas::AgentCall;
                $body
            }
            K::Report => {
                type $t = imarl_schemas::AgentReport;
                $body
            }
            K::Sightings => {
                type $t = imarl_schemas::SightingBatch;
                $body
            }
            K::PolicyUpdate => {
                type $t = imarl_schemas::PolicyUpdateMsg;
                $body
            }
            K::PolicySnapshot => {
                type $t = imarl_schemas::PolicySnapshot;
                $body
            }
            K::Control => {
                type $t = imarl_schemas::Control;
                $body
            }
            K::Status => {
                type $t = imarl_schemas::Status;
                $body
            }
            K::Truth => {
                type $t = imarl_schemas::Truth;
                $body
            }
        }
    }};
}

impl Kind {
    /// Every kind.
    pub const ALL: [Kind; 10] = [
        Kind::Frame,
        Kind::Camera,
        Kind::Call,
        Kind::Report,
        Kind::Sightings,
        Kind::PolicyUpdate,
        Kind::PolicySnapshot,
        Kind::Control,
        Kind::Status,
        Kind::Truth,
    ];

    /// Whether recorders get these messages on tapes (`imarl-watch`'s tapes)
    /// rather than by subscribing: everything the simulator publishes. The
    /// one list: the tape tap and replay refuse or republish by it.
    pub fn taped(self) -> bool {
        matches!(
            self,
            Kind::Frame | Kind::Camera | Kind::Call | Kind::Status | Kind::Truth
        )
    }

    /// The kind of the run service `topic` (`None` for event services and
    /// the recorder's own).
    pub fn of_topic(topic: &str) -> Option<Kind> {
        Some(match topic.parse::<Topic>().ok()? {
            Topic::Frame => Kind::Frame,
            Topic::Status => Kind::Status,
            Topic::Truth => Kind::Truth,
            Topic::Report => Kind::Report,
            Topic::Sightings => Kind::Sightings,
            Topic::PolicyUpdate => Kind::PolicyUpdate,
            Topic::PolicySnapshot => Kind::PolicySnapshot,
            Topic::Control => Kind::Control,
            Topic::Camera(_) => Kind::Camera,
            Topic::Call(_) => Kind::Call,
            Topic::SimWake | Topic::Wake(_) | Topic::RecorderProgress | Topic::Tape => return None,
        })
    }
}

/// One recorded service.
#[derive(Debug, Clone)]
pub struct Channel {
    /// The iceoryx2 service name, used as the MCAP topic.
    pub topic: String,
    /// Its message type.
    pub kind: Kind,
    /// Its QoS (the recorder's subscriber buffer is the service's maximum).
    pub qos: Qos,
}

/// Every publish-subscribe service of a run with `robots` robots.
pub fn of_run(robots: usize) -> Vec<Channel> {
    let c = |topic: &str, kind, qos| Channel {
        topic: topic.to_string(),
        kind,
        qos,
    };
    let mut v = vec![
        c(services::FRAME, Kind::Frame, qos::frame(robots)),
        c(services::STATUS, Kind::Status, qos::status(robots)),
        c(services::TRUTH, Kind::Truth, qos::truth()),
        c(services::REPORT, Kind::Report, qos::report(robots)),
        c(services::SIGHTINGS, Kind::Sightings, qos::sightings(robots)),
        c(
            services::POLICY_UPDATE,
            Kind::PolicyUpdate,
            qos::policy_update(robots),
        ),
        c(
            services::POLICY_SNAPSHOT,
            Kind::PolicySnapshot,
            qos::policy_snapshot(robots),
        ),
        c(services::CONTROL, Kind::Control, qos::control(robots)),
    ];
    for r in 0..robots {
        v.push(c(&services::camera(r), Kind::Camera, qos::camera()));
        v.push(c(&services::call(r), Kind::Call, qos::call()));
    }
    v
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_channel_of_a_run_is_found_by_its_topic() {
        for channel in of_run(3) {
            assert_eq!(
                Kind::of_topic(&channel.topic),
                Some(channel.kind),
                "{}",
                channel.topic
            );
        }
        for topic in [
            services::SIM_WAKE,
            services::TAPE,
            "imarl/robot/0/wake",
            "imarl/x",
        ] {
            assert_eq!(Kind::of_topic(topic), None, "{topic}");
        }
        let taped: Vec<Kind> = of_run(1)
            .iter()
            .filter(|c| c.kind.taped())
            .map(|c| c.kind)
            .collect();
        assert_eq!(
            taped,
            [
                Kind::Frame,
                Kind::Status,
                Kind::Truth,
                Kind::Camera,
                Kind::Call
            ]
        );
    }
}
