//! The RNN-POMDP baseline of section V-C 3: a model-free agent that values
//! goals directly from its observations, `Q(g, o) = f(o, g; W)` (eq. 13), with
//! the paper's LSTM(512)-FC(128)-FC(32) network ([`net`]), learned online
//! with Sarsa and chosen ε-greedily (authors: γ 0.9, ε 0.1, α 0.05, β 0.001,
//! inputs / 210, at most 4 humans, an episode per 15 building entries).
//!
//! * **Observation** `o_t` (one per tick of the history window, at most
//!   [`net::MAX_SEQ`], oldest first): own position, the 3 nearest other
//!   robots, the 4 nearest humans this robot knows of at that tick (own
//!   camera or a teammate's sighting), zeros when absent, every coordinate
//!   divided by `max(width, height)` of the scene. Built from the agent's
//!   [`History`], i.e. from exactly what the agent was given; never anyone's goal.
//! * **Goal** `g`: its position (a target's, or a tracked human's last seen)
//!   scaled likewise, and a one-hot of its `GoalType`. The candidates are the
//!   intent agent's: every static target and every recently seen human.
//! * **Learning**: one-step Sarsa over decisions (a semi-MDP: γ per decision),
//!   `δ = R + γ·Q(o', g') − Q(o, g)` with `R` the rewards between the two
//!   decisions, `W ← W + α·clip(δ, ±1)·∇Q − α·β·W`: α = 0.05 is the SGD step
//!   size; β = 0.001, the authors' second step size (their r̄'s in the
//!   differential setting, which discounted Sarsa does not have), is used as
//!   an L2 weight decay, the guard against the "numeric explosion of weights".
//! * **Episodes**: an episode ends when this robot has received 15 rewards
//!   since the last end (each reward is a building entry it observed or that
//!   nobody observed; it cannot count entries only a teammate saw). At an
//!   end the last transition is terminal (no bootstrap) and the LSTM restarts
//!   from an empty sequence (observations before the end are not fed).
//! * **Shared policy**: every robot's agent trains its OWN copy of W, all
//!   from identical seeded initial weights; W (≈ 1.1 M floats) is not
//!   exchanged between processes as θ is. Each robot's W is saved.

pub mod net;

use crate::checkpoint::{self, CheckpointLoadError, CheckpointSaveError};
use crate::history::History;
use imarl_sim::{GoalType, Pos, Rng, RobotId};
pub use net::{QNet, Weights, GOAL_LEN, OBS_LEN, RNN_LAYOUT_ID};
use serde::{Deserialize, Serialize};
use std::path::Path;

/// The payload kind of RNN checkpoints.
pub const RNN_KIND: &str = "rnn-weights";

/// An RNN checkpoint: W and how many Sarsa steps made it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RnnCheckpoint {
    /// W, `(name, shape, values)` per tensor in name order.
    pub weights: Weights,
    /// Sarsa steps taken.
    pub updates: u64,
}

/// Writes an `rnn-weights` checkpoint atomically.
pub fn save(path: &Path, value: &RnnCheckpoint) -> Result<(), CheckpointSaveError> {
    checkpoint::save(path, RNN_KIND, RNN_LAYOUT_ID, value)
}

/// Where W is saved when the team passes `iterations` reward iterations, for
/// a run that saves its final W to `save`: `rnn-0.bin` → `rnn-0-at-100.bin`.
pub fn checkpoint_path(save: &Path, iterations: u64) -> std::path::PathBuf {
    let stem = save.file_stem().unwrap_or_default().to_string_lossy();
    save.with_file_name(format!("{stem}-at-{iterations}.bin"))
}

/// Reads an `rnn-weights` checkpoint; refuses another kind, layout or a W
/// whose tensors do not fit the network.
pub fn load(path: &Path) -> Result<RnnCheckpoint, CheckpointLoadError> {
    let c: RnnCheckpoint = checkpoint::load(path, RNN_KIND, RNN_LAYOUT_ID)?;
    if QNet::from_weights(&c.weights).is_err() {
        return Err(CheckpointLoadError::Decode {
            path: path.to_owned(),
            source: bincode::error::DecodeError::Other("W does not fit the network"),
        });
    }
    Ok(c)
}

/// A goal's code: position / `scale` and a one-hot of its type.
pub fn goal_code(kind: GoalType, pos: Option<Pos>, scale: f32, out: &mut Vec<f32>) {
    let p = pos.unwrap_or(Pos::new(0.0, 0.0));
    out.extend_from_slice(&[p.x * scale, p.y * scale]);
    out.extend((0..4).map(|i| (i == kind.index()) as u8 as f32));
}

/// The observation sequence at `tick`: one `o_τ` per tick `τ` in
/// `[from_tick, tick]` inside the history at which this robot's own position
/// is known, the last [`net::MAX_SEQ`] of them; a single zero `o` if none.
pub fn observation_sequence(
    history: &History,
    me: RobotId,
    scale: f32,
    from_tick: u64,
    tick: u64,
    out: &mut Vec<f32>,
) {
    out.clear();
    let mut own = Vec::new();
    history.robot_track(me, &mut own);
    own.retain(|o| o.tick >= from_tick && o.tick <= tick);
    let skip = own.len().saturating_sub(net::MAX_SEQ);
    let own = &own[skip..];
    let mut others = Vec::new();
    for r in history.robots().filter(|&r| r != me) {
        let mut t = Vec::new();
        history.robot_track(r, &mut t);
        others.push(t);
    }
    let mut humans = Vec::new();
    for &(_, slot) in history.humans() {
        let mut t = Vec::new();
        history.human_track(slot, &mut t);
        humans.push(t);
    }
    let mut near: Vec<(f32, Pos)> = Vec::new();
    for o in own {
        out.extend_from_slice(&[o.pos.x * scale, o.pos.y * scale]);
        for (tracks, max) in [(&others, net::MAX_OTHER_ROBOTS), (&humans, net::MAX_HUMANS)] {
            near.clear();
            for t in tracks.iter() {
                if let Some(seen) = t.iter().find(|s| s.tick == o.tick) {
                    near.push(((seen.pos - o.pos).norm(), seen.pos));
                }
            }
            near.sort_by(|a, b| a.0.total_cmp(&b.0));
            for i in 0..max {
                match near.get(i) {
                    Some(&(_, p)) => out.extend_from_slice(&[p.x * scale, p.y * scale]),
                    None => out.extend_from_slice(&[0.0, 0.0]),
                }
            }
        }
    }
    if out.is_empty() {
        out.resize(OBS_LEN, 0.0);
    }
}

/// The previous decision, waiting for its Sarsa target.
#[derive(Debug, Clone)]
struct Pending {
    sequence: Vec<f32>,
    goal: Vec<f32>,
}

/// One robot's RNN-POMDP learner: W, the Sarsa chain and the episode count.
#[derive(Debug, Clone)]
pub struct RnnPolicy {
    net: QNet,
    updates: u64,
    pending: Option<Pending>,
    rewards: Vec<(u64, f32)>,
    episode_rewards: u32,
    episode_start: u64,
    terminal: bool,
    episodes: u64,
    last_delta: Option<f32>,
}

impl RnnPolicy {
    /// A learner starting from `checkpoint`.
    pub fn new(checkpoint: RnnCheckpoint) -> Result<RnnPolicy, net::NetError> {
        Ok(RnnPolicy {
            net: QNet::from_weights(&checkpoint.weights)?,
            updates: checkpoint.updates,
            pending: None,
            rewards: Vec::new(),
            episode_rewards: 0,
            episode_start: 0,
            terminal: false,
            episodes: 0,
            last_delta: None,
        })
    }

    /// A learner from the seeded initial W ([`net::initial_weights`]).
    pub fn seeded(seed: u64) -> RnnPolicy {
        RnnPolicy::new(RnnCheckpoint {
            weights: net::initial_weights(seed),
            updates: 0,
        })
        .expect("the initial weights fit the network")
    }

    /// Records a reward at `tick` (non-zero rewards count towards the episode).
    pub fn receive_reward(&mut self, tick: u64, reward: f32) {
        if reward != 0.0 && reward.is_finite() {
            self.rewards.push((tick, reward));
        }
    }

    /// Starts a decision at `tick`: collects the rewards since the last one,
    /// ends the episode after `episode_rewards` of them. Returns the summed
    /// reward and the first tick the observation sequence may use.
    pub fn begin_decision(&mut self, tick: u64, episode_rewards: u32) -> (f32, u64) {
        let mut reward = 0.0;
        let mut count = 0;
        self.rewards.retain(|&(t, r)| {
            if t <= tick {
                reward += r;
                count += 1;
                false
            } else {
                true
            }
        });
        self.episode_rewards += count;
        if self.episode_rewards >= episode_rewards.max(1) {
            self.episode_rewards = 0;
            self.episode_start = tick;
            self.terminal = true;
            self.episodes += 1;
        }
        (reward, self.episode_start)
    }

    /// `Q(g, o)` of every goal (`codes`: `G × GOAL_LEN`) for `sequence`.
    pub fn values(&self, sequence: &[f32], codes: &[f32]) -> Vec<f32> {
        self.net
            .q(sequence, codes)
            .and_then(|q| q.to_vec1::<f32>())
            .expect("observation and goal codes have the network's shapes")
    }

    /// Learns from the previous decision (when `learn`) given this one's
    /// `reward` and the value `q_next` of the goal chosen now, and keeps this
    /// decision (`sequence`, the chosen goal's `code`) for the next step.
    #[allow(clippy::too_many_arguments)]
    pub fn learn(
        &mut self,
        learn: bool,
        reward: f32,
        q_next: f32,
        sequence: Vec<f32>,
        code: Vec<f32>,
        gamma: f32,
        alpha: f32,
        beta: f32,
    ) {
        let terminal = std::mem::take(&mut self.terminal);
        if !learn {
            self.pending = None;
            return;
        }
        if let Some(p) = self.pending.take() {
            let target = reward + if terminal { 0.0 } else { gamma * q_next };
            let delta = self
                .net
                .sarsa_step(&p.sequence, &p.goal, target, alpha, beta)
                .expect("a pending decision has the network's shapes");
            self.updates += 1;
            self.last_delta = Some(delta);
        }
        self.pending = Some(Pending {
            sequence,
            goal: code,
        });
    }

    /// An ε-greedy index into `values` (the first best on ties).
    pub fn choose(values: &[f32], epsilon: f64, rng: &mut Rng) -> usize {
        if rng.chance(epsilon) {
            return rng.below(values.len() as u64) as usize;
        }
        let mut best = 0;
        for (i, v) in values.iter().enumerate() {
            if *v > values[best] {
                best = i;
            }
        }
        best
    }

    /// W and the step count, as saved.
    pub fn checkpoint(&self) -> RnnCheckpoint {
        RnnCheckpoint {
            weights: self.net.weights(),
            updates: self.updates,
        }
    }

    /// The network.
    pub fn net(&self) -> &QNet {
        &self.net
    }

    /// Sarsa steps taken.
    pub fn updates(&self) -> u64 {
        self.updates
    }

    /// Episodes ended.
    pub fn episodes(&self) -> u64 {
        self.episodes
    }

    /// δ of the last Sarsa step.
    pub fn last_delta(&self) -> Option<f32> {
        self.last_delta
    }

    /// Forgets the Sarsa chain and pending rewards (the simulator restarted:
    /// ticks may go back); W stays.
    pub fn reset(&mut self) {
        self.pending = None;
        self.rewards.clear();
        self.episode_start = 0;
        self.terminal = false;
    }
}

#[cfg(test)]
mod tests;
