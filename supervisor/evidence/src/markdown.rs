//! `table1.md`: Table I in the paper's layout, each cell "ours mean ± std
//! (paper X)", followed by the per-seed numbers and how they were made.

use super::table1::{Cell, Table1};
use std::fmt::Write;

/// A cell as text: `57.1 ± 3.2 (paper 60.3)`; `± n/a` with one seed;
/// `(paper —)` on a row the paper does not have.
pub fn cell_text(cell: &Cell, status: &str) -> String {
    let paper = cell
        .paper_percent
        .map_or("—".to_owned(), |p| format!("{p:.1}"));
    match &cell.spread_percent {
        None => format!("{status} (paper {paper})"),
        Some(s) => {
            let std = s.std.map_or("n/a".to_owned(), |v| format!("{v:.1}"));
            format!("{:.1} ± {std} (paper {paper})", s.mean)
        }
    }
}

/// The whole `table1.md`.
pub fn render(t: &Table1) -> String {
    let mut s = String::new();
    let _ = writeln!(s, "# Table I reproduced: surveillance capture rate (%)\n");
    let _ = writeln!(
        s,
        "Qi & Zhu, *Intent-aware Multi-agent Reinforcement Learning*, ICRA 2018, Table I. \
Each cell: this implementation's mean ± sample standard deviation over {} seed(s), \
then the paper's number. Capture rate = observed / entered building entries \
(section V-D), {} entries per evaluation, learning off, {} robots.\n",
        t.seeds.len(),
        t.entries,
        t.agents
    );
    let n = t.columns.len();
    let _ = writeln!(
        s,
        "| | Training scene{} | Testing scene |",
        " |".repeat(n - 2)
    );
    let _ = writeln!(s, "|---{}|", "|---".repeat(n));
    let headers: Vec<String> = t
        .columns
        .iter()
        .map(|c| {
            if c.scene == "testing" {
                "—".to_string()
            } else {
                c.label.clone()
            }
        })
        .collect();
    let _ = writeln!(s, "| Training iterations | {} |", headers.join(" | "));
    for row in &t.rows {
        let cells: Vec<String> = row
            .cells
            .iter()
            .map(|c| cell_text(c, &row.status))
            .collect();
        let _ = writeln!(s, "| {} | {} |", row.method, cells.join(" | "));
    }
    let _ = writeln!(
        s,
        "\nModels trained for 1000 iterations on the training scene are tested on the testing scene. \
random and greedy do not learn: one evaluation per seed and scene fills every training-scene column."
    );
    per_seed(&mut s, t);
    bounds(&mut s, t);
    provenance(&mut s, t);
    s
}

fn per_seed(s: &mut String, t: &Table1) {
    let _ = writeln!(s, "\n## Per seed (%)\n");
    let labels: Vec<&str> = t.columns.iter().map(|c| c.label.as_str()).collect();
    let _ = writeln!(s, "| method | seed | {} |", labels.join(" | "));
    let _ = writeln!(s, "|---|---:|{}", "---:|".repeat(labels.len()));
    for row in t.rows.iter().filter(|r| r.status == "measured") {
        for (i, seed) in t.seeds.iter().enumerate() {
            let values: Vec<String> = row
                .cells
                .iter()
                .map(|c| {
                    c.per_seed_percent
                        .get(i)
                        .map_or("—".into(), |v| format!("{v:.1}"))
                })
                .collect();
            let _ = writeln!(s, "| {} | {seed} | {} |", row.method, values.join(" | "));
        }
    }
}

/// Every evaluation's capture rate beside what its own entries allowed: the
/// best fixed posts and the clairvoyant bound (`summary.json`).
fn bounds(s: &mut String, t: &Table1) {
    let _ = writeln!(s, "\n## Beside the bounds (%)\n");
    let _ = writeln!(
        s,
        "Fixed posts: the robots hovering from tick 0 over the best {} distinct buildings on the \
evaluation's own entries; clairvoyant: the most of those entries they could have seen knowing \
them in advance (an upper bound on any policy).\n",
        t.agents
    );
    let _ = writeln!(
        s,
        "| method | seed | scene | iterations | capture | fixed posts | clairvoyant |"
    );
    let _ = writeln!(s, "|---|---:|---|---:|---:|---:|---:|");
    let p = |v: Option<f64>| v.map_or("—".into(), |v| format!("{:.1}", 100.0 * v));
    for r in &t.runs {
        let _ = writeln!(
            s,
            "| {} | {} | {} | {} | {:.1} | {} | {} |",
            r.method,
            r.seed,
            r.scene,
            r.iterations.map_or("—".into(), |k| k.to_string()),
            100.0 * r.eval.capture_rate,
            p(r.eval.monitor_bound),
            p(r.eval.clairvoyant_bound)
        );
    }
}

fn provenance(s: &mut String, t: &Table1) {
    let _ = writeln!(s, "\n## How these numbers were made\n");
    let seeds: Vec<String> = t.seeds.iter().map(|v| v.to_string()).collect();
    let eval: Vec<String> = t.eval_seeds.iter().map(|v| v.to_string()).collect();
    let _ = writeln!(
        s,
        "- training seeds: {}; evaluation world seeds: {}",
        seeds.join(", "),
        eval.join(", ")
    );
    let _ = writeln!(
        s,
        "- engine: {}{}",
        t.engine,
        if t.quick { " (quick setting)" } else { "" }
    );
    let _ = writeln!(
        s,
        "- imarl {}, schema {}, θ layout {:#010x}",
        t.versions.imarl, t.versions.schema, t.versions.theta_layout
    );
    for (name, fp) in &t.versions.scenes {
        let _ = writeln!(s, "- scene {name}: fingerprint {fp}");
    }
    let _ = writeln!(
        s,
        "- every run directory (run.json, summary.json, ledger.jsonl, goals.jsonl, theta.bin) is under runs/; \
table1.json holds every number above"
    );
    let _ = writeln!(
        s,
        "- RNN-POMDP (section V-C 3): one 1000-iteration training run per seed, each robot's W saved as the team passed 100, 200, 300 and 500 iterations; every robot evaluated with robot 0's W; seeds {}",
        if (t.rnn_seeds as usize) < t.seeds.len() {
            format!("{} only (`--rnn-seeds`)", seeds[..t.rnn_seeds as usize].join(", "))
        } else {
            "all".to_string()
        }
    );
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::Spread;

    #[test]
    fn a_cell_shows_mean_std_and_the_paper() {
        let cell = Cell {
            per_seed_percent: vec![50.0, 60.0],
            spread_percent: Spread::of(&[50.0, 60.0]),
            paper_percent: Some(60.3),
        };
        assert_eq!(cell_text(&cell, "measured"), "55.0 ± 7.1 (paper 60.3)");
        let empty = Cell {
            per_seed_percent: vec![],
            spread_percent: None,
            paper_percent: Some(14.3),
        };
        assert_eq!(cell_text(&empty, "not run"), "not run (paper 14.3)");
    }
}
