//! A run's goal timeline, read back from its `goals.jsonl` (one line per goal
//! change: tick, robot, goal label).

use anyhow::{bail, Context, Result};
use serde::Deserialize;
use std::path::Path;

#[derive(Deserialize)]
struct Line {
    tick: u64,
    robot: usize,
    goal: String,
}

/// Every robot's goal over a run.
#[derive(Debug, Clone, PartialEq)]
pub struct Timeline {
    /// The run's last tick.
    pub end: u64,
    /// Per robot, its goal changes `(tick, label)` in tick order.
    pub changes: Vec<Vec<(u64, String)>>,
}

impl Timeline {
    /// Reads `DIR/goals.jsonl` of a run with `robots` robots that ended at tick `end`.
    pub fn load(run: &Path, robots: usize, end: u64) -> Result<Timeline> {
        let path = run.join("goals.jsonl");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        Self::parse(&text, robots, end).with_context(|| format!("malformed {}", path.display()))
    }

    /// Parses the lines of a `goals.jsonl`.
    pub fn parse(text: &str, robots: usize, end: u64) -> Result<Timeline> {
        let mut changes = vec![Vec::new(); robots];
        for (i, raw) in text
            .lines()
            .enumerate()
            .filter(|(_, l)| !l.trim().is_empty())
        {
            let line: Line =
                serde_json::from_str(raw).with_context(|| format!("line {}", i + 1))?;
            let Some(robot) = changes.get_mut(line.robot) else {
                bail!(
                    "line {}: robot {} of a {robots}-robot run",
                    i + 1,
                    line.robot
                );
            };
            robot.push((line.tick, line.goal));
        }
        for robot in &mut changes {
            robot.sort_by_key(|(tick, _)| *tick);
        }
        Ok(Timeline { end, changes })
    }

    /// Number of robots.
    pub fn robots(&self) -> usize {
        self.changes.len()
    }

    /// `robot`'s goal at `tick` (the last change at or before it).
    pub fn goal_at(&self, robot: usize, tick: u64) -> Option<&str> {
        let changes = self.changes.get(robot)?;
        let i = changes.partition_point(|(t, _)| *t <= tick);
        (i > 0).then(|| changes[i - 1].1.as_str())
    }

    /// `robot`'s goals as `(from, to, label)` segments clipped to `[0, until)`.
    pub fn segments(&self, robot: usize, until: u64) -> Vec<(u64, u64, &str)> {
        let Some(changes) = self.changes.get(robot) else {
            return Vec::new();
        };
        let end = self.end.min(until);
        let mut out = Vec::new();
        for (i, (from, label)) in changes.iter().enumerate() {
            if *from >= end {
                break;
            }
            let to = changes.get(i + 1).map_or(end, |(t, _)| (*t).min(end));
            if to > *from {
                out.push((*from, to, label.as_str()));
            }
        }
        out
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const TEXT: &str = r#"{"goal":"building:museum","robot":0,"tick":0}
{"goal":"building:school","robot":1,"tick":0}
{"goal":"entrance:west-gate","robot":0,"tick":40}
{"goal":"building:bank","robot":0,"tick":90}
"#;

    #[test]
    fn goal_at_is_the_last_change_at_or_before() {
        let t = Timeline::parse(TEXT, 2, 200).unwrap();
        assert_eq!(t.goal_at(0, 0), Some("building:museum"));
        assert_eq!(t.goal_at(0, 39), Some("building:museum"));
        assert_eq!(t.goal_at(0, 40), Some("entrance:west-gate"));
        assert_eq!(t.goal_at(1, 150), Some("building:school"));
    }

    #[test]
    fn segments_cover_the_run_clipped_to_the_window() {
        let t = Timeline::parse(TEXT, 2, 200).unwrap();
        assert_eq!(
            t.segments(0, u64::MAX),
            vec![
                (0, 40, "building:museum"),
                (40, 90, "entrance:west-gate"),
                (90, 200, "building:bank")
            ]
        );
        assert_eq!(
            t.segments(0, 50),
            vec![(0, 40, "building:museum"), (40, 50, "entrance:west-gate")]
        );
    }

    #[test]
    fn a_robot_outside_the_run_is_refused() {
        assert!(Timeline::parse(TEXT, 1, 10).is_err());
    }
}
