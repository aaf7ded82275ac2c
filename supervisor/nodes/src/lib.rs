//! imarl's process shells: the simulator and agent loops, each wrapping a
//! pure library (the world, the agent) in an iceoryx2 loop that sleeps on
//! events: receive, call the core, publish.
//!
//! The agent binary (`imarl-agent`) is this crate and what it depends on: it
//! may not use the view, plotting or recording crates. The simulator's loop
//! knows recording only as a [`tap::Tap`], which `imarl-watch` implements.
#![warn(missing_docs)]

pub mod agent;
pub mod inbox;
pub mod sim;
pub mod tap;
