//! The process shells: each wraps a pure library (the world, the agent) in an
//! iceoryx2 loop that sleeps on events: receive, call the core, publish.

pub mod agent;
pub mod inbox;
pub mod lifeline;
pub mod sim;
