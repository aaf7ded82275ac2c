//! The reproduction as files: `imarl table1` runs the real binary for
//! every cell of Table I and writes table1.md, table1.json and the figures;
//! `imarl figures` redraws them from those files.

mod support;

use std::path::Path;
use support::*;

/// Table I's numbers, row by row (random, greedy, RNN-POMDP, ours).
const PAPER: [[f64; 6]; 4] = [
    [29.7, 29.7, 29.7, 29.7, 29.7, 34.4],
    [31.4, 31.4, 31.4, 31.4, 31.4, 35.2],
    [17.3, 22.9, 20.8, 21.0, 23.6, 14.3],
    [13.8, 19.1, 60.3, 62.4, 59.3, 77.3],
];
const FIGURES: [&str; 4] = ["fig7_theta", "learning_curve", "fig8_timeline", "map_paths"];

/// Asserts `path` is a PNG of a plausible size: the signature, then the IHDR
/// width and height.
fn assert_png(path: &Path) {
    let bytes = std::fs::read(path).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
    assert!(
        bytes.len() > 10_000,
        "{} is only {} bytes",
        path.display(),
        bytes.len()
    );
    assert_eq!(
        &bytes[..8],
        b"\x89PNG\r\n\x1a\n",
        "{} is not a PNG",
        path.display()
    );
    let width = u32::from_be_bytes(bytes[16..20].try_into().unwrap());
    let height = u32::from_be_bytes(bytes[20..24].try_into().unwrap());
    assert!(
        width >= 600 && height >= 400,
        "{}: {width}×{height}",
        path.display()
    );
}

fn assert_figures(dir: &Path) {
    for name in FIGURES {
        assert_png(&dir.join(format!("{name}.png")));
        let svg = std::fs::read_to_string(dir.join(format!("{name}.svg"))).unwrap();
        assert!(
            svg.starts_with("<svg") && svg.contains("<text"),
            "{name}.svg has no text"
        );
    }
}

#[test]
fn table1_quick_writes_every_cell_and_every_figure() {
    let out = fresh_dir("table1");
    let o = out.to_str().unwrap();
    run_ok(&["table1", "--quick", "--seeds", "1", "--out", o]);

    let md = std::fs::read_to_string(out.join("table1.md")).unwrap();
    for (method, paper) in ["random", "greedy", "RNN-POMDP", "ours"].iter().zip(PAPER) {
        let line = md
            .lines()
            .find(|l| l.starts_with(&format!("| {method} |")))
            .unwrap_or_else(|| panic!("no {method} row in table1.md:\n{md}"));
        let cells: Vec<&str> = line.trim_matches('|').split('|').skip(1).collect();
        assert_eq!(cells.len(), 6, "{line}");
        for (cell, p) in cells.iter().zip(paper) {
            assert!(
                cell.contains(&format!("(paper {p:.1})")),
                "{method}: {cell}"
            );
            if *method == "RNN-POMDP" {
                // --quick leaves the RNN out (25 minutes per seed; tests/rnn.rs trains it).
                assert!(cell.contains("not run"), "{cell}");
            } else {
                assert!(cell.contains(" ± "), "{method}: {cell}");
            }
        }
    }
    // The patrol row is ours alone: measured, no paper number.
    let patrol = md
        .lines()
        .find(|l| l.starts_with("| patrol |"))
        .unwrap_or_else(|| panic!("no patrol row in table1.md:\n{md}"));
    assert_eq!(patrol.matches(" ± ").count(), 6, "{patrol}");
    assert_eq!(patrol.matches("(paper —)").count(), 6, "{patrol}");
    // So is the learned extension's row: one training per column, like ours.
    let anticipate = md
        .lines()
        .find(|l| l.starts_with("| ours + anticipation |"))
        .unwrap_or_else(|| panic!("no anticipation row in table1.md:\n{md}"));
    assert_eq!(anticipate.matches(" ± ").count(), 6, "{anticipate}");
    assert_eq!(anticipate.matches("(paper —)").count(), 6, "{anticipate}");
    assert!(
        md.contains("| Training iterations | 100 | 200 | 300 | 500 | 1000 | — |"),
        "{md}"
    );

    let table = json(&out, "table1.json");
    assert_eq!(table["seeds"], serde_json::json!([1]));
    assert_eq!(table["engine"], "processes");
    assert_eq!(table["columns"].as_array().unwrap().len(), 6);
    let rows = table["rows"].as_array().unwrap();
    assert_eq!(rows.len(), 6);
    for row in &rows[4..] {
        assert!(row["cells"]
            .as_array()
            .unwrap()
            .iter()
            .all(|c| c["paper_percent"].is_null()));
    }
    for (row, paper) in rows.iter().zip(PAPER) {
        let cells = row["cells"].as_array().unwrap();
        for (cell, p) in cells.iter().zip(paper) {
            assert_eq!(cell["paper_percent"].as_f64(), Some(p));
            let measured = row["status"] == "measured";
            assert_eq!(
                cell["per_seed_percent"].as_array().unwrap().len(),
                measured as usize,
                "{row}"
            );
        }
    }
    // Every number is a child run's summary: ours after 1000 iterations on the training scene.
    let ours = &rows[3]["cells"][4];
    let rate = capture_rate(&out.join("runs/seed-1/intent-1000-training"));
    assert_eq!(ours["per_seed_percent"][0].as_f64(), Some(100.0 * rate));
    let runs = table["runs"].as_array().unwrap();
    assert_eq!(
        runs.len(),
        6 + 6 + 6,
        "5 + 1 intent evaluations, 3 × 2 baseline ones and 5 + 1 anticipate ones"
    );
    for run in runs {
        let dir = out.join(run["dir"].as_str().unwrap());
        assert_eq!(json(&dir, "summary.json")["mode"], "eval");
        assert_no_leftovers(&dir);
    }
    assert!(out.join("runs/seed-1/train-1000/theta.bin").exists());
    assert_figures(&out.join("figures"));

    // A second invocation with --reuse runs nothing and gives the same numbers.
    let again = run_ok(&[
        "table1",
        "--quick",
        "--seeds",
        "1",
        "--reuse",
        "--no-figures",
        "--out",
        o,
    ]);
    let stdout = String::from_utf8_lossy(&again.stdout);
    assert_eq!(stdout.matches(", reused)").count(), 12 + 5 + 11, "{stdout}");
    let reused = json(&out, "table1.json");
    assert_eq!(reused["rows"], table["rows"]);

    // `imarl figures` redraws them from the files alone.
    std::fs::remove_dir_all(out.join("figures")).unwrap();
    let drawn = run_ok(&["figures", "--out", o, "--ticks", "400"]);
    assert_figures(&out.join("figures"));
    // The map's in-process replay is the recorded run, goal for goal.
    let said = format!(
        "{}{}",
        String::from_utf8_lossy(&drawn.stdout),
        String::from_utf8_lossy(&drawn.stderr)
    );
    assert!(!said.contains("differs from its goals.jsonl"), "{said}");
}

#[test]
fn figures_refuses_a_missing_input() {
    let out = fresh_dir("figures-missing");
    let o = out.to_str().unwrap();
    let result = imarl()
        .args(["figures", "--out", o, "--theta", "no/such/theta.bin"])
        .output()
        .unwrap();
    assert_eq!(result.status.code(), Some(2));
    assert!(String::from_utf8_lossy(&result.stderr).contains("no/such/theta.bin"));
    let result = imarl().args(["figures", "--out", o]).output().unwrap();
    assert_eq!(
        result.status.code(),
        Some(2),
        "{}",
        String::from_utf8_lossy(&result.stderr)
    );
}

/// Draws the figures of a 60-entry evaluation of `policy` (with `theta`)
/// and checks the interception map: a robot leaving its post to follow a
/// human and flying back to it.
fn assert_draws_an_interception(policy: &str, theta: Option<&str>) {
    let run = fresh_dir(&format!("figures-intercept-run-{policy}"));
    let r = run.to_str().unwrap();
    let mut args = vec![
        "eval",
        "--policy",
        policy,
        "--entries",
        "60",
        "--engine",
        "inproc",
        "--seed",
        "1001",
        "--out",
        r,
    ];
    if let Some(theta) = theta {
        args.extend(["--theta", theta]);
    }
    run_ok(&args);
    let out = fresh_dir(&format!("figures-intercept-{policy}"));
    let o = out.to_str().unwrap();
    run_ok(&["figures", "--out", o, "--run", r]);
    let dir = out.join("figures");
    assert_png(&dir.join("map_interception.png"));
    let svg = std::fs::read_to_string(dir.join("map_interception.svg")).unwrap();
    assert!(svg.contains("leaves its post"), "no episode in the title");
}

#[test]
fn a_patrol_run_draws_a_robot_leaving_its_post_for_a_human_and_coming_back() {
    // Patrol follows whoever passes its crossroad and then flies back to it,
    // so an evaluation of 60 entries holds such an episode; `imarl figures`
    // finds the first in its replay and draws it.
    assert_draws_an_interception("patrol", None);
}

#[test]
fn an_anticipating_run_draws_its_interceptions_from_its_own_theta() {
    // The replay loads the run's θ as the run's own policy's checkpoint (an
    // `anticipate-theta`, which the paper's policy refuses). One short
    // training is enough: its team follows humans from its posts too.
    let train = fresh_dir("figures-intercept-train");
    let t = train.to_str().unwrap();
    run_ok(&[
        "train",
        "--policy",
        "anticipate",
        "--engine",
        "inproc",
        "--iterations",
        "300",
        "--tries",
        "1",
        "--out",
        t,
    ]);
    let theta = train.join("theta.bin");
    assert_draws_an_interception("anticipate", Some(theta.to_str().unwrap()));
}
