//! Why a sweep run fell short: a failure class read from the evaluation's end
//! (its final goals) and its goal timeline (how often goals changed).

use serde::{Deserialize, Serialize};

use imarl_core::town::EQUILIBRIUM_WINDOW;

/// Whether a team of `robots`, each changing building `changes_per_1000`
/// times per 1000 ticks, is hopping: the team as a whole changes building
/// more than once per [`EQUILIBRIUM_WINDOW`] on average, so the window of
/// quiet ticks an equilibrium needs rarely comes (trips to track a human and
/// back are no building change, [`goal_change_rate`]).
pub fn is_hopping(robots: usize, changes_per_1000: f64) -> bool {
    changes_per_1000 * robots as f64 * EQUILIBRIUM_WINDOW as f64 / 1000.0 > 1.0
}

/// How a run that did not settle (or fell below the floor) failed.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum FailureClass {
    /// Every robot ended on one and the same target.
    AllOnOneTarget,
    /// Robots kept moving from building to building ([`is_hopping`]).
    Hopping,
    /// A robot ended over an entrance or a crossroad, or with no goal.
    ParkedOffBuildings,
    /// Some robots shared a building, leaving another unwatched.
    SharedBuilding,
    /// A robot ended tracking a human.
    Tracking,
    /// The team settled on pairwise different buildings, and those buildings
    /// saw few of the run's entries (below the floor of fixed posts).
    QuietBuildings,
    /// None of the above (e.g. settled late, or the equilibrium broke).
    Other,
}

impl FailureClass {
    /// The class as written in `sweep.md`.
    pub fn label(self) -> &'static str {
        match self {
            FailureClass::AllOnOneTarget => "all on one target",
            FailureClass::Hopping => "hopping",
            FailureClass::ParkedOffBuildings => "parked off buildings",
            FailureClass::SharedBuilding => "shared building",
            FailureClass::Tracking => "tracking",
            FailureClass::QuietBuildings => "quiet buildings",
            FailureClass::Other => "other",
        }
    }
}

/// The class of a run from its final goal labels (`building:x`, `track:7`,
/// `entrance:y`, `none`, …), its goal changes per robot per 1000 ticks and
/// whether it settled into an equilibrium.
pub fn classify(final_goals: &[String], changes_per_1000: f64, settled: bool) -> FailureClass {
    let distinct: std::collections::BTreeSet<&str> =
        final_goals.iter().map(String::as_str).collect();
    if final_goals.len() > 1 && distinct.len() == 1 {
        return FailureClass::AllOnOneTarget;
    }
    if is_hopping(final_goals.len(), changes_per_1000) {
        return FailureClass::Hopping;
    }
    if final_goals.iter().any(|g| g.starts_with("track:")) {
        return FailureClass::Tracking;
    }
    if final_goals.iter().any(|g| !g.starts_with("building:")) {
        return FailureClass::ParkedOffBuildings;
    }
    if distinct.len() < final_goals.len() {
        return FailureClass::SharedBuilding;
    }
    if settled {
        return FailureClass::QuietBuildings;
    }
    FailureClass::Other
}

/// Building-to-building goal changes per robot per 1000 ticks in a run's
/// `goals.jsonl`. Only a change from one building to another is hopping: a
/// robot that leaves its building to track a human and comes back after the
/// entry is doing its job, and its first goal is no change at all. Lines
/// that are not a goal change (malformed, no `robot` or `goal`) are skipped.
pub fn goal_change_rate(goals_jsonl: &str, robots: usize, ticks: u64) -> f64 {
    let mut current: std::collections::HashMap<u64, String> = std::collections::HashMap::new();
    let mut changes = 0u64;
    for line in goals_jsonl.lines().filter(|l| !l.trim().is_empty()) {
        let Ok(v) = serde_json::from_str::<serde_json::Value>(line) else {
            continue;
        };
        let (Some(robot), Some(goal)) = (v["robot"].as_u64(), v["goal"].as_str()) else {
            continue;
        };
        let previous = current.insert(robot, goal.to_string());
        let is_building = |g: &str| g.starts_with("building:");
        if previous.is_some_and(|p| is_building(&p) && is_building(goal) && p != goal) {
            changes += 1;
        }
    }
    changes as f64 * 1000.0 / (robots.max(1) as f64 * ticks.max(1) as f64)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn goals(g: &[&str]) -> Vec<String> {
        g.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn classes_follow_the_final_goals_and_the_change_rate() {
        let one = goals(&["building:a", "building:a", "building:a"]);
        assert_eq!(classify(&one, 50.0, false), FailureClass::AllOnOneTarget);
        let spread = goals(&["building:a", "building:b", "building:c"]);
        assert_eq!(classify(&spread, 9.0, false), FailureClass::Hopping);
        // 3 robots × 0.8 per 1000 ticks: 1.2 changes per 500-tick window.
        assert_eq!(classify(&spread, 0.8, false), FailureClass::Hopping);
        // 3 robots × 0.6: 0.9 per window, quiet windows come.
        assert_eq!(classify(&spread, 0.6, false), FailureClass::Other);
        // Settled on three different buildings, below the floor all the same.
        assert_eq!(classify(&spread, 0.1, true), FailureClass::QuietBuildings);
        assert_eq!(classify(&one, 0.1, true), FailureClass::AllOnOneTarget);
        let parked = goals(&["building:a", "crossroad:x", "building:c"]);
        assert_eq!(
            classify(&parked, 0.1, false),
            FailureClass::ParkedOffBuildings
        );
        let shared = goals(&["building:a", "building:a", "building:c"]);
        assert_eq!(classify(&shared, 0.1, false), FailureClass::SharedBuilding);
        let tracking = goals(&["building:a", "track:12", "building:c"]);
        assert_eq!(classify(&tracking, 0.1, false), FailureClass::Tracking);
    }

    fn line(tick: u64, robot: u64, goal: &str) -> String {
        format!("{{\"tick\":{tick},\"robot\":{robot},\"goal\":\"{goal}\"}}\n")
    }

    #[test]
    fn the_change_rate_counts_only_building_to_building_changes() {
        let text: String = [
            line(0, 0, "building:a"), // first goals: no change
            line(0, 1, "building:b"),
            line(5, 0, "track:3"),     // leaves to track: not hopping
            line(9, 0, "building:a"),  // back to its building: not hopping
            line(12, 1, "building:c"), // b → c: one hop
            line(20, 1, "entrance:x"),
            line(30, 1, "building:b"), // c → entrance → b: no building-to-building step
            line(40, 0, "building:c"), // a → c: a second hop
        ]
        .concat();
        // 2 hops, 2 robots, 1000 ticks: 1 per robot per 1000 ticks.
        assert_eq!(goal_change_rate(&text, 2, 1000), 1.0);
        assert_eq!(goal_change_rate("", 3, 1000), 0.0);
        assert_eq!(goal_change_rate("{}\nnot json\n", 3, 1000), 0.0);
    }
}
