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

/// What the repetitions measured.
#[derive(Default)]
struct Walls {
    /// Wall seconds of each processes run.
    multi: Vec<f64>,
    /// Wall seconds of each in-process run.
    inproc: Vec<f64>,
    /// Processes runs that hit the cap.
    timeouts: usize,
    /// Per processes run: decisions that waited out a teammate's batch.
    batch_timeouts: Vec<f64>,
    /// Per processes run: warnings in its log.
    warnings: Vec<f64>,
    /// The wall time each processes run's summary reports.
    engine_wall: Vec<f64>,
    /// Ticks of a run that finished.
    ticks: Option<u64>,
}

/// Runs and records `train_wall_s.*`.
pub fn measure(size: Size, imarl: &Path, results: &mut Results) -> Result<()> {
    let reps = size.pick(3, 5);
    let cap = Duration::from_secs(size.pick(10, 60));
    let scratch = Scratch::new("train")?;
    let mut walls = Walls::default();
    for i in 0..reps {
        // Once a processes run hits the cap, more of them cannot change the verdict.
        if walls.timeouts == 0 {
            walls.processes_run(imarl, &scratch, i, cap)?;
        }
        walls.inproc_run(imarl, &scratch, i)?;
    }
    walls.record(cap, results);
    Ok(())
}

/// The default `imarl train` with `engine`, capped at `cap`.
fn default_train<'a>(imarl: &'a Path, engine: &'static str, cap: Duration) -> Train<'a> {
    Train {
        imarl,
        engine,
        agents: 3,
        iterations: None,
        record: false,
        realtime_hz: None,
        ticks: None,
        cap,
    }
}

impl Walls {
    /// Repetition `i` as processes.
    fn processes_run(
        &mut self,
        imarl: &Path,
        scratch: &Scratch,
        i: usize,
        cap: Duration,
    ) -> Result<()> {
        let run = default_train(imarl, "processes", cap);
        let o = runs::train(
            &run,
            &scratch.run_dir(&format!("multi-{i}")),
            &mut |_, _| {},
        )
        .context("processes run")?;
        self.timeouts += o.timed_out as usize;
        self.batch_timeouts.push(o.batch_timeouts as f64);
        self.warnings.push(o.warnings as f64);
        self.engine_wall.extend(o.summary_wall_s);
        self.multi.push(o.wall_s);
        if !o.timed_out {
            self.ticks = o.ticks.or(self.ticks);
        }
        eprintln!(
            "  processes: {:.2} s{}",
            o.wall_s,
            if o.timed_out { " (hit the cap)" } else { "" }
        );
        Ok(())
    }

    /// Repetition `i` in-process.
    fn inproc_run(&mut self, imarl: &Path, scratch: &Scratch, i: usize) -> Result<()> {
        let run = default_train(imarl, "inproc", Duration::from_secs(120));
        let o = runs::train(
            &run,
            &scratch.run_dir(&format!("inproc-{i}")),
            &mut |_, _| {},
        )
        .context("inproc run")?;
        self.ticks = self.ticks.or(o.ticks);
        self.inproc.push(o.wall_s);
        Ok(())
    }

    /// The medians, their ratio inproc / multi and the raw runs. A capped
    /// processes run only bounds the medians: they are written as bounds
    /// and fail their targets.
    fn record(&self, cap: Duration, results: &mut Results) {
        let m = median(&self.multi).unwrap_or(f64::NAN);
        let p = median(&self.inproc).unwrap_or(f64::NAN);
        let ratio = p / m;
        let capped = self.timeouts > 0;
        if capped {
            bound(
                results,
                "train_wall_s.multi",
                m,
                format!("> {m:.1} (capped)"),
                "≤ 2 s",
            );
        } else {
            results.figure("train_wall_s.multi", m, 3, "≤ 2 s", Some(m <= 2.0));
        }
        results.set("train_wall_s.multi_capped", capped);
        results.figure("train_wall_s.inproc", p, 3, "report", None);
        let target = "≥ 0.5 (inproc / multi)";
        if capped {
            bound(
                results,
                "train_wall_s.ratio",
                ratio,
                format!("< {ratio:.4}"),
                target,
            );
        } else {
            results.figure("train_wall_s.ratio", ratio, 3, target, Some(ratio >= 0.5));
        }
        let numbers = |v: &[f64]| v.iter().map(|&v| number(v)).collect::<Vec<_>>();
        results.set("train_wall_s.multi_runs", numbers(&self.multi));
        results.set("train_wall_s.inproc_runs", numbers(&self.inproc));
        results.set("train_wall_s.cap_s", cap.as_secs());
        if let Some(t) = self.ticks {
            results.set("train_wall_s.ticks", t);
        }
        results.set(
            "train_wall_s.multi_summary_wall_s",
            numbers(&self.engine_wall),
        );
        if let Some(w) = median(&self.warnings) {
            results.set("train_wall_s.multi_warnings", number(w));
        }
        if let Some(b) = median(&self.batch_timeouts) {
            results.figure(
                "train_wall_s.multi_batch_timeouts",
                b,
                0,
                "decisions that waited out a teammate's batch",
                None,
            );
        }
    }
}

/// A figure a capped run only bounds: its number, and a row that shows the
/// bound and fails its target.
fn bound(results: &mut Results, key: &str, value: f64, shown: String, target: &str) {
    results.set(key, number(value));
    results.row(key, &shown, target, Some(false));
}
