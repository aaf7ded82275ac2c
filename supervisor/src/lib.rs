//! imarl's supervisor and command line: `imarl train|eval` launch one
//! simulator process and one agent process per robot, watch them and restart
//! them ([`supervise`]); the chaos drill kills them on purpose ([`chaos`]);
//! [`cli`] parses every `imarl` command and calls the crate that owns it.
//!
//! The top of the dependency graph: it may use every imarl crate, and none
//! uses it. The one call a user makes first: `imarl_supervisor::cli::main()`.
#![warn(missing_docs)]

pub mod chaos;
mod children;
pub mod cli;
mod control;
mod hosts;
pub mod join;
pub mod supervise;
