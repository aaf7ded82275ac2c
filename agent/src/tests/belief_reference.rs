//! The belief update as it was first written (one goal at a time, scalar DTW,
//! every prediction recomputed per robot), kept verbatim but for its name as
//! the reference the batched [`crate::Beliefs::update`] must reproduce,
//! checked on random histories and on the bench's.

use crate::dtw::{dtw, DtwScratch};
use crate::history::{History, HumanSlot, Observation};
use crate::inference::{goal_type, InferenceParams};
use crate::policy::Theta;
use crate::Prior;
use imarl_sim::{Goal, HumanId, Pos, RobotId, Scene, TargetId, TargetKind};

#[derive(Debug, Clone, Default)]
pub(super) struct Reference {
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

#[derive(Debug, Clone, Default)]
struct Scratch {
    track: Vec<Observation>,
    observed: Vec<Pos>,
    predicted: Vec<Pos>,
    walk: Vec<Pos>,
    log_weight: Vec<f64>,
    dtw: DtwScratch,
}

impl Reference {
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
        for &(id, slot) in history.humans() {
            if history.latest_human(slot).is_some() {
                self.humans.push(id);
                self.human_slots.push(slot);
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

        self.robots.clear();
        self.robot_belief.clear();
        for robot in history.robots() {
            if robot == me {
                continue;
            }
            history.robot_track(robot, &mut self.scratch.track);
            self.robots.push(robot);
            self.infer_robot(history, scene, theta, params);
        }

        self.human_belief.clear();
        for i in 0..self.human_slots.len() {
            history.human_track(self.human_slots[i], &mut self.scratch.track);
            self.infer_human(scene, params);
        }
    }

    fn infer_robot(
        &mut self,
        history: &History,
        scene: &Scene,
        theta: &Theta,
        params: &InferenceParams,
    ) {
        let s = &mut self.scratch;
        load_observed(s);
        s.log_weight.clear();
        let start = s.track[0];
        for &goal in &self.robot_goals {
            let target = match goal {
                Goal::Monitor(t) => scene.targets[t.index()].pos,
                Goal::Track(h) => {
                    let i = self.humans.binary_search(&h).expect("known human");
                    history
                        .latest_human(self.human_slots[i])
                        .map_or(start.pos, |o| o.pos)
                }
            };
            let offset = target - start.pos;
            let dist = offset.norm();
            s.predicted.clear();
            for o in &s.track {
                let travel = (scene.robot_speed * (o.tick - start.tick) as f32).min(dist);
                let p = if dist > 1e-6 {
                    start.pos + offset * (travel / dist)
                } else {
                    start.pos
                };
                s.predicted.push(p);
            }
            let prior = match params.prior {
                Prior::Uniform => 0.0,
                Prior::OwnValue => theta.own_value(goal_type(scene, goal)) as f64,
            };
            let d = mean_dtw(s, params.dtw_band);
            s.log_weight.push(prior - params.inverse_temperature * d);
        }
        normalise(&s.log_weight, &mut self.robot_belief);
    }

    fn infer_human(&mut self, scene: &Scene, params: &InferenceParams) {
        let s = &mut self.scratch;
        load_observed(s);
        s.log_weight.clear();
        let first = s.track[0];
        let last = s.track[s.track.len() - 1];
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
        s.walk.clear();
        s.walk.resize(span, first.pos);
        for &goal in &self.human_goals {
            scene
                .roads
                .predict_walk(first.pos, goal, speed, &mut s.walk);
            s.predicted.clear();
            for o in &s.track {
                s.predicted.push(s.walk[(o.tick - first.tick) as usize]);
            }
            let d = mean_dtw(s, params.dtw_band);
            s.log_weight.push(-params.inverse_temperature * d);
        }
        normalise(&s.log_weight, &mut self.human_belief);
    }
}

fn load_observed(s: &mut Scratch) {
    s.observed.clear();
    s.observed.extend(s.track.iter().map(|o| o.pos));
}

/// `d(Γ_o, Γ_p)`: the banded DTW cost over `len(Γ_o)`, metres.
fn mean_dtw(s: &mut Scratch, band: usize) -> f64 {
    if s.observed.len() < 2 {
        return 0.0;
    }
    dtw(&s.observed, &s.predicted, band, &mut s.dtw) as f64 / s.observed.len() as f64
}

/// Appends `softmax(log_weight)` to `out` (as f32).
fn normalise(log_weight: &[f64], out: &mut Vec<f32>) {
    let max = log_weight.iter().copied().fold(f64::NEG_INFINITY, f64::max);
    let z: f64 = log_weight.iter().map(|w| (w - max).exp()).sum();
    out.extend(log_weight.iter().map(|w| ((w - max).exp() / z) as f32));
}

mod equal_to_the_batched_update {
    use super::*;
    use crate::policy::THETA_LEN;
    use crate::Beliefs;
    use proptest::collection::vec;
    use proptest::prelude::*;
    use std::sync::Arc;

    /// `(tick, x, y)` observations of one agent.
    type Track = Vec<(u64, f32, f32)>;

    /// The batched update gives bit for bit the reference's beliefs on the
    /// same history (bit-equal, stronger than the 1e-6 asked, because a
    /// learned θ stays bit-identical only then).
    fn assert_same(beliefs: &Beliefs, reference: &Reference) {
        assert_eq!(beliefs.tick(), reference.tick);
        assert_eq!(beliefs.n_targets(), reference.n_targets);
        assert_eq!(beliefs.robot_goals(), reference.robot_goals.as_slice());
        assert_eq!(beliefs.human_goals(), reference.human_goals.as_slice());
        assert_eq!(beliefs.robots().count(), reference.robots.len());
        assert_eq!(beliefs.known_humans(), reference.humans.as_slice());
        let bits = |b: &[f32]| b.iter().map(|p| p.to_bits()).collect::<Vec<_>>();
        assert_eq!(
            bits(&beliefs_of(beliefs).0),
            bits(&reference.robot_belief),
            "robots"
        );
        assert_eq!(
            bits(&beliefs_of(beliefs).1),
            bits(&reference.human_belief),
            "humans"
        );
        for ((r, _), want) in beliefs.robots().zip(&reference.robots) {
            assert_eq!(r, *want);
        }
    }

    /// Every robot's then every human's belief, concatenated.
    fn beliefs_of(beliefs: &Beliefs) -> (Vec<f32>, Vec<f32>) {
        (
            beliefs
                .robots()
                .flat_map(|(_, b)| b.iter().copied())
                .collect(),
            beliefs
                .humans()
                .flat_map(|(_, b)| b.iter().copied())
                .collect(),
        )
    }

    fn check(
        beliefs: &mut Beliefs,
        reference: &mut Reference,
        me: RobotId,
        history: &History,
        scene: &Scene,
        theta: &Theta,
        params: &InferenceParams,
    ) {
        let tick = history.now().unwrap_or(0);
        beliefs.update(tick, me, history, scene, theta, params);
        reference.update(tick, me, history, scene, theta, params);
        assert_same(beliefs, reference);
    }

    fn scenes() -> [Arc<Scene>; 2] {
        [super::super::training(), super::super::tiny()]
    }

    /// A property case's scene, inference parameters and θ.
    fn inputs(
        tiny: bool,
        band: usize,
        beta: f64,
        own_value_prior: bool,
        theta: Vec<f32>,
    ) -> (Arc<Scene>, InferenceParams, Theta) {
        let params = InferenceParams {
            inverse_temperature: beta,
            dtw_band: band,
            prior: if own_value_prior {
                Prior::OwnValue
            } else {
                Prior::Uniform
            },
        };
        let theta = Theta(theta.try_into().expect("THETA_LEN values"));
        (scenes()[tiny as usize].clone(), params, theta)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn on_random_histories(
            tiny in any::<bool>(),
            window in 1u64..20,
            band in 0usize..5,
            beta in 0.05f64..3.0,
            own_value_prior in any::<bool>(),
            theta in vec(-2.0f32..2.0, THETA_LEN),
            me in 0u16..8,
            robots in vec((0u16..8, vec((0u64..40, -10.0f32..210.0, -10.0f32..210.0), 1..24)), 0..6),
            humans in vec((0u32..30, vec((0u64..40, -10.0f32..210.0, -10.0f32..210.0), 1..24)), 0..12),
        ) {
            let (scene, params, theta) = inputs(tiny, band, beta, own_value_prior, theta);
            let me = RobotId(me);
            let mut history = History::new(window);
            let mut beliefs = Beliefs::default();
            let mut reference = Reference::default();
            // Half of the observations, then all: the second update reuses
            // the scratch of the first, which must not leak into it.
            for half in [true, false] {
                feed(&mut history, &robots, &humans, half);
                history.prune();
                check(&mut beliefs, &mut reference, me, &history, &scene, &theta, &params);
            }
        }
    }

    /// An agent moving in a straight line: id, first tick, ticks seen,
    /// start x and y, velocity x and y per tick, and a gap rule (with `g > 0`
    /// every tick `t` with `t % (g + 2) == 1` is missed).
    type Mover<Id> = (Id, u64, u64, f32, f32, f32, f32, u64);

    fn mover<Id: std::fmt::Debug>(
        id: impl Strategy<Value = Id>,
    ) -> impl Strategy<Value = Mover<Id>> {
        (
            id,
            0u64..30,
            1u64..40,
            -10.0f32..210.0,
            -10.0f32..210.0,
            -2.5f32..2.5,
            -2.5f32..2.5,
            0u64..4,
        )
    }

    /// Where a mover is at `tick`, if it is seen then.
    fn seen<Id: Copy>(m: &Mover<Id>, tick: u64) -> Option<(Id, Pos)> {
        let &(id, first, ticks, x, y, vx, vy, gap) = m;
        let missed = gap > 0 && tick % (gap + 2) == 1;
        if tick < first || tick >= first + ticks || missed {
            return None;
        }
        let dt = (tick - first) as f32;
        Some((id, Pos::new(x + vx * dt, y + vy * dt)))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(32))]
        /// Tick after tick, one `Beliefs` updated at every tick while the
        /// window fills, slides, loses ticks and agents come and go: the
        /// same bits as the reference at every tick (nothing carried from one
        /// update to the next may change a belief).
        #[test]
        fn tick_after_tick(
            tiny in any::<bool>(),
            window in 1u64..20,
            band in 0usize..5,
            beta in 0.05f64..3.0,
            own_value_prior in any::<bool>(),
            theta in vec(-2.0f32..2.0, THETA_LEN),
            robots in vec(mover(0u16..8), 0..6),
            humans in vec(mover(0u32..30), 0..12),
        ) {
            let (scene, params, theta) = inputs(tiny, band, beta, own_value_prior, theta);
            let mut history = History::new(window);
            let mut beliefs = Beliefs::default();
            let mut reference = Reference::default();
            for tick in 0..75 {
                for (id, pos) in robots.iter().filter_map(|m| seen(m, tick)) {
                    history.observe_robot(tick, RobotId(id), pos);
                }
                for (id, pos) in humans.iter().filter_map(|m| seen(m, tick)) {
                    history.observe_human(tick, HumanId(id), pos, false);
                }
                history.prune();
                check(&mut beliefs, &mut reference, RobotId(0), &history, &scene, &theta, &params);
            }
        }
    }

    fn feed(history: &mut History, robots: &[(u16, Track)], humans: &[(u32, Track)], half: bool) {
        for (id, track) in robots {
            let n = if half { track.len() / 2 } else { track.len() };
            for &(t, x, y) in &track[..n] {
                history.observe_robot(t, RobotId(*id), Pos::new(x, y));
            }
        }
        for (id, track) in humans {
            let n = if half { track.len() / 2 } else { track.len() };
            for &(t, x, y) in &track[..n] {
                history.observe_human(t, HumanId(*id), Pos::new(x, y), false);
            }
        }
    }

    /// The bench's input (robots hovering and flying, humans walking the
    /// roads, a full window): realistic tracks, not only random points.
    #[test]
    fn on_the_bench_histories() {
        let scene = super::super::training();
        for (robots, humans) in [(3, 10), (16, 50), (64, 200)] {
            let (mut agent, tick) = crate::synthetic::agent_knowing(&scene, robots, humans)
                .expect("the training scene has gates and goals");
            agent.update_beliefs(tick);
            let c = agent.config();
            let params = InferenceParams {
                inverse_temperature: c.inverse_temperature,
                dtw_band: c.dtw_band,
                prior: c.prior,
            };
            let mut reference = Reference::default();
            reference.update(
                tick,
                RobotId(0),
                agent.history(),
                &scene,
                &agent.policy().theta,
                &params,
            );
            assert_same(agent.beliefs(), &reference);
        }
    }
}
