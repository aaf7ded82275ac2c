//! imarl's run core: what a run is (its spec, its isolation as data), the
//! town that steps the world and schedules the agents in lockstep, the codec
//! between the libraries' types and the wire, the run's files (summary,
//! ledger, goals), and the in-process engine that runs a whole town with no
//! IPC, the reference the processes are tested against.
//!
//! Owns no process and no port: it may not use iceoryx2's ports, the view,
//! plotting or recording (those are `imarl-ipc`, `imarl-watch`,
//! `imarl-evidence`, which depend on this crate, never the reverse).
#![warn(missing_docs)]

pub mod codec;
pub mod engine;
pub mod errors;
pub mod heap;
pub mod isolation;
pub mod lateness;
pub mod lockstep;
pub mod report;
pub mod spec;
pub mod team_wait;
pub mod town;
