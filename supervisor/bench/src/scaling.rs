//! `scaling_ticks_per_s`: lockstep ticks per second of `imarl train` as
//! processes with N agents, and the cost of one agent-tick (clock time /
//! (ticks · N), the clock time being `summary.json`'s `clock_s`: from the
//! whole team there to the end, so start-up, which grows with N, is
//! reported apart as `scaling_startup_s`). The target holds when that cost
//! grows at most linearly with N: the slope of log(cost) against log(N) is
//! at most 1. Then a realtime run at [`REALTIME_HZ`] with
//! [`REALTIME_AGENTS`]: the share of its ticks that started late
//! (`summary.json`'s `late_ticks`), which should stay at most 1 %.

use crate::results::{number, Results};
use crate::runs::{self, Scratch, Train};
use crate::Size;
use anyhow::{Context, Result};
use std::path::Path;
use std::time::Duration;

/// Agent counts measured; the full run adds the most a run can hold.
pub fn agents(size: Size) -> Vec<u16> {
    let mut n = vec![1, 3, 8, 16, 32, 64];
    if !size.quick {
        n.push(imarl_schemas::MAX_ROBOTS as u16);
    }
    n
}

/// Agents of the realtime run.
pub const REALTIME_AGENTS: u16 = 64;

/// The realtime run's tick rate: the paper's robots decide at a few hertz,
/// the world a realtime run simulates at 20 Hz is the rate a viewer watches.
pub const REALTIME_HZ: f64 = 20.0;

/// Iterations per run (fewer for many agents: each tick costs more).
fn iterations(size: Size, agents: u16) -> u64 {
    match (size.quick, agents) {
        (true, 0..=8) => 200,
        (true, 9..=16) => 100,
        (true, 17..=32) => 50,
        (true, _) => 10,
        (false, 0..=3) => 1000,
        (false, 4..=8) => 500,
        (false, 9..=16) => 300,
        (false, 17..=32) => 200,
        (false, 33..=64) => 50,
        (false, _) => 20,
    }
}

/// The cap of one lockstep run: 64 agents take seconds only to start.
fn cap(size: Size, agents: u16) -> Duration {
    Duration::from_secs(match agents {
        0..=32 => size.pick(6, 60),
        33..=64 => size.pick(20, 120),
        _ => 240,
    })
}

/// Runs and records `scaling_*`.
pub fn measure(size: Size, imarl: &Path, results: &mut Results) -> Result<()> {
    let scratch = Scratch::new("scaling")?;
    let mut points = Vec::new();
    for n in agents(size) {
        let run = Train {
            imarl,
            engine: "processes",
            agents: n,
            iterations: Some(iterations(size, n)),
            record: false,
            realtime_hz: None,
            ticks: None,
            cap: cap(size, n),
        };
        let o = runs::train(&run, &scratch.run_dir(&format!("n{n}")), &mut |_, _| {})
            .with_context(|| format!("{n} agents"))?;
        let ticks = o.ticks.unwrap_or(0) as f64;
        // A capped run wrote no summary: its wall time is all there is.
        let clock_s = o.clock_s.unwrap_or(o.wall_s);
        let tps = ticks / clock_s;
        let per_agent_tick_us = clock_s * 1e6 / (ticks * n as f64);
        eprintln!(
            "  {n} agents: {ticks} ticks in {clock_s:.2} s of clock, {:.2} s in all{}",
            o.wall_s,
            if o.timed_out { " (hit the cap)" } else { "" }
        );
        let note = if o.timed_out {
            format!("capped at {:.0} s", cap(size, n).as_secs_f64())
        } else {
            format!("{} iterations", iterations(size, n))
        };
        results.figure(&format!("scaling_ticks_per_s.{n}"), tps, 0, &note, None);
        results.figure(
            &format!("scaling_us_per_agent_tick.{n}"),
            per_agent_tick_us,
            1,
            "",
            None,
        );
        results.figure(
            &format!("scaling_startup_s.{n}"),
            o.wall_s - clock_s,
            2,
            "spawn to clock start, and the end",
            None,
        );
        results.set(&format!("scaling_capped.{n}"), o.timed_out);
        results.set(&format!("scaling_batch_timeouts.{n}"), o.batch_timeouts);
        if per_agent_tick_us.is_finite() && per_agent_tick_us > 0.0 {
            points.push((n as f64, per_agent_tick_us));
        }
    }
    match loglog_slope(&points) {
        Some(slope) => results.figure(
            "scaling_cost_slope",
            slope,
            2,
            "≤ 1 (cost per agent-tick at most linear in N)",
            Some(slope <= 1.0),
        ),
        None => results.set("scaling_cost_slope", number(f64::NAN)),
    }
    realtime(size, imarl, &scratch, results)
}

/// `scaling_realtime_late_share.N`: a realtime run with the most agents
/// (its clock starts once they joined and decided, so start-up is not
/// counted; the cap still allows for it).
fn realtime(size: Size, imarl: &Path, scratch: &Scratch, results: &mut Results) -> Result<()> {
    let n = REALTIME_AGENTS;
    let ticks = size.pick(200, 600);
    let run = Train {
        imarl,
        engine: "processes",
        agents: n,
        iterations: None,
        record: false,
        realtime_hz: Some(REALTIME_HZ),
        ticks: Some(ticks),
        // The run's own length and a start-up's slack.
        cap: Duration::from_secs_f64(ticks as f64 / REALTIME_HZ + 30.0),
    };
    let o = runs::train(
        &run,
        &scratch.run_dir(&format!("realtime-n{n}")),
        &mut |_, _| {},
    )
    .with_context(|| format!("realtime, {n} agents"))?;
    let done = o.ticks.unwrap_or(0);
    let late = o
        .late_ticks
        .context("the realtime run reported no late_ticks")?;
    let share = late_share(late, done);
    eprintln!(
        "  realtime {REALTIME_HZ} Hz, {n} agents: {late} of {done} ticks late, max lag {:.1} ms{}",
        o.max_lag_ms.unwrap_or(f64::NAN),
        if o.timed_out { " (hit the cap)" } else { "" }
    );
    let note = format!("{done} ticks at {REALTIME_HZ} Hz; ≤ 0.01");
    let key = format!("scaling_realtime_late_share.{n}");
    results.figure(&key, share, 3, &note, Some(share <= 0.01));
    results.figure(
        &format!("scaling_realtime_max_lag_ms.{n}"),
        o.max_lag_ms.unwrap_or(f64::NAN),
        1,
        "",
        None,
    );
    results.set(&format!("scaling_realtime_capped.{n}"), o.timed_out);
    Ok(())
}

/// Late ticks as a share of the ticks run (1 when none ran: nothing kept time).
pub fn late_share(late: u64, ticks: u64) -> f64 {
    if ticks == 0 {
        1.0
    } else {
        late as f64 / ticks as f64
    }
}

/// Least-squares slope of ln(y) on ln(x); `None` with fewer than 2 points.
pub fn loglog_slope(points: &[(f64, f64)]) -> Option<f64> {
    if points.len() < 2 {
        return None;
    }
    let n = points.len() as f64;
    let xs: Vec<f64> = points.iter().map(|p| p.0.ln()).collect();
    let ys: Vec<f64> = points.iter().map(|p| p.1.ln()).collect();
    let mx = xs.iter().sum::<f64>() / n;
    let my = ys.iter().sum::<f64>() / n;
    let sxy: f64 = xs.iter().zip(&ys).map(|(x, y)| (x - mx) * (y - my)).sum();
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    (sxx > 0.0).then(|| sxy / sxx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_slope_of_a_power_law_is_its_exponent() {
        let linear: Vec<_> = [1.0, 2.0, 8.0].iter().map(|&x| (x, 3.0 * x)).collect();
        assert!((loglog_slope(&linear).unwrap() - 1.0).abs() < 1e-9);
        let flat: Vec<_> = [1.0, 4.0].iter().map(|&x| (x, 5.0)).collect();
        assert!(loglog_slope(&flat).unwrap().abs() < 1e-9);
        assert_eq!(loglog_slope(&[(1.0, 1.0)]), None);
    }

    #[test]
    fn the_late_share_is_late_ticks_over_ticks_and_a_run_without_ticks_kept_no_time() {
        assert_eq!(late_share(6, 600), 0.01);
        assert_eq!(late_share(0, 600), 0.0);
        assert_eq!(late_share(0, 0), 1.0);
    }
}
