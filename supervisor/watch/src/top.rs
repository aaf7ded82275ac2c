//! `imarl top --run DIR`: per-channel message rates, the world's tick rate,
//! and every process's restarts and resident memory, refreshed every second.
//! Like the view it only subscribes (and drains on a timer).

use super::cdr::Wire;
use super::view::processes;
use anyhow::Result;
use iceoryx2::node::Node;
use iceoryx2::port::subscriber::Subscriber;
use imarl_core::spec::RunSpec;
use imarl_ipc::channels::{self, Channel};
use imarl_ipc::with_wire_type;
use imarl_ipc::Isolation as _;
use imarl_ipc::{self as ipc, Svc};
use std::fmt::Write as _;
use std::path::Path;
use std::time::{Duration, Instant};

trait Counter {
    /// Takes what waits; returns how many samples and the newest tick seen.
    fn drain(&mut self) -> Result<(u64, Option<u64>)>;
}

struct Typed<T: Wire>(Subscriber<Svc, T, ()>);

impl<T: Wire> Counter for Typed<T> {
    fn drain(&mut self) -> Result<(u64, Option<u64>)> {
        let mut n = 0;
        let mut tick = None;
        while let Some(s) = self.0.receive()? {
            n += 1;
            if let Some((_, t)) = s.payload().clock() {
                tick = Some(t);
            }
        }
        Ok((n, tick))
    }
}

fn counter<T: Wire>(spec: &RunSpec, node: &Node<Svc>, c: &Channel) -> Result<Box<dyn Counter>> {
    Ok(Box::new(Typed::<T>(ipc::subscriber::<T>(
        &spec.ipc, node, &c.topic, c.qos,
    )?)))
}

/// One measurement of a run.
#[derive(Debug, Clone, Default)]
pub struct TopSample {
    /// Seconds measured.
    pub seconds: f64,
    /// World ticks per second (from frames).
    pub tick_rate: Option<f64>,
    /// Messages per second received per channel (at most the buffer per drain:
    /// a lower bound when a channel outruns the drain).
    pub rates: Vec<(String, f64)>,
}

/// Formats a measurement and the run's processes as a table.
pub fn table(dir: &Path, s: &TopSample) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "tick rate {}",
        s.tick_rate
            .map_or("–".to_string(), |r| format!("{r:.0} ticks/s"))
    );
    let _ = writeln!(
        out,
        "{:<8} {:>8} {:>9} {:>10}",
        "process", "pid", "restarts", "rss"
    );
    for p in processes(dir) {
        let who = match p.process.robot {
            Some(r) => format!("agent {r}"),
            None => p.process.role.to_string(),
        };
        let rss = p.rss_kb.map_or("gone".to_string(), |kb| {
            format!("{:.1} MB", kb as f64 / 1024.0)
        });
        let _ = writeln!(
            out,
            "{who:<8} {:>8} {:>9} {rss:>10}",
            p.process.pid, p.process.restarts
        );
    }
    let _ = writeln!(out, "{:<24} {:>10}", "channel", "msg/s");
    for (topic, rate) in &s.rates {
        let _ = writeln!(out, "{topic:<24} {rate:>10.1}");
    }
    out
}

/// `imarl top`: prints a table every second until SIGINT, or once with `once`.
pub fn run(dir: &Path, once: bool, drain_ms: u64) -> Result<()> {
    let spec = RunSpec::load(dir)?;
    super::check_running(&spec, dir)?;
    let node = spec.ipc.node(&format!("top-{}", std::process::id()))?;
    let chans = channels::of_run(spec.agents);
    let mut counters = Vec::new();
    for c in &chans {
        counters.push(with_wire_type!(c.kind, T => counter::<T>(&spec, &node, c)?));
    }
    let period = Duration::from_millis(drain_ms.clamp(1, 100));
    // What a late subscriber gets at once (history) is not a rate.
    for c in counters.iter_mut() {
        c.drain()?;
    }
    loop {
        let started = Instant::now();
        let mut counts = vec![0u64; chans.len()];
        let (mut first_tick, mut last_tick) = (None, None);
        let mut interrupted = false;
        while started.elapsed() < Duration::from_secs(1) {
            interrupted = node.wait(period).is_err();
            for (i, c) in counters.iter_mut().enumerate() {
                let (n, tick) = c.drain()?;
                counts[i] += n;
                if chans[i].topic == imarl_schemas::services::FRAME {
                    if let Some(t) = tick {
                        first_tick.get_or_insert(t);
                        last_tick = Some(t);
                    }
                }
            }
            if interrupted {
                break;
            }
        }
        let seconds = started.elapsed().as_secs_f64();
        let sample = TopSample {
            seconds,
            tick_rate: first_tick
                .zip(last_tick)
                .map(|(a, b)| b.saturating_sub(a) as f64 / seconds),
            rates: chans
                .iter()
                .zip(&counts)
                .map(|(c, &n)| (c.topic.clone(), n as f64 / seconds))
                .collect(),
        };
        print!("{}", table(dir, &sample));
        if once || interrupted {
            return Ok(());
        }
        println!();
    }
}
