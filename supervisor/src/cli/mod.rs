//! The `imarl` command line: the contract users and scripts rely on. Parsing
//! ([`args`]) is apart from resolving a run ([`spec`]: every check before any
//! process starts); `train`/`eval` ([`run`]) and `chaos` ([`chaos`]) have a
//! module each; the other commands belong to the crates that own them
//! (`imarl-watch`, `imarl-evidence`, `imarl-nodes`).

mod args;
mod chaos;
mod run;
mod spec;

use anyhow::Result;
use clap::{Parser, Subcommand};
use imarl_core::errors::{bad_input, exit_code};
use std::io::Write;
use std::path::PathBuf;
use std::process::ExitCode;

use args::{ChaosArgs, EvalArgs, SimArgs, TrainArgs};

/// Intent-aware multi-agent reinforcement learning (Qi & Zhu, ICRA 2018) as
/// real processes: one simulator, one agent per aerial robot, over iceoryx2.
#[derive(Debug, Parser)]
#[command(name = "imarl", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Learn θ until K reward iterations; writes DIR/theta.bin and DIR/summary.json.
    Train(TrainArgs),
    /// Run with learning off until E humans entered buildings; writes DIR/summary.json.
    Eval(EvalArgs),
    /// Run one robot's agent against a running town (the supervisor starts these;
    /// start one by hand to take over a robot).
    Agent(imarl_nodes::agent::AgentArgs),
    /// Run the simulator of a run (started by the supervisor).
    #[command(hide = true)]
    Sim(SimArgs),
    /// A bounded fault drill: SIGKILL random agents (and with --sim the
    /// simulator) during a realtime evaluation; report what survived.
    Chaos(ChaosArgs),
    /// Run some robots' agents on this host for a run on another host
    /// (its `--listen`/`--remote-robots`), relaying over zenoh.
    Join(crate::join::JoinArgs),
    /// Print a θ checkpoint as the labelled table of section IV-B.
    Explain {
        /// The checkpoint.
        theta: PathBuf,
    },
    /// Reproduce Table I (runs `imarl train`/`eval` per cell); writes DIR/table1.md, table1.json, figures/.
    Table1(imarl_evidence::Table1Args),
    /// Generate a town by the design rules of sim/SCENES.md; writes a scene file.
    Town(imarl_evidence::towns::TownArgs),
    /// Train and evaluate on generated towns; writes DIR/sweep.md and sweep.json.
    Sweep(imarl_evidence::towns::SweepArgs),
    /// Draw Fig. 7, Fig. 8, the learning curve and the map as PNG and SVG into DIR/figures.
    Figures(imarl_evidence::FiguresArgs),
    /// Record every message of a running town into an MCAP file (DIR/run.mcap).
    Record(imarl_watch::RecordArgs),
    /// Republish a recording on iceoryx2 under a fresh run directory.
    Replay(imarl_watch::ReplayArgs),
    /// A terminal view of a running town (or of a recording's end).
    View(imarl_watch::ViewArgs),
    /// Message rates, tick rate, restarts and memory of a running town.
    Top(imarl_watch::TopArgs),
}

/// Parses the command line, runs, and maps the outcome to an exit code.
pub fn main() -> ExitCode {
    let cli = Cli::parse();
    if cli.relays() {
        imarl_relay::session::choose_runtimes();
    }
    imarl_ipc::init_process();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that closed its end (`imarl eval … | head -c1`) wanted no
        // more: a quiet success, as ripgrep does.
        Err(e) if imarl_core::errors::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("imarl: error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

impl Cli {
    /// Whether this process will relay over zenoh (it listens for robot
    /// hosts, or is one).
    fn relays(&self) -> bool {
        match &self.command {
            Command::Train(a) => a.common.hosts.listen.is_some(),
            Command::Eval(a) => a.common.hosts.listen.is_some(),
            Command::Join(_) => true,
            _ => false,
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Train(a) => run::train(a),
        Command::Eval(a) => run::eval(a),
        Command::Agent(a) => imarl_nodes::agent::run(&a.run, a.robot, a.child),
        Command::Sim(a) => {
            imarl_nodes::sim::run(&a.run, a.resume, a.child, imarl_watch::sim_tap::open)
        }
        Command::Table1(a) => imarl_evidence::table1(a),
        Command::Town(a) => imarl_evidence::towns::town_cmd(a),
        Command::Sweep(a) => imarl_evidence::towns::sweep::sweep_cmd(a),
        Command::Figures(a) => imarl_evidence::figures(a),
        Command::Record(a) => imarl_watch::record_cmd(a),
        Command::Replay(a) => imarl_watch::replay_cmd(a),
        Command::View(a) => imarl_watch::view_cmd(a),
        Command::Top(a) => imarl_watch::top_cmd(a),
        Command::Chaos(a) => chaos::chaos(a),
        Command::Join(a) => crate::join::join(a),
        Command::Explain { theta } => {
            // Either policy's θ: the checkpoint's kind says how to read it.
            let text = match imarl_agent::checkpoint::load_policy(&theta) {
                Ok(policy) => imarl_agent::explain::markdown(&policy.theta, 0.01),
                Err(e) => match imarl_agent::checkpoint::load_policy_of(
                    &theta,
                    imarl_agent::PolicyKind::Anticipate,
                ) {
                    Ok(policy) => imarl_agent::anticipation::features::explain(&policy.theta, 1e-4),
                    Err(_) => return Err(bad_input(e)),
                },
            };
            let mut out = std::io::stdout().lock();
            out.write_all(text.as_bytes())?;
            out.flush()?;
            Ok(())
        }
    }
}
