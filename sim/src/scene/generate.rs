//! Generated towns: a scene file laid out by the design rules of
//! `sim/SCENES.md` from a seed, so learning can be measured on towns no one
//! tuned it on. The same [`TownParams`] give the same bytes (the world's own
//! [`Rng`], fixed formatting).
//!
//! The layout, by rejection sampling: crossroads in the middle of the map,
//! joined as a tree (plus, sometimes, one street that closes a loop);
//! entrances on the border, each with a road to its nearest crossroad; doors
//! anywhere clear of every other target, each at the end of its own lane from
//! its nearest crossroad. No road crosses another, and no door is near a road
//! but its own lane (so passers-by stay out of a hovering robot's camera). A
//! town is kept only if it validates and [`super::rules::violations`] finds
//! nothing (routes 80–200 m among them).

use super::rules::{violations, DOOR_CLEARANCE_RADII};
use super::Scene;
use crate::rng::Rng;
use crate::Pos;
use std::fmt::Write;

/// The random stream of the town generator (apart from every run's streams).
const TOWN_STREAM: u64 = 0x7077_4E5F_5345_4544;

/// Camera radius and flying speed of generated towns: the shipped scenes'.
const CAMERA_RADIUS: f32 = 12.0;
const ROBOT_SPEED: f32 = 2.0;

/// How close a door may come to a road other than its own lane, in camera
/// radii: beyond one radius and a half, a robot over the door sees no passer-by.
const ROAD_CLEARANCE_RADII: f32 = 1.5;

/// Whole towns tried before giving up, and tries to place one target.
const TOWN_ATTEMPTS: usize = 3000;
const PLACE_TRIES: usize = 200;

/// What to generate.
#[derive(Debug, Clone, PartialEq)]
pub struct TownParams {
    /// The layout's seed.
    pub seed: u64,
    /// Buildings (doors), ≥ 1.
    pub buildings: usize,
    /// Entrances on the border, ≥ 2.
    pub entrances: usize,
    /// Crossroads, ≥ 1.
    pub crossroads: usize,
    /// Map width, metres.
    pub width: f32,
    /// Map height, metres.
    pub height: f32,
}

impl Default for TownParams {
    /// The training scene's counts and size.
    fn default() -> Self {
        TownParams {
            seed: 1,
            buildings: 5,
            entrances: 3,
            crossroads: 3,
            width: 200.0,
            height: 200.0,
        }
    }
}

/// A generated town: the scene file's text and the scene it loads as.
#[derive(Debug, Clone)]
pub struct GeneratedTown {
    /// The TOML scene file.
    pub toml: String,
    /// `toml`, loaded and validated.
    pub scene: Scene,
}

/// Why no town was generated.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum TownGenerateError {
    /// An argument is out of its range.
    #[error("{0}")]
    Arguments(String),
    /// No layout obeying the rules was found (too many targets for the map,
    /// or a map too large for 80–200 m routes).
    #[error(
        "no town with {buildings} buildings, {entrances} entrances and {crossroads} crossroads \
         on {width} × {height} m obeys the design rules after {attempts} attempts \
         (doors {clearance} m from every target, routes 80-200 m): try fewer targets or a map nearer 200 × 200 m"
    )]
    NoLayout {
        /// Buildings asked for.
        buildings: usize,
        /// Entrances asked for.
        entrances: usize,
        /// Crossroads asked for.
        crossroads: usize,
        /// Map width.
        width: f32,
        /// Map height.
        height: f32,
        /// Whole towns tried.
        attempts: usize,
        /// A door's clearance, metres.
        clearance: f32,
    },
}

/// Generates the town of `p`.
pub fn generate(p: &TownParams) -> Result<GeneratedTown, TownGenerateError> {
    check(p)?;
    let mut rng = Rng::for_stream(p.seed, TOWN_STREAM);
    for _ in 0..TOWN_ATTEMPTS {
        let Some(layout) = Layout::try_new(p, &mut rng) else {
            continue;
        };
        let toml = layout.to_toml(p);
        let Ok(scene) = Scene::from_toml(&format!("town-{}.toml", p.seed), &toml) else {
            continue;
        };
        if violations(&scene).is_empty() {
            return Ok(GeneratedTown { toml, scene });
        }
    }
    Err(TownGenerateError::NoLayout {
        buildings: p.buildings,
        entrances: p.entrances,
        crossroads: p.crossroads,
        width: p.width,
        height: p.height,
        attempts: TOWN_ATTEMPTS,
        clearance: DOOR_CLEARANCE_RADII * CAMERA_RADIUS,
    })
}

fn check(p: &TownParams) -> Result<(), TownGenerateError> {
    let bad = |m: String| Err(TownGenerateError::Arguments(m));
    if !(1..=16).contains(&p.buildings) {
        return bad(format!("--buildings {}: must be 1..=16", p.buildings));
    }
    if !(2..=8).contains(&p.entrances) {
        return bad(format!("--entrances {}: must be 2..=8", p.entrances));
    }
    if !(1..=8).contains(&p.crossroads) {
        return bad(format!("--crossroads {}: must be 1..=8", p.crossroads));
    }
    for (flag, v) in [("--width", p.width), ("--height", p.height)] {
        if !(v.is_finite() && (100.0..=400.0).contains(&v)) {
            return bad(format!(
                "{flag} {v}: must be 100..=400 m (routes are 80-200 m)"
            ));
        }
    }
    Ok(())
}

/// One candidate layout, positions rounded to 0.1 m as the file writes them.
struct Layout {
    crossroads: Vec<Pos>,
    entrances: Vec<Pos>,
    doors: Vec<Pos>,
    /// Roads as (kind, index) pairs.
    roads: Vec<(Node, Node)>,
}

#[derive(Debug, Clone, Copy, PartialEq)]
enum Node {
    Building(usize),
    Entrance(usize),
    Crossroad(usize),
}

fn round(v: f32) -> f32 {
    (v * 10.0).round() / 10.0
}

fn point(x: f32, y: f32) -> Pos {
    Pos::new(round(x), round(y))
}

impl Layout {
    fn try_new(p: &TownParams, rng: &mut Rng) -> Option<Layout> {
        let clearance = DOOR_CLEARANCE_RADII * CAMERA_RADIUS;
        let mut l = Layout {
            crossroads: Vec::new(),
            entrances: Vec::new(),
            doors: Vec::new(),
            roads: Vec::new(),
        };
        // Crossroads in a central box that widens when there are many.
        let frac = 0.3 - 0.025 * p.crossroads.saturating_sub(4) as f32;
        let (mx, my) = (p.width * frac, p.height * frac);
        for i in 0..p.crossroads {
            let c = (0..PLACE_TRIES).find_map(|_| {
                let c = point(
                    rng.range_f32(mx, p.width - mx),
                    rng.range_f32(my, p.height - my),
                );
                l.all().all(|q| (q - c).norm() >= clearance).then_some(c)
            })?;
            l.crossroads.push(c);
            if i > 0 {
                let near = l.nearest_crossroad(c, i)?;
                l.add_road(Node::Crossroad(i), Node::Crossroad(near))?;
            }
        }
        l.add_streets(rng);
        for i in 0..p.entrances {
            let e = (0..PLACE_TRIES).find_map(|_| {
                let along = rng.range_f32(0.25, 0.75);
                let e = match rng.below(4) {
                    0 => point(along * p.width, 0.0),
                    1 => point(along * p.width, p.height),
                    2 => point(0.0, along * p.height),
                    _ => point(p.width, along * p.height),
                };
                let far = l.all().all(|q| (q - e).norm() >= clearance);
                let near = l.nearest_crossroad(e, p.crossroads)?;
                (far && !l.crosses(e, l.crossroads[near])).then_some((e, near))
            })?;
            l.entrances.push(e.0);
            l.add_road(Node::Entrance(i), Node::Crossroad(e.1))?;
        }
        let margin = CAMERA_RADIUS;
        let road_clearance = ROAD_CLEARANCE_RADII * CAMERA_RADIUS;
        for i in 0..p.buildings {
            // A lane of 1–1.6 door clearances from a crossroad drawn at random.
            let d = (0..PLACE_TRIES).find_map(|_| {
                let at = rng.below(p.crossroads as u64) as usize;
                let c = l.crossroads[at];
                let angle = rng.range_f32(0.0, std::f32::consts::TAU);
                let length = clearance * rng.range_f32(1.0, 1.6);
                let d = point(c.x + length * angle.cos(), c.y + length * angle.sin());
                let on_map = (margin..=p.width - margin).contains(&d.x)
                    && (margin..=p.height - margin).contains(&d.y);
                if !on_map || l.all().any(|q| (q - d).norm() < clearance) {
                    return None;
                }
                let clear_of_roads = l
                    .segments()
                    .all(|(a, b)| distance_to_segment(d, a, b) >= road_clearance);
                let lane_clear_of_doors = l
                    .doors
                    .iter()
                    .all(|&q| distance_to_segment(q, d, c) >= road_clearance);
                (clear_of_roads && lane_clear_of_doors && !l.crosses(d, c)).then_some((d, at))
            })?;
            l.doors.push(d.0);
            l.add_road(Node::Building(i), Node::Crossroad(d.1))?;
        }
        Some(l)
    }

    fn pos(&self, n: Node) -> Pos {
        match n {
            Node::Building(i) => self.doors[i],
            Node::Entrance(i) => self.entrances[i],
            Node::Crossroad(i) => self.crossroads[i],
        }
    }

    fn all(&self) -> impl Iterator<Item = Pos> + '_ {
        self.crossroads
            .iter()
            .chain(&self.entrances)
            .chain(&self.doors)
            .copied()
    }

    fn segments(&self) -> impl Iterator<Item = (Pos, Pos)> + '_ {
        self.roads.iter().map(|&(a, b)| (self.pos(a), self.pos(b)))
    }

    /// The crossroad nearest `p` among the first `count`.
    fn nearest_crossroad(&self, p: Pos, count: usize) -> Option<usize> {
        (0..count.min(self.crossroads.len()))
            .filter(|&i| self.crossroads[i] != p)
            .min_by(|&a, &b| {
                let da = (self.crossroads[a] - p).norm();
                let db = (self.crossroads[b] - p).norm();
                da.total_cmp(&db)
            })
    }

    /// Whether a road from `a` to `b` would cross an existing one.
    fn crosses(&self, a: Pos, b: Pos) -> bool {
        self.segments().any(|(c, d)| proper_crossing(a, b, c, d))
    }

    /// Adds a road unless it crosses another (then the layout is dropped).
    fn add_road(&mut self, a: Node, b: Node) -> Option<()> {
        if self.crosses(self.pos(a), self.pos(b)) {
            return None;
        }
        self.roads.push((a, b));
        Some(())
    }

    /// Beyond the tree, each street between two crossroads that crosses no
    /// other is built with probability 0.6: towns get loops, as the shipped
    /// scenes have, and routes stay short enough for the 200 m rule.
    fn add_streets(&mut self, rng: &mut Rng) {
        let n = self.crossroads.len();
        for i in 0..n {
            for j in i + 1..n {
                let joined = self.roads.iter().any(|&r| {
                    r == (Node::Crossroad(i), Node::Crossroad(j))
                        || r == (Node::Crossroad(j), Node::Crossroad(i))
                });
                if !joined && rng.chance(0.6) {
                    let _ = self.add_road(Node::Crossroad(i), Node::Crossroad(j));
                }
            }
        }
    }

    fn name(n: Node) -> String {
        match n {
            Node::Building(i) => format!("building-{}", i + 1),
            Node::Entrance(i) => format!("gate-{}", i + 1),
            Node::Crossroad(i) => format!("square-{}", i + 1),
        }
    }

    fn to_toml(&self, p: &TownParams) -> String {
        let mut s = String::new();
        let _ = writeln!(
            s,
            "# A generated town (`imarl town --seed {} --buildings {} --entrances {} --crossroads {} --width {} --height {}`),\n\
             # laid out by the design rules of sim/SCENES.md. Format: sim/SCENES.md.\n",
            p.seed, p.buildings, p.entrances, p.crossroads, p.width, p.height
        );
        let _ = writeln!(s, "name = \"town-{}\"\n", p.seed);
        let _ = writeln!(
            s,
            "[map]\nwidth = {:.1}\nheight = {:.1}\n",
            p.width, p.height
        );
        let _ = writeln!(
            s,
            "[robots]\ncamera_radius = {CAMERA_RADIUS:.1}\nspeed = {ROBOT_SPEED:.1}\nstart = [[{:.1}, {:.1}]]",
            round(p.width / 2.0),
            round(p.height / 2.0)
        );
        // One scene table per kind: its name, its points, how a point is named.
        type Group<'a> = (&'a str, &'a [Pos], fn(usize) -> Node);
        let groups: [Group; 3] = [
            ("building", &self.doors, Node::Building),
            ("entrance", &self.entrances, Node::Entrance),
            ("crossroad", &self.crossroads, Node::Crossroad),
        ];
        for (table, points, node) in groups {
            for (i, q) in points.iter().enumerate() {
                let _ = write!(
                    s,
                    "\n[[{table}]]\nname = \"{}\"\npos = [{:.1}, {:.1}]\n",
                    Self::name(node(i)),
                    q.x,
                    q.y
                );
            }
        }
        for &(a, b) in &self.roads {
            let _ = write!(
                s,
                "\n[[road]]\nbetween = [\"{}\", \"{}\"]\n",
                Self::name(a),
                Self::name(b)
            );
        }
        s
    }
}

fn distance_to_segment(p: Pos, a: Pos, b: Pos) -> f32 {
    let d = b - a;
    let len2 = d.norm_squared();
    let t = if len2 > 0.0 {
        ((p - a).dot(&d) / len2).clamp(0.0, 1.0)
    } else {
        0.0
    };
    (p - (a + d * t)).norm()
}

/// Whether segments `ab` and `cd` cross at a point inside both (touching at a
/// shared end point is no crossing: roads meet at crossroads).
fn proper_crossing(a: Pos, b: Pos, c: Pos, d: Pos) -> bool {
    if a == c || a == d || b == c || b == d {
        return false;
    }
    let cross = |o: Pos, p: Pos, q: Pos| (p - o).perp(&(q - o));
    let (d1, d2) = (cross(c, d, a), cross(c, d, b));
    let (d3, d4) = (cross(a, b, c), cross(a, b, d));
    (d1 > 0.0) != (d2 > 0.0) && (d3 > 0.0) != (d4 > 0.0) && d1 != 0.0 && d3 != 0.0
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::goal::TargetKind;

    fn params(seed: u64, buildings: usize, entrances: usize, crossroads: usize) -> TownParams {
        TownParams {
            seed,
            buildings,
            entrances,
            crossroads,
            ..TownParams::default()
        }
    }

    /// Every generated town (seeds 0..40 over the sizes the sweep uses)
    /// validates, has the counts asked for, is connected and obeys the rules.
    #[test]
    fn every_generated_town_validates_and_obeys_the_design_rules() {
        for seed in 0..40 {
            for (b, e, c) in [
                (4, 3, 3),
                (5, 3, 3),
                (6, 4, 4),
                (7, 4, 4),
                (4, 2, 1),
                (6, 3, 2),
            ] {
                let p = params(seed, b, e, c);
                let town = generate(&p).unwrap_or_else(|e| panic!("{p:?}: {e}"));
                let s = Scene::from_toml("again.toml", &town.toml).expect("the text loads");
                assert_eq!(s, town.scene);
                assert_eq!(s.buildings().count(), b);
                assert_eq!(s.entrances().count(), e);
                assert_eq!(s.targets_of(TargetKind::Crossroad).count(), c);
                // Connected: every pair of targets has a finite route.
                for t in &s.targets {
                    for u in &s.targets {
                        assert!(s.roads.distance(t.id, u.id).is_finite(), "{p:?}");
                    }
                }
                assert_eq!(violations(&s), Vec::<String>::new(), "{p:?}");
            }
        }
    }

    #[test]
    fn the_same_arguments_give_the_same_bytes_and_other_seeds_other_towns() {
        let a = generate(&params(7, 5, 3, 3)).unwrap().toml;
        assert_eq!(a, generate(&params(7, 5, 3, 3)).unwrap().toml);
        assert_ne!(a, generate(&params(8, 5, 3, 3)).unwrap().toml);
    }

    #[test]
    fn impossible_arguments_are_refused_with_a_reason() {
        let e = generate(&params(1, 0, 3, 3)).unwrap_err();
        assert!(e.to_string().contains("--buildings 0"), "{e}");
        let e = generate(&params(1, 5, 1, 3)).unwrap_err();
        assert!(e.to_string().contains("--entrances 1"), "{e}");
        let tiny = TownParams {
            width: 50.0,
            ..TownParams::default()
        };
        assert!(generate(&tiny)
            .unwrap_err()
            .to_string()
            .contains("--width 50"));
        // Sixteen doors 36 m apart do not fit on 100 × 100 m.
        let crowded = TownParams {
            buildings: 16,
            width: 100.0,
            height: 100.0,
            ..TownParams::default()
        };
        let e = generate(&crowded).unwrap_err();
        assert!(matches!(e, TownGenerateError::NoLayout { .. }), "{e}");
        assert!(e.to_string().contains("try fewer targets"), "{e}");
    }
}
