//! imarl's wire: the `#[repr(C)]` zero-copy messages that cross processes over
//! iceoryx2, the names of the services that carry them, and the schema version.
//! No logic lives here: every process links the same definitions, and iceoryx2
//! refuses to connect ports whose type name, size or alignment differ. The
//! bottom of the dependency graph: it may use no imarl crate and nothing but
//! iceoryx2's derive.
//!
//! Files are named by direction: `sim_to_agent.rs`, `agent_to_sim.rs`,
//! `agent_to_agent.rs`, `supervisor.rs` (supervisor ↔ sim and agents).
#![warn(missing_docs)]

/// A closed set of values that travels in a `u32` field. The field stays a
/// plain integer (a hostile sample may carry any bits, which a Rust enum in
/// shared memory could not hold soundly); writers use `wire()`, readers
/// `from_wire()`, which refuses whatever is not one of the values.
macro_rules! wire_enum {
    ($(#[$meta:meta])* pub enum $name:ident { $($(#[$vmeta:meta])* $variant:ident = $value:literal,)* }) => {
        $(#[$meta])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
        pub enum $name {
            $($(#[$vmeta])* $variant = $value,)*
        }

        impl $name {
            /// The value on the wire.
            pub const fn wire(self) -> u32 {
                self as u32
            }

            /// The value of a wire field, if it is one.
            pub const fn from_wire(value: u32) -> Option<Self> {
                match value {
                    $($value => Some(Self::$variant),)*
                    _ => None,
                }
            }
        }
    };
}

pub mod agent_to_agent;
pub mod agent_to_sim;
pub mod services;
pub mod sim_to_agent;
pub mod supervisor;
pub mod viewer;

pub use agent_to_agent::{PolicyUpdateMsg, SharedSighting, SightingBatch, PHI_BLOCK};
pub use agent_to_sim::{AgentReport, ReportKind};
pub use services::Topic;
pub use sim_to_agent::{AgentCall, CallKind, Camera, Frame, HumanSeen, RobotPose};
pub use supervisor::{Control, ControlKind, GoalKind, PolicySnapshot, Status, WireGoal};
pub use viewer::{HumanTruthWire, RecorderProgress, Tape, Truth, TAPE_BYTES, TAPE_TICKS};

/// Version of every message layout and of the protocol between processes.
/// A process that joins a run checks it (service attribute `imarl.schema` and
/// the `schema` field of [`AgentReport`]) and refuses to talk to another version.
/// 3: recorders get what the simulator publishes on tapes ([`Tape`]).
/// 4: 128 robots; robot sets travel as [`RobotMask`]s.
pub const SCHEMA_VERSION: u32 = 4;

/// The most robots a run can hold.
pub const MAX_ROBOTS: usize = 128;

/// A set of robots on the wire: bit `i % 64` of word `i / 64` is robot `i`.
/// Two words, not a `u128`, so that the messages keep their 8-byte alignment
/// and CDR records it as `uint64[2]`.
pub type RobotMask = [u64; MAX_ROBOTS / 64];

/// The most humans in one camera sample.
pub const MAX_SEEN: usize = 64;

/// The most human observations in one shared batch.
pub const MAX_SHARED: usize = 256;

/// The most humans in one evaluation-side status frame.
pub const MAX_HUMANS: usize = 256;

/// Length of θ (3 agent types × 4 own-goal types × 8 slots), checked against the agent crate.
pub const THETA_LEN: usize = 96;
