//! Not in the paper: the intent-aware agent extended so that it can learn to
//! scout and intercept (`policy = anticipate`).
//!
//! The paper's team learns fixed posts on buildings: its utility (eq. 10)
//! sees only where the other agents are believed to head, and Algorithm 1
//! credits only the decision a reward fell on, so a post from which a robot
//! later follows a human to its door is never worth anything. Two changes,
//! the rest of the machinery kept (beliefs by DTW, one shared θ of eq. 6's
//! shape, ε-greedy choice, differential Sarsa):
//!
//! * **Features that anticipate** ([`features`]): a target's share of the
//!   gate-to-building routes its camera sees and the part of it no teammate
//!   is believed to watch, the humans believed to pass it on their way into a
//!   building after this robot can be there (the belief's time to arrival
//!   against the robot's flight time), and for tracking a human its believed
//!   destination (building or leaving), whether the camera has it and whether
//!   a teammate is on it.
//! * **Credit over decisions** ([`learning`]): n-step differential Sarsa
//!   over the goals a robot takes, each charged the average reward per tick
//!   for as long as it held it, so a post is credited with the tracking and
//!   the entry that followed it.
//!
//! The robot looks every tick (a human crosses a camera disc in 10–30
//! ticks) but decides only when something happened: a human it did not have
//! in view entered its camera, the world ended its goal, its camera lost the
//! human it tracks, or its keep time `K ~ Geometric(1 − keep_goal_probability)`
//! ran out. Each such decision, whether it keeps the goal or not, is one
//! point of the chain, with `R` every reward since the previous one; while
//! learning it is ε-greedy there, an exploratory goal drawn among those it may
//! take (it tracks only a human its own camera saw within `track_recent`
//! ticks).
//!
//! What it reaches is measured in agent/ALGORITHM.md ("Anticipation"): about
//! 70–78 % on the training scene, above the paper's team and below the
//! hand-made patrol.

pub mod features;
pub mod learning;

use features::{RouteMap, Situation};
use learning::Chain;

/// The anticipating agent's own state (the shared θ stays in [`crate::Policy`]).
#[derive(Debug, Clone)]
pub struct Anticipation {
    /// The scene's routes, found once.
    pub map: RouteMap,
    /// The sums of the last decision.
    pub situation: Situation,
    /// The goals not yet credited.
    pub chain: Chain,
    /// Rewards since the current goal was taken (`R` of its decision).
    pub reward: f64,
    /// The world ended the current goal (its human entered or left).
    pub ended: bool,
    /// At this tick the robot re-weighs its goal even if nothing happened.
    pub next_post_tick: u64,
    /// The humans its own camera saw at the last tick.
    pub camera: Vec<imarl_sim::HumanId>,
}

impl Anticipation {
    /// For `scene`, with an empty chain.
    pub fn new(scene: &imarl_sim::Scene) -> Anticipation {
        Anticipation {
            map: RouteMap::new(scene),
            situation: Situation::default(),
            chain: Chain::default(),
            reward: 0.0,
            ended: false,
            next_post_tick: 0,
            camera: Vec::new(),
        }
    }
}
