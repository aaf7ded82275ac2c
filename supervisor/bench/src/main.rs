//! `imarl-bench`: imarl's performance benchmarks. It measures one
//! thing per module, prints a table (key, value, target, met?) and writes the
//! figures as JSON. `scripts/bench.sh` builds in release and runs it.
//!
//! Every figure is a median (or a percentile) over repeated runs, and every
//! ratio is taken within one invocation, so machine noise cancels. A missed
//! target is reported, not failed: the exit code is 0 unless a measurement
//! could not be made at all (then 1) or the command line is wrong (2).
//!
//! The two-process measurements spawn this same binary as their peer
//! (`imarl-bench --role …`, hidden from `--help`).
//!
//! It may use every library crate (micro-benchmarks call them directly; runs
//! are measured through the `imarl` binary), and nothing depends on it.

mod clock;
mod decision;
mod fanout_ice;
mod fanout_uds;
mod frame;
mod hosts;
mod ipc_event;
mod ipc_poll;
mod ipc_uds;
mod machine;
mod peer;
mod record;
mod record_offline;
mod results;
mod rnn_eval;
mod rss;
mod runs;
mod scaling;
mod stats;
mod train;

use anyhow::{Context, Result};
use clap::{Parser, ValueEnum};
use results::Results;
use std::path::PathBuf;
use std::process::ExitCode;

/// imarl's performance benchmarks: prints a table and writes a JSON file.
#[derive(Debug, Parser)]
#[command(name = "imarl-bench", version, about)]
struct Cli {
    /// A smaller version: about a minute on a 2-core machine.
    #[arg(long)]
    quick: bool,
    /// Where to write the JSON figures.
    #[arg(long, default_value = "target/bench/bench.json")]
    out: PathBuf,
    /// The `imarl` binary to run (default: the one beside this binary).
    #[arg(long)]
    imarl: Option<PathBuf>,
    /// Run only these groups (default: all).
    #[arg(long, value_enum, value_delimiter = ',')]
    only: Vec<Group>,
    /// Internal: run as the peer process of a two-process measurement.
    #[command(flatten)]
    peer: peer::PeerArgs,
}

/// A group of measurements, in the order they run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum Group {
    /// `decision_us`, `belief_update_us` (in-process, one agent).
    Decision,
    /// `ipc_one_way_us` (two processes).
    Ipc,
    /// `fanout8_us` (nine processes).
    Fanout,
    /// `train_wall_s` and `rnn.eval_300_entries_s` (the `imarl` binary).
    Train,
    /// `scaling_ticks_per_s` (the `imarl` binary).
    Scaling,
    /// `rss_mb` (the `imarl` binary).
    Rss,
    /// `record_overhead` (the `imarl` binary with and without `--record`).
    Record,
    /// `hosts.*`: robots on another host (the `imarl` binary, `imarl join`
    /// and the relay over zenoh on loopback).
    Hosts,
}

/// How big the run is.
#[derive(Debug, Clone, Copy)]
pub struct Size {
    /// `--quick`.
    pub quick: bool,
}

impl Size {
    /// `quick` in quick mode, else `full`.
    pub fn pick<T>(self, quick: T, full: T) -> T {
        if self.quick {
            quick
        } else {
            full
        }
    }
}

fn main() -> ExitCode {
    // The hosts group relays in this process too (`hosts.call_one_way_us`):
    // with the runtimes `imarl` relays with.
    imarl_relay::session::choose_runtimes();
    let cli = match Cli::try_parse() {
        Ok(cli) => cli,
        Err(e) => {
            let code = if e.use_stderr() { 2 } else { 0 };
            e.print().ok();
            return ExitCode::from(code);
        }
    };
    if let Some(role) = cli.peer.role {
        return match peer::run(role, &cli.peer) {
            Ok(()) => ExitCode::SUCCESS,
            Err(e) => {
                eprintln!("imarl-bench peer: error: {e:#}");
                ExitCode::from(1)
            }
        };
    }
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    match run(&cli) {
        Ok(Exit::Measured) => ExitCode::SUCCESS,
        Ok(Exit::Failed) => ExitCode::from(1),
        Ok(Exit::BadInput) => ExitCode::from(2),
        Err(e) => {
            eprintln!("imarl-bench: error: {e:#}");
            ExitCode::from(1)
        }
    }
}

/// How a run ended.
enum Exit {
    /// Every group was measured (targets met or not).
    Measured,
    /// A group could not be measured.
    Failed,
    /// The command line or the environment is wrong.
    BadInput,
}

/// Runs the chosen groups.
fn run(cli: &Cli) -> Result<Exit> {
    let size = Size { quick: cli.quick };
    let imarl = match &cli.imarl {
        Some(p) => p.clone(),
        None => std::env::current_exe()
            .context("cannot find this binary")?
            .with_file_name("imarl"),
    };
    let mut results = Results::new(machine::Machine::probe(), cli.quick);
    let wanted = |g: Group| cli.only.is_empty() || cli.only.contains(&g);
    if [
        Group::Train,
        Group::Scaling,
        Group::Rss,
        Group::Record,
        Group::Hosts,
    ]
    .into_iter()
    .any(wanted)
        && !imarl.is_file()
    {
        eprintln!(
            "imarl-bench: no imarl binary at {} (build it: cargo build --release, or pass --imarl)",
            imarl.display()
        );
        return Ok(Exit::BadInput);
    }
    // Fail on an unwritable --out now, not after the measurements.
    if let Err(e) = results.write(&cli.out) {
        eprintln!("imarl-bench: {e:#}");
        return Ok(Exit::BadInput);
    }
    let groups = [
        Group::Decision,
        Group::Ipc,
        Group::Fanout,
        Group::Train,
        Group::Scaling,
        Group::Rss,
        Group::Record,
        Group::Hosts,
    ];
    let mut ok = true;
    for group in groups {
        if !wanted(group) {
            continue;
        }
        let name = format!("{group:?}").to_lowercase();
        eprintln!("imarl-bench: {name} …");
        results.set(
            &format!("meta.load_1min_before.{name}"),
            machine::load_1min(),
        );
        let outcome = match group {
            Group::Decision => decision::measure(size, &mut results),
            Group::Ipc => measure_ipc(size, &mut results),
            Group::Fanout => measure_fanout(size, &mut results),
            Group::Train => train::measure(size, &imarl, &mut results)
                .and_then(|()| rnn_eval::measure(&imarl, &mut results)),
            Group::Scaling => scaling::measure(size, &imarl, &mut results),
            Group::Rss => rss::measure(size, &imarl, &mut results),
            Group::Record => record::measure(size, &imarl, &mut results),
            Group::Hosts => hosts::measure(size, &imarl, &mut results),
        };
        if let Err(e) = outcome {
            eprintln!("imarl-bench: {name} failed: {e:#}");
            results.error(&name, &format!("{e:#}"));
            ok = false;
        }
    }
    print!("{}", results.table());
    results.write(&cli.out)?;
    println!("figures written to {}", cli.out.display());
    Ok(if ok { Exit::Measured } else { Exit::Failed })
}

fn measure_ipc(size: Size, results: &mut Results) -> Result<()> {
    // In rounds, each transport in turn, so the machine's noise falls on all alike.
    let rounds = size.pick(4, 5);
    let (pings, polls) = (
        size.pick(2000, 10_000) / rounds,
        size.pick(20_000, 100_000) / rounds,
    );
    let (mut event, mut poll, mut uds) = (Vec::new(), Vec::new(), Vec::new());
    for _ in 0..rounds {
        event.extend(ipc_event::measure(pings)?);
        poll.extend(ipc_poll::measure(polls)?);
        uds.extend(ipc_uds::measure(pings)?);
    }
    ipc_uds::report(results, &event, &poll, &uds);
    Ok(())
}

fn measure_fanout(size: Size, results: &mut Results) -> Result<()> {
    let fanouts = fanout_uds::measure(size)?;
    fanout_uds::report(results, &fanouts);
    Ok(())
}
