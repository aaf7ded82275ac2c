//! Turns a parsed [`SceneFile`] into a [`Scene`], refusing anything the world
//! could not run on. Each check returns the first problem as a lowercase
//! sentence naming the key or target; [`super::Scene::from_toml`] adds the
//! file name.

use super::file::{SceneFile, TargetEntry};
use super::{HumanParams, RoadGraph, Scene, Target};
use crate::goal::TargetKind;
use crate::ids::TargetId;
use crate::Pos;
use std::collections::{HashMap, HashSet};

/// How far from the map's edge an entrance may lie, metres.
const BORDER_TOLERANCE: f32 = 1.0;

/// Validates `file` and builds the scene; `default_name` is used when the file
/// has no `name`.
pub(super) fn build(file: SceneFile, default_name: &str) -> Result<Scene, String> {
    let name = file
        .name
        .clone()
        .unwrap_or_else(|| default_name.to_string());
    if name.trim().is_empty() {
        return Err("name is empty".into());
    }
    let width = positive("map.width", file.map.width)?;
    let height = positive("map.height", file.map.height)?;
    let inside = |p: Pos| (0.0..=width).contains(&p.x) && (0.0..=height).contains(&p.y);

    let camera_radius = positive("robots.camera_radius", file.robots.camera_radius)?;
    let robot_speed = positive("robots.speed", file.robots.speed)?;
    let robot_start = match &file.robots.start {
        None => vec![Pos::new(width / 2.0, height / 2.0)],
        Some(points) => {
            if points.is_empty() {
                return Err("robots.start is empty (omit it to start at the map centre)".into());
            }
            let mut out = Vec::with_capacity(points.len());
            for (i, p) in points.iter().enumerate() {
                let p = point(&format!("robots.start[{i}]"), *p)?;
                if !inside(p) {
                    return Err(format!(
                        "robots.start[{i}] = ({}, {}) is outside the map (0..{width} × 0..{height})",
                        p.x, p.y
                    ));
                }
                out.push(p);
            }
            out
        }
    };

    let h = &file.humans;
    if h.max_alive == 0 {
        return Err("humans.max_alive is 0: no human could ever appear".into());
    }
    let spawn_probability = probability("humans.spawn_probability", h.spawn_probability)?;
    let building_probability = probability("humans.building_probability", h.building_probability)?;
    if h.spawn_gap == u64::MAX {
        return Err(format!(
            "humans.spawn_gap is {}: a spawn needs more ticks than a run can count",
            u64::MAX
        ));
    }
    let speed_min = positive("humans.speed min", h.speed[0])?;
    let speed_max = positive("humans.speed max", h.speed[1])?;
    if speed_min > speed_max {
        return Err(format!(
            "humans.speed: min {speed_min} is greater than max {speed_max}"
        ));
    }
    // Positions are f32: a step shorter than a few ulps of the map's largest
    // coordinate rounds away and the walker never reaches a door.
    let slowest = 4.0 * f32::EPSILON * width.max(height);
    if speed_min < slowest {
        return Err(format!(
            "humans.speed min {speed_min} m/tick is too slow to move on a {} m map (at least {slowest})",
            width.max(height)
        ));
    }

    if file.buildings.is_empty() {
        return Err("no building: a scene needs at least one [[building]]".into());
    }
    if file.entrances.len() < 2 {
        return Err(format!(
            "fewer than 2 entrances (found {}): humans need one to come in and another to leave by",
            file.entrances.len()
        ));
    }
    let building_weights = match &h.building_weights {
        None => None,
        Some(w) => Some(weights(w, file.buildings.len())?),
    };

    let targets = targets(&file, width, height)?;
    let by_name: HashMap<&str, TargetId> =
        targets.iter().map(|t| (t.name.as_str(), t.id)).collect();
    let roads = roads(&file, &by_name)?;
    connected(&targets, &roads)?;

    let graph = RoadGraph::new(targets.iter().map(|t| t.pos).collect(), roads);
    Ok(Scene {
        rewards: file.rewards.pay,
        name,
        width,
        height,
        camera_radius,
        robot_speed,
        robot_start,
        humans: HumanParams {
            max_alive: h.max_alive,
            spawn_gap: h.spawn_gap,
            spawn_probability,
            building_probability,
            speed_min,
            speed_max,
            building_weights,
        },
        targets,
        roads: graph,
    })
}

/// Why no human can ever enter a building under `humans`, naming the key, or
/// `None`. Such a scene is valid for a run bounded in ticks (the bridge of
/// section IV-C has no humans at all), never for one that waits for entries or
/// reward iterations: those would never come.
pub(super) fn no_entry(humans: &HumanParams) -> Option<String> {
    if humans.spawn_probability == 0.0 {
        Some("humans.spawn_probability is 0: no human ever appears".into())
    } else if humans.building_probability == 0.0 {
        Some(
            "humans.building_probability is 0: every human leaves, none ever enters a building"
                .into(),
        )
    } else {
        None
    }
}

/// A finite number that is still finite as `f32`.
fn finite(key: &str, v: f64) -> Result<f32, String> {
    let f = v as f32;
    if v.is_finite() && f.is_finite() {
        Ok(f)
    } else {
        Err(format!("{key} is not a finite number ({v})"))
    }
}

/// A finite number `> 0`.
fn positive(key: &str, v: f64) -> Result<f32, String> {
    let f = finite(key, v)?;
    if f > 0.0 {
        Ok(f)
    } else {
        Err(format!("{key} must be greater than 0, got {v}"))
    }
}

/// A probability in `[0, 1]`.
fn probability(key: &str, v: f64) -> Result<f64, String> {
    finite(key, v)?;
    if (0.0..=1.0).contains(&v) {
        Ok(v)
    } else {
        Err(format!(
            "{key} is a probability and must lie in [0, 1], got {v}"
        ))
    }
}

/// A point with finite coordinates.
fn point(key: &str, p: [f64; 2]) -> Result<Pos, String> {
    Ok(Pos::new(finite(key, p[0])?, finite(key, p[1])?))
}

/// One weight per building, none negative, not all zero.
fn weights(w: &[f64], buildings: usize) -> Result<Vec<f64>, String> {
    if w.len() != buildings {
        return Err(format!(
            "humans.building_weights has {} entries but there are {buildings} buildings",
            w.len()
        ));
    }
    for (i, &x) in w.iter().enumerate() {
        finite(&format!("humans.building_weights[{i}]"), x)?;
        if x < 0.0 {
            return Err(format!("humans.building_weights[{i}] is negative ({x})"));
        }
    }
    if w.iter().all(|&x| x == 0.0) {
        return Err("humans.building_weights are all zero: no building could be chosen".into());
    }
    Ok(w.to_vec())
}

/// The targets in id order (buildings, entrances, crossroads), with unique
/// names and positions on the map (entrances on its border).
fn targets(file: &SceneFile, width: f32, height: f32) -> Result<Vec<Target>, String> {
    let groups: [(&[TargetEntry], TargetKind, &str); 3] = [
        (&file.buildings, TargetKind::Building, "building"),
        (&file.entrances, TargetKind::Entrance, "entrance"),
        (&file.crossroads, TargetKind::Crossroad, "crossroad"),
    ];
    let total: usize = groups.iter().map(|g| g.0.len()).sum();
    if total >= u16::MAX as usize {
        return Err(format!(
            "too many targets ({total}), at most {}",
            u16::MAX - 1
        ));
    }
    let mut out: Vec<Target> = Vec::with_capacity(total);
    let mut names = HashSet::new();
    for (entries, kind, label) in groups {
        for e in entries {
            if e.name.trim().is_empty() {
                return Err(format!("a {label} has an empty name"));
            }
            if !names.insert(e.name.as_str()) {
                return Err(format!("duplicate target name `{}`", e.name));
            }
            let pos = point(&format!("{label} `{}` pos", e.name), e.pos)?;
            if !((0.0..=width).contains(&pos.x) && (0.0..=height).contains(&pos.y)) {
                return Err(format!(
                    "{label} `{}` at ({}, {}) is outside the map (0..{width} × 0..{height})",
                    e.name, pos.x, pos.y
                ));
            }
            let to_border = pos.x.min(width - pos.x).min(pos.y).min(height - pos.y);
            if kind == TargetKind::Entrance && to_border > BORDER_TOLERANCE {
                return Err(format!(
                    "entrance `{}` at ({}, {}) is not on the map border ({to_border} m from it, at most {BORDER_TOLERANCE} m)",
                    e.name, pos.x, pos.y
                ));
            }
            out.push(Target {
                id: TargetId(out.len() as u16),
                name: e.name.clone(),
                kind,
                pos,
            });
        }
    }
    Ok(out)
}

/// The roads as id pairs: every name known, no road to itself, no road twice.
fn roads(
    file: &SceneFile,
    by_name: &HashMap<&str, TargetId>,
) -> Result<Vec<(TargetId, TargetId)>, String> {
    let mut out = Vec::with_capacity(file.roads.len());
    let mut seen = HashSet::new();
    for (i, road) in file.roads.iter().enumerate() {
        let [a, b] = &road.between;
        let id = |name: &String| {
            by_name
                .get(name.as_str())
                .copied()
                .ok_or_else(|| format!("road {} names a missing target `{name}`", i + 1))
        };
        let (ia, ib) = (id(a)?, id(b)?);
        if ia == ib {
            return Err(format!("road {} joins `{a}` to itself", i + 1));
        }
        if !seen.insert((ia.min(ib), ia.max(ib))) {
            return Err(format!(
                "duplicate road between `{a}` and `{b}` (road {})",
                i + 1
            ));
        }
        out.push((ia, ib));
    }
    Ok(out)
}

/// Every target has a road, and all are connected to the entrances.
fn connected(targets: &[Target], roads: &[(TargetId, TargetId)]) -> Result<(), String> {
    let n = targets.len();
    let mut adjacent = vec![Vec::new(); n];
    for &(a, b) in roads {
        adjacent[a.index()].push(b.index());
        adjacent[b.index()].push(a.index());
    }
    if let Some(t) = targets.iter().find(|t| adjacent[t.id.index()].is_empty()) {
        return Err(format!("no road reaches target `{}`", t.name));
    }
    // The whole graph must be one piece: then every building and entrance is
    // reachable from every entrance (a leaver walks to another one).
    let first = targets
        .iter()
        .find(|t| t.kind == TargetKind::Entrance)
        .map_or(0, |t| t.id.index());
    let mut reached = vec![false; n];
    reached[first] = true;
    let mut stack = vec![first];
    while let Some(u) = stack.pop() {
        for &v in &adjacent[u] {
            if !reached[v] {
                reached[v] = true;
                stack.push(v);
            }
        }
    }
    let cut_off: Vec<String> = targets
        .iter()
        .filter(|t| !reached[t.id.index()])
        .map(|t| format!("`{}`", t.name))
        .collect();
    if cut_off.is_empty() {
        Ok(())
    } else {
        Err(format!(
            "the road graph is not connected: {} cannot be reached from `{}`",
            cut_off.join(", "),
            targets[first].name
        ))
    }
}
