//! `sweep.md`: the summary line, then one row per run.

use super::sweep::Sweep;
use std::fmt::Write;

fn percent(v: Option<f64>) -> String {
    v.map_or("—".into(), |v| format!("{:.1}", 100.0 * v))
}

/// The whole `sweep.md`.
pub fn render(s: &Sweep) -> String {
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Sweep over generated towns: policy {}\n",
        s.policy.name()
    );
    let _ = writeln!(out, "{}\n", s.summary.line());
    let _ = writeln!(
        out,
        "Towns {:?} ({} entrances, {} crossroads), training seeds {:?} ({} iterations), \
evaluation world seed 1000 + seed ({} entries, learning off), engine {}. \
Fixed posts: the robots hovering from tick 0 over the best k distinct buildings on the run's own \
entries; clairvoyant: the most entries they could have seen knowing them in advance. \
A run is a failure when it did not settle or caught less than 0.8 × fixed posts.\n",
        s.towns, s.entrances, s.crossroads, s.seeds, s.iterations, s.entries, s.engine
    );
    let _ = writeln!(
        out,
        "| town | buildings | robots | seed | capture % | fixed posts % | clairvoyant % | capture / posts | settled at tick | distinct after | building changes / robot / 1000 ticks | failure |"
    );
    let _ = writeln!(
        out,
        "|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---:|---|"
    );
    for r in &s.runs {
        let _ = writeln!(
            out,
            "| {} | {} | {} | {} | {:.1} | {} | {} | {} | {} | {} | {:.1} | {} |",
            r.town,
            r.buildings,
            r.agents,
            r.seed,
            100.0 * r.capture_rate,
            percent(r.monitor_bound),
            percent(r.clairvoyant_bound),
            r.of_monitor.map_or("—".into(), |v| format!("{v:.2}")),
            r.equilibrium_tick.map_or("—".into(), |t| t.to_string()),
            percent(r.distinct_fraction),
            r.goal_changes_per_1000,
            r.failure.map_or("", |f| f.label())
        );
    }
    out
}
