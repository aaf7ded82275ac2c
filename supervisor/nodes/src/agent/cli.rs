//! The agent's command line: `imarl agent` and the `imarl-agent` binary,
//! which holds this crate and what it depends on, nothing else.

use clap::{Args, Parser};
use std::path::PathBuf;
use std::process::ExitCode;

/// Which agent to run.
#[derive(Debug, Args)]
pub struct AgentArgs {
    /// The run directory of a running town.
    #[arg(long)]
    pub run: PathBuf,
    /// The robot to drive.
    #[arg(long)]
    pub robot: usize,
    /// Started by the supervisor: exit when it dies.
    #[arg(long, hide = true)]
    pub child: bool,
}

/// `imarl-agent`'s command line: `imarl agent`'s.
#[derive(Debug, Parser)]
#[command(
    name = "imarl-agent",
    version,
    about = "One robot's agent of a running town (as `imarl agent`)"
)]
struct AgentCli {
    #[command(flatten)]
    args: AgentArgs,
}

/// `imarl-agent`: parses the command line, runs the agent, and maps the
/// outcome to an exit code (2: bad input).
pub fn main() -> ExitCode {
    imarl_ipc::init_process();
    let a = AgentCli::parse().args;
    match super::run(&a.run, a.robot, a.child) {
        Ok(()) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("imarl-agent: error: {e:#}");
            ExitCode::from(imarl_core::errors::exit_code(&e))
        }
    }
}
