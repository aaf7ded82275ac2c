//! imarl's runtime: the supervisor that launches one simulator process and one
//! agent process per robot, the process shells around the `sim` and `agent`
//! libraries, the iceoryx2 plumbing between them, the in-process engine that
//! runs the same libraries without IPC, and the `imarl` command line.
//!
//! The one call a user makes first: `imarl_supervisor::cli::main()`.
#![warn(missing_docs)]

pub mod chaos;
pub mod cli;
pub mod codec;
pub mod engine;
pub mod errors;
pub mod evidence;
pub mod heap;
pub mod ipc;
pub mod janitor;
pub mod lockstep;
pub mod nodes;
pub mod report;
pub mod spec;
pub mod supervise;
pub mod town;
pub mod towns;
pub mod watch;
