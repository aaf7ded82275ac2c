//! `rnn.eval_300_entries_s`: what an RNN-POMDP evaluation costs its user,
//! `imarl eval --policy rnn --entries 300 --engine inproc` on the training
//! scene. Its W comes from a one-iteration training (a forward pass costs
//! the same whatever W holds); in-process, so that the time is the agents'
//! decisions and the world's ticks, not IPC.

use crate::results::{number, Results};
use crate::runs::{read_json, Scratch};
use anyhow::{bail, Context, Result};
use std::path::Path;
use std::process::{Command, Stdio};
use std::time::Instant;

/// Entries the evaluation runs for.
const ENTRIES: u64 = 300;

/// Runs and records `rnn.eval_300_entries_s` and `rnn.eval_ms_per_tick`.
pub fn measure(imarl: &Path, results: &mut Results) -> Result<()> {
    let scratch = Scratch::new("rnn-eval")?;
    let train = scratch.run_dir("train");
    let eval = scratch.run_dir("eval");
    let run = |args: &[&str], out: &Path| -> Result<f64> {
        let start = Instant::now();
        let o = Command::new(imarl)
            .args(args)
            .args(["--engine", "inproc", "--out"])
            .arg(out)
            .stdin(Stdio::null())
            .output()
            .with_context(|| format!("cannot start {}", imarl.display()))?;
        if !o.status.success() {
            bail!(
                "imarl {} failed: {}",
                args.join(" "),
                String::from_utf8_lossy(&o.stderr)
            );
        }
        Ok(start.elapsed().as_secs_f64())
    };
    run(&["train", "--policy", "rnn", "--iterations", "1"], &train)?;
    let w = train.join("rnn-0.bin");
    let entries = ENTRIES.to_string();
    let w_arg = w.to_string_lossy().into_owned();
    let wall = run(
        &[
            "eval",
            "--policy",
            "rnn",
            "--theta",
            &w_arg,
            "--entries",
            &entries,
        ],
        &eval,
    )?;
    let ticks = read_json(&eval.join("summary.json"))
        .and_then(|s| s["ticks"].as_u64())
        .context("the evaluation wrote no ticks")?;
    eprintln!("  rnn eval: {ENTRIES} entries, {ticks} ticks in {wall:.1} s");
    results.figure(
        "rnn.eval_300_entries_s",
        wall,
        1,
        "report (3 robots, inproc)",
        None,
    );
    results.set("rnn.eval_ms_per_tick", number(wall * 1e3 / ticks as f64));
    Ok(())
}
