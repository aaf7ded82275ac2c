//! The most robots a run holds: 128 agent processes beside one simulator, on
//! its own test binary so that their start-up shares the machine with no
//! other test.

mod support;

use support::*;

#[test]
fn a_lockstep_team_of_128_robots_equals_the_in_process_engine_and_drops_nothing() {
    // Robot sets of 128 bits on the wire (a second mask word), and the
    // team's θ steps bounded so that 128 learners sharing it do not make it
    // diverge: before the bound, teams of 16 and more sent steps their
    // teammates refused as out of range (544 samples at 16 robots), so θ,
    // the ledger and the goals of the processes parted from the in-process
    // engine's. Here they must agree bit for bit, with nothing refused.
    let (multi, inproc) = run_on_both_engines(
        "scale-128",
        &[
            "train",
            "--agents",
            "128",
            "--iterations",
            "10",
            "--seed",
            "7",
        ],
    );
    let summary = json(&multi, "summary.json");
    assert_eq!(summary["agents"], 128, "{summary}");
    assert_eq!(summary["rejected_samples"], 0, "{summary}");
    assert_same_run(
        &multi,
        &inproc,
        &["theta.bin", "ledger.jsonl", "goals.jsonl"],
    );
    let goals = std::fs::read_to_string(multi.join("goals.jsonl")).unwrap();
    assert!(goals.contains("\"robot\":127"), "robot 127 never decided");
    assert_no_leftovers(&multi);
}
