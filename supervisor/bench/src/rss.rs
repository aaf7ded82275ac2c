//! `rss_mb`: peak resident memory (`VmHWM`) of each process kind of a
//! 3-agent processes run, polled every 10 ms from /proc until the run ends
//! (or hits the cap and is stopped). Also what the peak is made of
//! (anonymous, file-backed, shared memory) when it was last read, and the
//! context switches of each kind (voluntary ones are sleeps, i.e. wake-ups).

use crate::results::{number, Results};
use crate::runs::{self, Scratch, Train};
use crate::Size;
use anyhow::{Context, Result};
use imarl_core::report::{ProcessRole, Processes};
use std::collections::BTreeMap;
use std::path::Path;
use std::time::Duration;

/// Bytes in a "MB" of the table: MiB, as /proc counts kB = KiB.
const MIB: f64 = 1024.0 * 1024.0;

/// One process's memory, bytes.
#[derive(Debug, Clone, Copy, Default)]
struct Memory {
    hwm: u64,
    anon: u64,
    file: u64,
    shmem: u64,
    voluntary: u64,
    involuntary: u64,
}

fn read_memory(pid: u32) -> Option<Memory> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let value = |name: &str| -> u64 {
        text.lines()
            .find(|l| l.starts_with(name))
            .and_then(|l| l.split_whitespace().nth(1))
            .and_then(|v| v.parse::<u64>().ok())
            .unwrap_or(0)
    };
    Some(Memory {
        hwm: value("VmHWM:") * 1024,
        anon: value("RssAnon:") * 1024,
        file: value("RssFile:") * 1024,
        shmem: value("RssShmem:") * 1024,
        voluntary: value("voluntary_ctxt_switches:"),
        involuntary: value("nonvoluntary_ctxt_switches:"),
    })
}

/// Runs and records `rss_mb.*`.
pub fn measure(size: Size, imarl: &Path, results: &mut Results) -> Result<()> {
    let scratch = Scratch::new("rss")?;
    let run = Train {
        imarl,
        engine: "processes",
        agents: 3,
        iterations: Some(4000),
        record: false,
        realtime_hz: None,
        ticks: None,
        cap: Duration::from_secs(size.pick(5, 30)),
    };
    let mut peak: BTreeMap<&'static str, Memory> = BTreeMap::new();
    let mut last: BTreeMap<u32, (&'static str, Memory)> = BTreeMap::new();
    let mut hook = |out: &Path, supervisor: u32| {
        let mut pids = vec![("supervisor", supervisor)];
        for c in Processes::children_of(out) {
            let kind = match c.role {
                ProcessRole::Sim => "sim",
                ProcessRole::Agent => "agent",
            };
            pids.push((kind, c.pid));
        }
        for (kind, pid) in pids {
            if let Some(m) = read_memory(pid) {
                last.insert(pid, (kind, m));
                let e = peak.entry(kind).or_default();
                if m.hwm >= e.hwm {
                    *e = m;
                }
            }
        }
    };
    let o = runs::train(&run, &scratch.run_dir("rss"), &mut hook).context("processes run")?;
    for kind in ["agent", "sim", "supervisor"] {
        let Some(m) = peak.get(kind) else {
            results.set(&format!("rss_mb.{kind}"), serde_json::Value::Null);
            results.row(&format!("rss_mb.{kind}"), "not seen", "", None);
            continue;
        };
        let mb = m.hwm as f64 / MIB;
        if kind == "agent" {
            results.figure("rss_mb.agent", mb, 2, "≤ 10 MiB (VmHWM)", Some(mb <= 10.0));
        } else {
            results.figure(&format!("rss_mb.{kind}"), mb, 2, "report (VmHWM)", None);
        }
        results.set(
            &format!("rss_now_mb.{kind}.anon"),
            number(m.anon as f64 / MIB),
        );
        results.set(
            &format!("rss_now_mb.{kind}.file"),
            number(m.file as f64 / MIB),
        );
        results.set(
            &format!("rss_now_mb.{kind}.shmem"),
            number(m.shmem as f64 / MIB),
        );
    }
    let mut total = 0;
    for kind in ["agent", "sim", "supervisor"] {
        let of_kind = last.values().filter(|(k, _)| *k == kind);
        let (v, i) = of_kind.fold((0, 0), |(v, i), (_, m)| {
            (v + m.voluntary, i + m.involuntary)
        });
        total += v;
        results.set(&format!("context_switches.{kind}.voluntary"), v);
        results.set(&format!("context_switches.{kind}.involuntary"), i);
    }
    if let Some(t) = o.ticks.filter(|&t| t > 0) {
        results.figure(
            "context_switches.voluntary_per_tick",
            total as f64 / t as f64,
            3,
            "report (sleeps = wake-ups, all processes)",
            None,
        );
    }
    results.set("rss_run.wall_s", number(o.wall_s));
    results.set("rss_run.capped", o.timed_out);
    if let Some(t) = o.ticks {
        results.set("rss_run.ticks", t);
    }
    Ok(())
}
