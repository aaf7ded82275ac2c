//! imarl's evidence as files: `imarl table1` reproduces Table I by running
//! the `imarl` binary itself for every cell and writes `table1.md` and
//! `table1.json`; `imarl sweep` does the same over generated towns
//! ([`towns`]); `imarl figures` draws Fig. 7, Fig. 8, the learning curve and
//! the scene's map as PNG and SVG.
//!
//! Reads run files and runs the binary; it may not use IPC, and nothing but
//! the command line depends on it. The one call a user makes first:
//! `imarl table1 --quick`.
#![warn(missing_docs)]

pub mod args;
pub mod children;
pub mod experiment;
pub mod figures;
pub mod markdown;
pub mod paper;
pub mod stats;
pub mod table1;
pub mod towns;

pub use args::{FiguresArgs, Table1Args};

use anyhow::{Context, Result};
use imarl_core::errors::bad_input;
use std::path::{Path, PathBuf};

/// Robots per team in Table I (section V-B: three aerial robots).
pub const AGENTS: usize = 3;

/// `imarl table1`: runs every cell, writes `DIR/table1.{md,json}`, then the figures.
pub fn table1(args: Table1Args) -> Result<()> {
    let seeds = args.seeds.unwrap_or(if args.quick { 2 } else { 5 });
    let entries = args.entries.unwrap_or(if args.quick { 100 } else { 300 });
    std::fs::create_dir_all(&args.out)
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))
        .map_err(bad_input)?;
    let out = std::fs::canonicalize(&args.out)
        .with_context(|| format!("output directory {}", args.out.display()))
        .map_err(bad_input)?;
    let settings = experiment::Settings {
        out: out.clone(),
        seeds: (1..=seeds).collect(),
        entries,
        quick: args.quick,
        methods: paper::Method::ALL
            .into_iter()
            .filter(|m| {
                args.methods.is_empty() || args.methods.iter().any(|p| *p == m.policy().name())
            })
            .collect(),
        reuse: args.reuse,
        // A quick look leaves out the RNN (25 minutes per seed) unless asked.
        rnn_seeds: args
            .rnn_seeds
            .unwrap_or(if args.quick { 0 } else { seeds })
            .min(seeds),
    };
    let runner = children::Runner::current(args.engine)?;
    println!(
        "table1: {seeds} seed(s), {entries} entries per evaluation, engine {}, into {}",
        runner.engine(),
        out.display()
    );
    let runs = experiment::run(&settings, &runner)?;
    let table = table1::Table1::assemble(&settings, runner.engine(), AGENTS, runs)?;
    table.write(&out)?;
    let md = markdown::render(&table);
    let md_path = out.join("table1.md");
    imarl_core::spec::write_atomic(&md_path, md.as_bytes())?;
    println!(
        "\n{}",
        md.lines()
            .take_while(|l| !l.starts_with("## "))
            .collect::<Vec<_>>()
            .join("\n")
    );
    println!(
        "wrote {} and {}",
        md_path.display(),
        table1::Table1::path(&out).display()
    );
    if !args.no_figures {
        let inputs = default_inputs(&out, 1500);
        let written = figures::render(&inputs, &figures::figures_dir(&out))?;
        print_written(&written);
    }
    Ok(())
}

/// `imarl figures`: draws what its inputs allow into `DIR/figures`.
pub fn figures(args: FiguresArgs) -> Result<()> {
    let defaults = default_inputs(&args.out, args.ticks);
    let inputs = figures::Inputs {
        theta: pick("--theta", args.theta, defaults.theta)?,
        run: pick("--run", args.run, defaults.run)?,
        table: pick("--table", args.table, defaults.table)?,
        window: args.ticks,
    };
    if inputs.theta.is_none() && inputs.run.is_none() && inputs.table.is_none() {
        return Err(bad_input(anyhow::anyhow!(
            "nothing to draw: no --theta, --run or --table, and {} holds no `imarl table1` output",
            args.out.display()
        )));
    }
    let written = figures::render(&inputs, &figures::figures_dir(&args.out))?;
    print_written(&written);
    Ok(())
}

/// The inputs of an `imarl table1` output directory that exist: seed 1's
/// 1000-iteration θ, its evaluation on the training scene, and `table1.json`.
pub fn default_inputs(out: &Path, window: u64) -> figures::Inputs {
    let existing = |p: PathBuf| p.exists().then_some(p);
    figures::Inputs {
        theta: existing(experiment::train_dir(out, 1, 1000).join("theta.bin")),
        run: existing(experiment::eval_dir(
            out,
            1,
            paper::Method::Ours,
            Some(1000),
            "training",
        )),
        table: existing(table1::Table1::path(out)),
        window,
    }
}

/// An explicit path must exist; a default one is used when present.
fn pick(
    flag: &str,
    explicit: Option<PathBuf>,
    default: Option<PathBuf>,
) -> Result<Option<PathBuf>> {
    match explicit {
        Some(p) if !p.exists() => Err(bad_input(anyhow::anyhow!(
            "{flag} {}: no such file or directory",
            p.display()
        ))),
        Some(p) => Ok(Some(p)),
        None => Ok(default),
    }
}

fn print_written(written: &[PathBuf]) {
    for path in written {
        println!("figure: {}", path.display());
    }
}
