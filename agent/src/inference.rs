//! Intent inference (section V-A c, eq. 11–12): the belief `p(g | h)` of every
//! other agent's goal, from its observed trajectory only (never a true goal).
//!
//! `p(g | h) ∝ p(g) · exp(−β · d(Γ_o, Γ_p))` where `Γ_o` is the agent's
//! observed positions in the window, `Γ_p` the positions it would have at the
//! same ticks had it headed for `g` from `Γ_o[0]`, and `d` the banded DTW cost
//! divided by `len(Γ_o)`: a mean distance in metres, so β is per metre.
//!
//! * Robots fly straight at the scene's robot speed and stop at the goal (a
//!   `Track(h)` goal: human h's latest known position). Their candidate goals
//!   are the whole goal space: every static target, then `Track(h)` for every
//!   known human, in id order.
//! * Humans walk the road graph ([`imarl_sim::RoadGraph::predict_walk`]) at
//!   their estimated speed (observed path length / elapsed ticks, clamped to
//!   the scene's range; the mean of the range with one observation). Their
//!   candidate goals are every building and entrance.
//!
//! With one observation every distance is 0 and the belief is the prior.
//!
//! **Tuning β** (`inverse_temperature`, default 0.5 /m). Measured on the
//! shipped training scene (robots 2 m/tick, humans 1 m/tick, targets ≥ 36 m
//! apart), belief on the true goal:
//!
//! | β (1/m) | hovering robot, 16 ticks | flying robot after 4 / 8 ticks | walker, ticks after its branch point to > 0.8 |
//! |---|---|---|---|
//! | 0.5 | 0.994 | 0.44 / 0.69 | ≥ 10 |
//! | 1.0 | 1.000 | 0.69 / 0.90 | 7 – 9 |
//! | 2.0 | 1.000 | 0.90 / 0.99 | 5 – 6 |
//! | 3.0 | 1.000 | 0.97 / 1.00 | 4 – 5 |
//!
//! Before the branch point the routes coincide and the belief honestly stays
//! spread over the goals beyond it. β = 2 picks a route within about 5 m of
//! walking past the branch; larger β gains a tick but makes the belief brittle
//! against what the prediction does not model (a robot's planner not flying
//! straight, a tracked human moving, speed changes).
//!
//! Sharper is not better for learning, though: trained and evaluated on seeds
//! other than the test suite's, β = 0.5 learned reliably from 300 iterations
//! on (no seed collapsed onto one building) where β = 2 did not (two of five
//! seeds put every robot on one building at 300 iterations), and its θ
//! transferred as well to the testing scene. A hovering robot, the belief the
//! equilibrium rests on, is still read at 0.99. Hence the default 0.5.

use crate::dtw::{dtw_lanes, LaneScratch, Lanes, LANES};
use crate::history::{History, HumanSlot, Observation};
use crate::policy::Theta;
use crate::simd::with_avx;
use crate::Prior;
use imarl_sim::{
    Goal, GoalType, HumanId, NearestRoad, Pos, RoadGraph, RobotId, Scene, TargetId, TargetKind,
};

/// The parameters of eq. 11–12.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct InferenceParams {
    /// β of eq. 12, per metre.
    pub inverse_temperature: f64,
    /// Sakoe–Chiba band radius of the DTW.
    pub dtw_band: usize,
    /// `p(g)` of eq. 11.
    pub prior: Prior,
}

/// The type of a goal (θ's goal axis) in `scene`.
pub fn goal_type(scene: &Scene, goal: Goal) -> GoalType {
    match goal {
        Goal::Monitor(t) => GoalType::from(scene.targets[t.index()].kind),
        Goal::Track(_) => GoalType::Track,
    }
}

/// Every agent's belief, `b_t` of Fig. 2, as of the last update.
#[derive(Debug, Clone, Default)]
pub struct Beliefs {
    tick: u64,
    n_targets: usize,
    robot_goals: Vec<Goal>,
    human_goals: Vec<TargetId>,
    robots: Vec<RobotId>,
    robot_belief: Vec<f32>,
    humans: Vec<HumanId>,
    human_slots: Vec<HumanSlot>,
    human_belief: Vec<f32>,
    scratch: Scratch,
}

/// Every buffer of an update, kept between updates so that steady state
/// allocates nothing.
#[derive(Debug, Clone, Default)]
struct Scratch {
    track: Vec<Observation>,
    observed: Vec<Pos>,
    /// Where each of [`Beliefs::robot_goals`] is (a `Track` goal: the human's
    /// latest position), the same for every robot, so found once per update.
    goal_pos: Vec<Pos>,
    /// `log p(g)` of each of [`Beliefs::robot_goals`], once per update.
    goal_prior: Vec<f64>,
    /// `Γ_p` of a human's [`LANES`] goals, point by point (x and y apart).
    predicted_x: Vec<Lanes>,
    predicted_y: Vec<Lanes>,
    /// How far a robot flies by each tick of its track (the same for every goal).
    reach: Vec<f32>,
    /// `Γ_p` of a robot's [`ROBOT_LANES`] goals, point by point.
    flight_x: Vec<[f32; ROBOT_LANES]>,
    flight_y: Vec<[f32; ROBOT_LANES]>,
    /// A human's walk toward [`LANES`] goals, tick by tick from its first observation.
    walks: Vec<[Pos; LANES]>,
    log_weight: Vec<f64>,
    weight: Vec<f64>,
    dtw: LaneScratch,
    robot_dtw: LaneScratch<ROBOT_LANES>,
}

/// A robot's candidate goals are valued this many at a time: two AVX
/// registers, so two DTW chains interleave (a robot has many goals, a
/// human [`LANES`]: the town's buildings and entrances).
const ROBOT_LANES: usize = 2 * LANES;

impl Beliefs {
    /// The tick of the last update.
    pub fn tick(&self) -> u64 {
        self.tick
    }

    /// The candidate goals of other robots: every static target (index order),
    /// then `Track(h)` for every known human (id order).
    pub fn robot_goals(&self) -> &[Goal] {
        &self.robot_goals
    }

    /// The candidate goals of humans: every building and entrance (index order).
    pub fn human_goals(&self) -> &[TargetId] {
        &self.human_goals
    }

    /// The number of static targets (`robot_goals()[..n]` are `Monitor`).
    pub fn n_targets(&self) -> usize {
        self.n_targets
    }

    /// Every other known robot with its belief over [`Beliefs::robot_goals`].
    pub fn robots(&self) -> impl Iterator<Item = (RobotId, &[f32])> + '_ {
        let n = self.robot_goals.len().max(1);
        self.robots.iter().copied().zip(self.robot_belief.chunks(n))
    }

    /// Every known human with its belief over [`Beliefs::human_goals`].
    pub fn humans(&self) -> impl Iterator<Item = (HumanId, &[f32])> + '_ {
        let n = self.human_goals.len().max(1);
        self.humans.iter().copied().zip(self.human_belief.chunks(n))
    }

    /// The known humans in id order (the `Track` part of [`Beliefs::robot_goals`]).
    pub fn known_humans(&self) -> &[HumanId] {
        &self.humans
    }

    /// The history slots of [`Beliefs::known_humans`].
    pub fn known_human_slots(&self) -> &[HumanSlot] {
        &self.human_slots
    }

    /// `p(g | h)` of a robot's goal, over [`Beliefs::robot_goals`].
    pub fn robot(&self, robot: RobotId) -> Option<&[f32]> {
        let i = self.robots.binary_search(&robot).ok()?;
        let n = self.robot_goals.len();
        Some(&self.robot_belief[i * n..(i + 1) * n])
    }

    /// `p(g | h)` of a human's goal, over [`Beliefs::human_goals`].
    pub fn human(&self, human: HumanId) -> Option<&[f32]> {
        let i = self.humans.binary_search(&human).ok()?;
        let n = self.human_goals.len();
        Some(&self.human_belief[i * n..(i + 1) * n])
    }

    /// The index of `goal` in [`Beliefs::robot_goals`] (a `Track` goal only for a known human).
    pub fn goal_index(&self, goal: Goal) -> Option<usize> {
        match goal {
            Goal::Monitor(t) => (t.index() < self.n_targets).then_some(t.index()),
            Goal::Track(h) => self
                .humans
                .binary_search(&h)
                .ok()
                .map(|i| self.n_targets + i),
        }
    }

    /// Forgets every belief (the history was reset).
    pub fn clear(&mut self) {
        self.robots.clear();
        self.robot_belief.clear();
        self.humans.clear();
        self.human_slots.clear();
        self.human_belief.clear();
    }

    /// Recomputes every belief from `history` (eq. 11–12) at `tick`; `me` is left out.
    pub fn update(
        &mut self,
        tick: u64,
        me: RobotId,
        history: &History,
        scene: &Scene,
        theta: &Theta,
        params: &InferenceParams,
    ) {
        self.tick = tick;
        self.n_targets = scene.targets.len();
        self.humans.clear();
        self.human_slots.clear();
        let s = &mut self.scratch;
        s.goal_pos.clear();
        s.goal_pos.extend(scene.targets.iter().map(|t| t.pos));
        for &(id, slot) in history.humans() {
            if let Some(latest) = history.latest_human(slot) {
                self.humans.push(id);
                self.human_slots.push(slot);
                s.goal_pos.push(latest.pos);
            }
        }
        self.robot_goals.clear();
        self.robot_goals
            .extend(scene.targets.iter().map(|t| Goal::Monitor(t.id)));
        self.robot_goals
            .extend(self.humans.iter().map(|&h| Goal::Track(h)));
        self.human_goals.clear();
        self.human_goals.extend(
            scene
                .targets
                .iter()
                .filter(|t| matches!(t.kind, TargetKind::Building | TargetKind::Entrance))
                .map(|t| t.id),
        );

        let s = &mut self.scratch;
        s.goal_prior.clear();
        s.goal_prior
            .extend(self.robot_goals.iter().map(|&goal| match params.prior {
                Prior::Uniform => 0.0,
                Prior::OwnValue => theta.own_value(goal_type(scene, goal)) as f64,
            }));

        self.robots.clear();
        self.robot_belief.clear();
        for robot in history.robots() {
            if robot == me {
                continue;
            }
            history.robot_track(robot, &mut self.scratch.track);
            self.robots.push(robot);
            self.infer_robot(scene, params);
        }

        self.human_belief.clear();
        for i in 0..self.human_slots.len() {
            history.human_track(self.human_slots[i], &mut self.scratch.track);
            self.infer_human(scene, params);
        }
    }

    /// Eq. 11–12 for the robot whose track is in the scratch, [`ROBOT_LANES`]
    /// goals at a time.
    fn infer_robot(&mut self, scene: &Scene, params: &InferenceParams) {
        let s = &mut self.scratch;
        load_observed(s);
        s.log_weight.clear();
        robot_log_weights(s, scene.robot_speed, params);
        normalise(&s.log_weight, &mut s.weight, &mut self.robot_belief);
    }

    /// Eq. 11–12 for the human whose track is in the scratch.
    fn infer_human(&mut self, scene: &Scene, params: &InferenceParams) {
        let s = &mut self.scratch;
        load_observed(s);
        s.log_weight.clear();
        let n = s.track.len();
        let first = s.track[0];
        let last = s.track[n - 1];
        let (lo, hi) = (
            scene.humans.speed_min,
            scene.humans.speed_max.max(scene.humans.speed_min),
        );
        let speed = if last.tick > first.tick {
            let path: f32 = s.observed.windows(2).map(|w| (w[1] - w[0]).norm()).sum();
            (path / (last.tick - first.tick) as f32).clamp(lo, hi)
        } else {
            0.5 * (lo + hi)
        };
        let span = (last.tick - first.tick) as usize + 1;
        s.walks.clear();
        s.walks.resize(span, [first.pos; LANES]);
        // Where the walker stands on the roads does not depend on its goal.
        let start = scene.roads.nearest_road(first.pos);
        human_log_weights(s, &scene.roads, &start, &self.human_goals, speed, params);
        normalise(&s.log_weight, &mut s.weight, &mut self.human_belief);
    }
}

with_avx! {
    /// `−β·d` of each of `goals` for the human whose track is in the scratch,
    /// walking from `start` at `speed`, [`LANES`] goals at a time; in AVX2
    /// when the CPU has it (the walks too: `predict_walks` is inlined here).
    fn human_log_weights(s: &mut Scratch, roads: &RoadGraph, start: &NearestRoad, goals: &[TargetId], speed: f32, params: &InferenceParams) => human_log_weights_in
}

#[inline(always)]
fn human_log_weights_in(
    s: &mut Scratch,
    roads: &RoadGraph,
    start: &NearestRoad,
    goals: &[TargetId],
    speed: f32,
    params: &InferenceParams,
) {
    let n = s.track.len();
    let first = s.track[0];
    for goals in goals.chunks(LANES) {
        let cost = if n < 2 {
            [0.0; LANES]
        } else {
            s.predicted_x.clear();
            s.predicted_x.resize(n, [first.pos.x; LANES]);
            s.predicted_y.clear();
            s.predicted_y.resize(n, [first.pos.y; LANES]);
            roads.predict_walks(start, goals, speed, &mut s.walks);
            for (j, o) in s.track.iter().enumerate() {
                let walks = &s.walks[(o.tick - first.tick) as usize];
                for (k, p) in walks[..goals.len()].iter().enumerate() {
                    s.predicted_x[j][k] = p.x;
                    s.predicted_y[j][k] = p.y;
                }
            }
            dtw_lanes(
                &s.observed,
                &s.predicted_x,
                &s.predicted_y,
                params.dtw_band,
                &mut s.dtw,
            )
        };
        for &cost in &cost[..goals.len()] {
            let d = mean_cost(cost, n);
            s.log_weight.push(-params.inverse_temperature * d);
        }
    }
}

with_avx! {
    /// `log p(g) − β·d` of every goal in [`Scratch::goal_pos`] for the robot
    /// whose track is in the scratch, [`ROBOT_LANES`] goals at a time; in
    /// AVX2 when the CPU has it ([`crate::simd`]).
    fn robot_log_weights(s: &mut Scratch, speed: f32, params: &InferenceParams) => robot_log_weights_in
}

#[inline(always)]
fn robot_log_weights_in(s: &mut Scratch, speed: f32, params: &InferenceParams) {
    let n = s.track.len();
    let start = s.track[0];
    s.reach.clear();
    s.reach
        .extend(s.track.iter().map(|o| speed * (o.tick - start.tick) as f32));
    for (goals, priors) in s
        .goal_pos
        .chunks(ROBOT_LANES)
        .zip(s.goal_prior.chunks(ROBOT_LANES))
    {
        let cost = if n < 2 {
            [0.0; ROBOT_LANES]
        } else {
            predict_flights(start.pos, &s.reach, goals, &mut s.flight_x, &mut s.flight_y);
            dtw_lanes(
                &s.observed,
                &s.flight_x,
                &s.flight_y,
                params.dtw_band,
                &mut s.robot_dtw,
            )
        };
        for (&prior, &cost) in priors.iter().zip(&cost) {
            let d = mean_cost(cost, n);
            s.log_weight.push(prior - params.inverse_temperature * d);
        }
    }
}

fn load_observed(s: &mut Scratch) {
    s.observed.clear();
    s.observed.extend(s.track.iter().map(|o| o.pos));
}

/// `Γ_p` of a robot flying straight from `start` toward each of `goals` (at
/// most `L`; the lanes past them stay at the start) and stopping there, at
/// the ticks of its track (`reach`: how far it has flown by each):
/// lane `k` of point `j` is
/// `start + offset_k · (min(reach_j, |offset_k|) / |offset_k|)`, or `start`
/// when `|offset_k| ≤ 1e-6` (the goal is where the robot started).
#[inline(always)]
fn predict_flights<const L: usize>(
    start: Pos,
    reach: &[f32],
    goals: &[Pos],
    x: &mut Vec<[f32; L]>,
    y: &mut Vec<[f32; L]>,
) {
    let (mut dx, mut dy, mut dist) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
    for (k, &goal) in goals.iter().enumerate() {
        let offset = goal - start;
        (dx[k], dy[k], dist[k]) = (offset.x, offset.y, offset.norm());
    }
    let moves: [bool; L] = std::array::from_fn(|k| dist[k] > 1e-6);
    x.clear();
    y.clear();
    for &reach in reach {
        // Every lane computed, then the stay-put ones selected: no branch,
        // so it runs in SIMD. The plain compare stands for `f32::min`: they
        // differ only when `dist` is NaN, and then the lane stays put anyway.
        let along: [f32; L] = std::array::from_fn(|k| {
            let flown = if reach < dist[k] { reach } else { dist[k] };
            flown / dist[k]
        });
        x.push(std::array::from_fn(|k| {
            let flown = start.x + dx[k] * along[k];
            if moves[k] {
                flown
            } else {
                start.x
            }
        }));
        y.push(std::array::from_fn(|k| {
            let flown = start.y + dy[k] * along[k];
            if moves[k] {
                flown
            } else {
                start.y
            }
        }));
    }
}

/// `d(Γ_o, Γ_p)` from the banded DTW cost of `n` observations: over `n`,
/// metres (0 with fewer than two, when every prediction equals the track).
fn mean_cost(cost: f32, n: usize) -> f64 {
    if n < 2 {
        return 0.0;
    }
    cost as f64 / n as f64
}

/// Appends `softmax(log_weight)` to `out` (as f32); `weight` holds the
/// unnormalised terms so each exponential is taken once.
fn normalise(log_weight: &[f64], weight: &mut Vec<f64>, out: &mut Vec<f32>) {
    let max = log_weight.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    weight.clear();
    weight.extend(log_weight.iter().map(|w| (w - max).exp()));
    let z: f64 = weight.iter().sum();
    out.extend(weight.iter().map(|e| (e / z) as f32));
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalise_is_a_softmax() {
        let mut out = Vec::new();
        normalise(&[0.0, 0.0, (2.0f64).ln()], &mut Vec::new(), &mut out);
        assert!((out[0] - 0.25).abs() < 1e-7 && (out[2] - 0.5).abs() < 1e-7);
    }
}
