//! `record_overhead`: what `--record` costs a run. The default `imarl train`
//! (processes, lockstep) without and with `--record`, alternating, each
//! repeated; the medians, their ratio (recorded / plain) and the recording's
//! size, and the same for the CPU time of the simulator (the lockstep's
//! critical path) and of the simulator and agents together (steadier than
//! wall time on a shared host; the steal share says how shared it was). (That a recording
//! loses no sample is tested in tests/watch.rs.)

use crate::machine::CpuTimes;
use crate::results::{number, Results};
use crate::runs::{self, Scratch, Train};
use crate::stats::median;
use crate::Size;
use anyhow::{Context, Result};
use imarl_watch::record::{read_stats, recording_path};
use std::path::Path;
use std::time::Duration;

/// Runs and records `record_overhead.*`.
pub fn measure(size: Size, imarl: &Path, results: &mut Results) -> Result<()> {
    let reps = size.pick(5, 7);
    let scratch = Scratch::new("record")?;
    let (mut plain, mut recorded, mut mb) = (Vec::new(), Vec::new(), Vec::new());
    let (mut plain_cpu, mut recorded_cpu, mut holds) = (Vec::new(), Vec::new(), Vec::new());
    let (mut plain_run_cpu, mut recorded_run_cpu) = (Vec::new(), Vec::new());
    let (mut recorder_cpu, mut per_msg_us) = (Vec::new(), Vec::new());
    let mut last_recording = None;
    let before = CpuTimes::now();
    for i in 0..reps {
        for record in [false, true] {
            let run = Train {
                imarl,
                engine: "processes",
                agents: 3,
                iterations: None,
                record,
                realtime_hz: None,
                ticks: None,
                cap: Duration::from_secs(size.pick(20, 60)),
            };
            let dir = scratch.run_dir(&format!("{}-{i}", if record { "record" } else { "plain" }));
            let o = runs::train(&run, &dir, &mut |_, _| {})
                .with_context(|| format!("train, record {record}"))?;
            let world = runs::read_json(&dir.join("world.json"))
                .with_context(|| format!("no readable world.json in {}", dir.display()))?;
            let cpu = world["sim_cpu_s"]
                .as_f64()
                .with_context(|| format!("{} has no sim_cpu_s", dir.display()))?;
            let summary = runs::read_json(&dir.join("summary.json"))
                .with_context(|| format!("no readable summary.json in {}", dir.display()))?;
            let run_cpu = summary["run_cpu_s"]
                .as_f64()
                .with_context(|| format!("{} has no run_cpu_s", dir.display()))?;
            if record {
                recorded_run_cpu.push(run_cpu);
                recorded_cpu.push(cpu);
                holds.push(world["recorder_holds"].as_f64().unwrap_or(f64::NAN));
                recorded.push(o.wall_s);
                let mcap = recording_path(&dir);
                last_recording = Some(mcap.clone());
                let bytes = std::fs::metadata(&mcap).map_or(0, |m| m.len());
                mb.push(bytes as f64 / (1024.0 * 1024.0));
                let stats = read_stats(&mcap)?;
                let cpu_s = stats.get("cpu_s").and_then(|v| v.parse::<f64>().ok());
                recorder_cpu.push(cpu_s.unwrap_or(f64::NAN));
                let messages = stats.get("recorded").and_then(|v| v.parse::<f64>().ok());
                per_msg_us.push(match (cpu_s, messages) {
                    (Some(s), Some(n)) if n > 0.0 => s * 1e6 / n,
                    _ => f64::NAN,
                });
            } else {
                plain_run_cpu.push(run_cpu);
                plain_cpu.push(cpu);
                plain.push(o.wall_s);
            }
        }
    }
    let ratio = compare(results, "", &plain, &recorded);
    results.figure(
        "record_overhead.ratio",
        ratio,
        3,
        // Retired on a 2-core machine: any work on the core a lockstep run
        // leaves idle slows it about 1.1× (BENCHMARKS.md).
        "report (≤ 1.05 retired here: the run's CPU ratio counts)",
        None,
    );
    let run_cpu_ratio = compare(results, "run_cpu_", &plain_run_cpu, &recorded_run_cpu);
    results.figure(
        "record_overhead.run_cpu_ratio",
        run_cpu_ratio,
        3,
        "≤ 1.03 (the simulator's and agents' CPU, recorded / plain)",
        Some(run_cpu_ratio <= 1.03),
    );
    let cpu_ratio = compare(results, "sim_cpu_", &plain_cpu, &recorded_cpu);
    results.figure(
        "record_overhead.sim_cpu_ratio",
        cpu_ratio,
        3,
        "report: the simulator's CPU, recorded / plain",
        None,
    );
    results.figure(
        "record_overhead.recorder_cpu_s",
        median(&recorder_cpu).unwrap_or(f64::NAN),
        3,
        "report: the recorder's own CPU (what the run's slowdown follows, WATCHING.md)",
        None,
    );
    let per_msg = median(&per_msg_us).unwrap_or(f64::NAN);
    results.figure(
        "record_overhead.recorder_cpu_us_per_msg",
        per_msg,
        3,
        "≤ 0.8 (the recorder's CPU per recorded message, µs)",
        Some(per_msg <= 0.8),
    );
    results.figure(
        "record_overhead.recorder_holds",
        median(&holds).unwrap_or(f64::NAN),
        0,
        "report: times the simulator waited for the recorder (watch::gate)",
        None,
    );
    if let (Some(a), Some(b)) = (before, CpuTimes::now()) {
        results.figure(
            "record_overhead.steal_share",
            b.steal_since(&a),
            3,
            "report: CPU time the hypervisor gave to other guests meanwhile (wall-time noise)",
            None,
        );
    }
    if let Some(m) = median(&mb) {
        results.figure("record_overhead.mcap_mb", m, 1, "report", None);
    }
    if let Some(mcap) = last_recording {
        crate::record_offline::measure(&mcap, results)?;
    }
    results.set(
        "record_overhead.plain_runs",
        plain.iter().map(|&v| number(v)).collect::<Vec<_>>(),
    );
    results.set(
        "record_overhead.record_runs",
        recorded.iter().map(|&v| number(v)).collect::<Vec<_>>(),
    );
    Ok(())
}

/// Reports `record_overhead.{what}plain_s` and `{what}record_s`, the medians
/// of the two, and returns their ratio (recorded / plain).
fn compare(results: &mut Results, what: &str, plain: &[f64], recorded: &[f64]) -> f64 {
    let p = median(plain).unwrap_or(f64::NAN);
    let r = median(recorded).unwrap_or(f64::NAN);
    results.figure(
        &format!("record_overhead.{what}plain_s"),
        p,
        3,
        "report",
        None,
    );
    results.figure(
        &format!("record_overhead.{what}record_s"),
        r,
        3,
        "report",
        None,
    );
    r / p
}
