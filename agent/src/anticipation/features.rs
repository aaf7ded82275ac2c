//! The features of the anticipating utility: what a goal is worth now, read
//! from the map's routes, the robots' positions and the inferred beliefs
//! (eq. 11–12), never from a true goal.
//!
//! They fill the 16 free slots of one own-goal type's rows of θ (the 8 "robot"
//! and 8 "human" slots of [`Features`]), so a step travels as the paper's
//! updates do and `Q = ⟨θ, φ⟩` keeps eq. 6's shape: `θ[self][K][K]` is the
//! type's bias, then per type `K` its own weight of each feature:
//!
//! | slot | monitor a target `t` | track a human `h` |
//! |---|---|---|
//! | 0 / 8 | `flow(t)`: share of entries whose route passes within the camera of `t` | `p_h(building)` |
//! | 1 / 9 | that flow not already seen from teammates' posts (or, unknown, where they are believed to hover) | `p_h(entrance)`: believed to be leaving |
//! | 2 / 10 | teammates' belief mass on monitoring `t` | `h` is in the own camera |
//! | 3 / 11 | interception: belief mass of humans nobody is on that will pass `t` on their way into a building after this robot can be there | `taken_h`: teammates' belief mass on tracking `h`, or a teammate on top of it |
//! | 4 / 12 | — | catchable: `(1 − taken_h) · Σ_d p_h(d)` over buildings `d` the robot reaches before `h` |
//! | 5 / 13 | — | distance to `h` / 100 m |
//! | 6 / 14 | teammates whose post is `t` ([`super::posts`]) | `p_h(building) · in camera · (1 − taken_h)` |
//! | 7 / 15 | — | `1 − taken_h` |
//!
//! A post's value has no distance or "already there" term: where the robot
//! happens to be when it chooses a post says nothing of what the post is
//! worth, and such a term also carries the value of declining an
//! interception (a robot at its post that lets a human go is "over the
//! target"), which drove robots off their posts. The flight there is paid
//! for by the return, through the time it takes.
//!
//! "Reaches before": the robot's flight time to within camera radius of the
//! point, `T_r = max(0, |t − x| − r) / v_robot`, against the human's walk along
//! its believed route, `T_h = road distance / v_human,max` (the fastest a human
//! walks, so an interception counted here is one the robot makes).

use crate::features::Features;
use crate::history::History;
use crate::inference::Beliefs;
use crate::patrol::{routes, sees};
use imarl_sim::{Goal, GoalType, HumanId, Pos, RobotId, Scene, TargetId, TargetKind};

/// The features are scaled by this distance (metres).
const DISTANCE_SCALE: f32 = 100.0;

/// What the map alone says about each target: the gate-to-building routes its
/// camera sees, weighted by their share of the entries.
#[derive(Debug, Clone, PartialEq)]
pub struct RouteMap {
    /// `weight[r]`: route `r`'s share of the entries.
    weight: Vec<f32>,
    /// `sees[t][r]`: target `t`'s camera sees route `r`.
    sees: Vec<Vec<bool>>,
    /// `flow[t] = Σ_r weight[r] · sees[t][r]`.
    flow: Vec<f32>,
}

impl RouteMap {
    /// The routes of `scene` ([`crate::patrol::routes`]) and what each target sees of them.
    pub fn new(scene: &Scene) -> RouteMap {
        let routes = routes(scene);
        let weight: Vec<f32> = routes.iter().map(|r| r.weight as f32).collect();
        let sees: Vec<Vec<bool>> = scene
            .targets
            .iter()
            .map(|t| routes.iter().map(|r| sees(scene, t.pos, r)).collect())
            .collect();
        let flow = sees
            .iter()
            .map(|s| {
                s.iter()
                    .zip(&weight)
                    .filter(|(&s, _)| s)
                    .map(|(_, &w)| w)
                    .sum()
            })
            .collect();
        RouteMap { weight, sees, flow }
    }

    /// `flow(t)`: the share of entries whose route passes within camera radius of `t`.
    pub fn flow(&self, t: TargetId) -> f32 {
        self.flow[t.index()]
    }
}

/// One human as the features see it.
#[derive(Debug, Clone)]
struct Known {
    id: HumanId,
    pos: Pos,
    in_camera: bool,
    /// A teammate is on top of it (within one flight step).
    followed: bool,
    taken: f32,
    building_mass: f32,
    entrance_mass: f32,
}

/// The per-decision sums the features of every candidate are read from.
#[derive(Debug, Clone, Default)]
pub struct Situation {
    own: Option<Pos>,
    /// Teammates' belief mass on monitoring each target.
    monitor_mass: Vec<f32>,
    /// Uncovered flow of each target.
    uncovered: Vec<f32>,
    /// How many teammates hold each target as their post.
    posted: Vec<f32>,

    /// Interception mass of each target.
    intercept: Vec<f32>,
    /// Every known human (id order, the order of [`Beliefs::known_humans`]).
    humans: Vec<Known>,
    /// Catchable mass of each known human.
    catchable: Vec<f32>,
    /// Scratch: each route's chance of being seen from a teammate's post.
    route_seen: Vec<f32>,
    /// Scratch: arrival distance along a believed route, per target.
    along: Vec<f32>,
}

/// Everything a decision's features are computed from.
#[derive(Debug, Clone, Copy)]
pub struct Inputs<'a> {
    /// The map.
    pub scene: &'a Scene,
    /// Its routes.
    pub map: &'a RouteMap,
    /// The deciding robot.
    pub robot: RobotId,
    /// Its observation history (robots' positions, sightings).
    pub history: &'a History,
    /// The inferred beliefs (eq. 11).
    pub beliefs: &'a Beliefs,
    /// The humans this robot's own camera saw within `track_recent` ticks.
    pub in_camera: &'a [HumanId],
    /// Where each teammate was last seen holding still.
    pub posts: &'a super::posts::Posts,
}

impl Situation {
    /// Sums `inputs` once per decision (reusing the buffers).
    pub fn update(&mut self, inputs: Inputs) {
        let Inputs {
            scene,
            map,
            robot,
            history,
            beliefs,
            in_camera,
            posts,
        } = inputs;
        let n = scene.targets.len();
        self.own = history.latest_robot(robot).map(|o| o.pos);
        let goals = beliefs.robot_goals();
        self.monitor_mass.clear();
        self.monitor_mass.resize(n, 0.0);
        let mut track_mass = vec![0.0f32; goals.len().saturating_sub(n)];
        self.route_seen.clear();
        self.route_seen.resize(map.weight.len(), 0.0);
        let mut unseen = vec![1.0f32; map.weight.len()];
        self.posted.clear();
        self.posted.resize(n, 0.0);
        for (mate, belief) in beliefs.robots() {
            // A teammate's post, when its trajectory showed one, says what it
            // watches better than its belief does while it is away tracking.
            let post = posts.of(mate);
            if let Some(p) = post {
                self.posted[p.index()] += 1.0;
            }
            for (r, u) in unseen.iter_mut().enumerate() {
                let seen: f32 = match post {
                    Some(p) => f32::from(u8::from(map.sees[p.index()][r])),
                    None => (0..n).filter(|&t| map.sees[t][r]).map(|t| belief[t]).sum(),
                };
                *u *= 1.0 - seen.min(1.0);
            }
            for (t, m) in self.monitor_mass.iter_mut().enumerate() {
                *m += belief[t];
            }
            for (i, m) in track_mass.iter_mut().enumerate() {
                *m += belief[n + i];
            }
        }
        self.uncovered.clear();
        self.uncovered.extend((0..n).map(|t| {
            map.sees[t]
                .iter()
                .zip(&map.weight)
                .zip(&unseen)
                .filter(|((&s, _), _)| s)
                .map(|((_, &w), &u)| w * u)
                .sum::<f32>()
        }));
        let teammates: Vec<Pos> = history
            .robots()
            .filter(|&r| r != robot)
            .filter_map(|r| history.latest_robot(r))
            .map(|o| o.pos)
            .collect();
        let on_it2 = scene.robot_speed * scene.robot_speed;
        self.humans.clear();
        let human_goals = beliefs.human_goals();
        for (i, ((id, belief), &slot)) in beliefs
            .humans()
            .zip(beliefs.known_human_slots())
            .enumerate()
        {
            // Beliefs are inferred from this history, so the human is in it;
            // were it not, it would count as taken (nobody would go for it).
            let latest = history.latest_human(slot).map(|o| o.pos);
            let on_top = latest.is_none_or(|pos| {
                teammates
                    .iter()
                    .any(|&m| (m - pos).norm_squared() <= on_it2)
            });
            let (building_mass, entrance_mass) = destination_masses(scene, human_goals, belief);
            self.humans.push(Known {
                id,
                pos: latest.unwrap_or(Pos::new(0.0, 0.0)),
                in_camera: in_camera.contains(&id),
                followed: on_top,
                taken: if on_top { 1.0 } else { track_mass[i].min(1.0) },
                building_mass,
                entrance_mass,
            });
        }
        self.interceptions(scene, beliefs);
    }

    /// The interception mass of every target and the catchable mass of every human.
    fn interceptions(&mut self, scene: &Scene, beliefs: &Beliefs) {
        let n = scene.targets.len();
        self.intercept.clear();
        self.intercept.resize(n, 0.0);
        self.catchable.clear();
        self.catchable.resize(self.humans.len(), 0.0);
        let Some(own) = self.own else { return };
        let flight = |p: Pos| ((p - own).norm() - scene.camera_radius).max(0.0) / scene.robot_speed;
        let walk = scene.humans.speed_max.max(f32::MIN_POSITIVE);
        let human_goals = beliefs.human_goals();
        let mut along = std::mem::take(&mut self.along);
        for (h, (k, (_, belief))) in self.humans.iter().zip(beliefs.humans()).enumerate() {
            let free = 1.0 - k.taken;
            let near = scene.roads.nearest_road(k.pos);
            for (j, &p) in belief.iter().enumerate() {
                let d = human_goals[j];
                if p <= 0.0 || scene.targets[d.index()].kind != TargetKind::Building {
                    continue;
                }
                let at = scene.roads.snap_nearest(&near, d);
                // Road distance to every node of the believed route.
                along.clear();
                along.resize(n, f32::INFINITY);
                let mut dist = (scene.roads.position(at.next) - at.pos).norm();
                let mut node = at.next;
                loop {
                    along[node.index()] = dist;
                    match scene.roads.next_hop(node, d) {
                        Some(next) => {
                            dist +=
                                (scene.roads.position(next) - scene.roads.position(node)).norm();
                            node = next;
                        }
                        None => break,
                    }
                }
                if flight(scene.targets[d.index()].pos) <= along[d.index()] / walk {
                    self.catchable[h] += free * p;
                }
                for (t, &a) in along.iter().enumerate() {
                    if a.is_finite() && flight(scene.targets[t].pos) <= a / walk {
                        self.intercept[t] += free * p * (1.0 - self.monitor_mass[t].min(1.0));
                    }
                }
            }
        }
        self.along = along;
    }

    /// `φ(h, goal)` for a candidate goal of type `kind` (its index in
    /// [`Beliefs::robot_goals`] is `index`).
    pub fn features(&self, scene: &Scene, map: &RouteMap, goal: Goal, index: usize) -> Features {
        let mut robot = [0.0f32; 8];
        let mut human = [0.0f32; 8];
        let own_type = match goal {
            Goal::Monitor(t) => {
                let target = &scene.targets[t.index()];
                robot[0] = map.flow(t);
                robot[1] = self.uncovered[t.index()];
                robot[2] = self.monitor_mass[t.index()];
                robot[3] = self.intercept[t.index()];
                robot[6] = self.posted[t.index()];

                GoalType::from(target.kind)
            }
            Goal::Track(_) => {
                let h = index - scene.targets.len();
                let k = &self.humans[h];
                let free = 1.0 - k.taken;
                let cam = f32::from(u8::from(k.in_camera));
                human[0] = k.building_mass;
                human[1] = k.entrance_mass;
                human[2] = cam;
                human[3] = k.taken;
                human[4] = self.catchable[h];
                human[5] = self
                    .own
                    .map_or(0.0, |o| (k.pos - o).norm() / DISTANCE_SCALE);
                human[6] = k.building_mass * cam * free;
                human[7] = free;
                GoalType::Track
            }
        };
        Features {
            own_type,
            robot,
            human,
        }
    }

    /// Whether a teammate is on top of `human` (within one flight step of
    /// where it was last seen): it follows that human already.
    pub fn followed(&self, human: HumanId) -> bool {
        self.humans.iter().any(|k| k.id == human && k.followed)
    }

    /// The known humans, in the order of [`Beliefs::known_humans`].
    pub fn human_ids(&self) -> impl Iterator<Item = HumanId> + '_ {
        self.humans.iter().map(|k| k.id)
    }
}

/// What slot `s` of an own-goal type's 16 feature weights means (the table
/// of this module's docs), for `imarl explain`.
const MONITOR_SLOTS: [&str; 7] = [
    "flow: share of entry routes the camera sees",
    "uncovered flow: not seen from teammates' posts",
    "teammates' belief mass on this target",
    "interception: free humans believed to pass here after the robot can",
    "",
    "",
    "teammates whose post this is",
];
const TRACK_SLOTS: [&str; 8] = [
    "p(building): believed to head into a building",
    "p(entrance): believed to be leaving",
    "in the own camera",
    "taken: a teammate is believed on it or over it",
    "catchable: free building mass the robot reaches first",
    "distance / 100 m",
    "p(building) · in camera · free",
    "free (1 − taken)",
];

/// θ of an `anticipate` agent as a markdown table: per own-goal type its
/// bias and the weight of each feature (entries below `epsilon` left out).
pub fn explain(theta: &crate::Theta, epsilon: f32) -> String {
    use crate::policy::AgentType;
    use std::fmt::Write;
    let mut out = String::from("| own goal | feature | θ |\n|---|---|---:|\n");
    for k in [
        GoalType::Building,
        GoalType::Entrance,
        GoalType::Crossroad,
        GoalType::Track,
    ] {
        let name = format!("{k:?}").to_lowercase();
        let _ = writeln!(out, "| {name} | bias | {:+.4} |", theta.own_value(k));
        let slots: &[&str] = if k == GoalType::Track {
            &TRACK_SLOTS
        } else {
            &MONITOR_SLOTS
        };
        for (s, label) in slots.iter().enumerate().filter(|(_, l)| !l.is_empty()) {
            // Monitoring fills the "robot" slots, tracking the "human" ones.
            let a = if k == GoalType::Track {
                AgentType::Human
            } else {
                AgentType::Robot
            };
            let v = theta.0[a as usize * 32 + k as usize * 8 + s];
            if v.abs() >= epsilon {
                let _ = writeln!(out, "| {name} | {label} | {v:+.4} |");
            }
        }
    }
    out
}

/// A human's belief (over `human_goals`, as [`Beliefs::human_goals`] orders
/// them) split by where it ends: `(into a building, out through an entrance)`.
pub fn destination_masses(scene: &Scene, human_goals: &[TargetId], belief: &[f32]) -> (f32, f32) {
    let (mut building, mut entrance) = (0.0, 0.0);
    for (&p, t) in belief.iter().zip(human_goals) {
        match scene.targets[t.index()].kind {
            TargetKind::Building => building += p,
            _ => entrance += p,
        }
    }
    (building, entrance)
}
