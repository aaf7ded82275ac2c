//! Messages from the agents to the simulator.

use iceoryx2::prelude::ZeroCopySend;

wire_enum! {
    /// What an [`AgentReport`] says (its `kind`).
    pub enum ReportKind {
        /// A (re)started agent takes over its robot.
        Join = 1,
        /// The agent decided at `tick`.
        Decided = 2,
        /// The agent leaves cleanly.
        Leave = 3,
    }
}

/// An agent's report to the simulator: join, decision or leave.
#[repr(C)]
#[derive(Debug, Clone, Copy, Default, PartialEq, ZeroCopySend)]
#[type_name("imarl.AgentReport.v1")]
pub struct AgentReport {
    /// The agent's [`crate::SCHEMA_VERSION`]; a mismatch is refused.
    pub schema: u32,
    /// [`ReportKind`].
    pub kind: u32,
    /// Robot slot.
    pub robot: u32,
    /// The agent process id (for logs and `processes.json`).
    pub pid: u32,
    /// The tick decided at (DECIDED), the epoch seen (JOIN).
    pub tick: u64,
    /// The chosen goal.
    pub goal: crate::WireGoal,
    /// The next tick this agent decides at unless called earlier.
    pub next_decision_tick: u64,
    /// How many policy updates it published with this decision (0 or 1).
    pub updates: u32,
    /// Simulator epoch the decision was made in.
    pub epoch: u32,
}
