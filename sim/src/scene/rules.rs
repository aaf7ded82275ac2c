//! The design rules of `sim/SCENES.md` ("Designing a scene for learning") as a
//! check: a valid scene may still break them, and then the learning problem
//! is not the one the shipped scenes pose (a robot over one door sees another,
//! passers-by cross a door, a route is too short to predict or too long to
//! wait for).

use super::Scene;
use crate::goal::TargetKind;

/// Shortest and longest road route from an entrance to a door, metres.
pub const ROUTE_RANGE: std::ops::RangeInclusive<f32> = 80.0..=200.0;

/// How many camera radii a door keeps from every other target.
pub const DOOR_CLEARANCE_RADII: f32 = 3.0;

/// Every broken design rule of `scene`, one sentence each (empty: it obeys them all).
pub fn violations(scene: &Scene) -> Vec<String> {
    let mut out = Vec::new();
    let clearance = DOOR_CLEARANCE_RADII * scene.camera_radius;
    let mut degree = vec![0usize; scene.targets.len()];
    for &(a, b) in scene.roads.roads() {
        degree[a.index()] += 1;
        degree[b.index()] += 1;
    }
    for b in scene.buildings() {
        for t in scene.targets.iter().filter(|t| t.id != b.id) {
            let d = (t.pos - b.pos).norm();
            if d < clearance {
                out.push(format!(
                    "door `{}` is {d:.1} m from `{}` (at least {clearance} m)",
                    b.name, t.name
                ));
            }
        }
        if degree[b.id.index()] != 1 {
            out.push(format!(
                "building `{}` has {} roads (a building is a leaf: one lane)",
                b.name,
                degree[b.id.index()]
            ));
        }
        for e in scene.entrances() {
            let route = scene.roads.distance(e.id, b.id);
            if !ROUTE_RANGE.contains(&route) {
                out.push(format!(
                    "the route `{}` -> `{}` is {route:.1} m (80-200 m)",
                    e.name, b.name
                ));
            }
        }
    }
    for &(a, b) in scene.roads.roads() {
        let (ka, kb) = (scene.targets[a.index()].kind, scene.targets[b.index()].kind);
        if ka == TargetKind::Building && kb == TargetKind::Building {
            out.push(format!(
                "a road joins two buildings, `{}` and `{}`",
                scene.targets[a.index()].name,
                scene.targets[b.index()].name
            ));
        }
    }
    if scene.robot_start.len() != 1 {
        out.push(format!(
            "robots start from {} points (one launch point)",
            scene.robot_start.len()
        ));
    }
    out
}
