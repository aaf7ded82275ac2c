//! One robot's mind (Fig. 2): observations → history → beliefs → utilities →
//! goal, and the Sarsa step that goes with it.

use crate::baselines;
use crate::choice::choose;
use crate::features::Aggregates;
use crate::history::History;
use crate::inference::{Beliefs, InferenceParams};
use crate::learning::Learner;
use crate::policy::{Policy, PolicyUpdate};
use crate::{AgentConfig, Decision, PolicyKind, Sighting, Source};
use imarl_sim::{Goal, HumanId, Pos, Rng, RobotId, Scene, TargetId};
use std::sync::Arc;

/// Why an agent could not be made ([`Agent::try_new`]).
#[derive(Debug, thiserror::Error)]
pub enum AgentCreateError {
    /// The config fails [`AgentConfig::validate`] (the message names the key).
    #[error("invalid agent config: {0}")]
    Config(crate::ConfigValidateError),
    /// A patrol agent's config names no posts.
    #[error("invalid agent config: posts: a patrol agent needs its posts")]
    NoPosts,
    /// A patrol agent's post is not a target of the scene.
    #[error("invalid agent config: posts: {post:?} is no target of scene {scene}")]
    UnknownPost {
        /// The post as the config names it.
        post: String,
        /// The scene's name.
        scene: String,
    },
    /// The scene has no target to monitor.
    #[error("scene {0} has no target")]
    NoTarget(String),
    /// `rnn.weights` cannot be read or is not an RNN checkpoint.
    #[error("cannot load the RNN's W")]
    RnnLoad(#[from] crate::CheckpointLoadError),
    /// `rnn.weights` holds tensors that do not fit the network.
    #[error("the RNN's W in {path} does not fit the network: {problem}")]
    RnnWeights {
        /// The weights file.
        path: std::path::PathBuf,
        /// What does not fit.
        problem: String,
    },
}

/// One robot's mind.
///
/// The runtime feeds it observations ([`Agent::observe_robot`],
/// [`Agent::observe_human`]), rewards and policy updates in any order, and
/// calls [`Agent::decide`] at [`Decision::next_decision_tick`], or earlier when
/// a reward arrives or the goal ended.
#[derive(Debug, Clone)]
pub struct Agent {
    robot: RobotId,
    scene: Arc<Scene>,
    config: AgentConfig,
    rng: Rng,
    history: History,
    beliefs: Beliefs,
    aggregates: Aggregates,
    policy: Policy,
    queue: Vec<PolicyUpdate>,
    stale_updates: u64,
    learner: Learner,
    goal: Option<Goal>,
    next_decision_tick: Option<u64>,
    last_shared: Option<u64>,
    /// Candidate goals of the last choice with their index in `beliefs.robot_goals()`.
    candidates: Vec<(Goal, usize)>,
    values: Vec<(Goal, f32)>,
    utilities: Vec<f64>,
    goals: Vec<Goal>,
    chosen: Option<usize>,
    /// The RNN-POMDP learner (`policy = rnn` only).
    rnn: Option<Box<crate::rnn::RnnPolicy>>,
    /// How many of `config.rnn.checkpoints` were saved.
    rnn_checkpoints_saved: usize,
    /// This robot's post (`policy = patrol` only).
    post: Option<TargetId>,
    /// Scratch: own-camera sightings of the last few ticks (patrol, anticipate).
    seen: Vec<Sighting>,
    /// The anticipating agent's state (`policy = anticipate` only).
    anticipation: Option<Box<crate::anticipation::Anticipation>>,
}

impl Agent {
    /// A fresh agent for `robot`, knowing the map of `scene`, with θ = 0 and
    /// r̄ = 0 (Algorithm 1 line 1). Its random stream is
    /// `Rng::for_stream(seed, robot)`, so agents given one run seed still draw
    /// independently.
    ///
    /// # Panics
    /// Where [`Agent::try_new`] fails: for callers whose config is their own
    /// (tests, examples); a process reading a config from a file uses `try_new`.
    pub fn new(robot: RobotId, scene: Arc<Scene>, config: AgentConfig, seed: u64) -> Agent {
        Agent::try_new(robot, scene, config, seed).unwrap_or_else(|e| panic!("{e}"))
    }

    /// [`Agent::new`], refusing what it cannot run: a config that fails
    /// [`AgentConfig::validate`], a scene without a target, (`rnn`) a
    /// `config.rnn.weights` file that cannot be loaded, or (`patrol`) no
    /// posts or a post that is no target of the scene.
    pub fn try_new(
        robot: RobotId,
        scene: Arc<Scene>,
        config: AgentConfig,
        seed: u64,
    ) -> Result<Agent, AgentCreateError> {
        config.validate().map_err(AgentCreateError::Config)?;
        if scene.targets.is_empty() {
            return Err(AgentCreateError::NoTarget(scene.name.clone()));
        }
        let rnn = match (config.policy, &config.rnn.weights) {
            (PolicyKind::Rnn, None) => Some(Box::new(crate::rnn::RnnPolicy::seeded(
                config.rnn.init_seed,
            ))),
            (PolicyKind::Rnn, Some(path)) => {
                let weights = crate::rnn::load(path)?;
                let rnn = crate::rnn::RnnPolicy::new(weights).map_err(|e| {
                    AgentCreateError::RnnWeights {
                        path: path.clone(),
                        problem: e.to_string(),
                    }
                })?;
                Some(Box::new(rnn))
            }
            _ => None,
        };
        let post = match config.policy {
            PolicyKind::Patrol => {
                let name = config
                    .posts
                    .get(robot.index() % config.posts.len().max(1))
                    .ok_or(AgentCreateError::NoPosts)?;
                let target =
                    scene
                        .target_by_name(name)
                        .ok_or_else(|| AgentCreateError::UnknownPost {
                            post: name.clone(),
                            scene: scene.name.clone(),
                        })?;
                Some(target.id)
            }
            _ => None,
        };
        let anticipation = (config.policy == PolicyKind::Anticipate)
            .then(|| Box::new(crate::anticipation::Anticipation::new(&scene)));
        Ok(Agent {
            robot,
            anticipation,
            rnn,
            rnn_checkpoints_saved: 0,
            post,
            seen: Vec::new(),
            history: History::new(config.window),
            learner: Learner::new(config.n_step),
            rng: Rng::for_stream(seed, 0xA6E7_0000 + robot.0 as u64),
            scene,
            config,
            beliefs: Beliefs::default(),
            aggregates: Aggregates::default(),
            policy: Policy::default(),
            queue: Vec::new(),
            stale_updates: 0,
            goal: None,
            next_decision_tick: None,
            last_shared: None,
            candidates: Vec::new(),
            values: Vec::new(),
            utilities: Vec::new(),
            goals: Vec::new(),
            chosen: None,
        })
    }

    /// The robot this agent drives.
    pub fn robot(&self) -> RobotId {
        self.robot
    }

    /// The configuration.
    pub fn config(&self) -> &AgentConfig {
        &self.config
    }

    /// Records a robot's position at `tick` (the world frame; includes this robot).
    pub fn observe_robot(&mut self, tick: u64, robot: RobotId, pos: Pos) {
        self.history.observe_robot(tick, robot, pos);
    }

    /// Records a human seen at `tick`, by this robot's camera or a teammate.
    pub fn observe_human(&mut self, tick: u64, human: HumanId, pos: Pos, source: Source) {
        self.history
            .observe_human(tick, human, pos, source == Source::Own);
    }

    /// Records this robot's reward at `tick`; it counts in `R_k` of the first
    /// decision at or after `tick`.
    pub fn receive_reward(&mut self, tick: u64, reward: f32) {
        self.learner.receive_reward(tick, reward);
        if let Some(rnn) = self.rnn.as_mut() {
            rnn.receive_reward(tick, reward);
        }
    }

    /// Queues a policy update (a teammate's or its own) for the next decision.
    /// Ignored: another robot's update when `shared_policy` is off; an update
    /// already in θ (key ≤ [`Policy::last_applied`]) or already queued.
    pub fn receive_update(&mut self, update: PolicyUpdate) {
        if !self.config.shared_policy && update.robot != self.robot {
            return;
        }
        if self
            .policy
            .last_applied
            .is_some_and(|last| update.key() <= last)
        {
            self.stale_updates += 1;
            return;
        }
        if self.queue.iter().any(|u| u.key() == update.key()) {
            return;
        }
        self.queue.push(update);
    }

    /// How many updates arrived after later ones had been applied (or twice)
    /// and were dropped: non-zero means the runtime delivered late.
    pub fn stale_updates(&self) -> u64 {
        self.stale_updates
    }

    /// Updates queued, not yet applied.
    pub fn queued_updates(&self) -> usize {
        self.queue.len()
    }

    /// Applies every queued update with tick < `tick`, in (tick, robot) order,
    /// so every copy of θ is bit-identical whatever the arrival order.
    pub fn apply_updates(&mut self, tick: u64) {
        self.queue.sort_unstable_by_key(|u| u.key());
        let n = self.queue.partition_point(|u| u.tick < tick);
        for u in &self.queue[..n] {
            self.policy.apply(u);
        }
        self.queue.drain(..n);
    }

    /// Own-camera sightings with tick in `(last share, tick]` within the window,
    /// ordered by (tick, human); `out` is cleared first. They are then marked shared.
    pub fn take_unshared(&mut self, tick: u64, out: &mut Vec<Sighting>) {
        out.clear();
        self.history.own_sightings(self.last_shared, tick, out);
        self.last_shared = Some(self.last_shared.map_or(tick, |t| t.max(tick)));
    }

    /// Forgets the history, beliefs, the Sarsa chain and pending rewards (the
    /// simulator restarted from a snapshot: ticks may go back). The policy,
    /// queued updates and the current goal stay; the next `decide` re-decides.
    pub fn reset_history(&mut self) {
        self.history.clear();
        self.beliefs.clear();
        self.learner.reset();
        if let Some(a) = self.anticipation.as_mut() {
            a.chain.reset();
            a.reward = 0.0;
            a.camera.clear();
            a.home = None;
            a.posts.clear();
        }
        if let Some(rnn) = self.rnn.as_mut() {
            rnn.reset();
        }
        self.last_shared = None;
        self.next_decision_tick = None;
        self.values.clear();
        self.candidates.clear();
        self.chosen = None;
    }

    /// The current goal ended (the world says its tracked human left the
    /// town): that human is forgotten at once, so the next [`Agent::decide`]
    /// cannot pick it again from observations still inside `track_recent`.
    /// Call it before that `decide`.
    pub fn goal_ended(&mut self) {
        if let Some(Goal::Track(h)) = self.goal {
            self.history.forget_human(h);
        }
        if let Some(a) = self.anticipation.as_mut() {
            a.ended = true;
        }
        self.next_decision_tick = None;
    }

    /// Recomputes the beliefs of every other agent's intent from the history
    /// (eq. 11–12), forgetting agents with nothing left in the window.
    pub fn update_beliefs(&mut self, tick: u64) {
        self.history.prune();
        let params = InferenceParams {
            inverse_temperature: self.config.inverse_temperature,
            dtw_band: self.config.dtw_band,
            prior: self.config.prior,
        };
        self.beliefs.update(
            tick,
            self.robot,
            &self.history,
            &self.scene,
            &self.policy.theta,
            &params,
        );
    }

    /// The decision proper, from the current beliefs: the utility of every
    /// candidate goal (eq. 5–6, 10) and the ε-greedy choice with the tie rule
    /// (eq. 4). Fills [`Agent::values`]; does not learn, set the goal or draw
    /// the keep time ([`Agent::decide`] does all that). For `rnn` it is a
    /// whole decision with learning off (it consumes pending rewards).
    pub fn choose_goal(&mut self, tick: u64) -> Goal {
        self.collect_candidates(tick);
        if self.config.policy == PolicyKind::Rnn {
            return self.decide_rnn(tick, false).goal;
        }
        if self.config.policy == PolicyKind::Patrol {
            self.values.clear();
            return self.patrol_goal(tick);
        }
        if self.config.policy == PolicyKind::Anticipate {
            return self.anticipate_goal(tick);
        }
        if self.config.policy != PolicyKind::Intent {
            self.values.clear();
            let nearest = self.nearest_recent_human(tick);
            self.goals.clear();
            self.goals.extend(self.candidates.iter().map(|c| c.0));
            return baselines::pick(self.config.policy, &self.goals, nearest, &mut self.rng);
        }
        self.aggregates.update(&self.beliefs, &self.scene);
        let own = self.history.latest_robot(self.robot).map(|o| o.pos);
        self.values.clear();
        self.utilities.clear();
        for &(goal, index) in &self.candidates {
            let q = self.aggregates.features(goal, index).q(&self.policy.theta);
            self.values.push((goal, q));
            let u = self.utility(goal, q, own);
            self.utilities.push(u);
        }
        let epsilon = self.epsilon(tick);
        let current = self
            .goal
            .and_then(|g| self.candidates.iter().position(|c| c.0 == g));
        let mut i = choose(
            &self.utilities,
            current,
            epsilon,
            self.config.switch_margin,
            &mut self.rng,
        );
        // Algorithm 1's keep draw once more for a robot on a building: θ makes
        // some other goal a little better at most decisions.
        let p = self.config.building_keep_probability;
        if let Some(c) = current.filter(|&c| c != i && p > 0.0) {
            if self.is_building(self.candidates[c].0) && self.rng.chance(p) {
                i = c;
            }
        }
        self.chosen = Some(i);
        self.candidates[i].0
    }

    /// Whether `goal` is monitoring a building (what `building_keep_probability` holds).
    fn is_building(&self, goal: Goal) -> bool {
        matches!(goal, Goal::Monitor(t)
            if self.scene.targets.get(t.index()).is_some_and(|t| t.kind == imarl_sim::TargetKind::Building))
    }

    /// Decides at `tick`: applies the queued updates with an earlier tick,
    /// updates the beliefs, chooses a goal, computes the Sarsa step (returned,
    /// not applied: the runtime delivers it to every agent, this one included)
    /// and draws the keep time `K ~ Geometric(1 − keep_goal_probability)`.
    pub fn decide(&mut self, tick: u64) -> Decision {
        if self.config.policy == PolicyKind::Rnn {
            self.history.prune();
            self.collect_candidates(tick);
            return self.decide_rnn(tick, self.config.learn);
        }
        if self.config.policy == PolicyKind::Patrol {
            return self.decide_patrol(tick);
        }
        if self.config.policy == PolicyKind::Anticipate {
            return self.decide_anticipate(tick);
        }
        if self.config.policy != PolicyKind::Intent {
            return self.decide_baseline(tick);
        }
        self.apply_updates(tick);
        self.update_beliefs(tick);
        let goal = self.choose_goal(tick);
        let (chosen_goal, index) = self.candidates[self.chosen.expect("a goal was chosen")];
        debug_assert_eq!(chosen_goal, goal);
        let features = self.aggregates.features(goal, index);
        let q = features.q(&self.policy.theta);
        let reward = self.learner.take_rewards(tick);
        let (history, scene, config, robot) =
            (&self.history, &self.scene, &self.config, self.robot);
        let update = self.learner.decide(
            self.robot,
            tick,
            reward,
            features.to_phi(),
            q,
            &self.policy,
            &self.config,
            self.config.learn,
            || learners(history, scene, config, robot),
        );
        self.finish(tick, goal, update)
    }

    /// The RNN-POMDP decision ([`crate::rnn`]): `Q(g, o)` of every candidate
    /// in one batch, ε-greedy, and (when `learn`) the Sarsa step of the
    /// previous decision. W stays in this agent: no update is published.
    fn decide_rnn(&mut self, tick: u64, learn: bool) -> Decision {
        let _ = self.learner.take_rewards(tick);
        let c = self.config.rnn.clone();
        let rnn = self.rnn.as_mut().expect("an rnn agent has its learner");
        let (reward, from) = rnn.begin_decision(tick, c.episode_rewards);
        let scale = 1.0 / self.scene.width.max(self.scene.height).max(1e-3);
        let mut sequence = Vec::new();
        crate::rnn::observation_sequence(
            &self.history,
            self.robot,
            scale,
            from,
            tick,
            &mut sequence,
        );
        let mut codes = Vec::with_capacity(self.candidates.len() * crate::rnn::GOAL_LEN);
        for &(goal, _) in &self.candidates {
            let kind = match goal {
                Goal::Monitor(t) => self.scene.targets[t.index()].kind.into(),
                Goal::Track(_) => imarl_sim::GoalType::Track,
            };
            crate::rnn::goal_code(kind, self.goal_position(goal), scale, &mut codes);
        }
        let rnn = self.rnn.as_mut().expect("an rnn agent has its learner");
        let q = rnn.values(&sequence, &codes);
        let epsilon = if learn {
            c.epsilon
        } else {
            self.config.eval_epsilon
        };
        let i = crate::rnn::RnnPolicy::choose(&q, epsilon, &mut self.rng);
        let code = codes[i * crate::rnn::GOAL_LEN..(i + 1) * crate::rnn::GOAL_LEN].to_vec();
        rnn.learn(
            learn,
            reward,
            q[i],
            sequence,
            code,
            c.gamma as f32,
            c.alpha as f32,
            c.beta as f32,
        );
        self.values.clear();
        self.values
            .extend(self.candidates.iter().map(|c| c.0).zip(q.iter().copied()));
        self.chosen = Some(i);
        let goal = self.candidates[i].0;
        self.finish(tick, goal, None)
    }

    /// The RNN-POMDP learner (`policy = rnn` only).
    pub fn rnn(&self) -> Option<&crate::rnn::RnnPolicy> {
        self.rnn.as_deref()
    }

    /// Saves this robot's W to `config.rnn.save`, if it is an RNN agent and a
    /// path is set (the shells call it at the end of a run).
    pub fn save_rnn(&self) -> Result<(), crate::CheckpointSaveError> {
        match (&self.rnn, &self.config.rnn.save) {
            (Some(rnn), Some(path)) => crate::rnn::save(path, &rnn.checkpoint()),
            _ => Ok(()),
        }
    }

    /// Tells the agent the team's reward iterations so far (on every call). An
    /// RNN agent saves W once for each `config.rnn.checkpoints` entry passed:
    /// W as the team reached it, before this call's learning step.
    pub fn reached_iterations(
        &mut self,
        iterations: u64,
    ) -> Result<(), crate::CheckpointSaveError> {
        let (Some(rnn), Some(save)) = (&self.rnn, &self.config.rnn.save) else {
            return Ok(());
        };
        // `validate` keeps the checkpoints increasing.
        while let Some(&k) = self.config.rnn.checkpoints.get(self.rnn_checkpoints_saved) {
            if k > iterations {
                break;
            }
            crate::rnn::save(&crate::rnn::checkpoint_path(save, k), &rnn.checkpoint())?;
            self.rnn_checkpoints_saved += 1;
        }
        Ok(())
    }

    fn decide_baseline(&mut self, tick: u64) -> Decision {
        let _ = self.learner.take_rewards(tick);
        self.history.prune();
        if let (Some(goal), Some(next)) = (self.goal, self.next_decision_tick) {
            if tick < next && self.goal_valid(goal, tick) {
                return Decision {
                    tick,
                    goal,
                    next_decision_tick: next,
                    update: None,
                };
            }
        }
        let goal = self.choose_goal(tick);
        self.finish(tick, goal, None)
    }

    /// The patrol decision ([`crate::patrol`]): it looks again at the next
    /// tick, since a human crosses a camera disc in 10–30 ticks and no timer
    /// of the world would wake it when one appears.
    fn decide_patrol(&mut self, tick: u64) -> Decision {
        let _ = self.learner.take_rewards(tick);
        self.history.prune();
        let goal = self.patrol_goal(tick);
        self.goal = Some(goal);
        self.next_decision_tick = Some(tick + 1);
        Decision {
            tick,
            goal,
            next_decision_tick: tick + 1,
            update: None,
        }
    }

    /// The patrol goal at `tick` from this robot's own camera (the last
    /// `track_recent` ticks for the human it tracks, this tick for a new one)
    /// and its teammates' positions.
    fn patrol_goal(&mut self, tick: u64) -> Goal {
        let post = self.post.expect("a patrol agent has its post");
        let mut seen = std::mem::take(&mut self.seen);
        seen.clear();
        let after = tick.checked_sub(self.config.track_recent);
        self.history.own_sightings(after, tick, &mut seen);
        let tracking = match self.goal {
            Some(Goal::Track(h)) => seen.iter().any(|s| s.human == h).then_some(h),
            _ => None,
        };
        let camera: Vec<(HumanId, Pos)> = seen
            .iter()
            .filter(|s| s.tick == tick)
            .map(|s| (s.human, s.pos))
            .collect();
        let teammates: Vec<Pos> = self
            .history
            .robots()
            .filter(|&r| r != self.robot)
            .filter_map(|r| self.history.latest_robot(r))
            .map(|o| o.pos)
            .collect();
        let own = self.history.latest_robot(self.robot).map(|o| o.pos);
        self.seen = seen;
        crate::patrol::next_goal(
            post,
            tracking,
            crate::patrol::View {
                own,
                camera: &camera,
                teammates: &teammates,
                on_it: self.scene.robot_speed,
            },
        )
    }

    /// The anticipating decision ([`crate::anticipation`]). The robot looks
    /// every tick; [`crate::anticipation::Moment::due`] says whether it
    /// decides: a post when it has none or its keep time ran out, whether to
    /// intercept when a human it had not in view entered its camera, and
    /// after a tracking whom to take up next or nothing (it flies back). At a
    /// decision it updates the beliefs, takes the ε-greedy goal among those
    /// the decision may choose and makes the n-step Sarsa step of the
    /// decision `n` back.
    fn decide_anticipate(&mut self, tick: u64) -> Decision {
        use crate::anticipation::{Choice, Due, Moment};
        self.apply_updates(tick);
        let reward = self.learner.take_rewards(tick);
        self.history.prune();
        let mut seen = std::mem::take(&mut self.seen);
        seen.clear();
        self.history
            .own_sightings(tick.checked_sub(self.config.track_recent), tick, &mut seen);
        let previous = self.goal;
        let tracking = matches!(previous, Some(Goal::Track(_)));
        let lost = matches!(previous, Some(Goal::Track(h)) if !seen.iter().any(|s| s.human == h));
        let a = self
            .anticipation
            .as_mut()
            .expect("an anticipating agent has its state");
        a.reward += reward;
        a.posts.watch(&self.scene, &self.history);
        let before = std::mem::take(&mut a.camera);
        a.camera
            .extend(seen.iter().filter(|s| s.tick == tick).map(|s| s.human));
        let moment = Moment {
            settled: previous.is_some() && a.home.is_some(),
            tracking,
            finished: a.ended || lost,
            anyone_in_view: !seen.is_empty(),
            appeared: a.camera.iter().any(|h| !before.contains(h)),
            keep_over: tick >= a.next_post_tick,
        };
        self.seen = seen;
        let mut due = moment.due();
        if let (Due::Nothing, Some(Goal::Track(h))) = (due, previous) {
            if self.config.leaving_cutoff < 1.0
                && tick.is_multiple_of(crate::anticipation::LEAVING_CHECK_EVERY)
            {
                self.update_beliefs(tick);
                let leaving = self.leaving_mass(h);
                if crate::anticipation::believed_leaving(leaving, self.config.leaving_cutoff) {
                    due = Due::Return;
                }
            }
        }
        let a = self
            .anticipation
            .as_mut()
            .expect("an anticipating agent has its state");
        let choice = match due {
            Due::Decide(choice) => choice,
            due => {
                let goal = match (due, a.home) {
                    (Due::Return, Some(home)) => Goal::Monitor(home),
                    _ => previous.expect("a settled robot has a goal"),
                };
                a.ended = false;
                self.goal = Some(goal);
                self.next_decision_tick = Some(tick + 1);
                return Decision {
                    tick,
                    goal,
                    next_decision_tick: tick + 1,
                    update: None,
                };
            }
        };
        a.choice = choice;
        self.update_beliefs(tick);
        let goal = self.choose_goal(tick);
        let i = self.chosen.expect("a goal was chosen");
        let a = self
            .anticipation
            .as_mut()
            .expect("an anticipating agent has its state");
        if choice == Choice::Post {
            a.next_post_tick =
                tick.saturating_add(self.rng.geometric(1.0 - self.config.keep_goal_probability));
        }
        if let Goal::Monitor(t) = goal {
            a.home = Some(t);
        }
        // Every decision is a point of the chain, a kept goal too: a post
        // held for thousands of ticks as one point would be one long step
        // whose value is mostly how long it lasted.
        let index = self.candidates[i].1;
        let features = a.situation.features(&self.scene, &a.map, goal, index);
        let q = features.q(&self.policy.theta);
        let (history, scene, config, robot) =
            (&self.history, &self.scene, &self.config, self.robot);
        let update = a.chain.decide(
            self.robot,
            tick,
            std::mem::take(&mut a.reward),
            features.to_phi(),
            q,
            &self.policy,
            &self.config,
            self.config.learn,
            || learners(history, scene, config, robot),
        );
        a.ended = false;
        self.goal = Some(goal);
        self.next_decision_tick = Some(tick + 1);
        Decision {
            tick,
            goal,
            next_decision_tick: tick + 1,
            update,
        }
    }

    /// The current belief that `human` is leaving the town: its mass on the
    /// entrances (0 for a human with no belief).
    fn leaving_mass(&self, human: HumanId) -> f32 {
        self.beliefs.human(human).map_or(0.0, |belief| {
            crate::anticipation::features::destination_masses(
                &self.scene,
                self.beliefs.human_goals(),
                belief,
            )
            .1
        })
    }

    /// The anticipating agent's goal from the current beliefs: every
    /// candidate's `Q = ⟨θ, φ⟩` ([`crate::anticipation::features`]) less the
    /// movement cost, if any, among the goals of the pending choice (a post:
    /// any target; an interception: the post, or a human its own camera saw
    /// within `track_recent` ticks that no teammate follows), and the
    /// ε-greedy choice with the tie rule of eq. 4 (ε while learning,
    /// `eval_epsilon` otherwise; an exploratory goal is drawn among those).
    fn anticipate_goal(&mut self, tick: u64) -> Goal {
        let mut seen = std::mem::take(&mut self.seen);
        seen.clear();
        self.history
            .own_sightings(tick.checked_sub(self.config.track_recent), tick, &mut seen);
        let in_camera: Vec<HumanId> = seen.iter().map(|s| s.human).collect();
        self.seen = seen;
        let a = self
            .anticipation
            .as_mut()
            .expect("an anticipating agent has its state");
        a.situation.update(crate::anticipation::features::Inputs {
            scene: &self.scene,
            map: &a.map,
            robot: self.robot,
            history: &self.history,
            beliefs: &self.beliefs,
            in_camera: &in_camera,
            posts: &a.posts,
        });
        self.values.clear();
        for &(goal, index) in &self.candidates {
            let q = a
                .situation
                .features(&self.scene, &a.map, goal, index)
                .q(&self.policy.theta);
            self.values.push((goal, q));
        }
        let (choice, home) = (a.choice, a.home);
        // A human a teammate already follows is no option: a second robot on
        // it catches nothing more and leaves its post unwatched.
        let followed: Vec<HumanId> = in_camera
            .iter()
            .copied()
            .filter(|&h| a.situation.followed(h))
            .collect();
        let own = self.history.latest_robot(self.robot).map(|o| o.pos);
        self.utilities.clear();
        for &(goal, q) in &self.values {
            let allowed = match (choice, goal) {
                (crate::anticipation::Choice::Post, Goal::Monitor(_)) => true,
                (crate::anticipation::Choice::Intercept, Goal::Monitor(t)) => home == Some(t),
                (crate::anticipation::Choice::Intercept, Goal::Track(h)) => {
                    in_camera.contains(&h) && !followed.contains(&h)
                }
                (crate::anticipation::Choice::Post, Goal::Track(_)) => false,
            };
            let u = if allowed {
                self.utility(goal, q, own)
            } else {
                f64::NEG_INFINITY
            };
            self.utilities.push(u);
        }
        let epsilon = self.epsilon(tick);
        let i = if epsilon > 0.0 && self.rng.chance(epsilon) {
            let allowed = self.utilities.iter().filter(|u| u.is_finite()).count();
            let pick = self.rng.below(allowed.max(1) as u64) as usize;
            self.utilities
                .iter()
                .enumerate()
                .filter(|(_, u)| u.is_finite())
                .nth(pick)
                .map_or(0, |(i, _)| i)
        } else {
            let current = self
                .goal
                .and_then(|g| self.candidates.iter().position(|c| c.0 == g));
            choose(
                &self.utilities,
                current,
                0.0,
                self.config.switch_margin,
                &mut self.rng,
            )
        };
        self.chosen = Some(i);
        self.candidates[i].0
    }

    fn finish(&mut self, tick: u64, goal: Goal, update: Option<PolicyUpdate>) -> Decision {
        self.goal = Some(goal);
        let keep = self.rng.geometric(1.0 - self.config.keep_goal_probability);
        let next = tick.saturating_add(keep);
        self.next_decision_tick = Some(next);
        Decision {
            tick,
            goal,
            next_decision_tick: next,
            update,
        }
    }

    fn recent(&self, latest_tick: u64, tick: u64) -> bool {
        latest_tick + self.config.track_recent > tick
    }

    fn goal_valid(&self, goal: Goal, tick: u64) -> bool {
        match goal {
            Goal::Monitor(t) => t.index() < self.scene.targets.len(),
            Goal::Track(h) => self
                .history
                .human_slot(h)
                .and_then(|s| self.history.latest_human(s))
                .is_some_and(|o| self.recent(o.tick, tick)),
        }
    }

    /// Every static target, then `Track(h)` for humans observed within
    /// `track_recent` ticks (id order), with their index in the belief goal list.
    fn collect_candidates(&mut self, tick: u64) {
        self.candidates.clear();
        let n = self.scene.targets.len();
        self.candidates.extend(
            self.scene
                .targets
                .iter()
                .map(|t| (Goal::Monitor(t.id), t.id.index())),
        );
        for &(human, slot) in self.history.humans() {
            let Some(o) = self.history.latest_human(slot) else {
                continue;
            };
            if !self.recent(o.tick, tick) {
                continue;
            }
            let goal = Goal::Track(human);
            let index = if matches!(
                self.config.policy,
                PolicyKind::Intent | PolicyKind::Anticipate
            ) {
                match self.beliefs.goal_index(goal) {
                    Some(i) => i,
                    None => continue, // seen after the last belief update
                }
            } else {
                n
            };
            self.candidates.push((goal, index));
        }
    }

    fn nearest_recent_human(&self, tick: u64) -> Option<HumanId> {
        let own = self.history.latest_robot(self.robot).map(|o| o.pos);
        let mut best: Option<(f32, HumanId)> = None;
        for &(human, slot) in self.history.humans() {
            let Some(o) = self.history.latest_human(slot) else {
                continue;
            };
            if !self.recent(o.tick, tick) {
                continue;
            }
            let d = own.map_or(0.0, |p| (o.pos - p).norm());
            if best.is_none_or(|(bd, _)| d < bd) {
                best = Some((d, human));
            }
        }
        best.map(|(_, h)| h)
    }

    /// What a goal is worth to decide by: `q` less the movement cost of the
    /// flight from `own` to it.
    fn utility(&self, goal: Goal, q: f32, own: Option<Pos>) -> f64 {
        let mut u = q as f64;
        if self.config.movement_cost > 0.0 {
            if let (Some(own), Some(at)) = (own, self.goal_position(goal)) {
                u -= self.config.movement_cost * (at - own).norm() as f64;
            }
        }
        u
    }

    /// The exploration probability at `tick`: decayed while learning, the
    /// evaluation's otherwise.
    fn epsilon(&self, tick: u64) -> f64 {
        if self.config.learn {
            self.config.decayed(self.config.epsilon, tick)
        } else {
            self.config.eval_epsilon
        }
    }

    fn goal_position(&self, goal: Goal) -> Option<Pos> {
        match goal {
            Goal::Monitor(t) => self.scene.targets.get(t.index()).map(|t| t.pos),
            Goal::Track(h) => self
                .history
                .human_slot(h)
                .and_then(|s| self.history.latest_human(s))
                .map(|o| o.pos),
        }
    }

    /// The agent's copy of the shared policy.
    pub fn policy(&self) -> &Policy {
        &self.policy
    }

    /// Replaces the policy (a restarted agent resumes from the team's
    /// snapshot); queued updates already included in it are dropped.
    pub fn set_policy(&mut self, policy: Policy) {
        self.policy = policy;
        if let Some(last) = self.policy.last_applied {
            self.queue.retain(|u| u.key() > last);
        }
    }

    /// The current goal (`None` before the first decision).
    pub fn goal(&self) -> Option<Goal> {
        self.goal
    }

    /// The tick of the next timed decision (`None` before the first decision).
    pub fn next_decision_tick(&self) -> Option<u64> {
        self.next_decision_tick
    }

    /// The last decision's candidate goals with their `Q(h, g)` (eq. 6; the
    /// movement cost, if any, not included). Empty for the baselines.
    pub fn values(&self) -> &[(Goal, f32)] {
        &self.values
    }

    /// The beliefs of every other agent's intent (eq. 11), as last updated.
    pub fn beliefs(&self) -> &Beliefs {
        &self.beliefs
    }

    /// The observation history `h`.
    pub fn history(&self) -> &History {
        &self.history
    }
}

/// The robots whose steps on the team's θ may coincide with `robot`'s
/// ([`crate::learning::step_size`]): itself and the teammates last seen
/// close enough to be paid for the same entries (their cameras overlap its
/// own), or itself alone when it learns alone. Asked only when a step is
/// taken.
fn learners(history: &History, scene: &Scene, config: &AgentConfig, robot: RobotId) -> usize {
    let own = history.latest_robot(robot).map(|o| o.pos);
    let (Some(own), true) = (own, config.shared_policy) else {
        return 1;
    };
    let reach = 2.0 * scene.camera_radius;
    let near = |r: RobotId| {
        history
            .latest_robot(r)
            .is_some_and(|o| (o.pos - own).norm() <= reach)
    };
    1 + history.robots().filter(|&r| r != robot && near(r)).count()
}
