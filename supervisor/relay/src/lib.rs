//! imarl's bridge between hosts over zenoh: a robot host runs some robots'
//! agents in its own iceoryx2 domain, and each side's relay mirrors exactly
//! the services those agents use ([`route`]), in order and sample before
//! event ([`pump`]), so a lockstep run across hosts equals one on one host.
//! The run calls [`RunLink::listen`]; a host [`session::connect`],
//! [`greet`] and [`HostLink::start`]. The only crate that links zenoh; it
//! may use the wire, the run core and the IPC plumbing, never the process
//! shells, recording or evidence (the supervisor starts processes around it).
#![warn(missing_docs)]

pub mod greeting;
mod host_side;
pub mod keys;
pub mod pump;
pub mod route;
mod run_side;
pub mod session;
pub mod wire;
mod zerror;

pub use host_side::{greet, GreetError, HostLink, ANSWER_TIMEOUT};
pub use run_side::{token_path, LinkEvent, RunHosts, RunLink};
pub use zenoh::{self, Session};
