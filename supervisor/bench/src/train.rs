//! `train_wall_s`: the default `imarl train` (3 agents, training scene, 1000
//! iterations, lockstep) as processes and in-process, alternating, each
//! repeated; the medians and their ratio inproc / multi. Wall time is spawn
//! to exit of the `imarl` command, what a user waits for.

use crate::results::{number, Results};
use crate::runs::{self, Scratch, Train};
use crate::stats::median;
use crate::Size;
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Duration;

/// Runs and records `train_wall_s.*`.
pub fn measure(size: Size, imarl: &Path, results: &mut Results) -> Result<()> {
    let reps = size.pick(3, 5);
    let cap = Duration::from_secs(size.pick(10, 60));
    let scratch = Scratch::new("train")?;
    let (mut multi, mut inproc) = (Vec::new(), Vec::new());
    let (mut timeouts, mut batch_timeouts, mut ticks) = (0usize, Vec::new(), None);
    let (mut warnings, mut engine_wall) = (Vec::new(), Vec::new());
    for i in 0..reps {
        // Once a processes run hits the cap, more of them cannot change the verdict.
        if timeouts == 0 {
            let run = Train {
                imarl,
                engine: "processes",
                agents: 3,
                iterations: None,
                record: false,
                realtime_hz: None,
                ticks: None,
                cap,
            };
            let o = runs::train(
                &run,
                &scratch.run_dir(&format!("multi-{i}")),
                &mut |_, _| {},
            )
            .context("processes run")?;
            timeouts += o.timed_out as usize;
            batch_timeouts.push(o.batch_timeouts as f64);
            warnings.push(o.warnings as f64);
            engine_wall.extend(o.summary_wall_s);
            multi.push(o.wall_s);
            if !o.timed_out {
                ticks = o.ticks.or(ticks);
            }
            eprintln!(
                "  processes: {:.2} s{}",
                o.wall_s,
                if o.timed_out { " (hit the cap)" } else { "" }
            );
        }
        let run = Train {
            imarl,
            engine: "inproc",
            agents: 3,
            iterations: None,
            record: false,
            realtime_hz: None,
            ticks: None,
            cap: Duration::from_secs(120),
        };
        let o = runs::train(
            &run,
            &scratch.run_dir(&format!("inproc-{i}")),
            &mut |_, _| {},
        )
        .context("inproc run")?;
        ticks = ticks.or(o.ticks);
        inproc.push(o.wall_s);
    }
    let m = median(&multi).unwrap_or(f64::NAN);
    let p = median(&inproc).unwrap_or(f64::NAN);
    let ratio = p / m;
    if timeouts > 0 {
        results.set("train_wall_s.multi", number(m));
        results.row(
            "train_wall_s.multi",
            &format!("> {m:.1} (capped)"),
            "≤ 2 s",
            Some(false),
        );
        results.set("train_wall_s.multi_capped", true);
    } else {
        results.figure("train_wall_s.multi", m, 3, "≤ 2 s", Some(m <= 2.0));
        results.set("train_wall_s.multi_capped", false);
    }
    results.figure("train_wall_s.inproc", p, 3, "report", None);
    if timeouts > 0 {
        results.set("train_wall_s.ratio", number(ratio));
        results.row(
            "train_wall_s.ratio",
            &format!("< {ratio:.4}"),
            "≥ 0.5 (inproc / multi)",
            Some(false),
        );
    } else {
        results.figure(
            "train_wall_s.ratio",
            ratio,
            3,
            "≥ 0.5 (inproc / multi)",
            Some(ratio >= 0.5),
        );
    }
    results.set(
        "train_wall_s.multi_runs",
        multi.iter().map(|&v| number(v)).collect::<Vec<_>>(),
    );
    results.set(
        "train_wall_s.inproc_runs",
        inproc.iter().map(|&v| number(v)).collect::<Vec<_>>(),
    );
    results.set("train_wall_s.cap_s", cap.as_secs());
    if let Some(t) = ticks {
        results.set("train_wall_s.ticks", t);
    }
    results.set(
        "train_wall_s.multi_summary_wall_s",
        engine_wall.iter().map(|&v| number(v)).collect::<Vec<_>>(),
    );
    if let Some(w) = median(&warnings) {
        results.set("train_wall_s.multi_warnings", number(w));
    }
    if let Some(b) = median(&batch_timeouts) {
        results.figure(
            "train_wall_s.multi_batch_timeouts",
            b,
            0,
            "decisions that waited out a teammate's batch",
            None,
        );
    }
    Ok(())
}
