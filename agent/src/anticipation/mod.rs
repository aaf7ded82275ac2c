//! Not in the paper: the intent-aware agent extended so that it can learn to
//! scout and intercept (`policy = anticipate`).
//!
//! The paper's team learns fixed posts on buildings: its utility (eq. 10)
//! sees only where the other agents are believed to head, and Algorithm 1
//! credits only the decision a reward fell on, so a post from which a robot
//! later follows a human to its door is never worth anything. Three changes,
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
//! * **Options** ([`Moment::due`]): where to hover and whether to leave the
//!   post for a human are separate decisions, and following a human until it
//!   enters or leaves, then flying back, is one option, so a post is valued
//!   with the trackings it leads to. A human a teammate already follows is no
//!   option; a teammate's post is read from its trajectory ([`posts`]).
//!
//! The robot looks every tick (a human crosses a camera disc in 10–30
//! ticks) but decides only when something happened. Each decision is one
//! point of the chain, with `R` every reward since the previous one; while
//! learning it is ε-greedy there, an exploratory goal drawn among those the
//! decision may choose.
//!
//! What it reaches is measured in agent/ALGORITHM.md ("Anticipation"): the
//! patrol's own 86–93 %, found by learning; about one training in three
//! locks into the gates instead, which its own capture rate shows, so
//! `imarl train` keeps the best of several.

pub mod features;
pub mod learning;
pub mod posts;

use features::{RouteMap, Situation};
use learning::Chain;

/// How often (in ticks) a robot following a human infers that human's intent
/// to see whether it is leaving ([`crate::AgentConfig::leaving_cutoff`]): a
/// human walks 4–6 m in 5 ticks (0.8–1.2 m a tick) and passes a camera disc in 10–30, and
/// an inference costs tens of microseconds.
pub const LEAVING_CHECK_EVERY: u64 = 5;

/// Whether a tracking ends because its human is believed to be leaving:
/// `leaving` is the belief's mass on the entrances, `cutoff` the agent's
/// [`crate::AgentConfig::leaving_cutoff`] (1 or more: never).
pub fn believed_leaving(leaving: f32, cutoff: f64) -> bool {
    cutoff < 1.0 && f64::from(leaving) > cutoff
}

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
    /// The post: the target it hovers over and returns to after a tracking.
    pub home: Option<imarl_sim::TargetId>,
    /// What the next choice chooses among.
    pub choice: Choice,
    /// Where each teammate was last seen holding still over a target.
    pub posts: posts::Posts,
}

/// What one decision of the anticipating agent chooses among: a post and the
/// option of following a human from it are two decisions, so a post is
/// valued with the trackings it leads to (an option in the sense of Sutton,
/// Precup & Singh, 1999: follow the human until it enters or leaves, then
/// fly back).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum Choice {
    /// Where to hover: any target.
    #[default]
    Post,
    /// Whether to leave the post: the post itself or a human the own camera has.
    Intercept,
}

/// What a tick asks of the anticipating agent.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Due {
    /// Nothing happened: the goal stays (a tracking runs on).
    Nothing,
    /// The tracking ended with nobody else in view: back to the post, no decision.
    Return,
    /// A decision among these goals.
    Decide(Choice),
}

/// What the agent's state at a tick asks for.
#[derive(Debug, Clone, Copy)]
pub struct Moment {
    /// It has a goal and a post.
    pub settled: bool,
    /// It is tracking a human.
    pub tracking: bool,
    /// The tracking is over: the world ended it or the camera lost the human.
    pub finished: bool,
    /// Its camera has a human it could track now.
    pub anyone_in_view: bool,
    /// A human it did not have in view entered its camera.
    pub appeared: bool,
    /// Its keep time ran out.
    pub keep_over: bool,
}

impl Moment {
    /// The rule: a post first; a tracking runs until it is over, then the
    /// robot either takes up someone else in view or flies back; at the post
    /// a new face asks whether to intercept, and the keep time whether to
    /// move.
    pub fn due(self) -> Due {
        match self {
            Moment { settled: false, .. } => Due::Decide(Choice::Post),
            Moment {
                tracking: true,
                finished: false,
                ..
            } => Due::Nothing,
            Moment {
                tracking: true,
                anyone_in_view,
                ..
            } => {
                if anyone_in_view {
                    Due::Decide(Choice::Intercept)
                } else {
                    Due::Return
                }
            }
            Moment { appeared: true, .. } => Due::Decide(Choice::Intercept),
            Moment {
                keep_over: true, ..
            } => Due::Decide(Choice::Post),
            _ => Due::Nothing,
        }
    }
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
            home: None,
            choice: Choice::Post,
            posts: posts::Posts::default(),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const AT_POST: Moment = Moment {
        settled: true,
        tracking: false,
        finished: false,
        anyone_in_view: false,
        appeared: false,
        keep_over: false,
    };

    #[test]
    fn a_post_first_then_interceptions_then_the_keep_time() {
        let fresh = Moment {
            settled: false,
            ..AT_POST
        };
        assert_eq!(fresh.due(), Due::Decide(Choice::Post));
        assert_eq!(AT_POST.due(), Due::Nothing);
        let face = Moment {
            appeared: true,
            anyone_in_view: true,
            keep_over: true,
            ..AT_POST
        };
        assert_eq!(
            face.due(),
            Due::Decide(Choice::Intercept),
            "a face before the timer"
        );
        let timer = Moment {
            keep_over: true,
            ..AT_POST
        };
        assert_eq!(timer.due(), Due::Decide(Choice::Post));
    }

    #[test]
    fn a_tracking_ends_early_only_when_the_human_is_believed_to_leave() {
        assert!(believed_leaving(0.8, 0.7));
        assert!(!believed_leaving(0.7, 0.7), "strictly above the cutoff");
        assert!(!believed_leaving(0.2, 0.7));
        assert!(!believed_leaving(1.0, 1.0), "1 is off");
        assert!(!believed_leaving(1.0 + 1e-6, 1.0), "1 is off, rounding too");
    }

    #[test]
    fn a_tracking_runs_to_its_end_then_the_robot_flies_back_or_takes_up_another() {
        let tracking = Moment {
            tracking: true,
            appeared: true,
            anyone_in_view: true,
            keep_over: true,
            ..AT_POST
        };
        assert_eq!(
            tracking.due(),
            Due::Nothing,
            "nothing interrupts a tracking"
        );
        let over = Moment {
            finished: true,
            anyone_in_view: false,
            ..tracking
        };
        assert_eq!(over.due(), Due::Return);
        let another = Moment {
            finished: true,
            ..tracking
        };
        assert_eq!(another.due(), Due::Decide(Choice::Intercept));
    }
}
