//! Every parameter of an agent ([`AgentConfig`]), with the paper-faithful
//! defaults and the authors' training / evaluation values (REFERENCE §1).
//!
//! Config files use kebab-case keys (`keep-goal-probability = 0.9`), refuse
//! unknown ones, and fill missing ones from [`AgentConfig::default`]:
//!
//! ```
//! use imarl_agent::{AgentConfig, PolicyKind};
//! let config = AgentConfig::evaluation(PolicyKind::Intent);
//! assert!(!config.learn && config.keep_goal_probability == 0.9);
//! ```

use serde::{Deserialize, Serialize};

/// Which decision rule drives the robot.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum PolicyKind {
    /// The paper's intent-aware agent (eq. 4–12, Algorithm 1).
    Intent,
    /// A random goal, kept for a random time (section V-C 1).
    Random,
    /// Track a human whenever one is observed, else a random goal (section V-C 2).
    Greedy,
    /// The RNN-POMDP baseline, `Q(g, o) = f(o, g; W)` (section V-C 3, eq. 13; [`crate::rnn`]).
    Rnn,
    /// Not in the paper: hover over a post chosen from the road graph, track a
    /// human that passes inside the camera, return ([`crate::patrol`]).
    Patrol,
    /// Not in the paper: the intent-aware agent with features that anticipate
    /// (route coverage, interception) and n-step credit over decisions
    /// ([`crate::anticipation`]).
    Anticipate,
}

impl PolicyKind {
    /// The `--policy` value (also `summary.json`'s `policy`).
    pub fn name(self) -> &'static str {
        match self {
            PolicyKind::Intent => "intent",
            PolicyKind::Random => "random",
            PolicyKind::Greedy => "greedy",
            PolicyKind::Rnn => "rnn",
            PolicyKind::Patrol => "patrol",
            PolicyKind::Anticipate => "anticipate",
        }
    }
}

impl std::fmt::Display for PolicyKind {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

/// The RNN-POMDP baseline's parameters (the authors' values, REFERENCE §1).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct RnnConfig {
    /// SGD step size of W. Default 0.05.
    pub alpha: f64,
    /// L2 weight decay per step, `W ← W − α·β·W` (the authors' β). Default 0.001.
    pub beta: f64,
    /// Sarsa discount per decision. Default 0.9.
    pub gamma: f64,
    /// ε of the ε-greedy choice while learning. Default 0.1.
    pub epsilon: f64,
    /// An episode ends after this many rewards of this robot. Default 15.
    pub episode_rewards: u32,
    /// Seed of the initial W (the same for every robot). Default 1.
    pub init_seed: u64,
    /// Start from this `rnn-weights` checkpoint instead of the seeded W.
    pub weights: Option<std::path::PathBuf>,
    /// Where the shell saves this robot's W at the end of the run.
    pub save: Option<std::path::PathBuf>,
    /// Reward iterations of the team at which W is also saved, next to `save`
    /// ([`crate::rnn::checkpoint_path`]); one long run gives Table I's columns.
    pub checkpoints: Vec<u64>,
}

impl Default for RnnConfig {
    fn default() -> Self {
        RnnConfig {
            alpha: 0.05,
            beta: 0.001,
            gamma: 0.9,
            epsilon: 0.1,
            episode_rewards: 15,
            init_seed: 1,
            weights: None,
            save: None,
            checkpoints: Vec::new(),
        }
    }
}

/// The prior `p(g)` of the intent inference (eq. 11).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Prior {
    /// `p(g)` uniform over the candidate goals (the default).
    Uniform,
    /// For other robots' goals, a softmax of this agent's own value of each goal,
    /// `p(g) ∝ exp(θ[self][type g][type g])` (eq. 5's "agent's value"), i.e. "a
    /// prior given by the agent's own q-value estimation of the goal" (eq. 11).
    /// Humans' goals keep the uniform prior.
    OwnValue,
}

/// Every parameter of an agent.
///
/// `Default` is the paper-faithful intent-aware TRAINING configuration;
/// [`AgentConfig::training`] and [`AgentConfig::evaluation`] give the authors'
/// values for each [`PolicyKind`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case", deny_unknown_fields, default)]
pub struct AgentConfig {
    /// Decision rule. Default `intent`.
    pub policy: PolicyKind,
    /// `q`, the probability of keeping the goal on a tick without reward
    /// (Algorithm 1 line 7, the goal update frequency `f = 1/(1 − q)`): after each
    /// decision the agent draws its keep time `K ~ Geometric(1 − q)` once.
    /// Default 0.98 (the authors re-decided with probability 1/50 per step in
    /// training; 0.9 at test; 0.998 for the random and greedy baselines).
    pub keep_goal_probability: f64,
    /// Whether θ and r̄ are learned (eq. 7–9). Default `true`.
    pub learn: bool,
    /// α, the step size of θ (eq. 8) at tick 0. Default 0.05. On generated
    /// towns 0.03 avoids a trap 0.05 falls into (the first, mostly negative
    /// rewards can leave entrances or tracking worth more than buildings for
    /// good: 2 of 80 development runs), but on the shipped training scene it
    /// breaks two of the paper's claims, so it is a config file's choice
    /// (README, "Learning").
    pub alpha: f64,
    /// β, the step size of the average reward r̄ (eq. 9) at tick 0. Default 0.05.
    pub beta: f64,
    /// ε of the ε-greedy choice (Algorithm 1 line 11) at tick 0, while learning.
    /// Default 0.2.
    pub epsilon: f64,
    /// α, β and ε are each multiplied by `decay` every `decay_every` ticks:
    /// `α_t = α · decay^⌊t / decay_every⌋`. Default 0.97 (the authors used
    /// 0.95, which on our scenes froze learning before 300 iterations on some
    /// seeds; agent/ALGORITHM.md, "Learning").
    pub decay: f64,
    /// See `decay`. Default 1000 ticks.
    pub decay_every: u64,
    /// `n` of n-step differential Sarsa (Sutton & Barto §10.5); 1 is exactly
    /// Algorithm 1. Default 1: the authors' code used 5, which on our scenes
    /// learned less reliably across seeds (agent/ALGORITHM.md, "Learning").
    pub n_step: usize,
    /// Length of the observation history `h` in ticks: the window
    /// `(t − window, t]` kept for each observed agent (section III). Default 16.
    pub window: u64,
    /// Sakoe–Chiba band radius of the DTW distance `d(Γ_o, Γ_p)` (eq. 12).
    /// Default 3.
    pub dtw_band: usize,
    /// β of the Gibbs likelihood `exp(−β · d)` (eq. 12), per metre of mean DTW
    /// distance. Default 0.5 /m (tuned, see [`crate::inference`]).
    pub inverse_temperature: f64,
    /// The prior `p(g)` of eq. 11. Default `uniform`.
    pub prior: Prior,
    /// Goals whose utility is within this of the best are ties (eq. 4's argmax):
    /// the current goal is kept if it is among them, else one is drawn
    /// uniformly. Default 1e-4.
    pub switch_margin: f64,
    /// Algorithm 1's keep-goal probability once more for a robot whose goal
    /// is a building: a decision that would change it (to another target or
    /// to tracking a human) keeps the building with this probability. θ
    /// values a building by the beliefs about who heads to it, so at most
    /// decisions some other goal is a little better; a team that follows
    /// every such change, trips after humans included, rarely stays put for
    /// an equilibrium, and while learning its robots crowd one building or
    /// the gates. Unlike a longer keep time, rewards still force decisions,
    /// so a robot on a shared building still leaves it, about `1/(1 − p)`
    /// decisions later. Default 0.0 (off); 0.9 in `agent/configs/town.toml`
    /// (agent/ALGORITHM.md, "Learning").
    pub building_keep_probability: f64,
    /// The termination of an anticipating robot's tracking (`policy =
    /// anticipate` only): while it follows a human, every
    /// [`crate::anticipation::LEAVING_CHECK_EVERY`] ticks it infers that
    /// human's intent, and once the belief that the human is leaving the town
    /// (its mass on the entrances) exceeds this, it stops following and flies
    /// back to its post. A leaver is never worth a reward, and a robot away
    /// from its post misses whoever passes it meanwhile.
    /// [`ANTICIPATE_LEAVING_CUTOFF`] for `anticipate`; 1.0 (off: a tracking
    /// runs until the human enters or leaves, and no belief is inferred for
    /// it) for every other policy; agent/ALGORITHM.md, "Ending a tracking on
    /// a believed leaver".
    pub leaving_cutoff: f64,
    /// Movement cost per metre of distance to the goal, subtracted from Q in
    /// the choice only (never in learning). Default 0.0 = off in training
    /// (paper-faithful); [`EVAL_MOVEMENT_COST`] in [`AgentConfig::evaluation`].
    /// The authors used 1/100 in training and 1/10000 at test.
    pub movement_cost: f64,
    /// A human is a candidate goal `Track(h)` when observed (by this robot or a
    /// teammate) within the last `track_recent` ticks. Default 2.
    pub track_recent: u64,
    /// Whether every robot learns one team θ (section V-C, after Tan, ref. 42 of the paper): when
    /// `false` the agent ignores other robots' updates and learns alone.
    /// Default `true`.
    pub shared_policy: bool,
    /// ε when `learn` is `false` (evaluation). Default 0.0.
    pub eval_epsilon: f64,
    /// The RNN-POMDP baseline's parameters (`policy = "rnn"` only).
    pub rnn: RnnConfig,
    /// The patrol posts by target name, robot i taking `posts[i % len]`
    /// (`policy = "patrol"` only). Empty: the CLI fills in
    /// [`crate::patrol::posts`] for the scene and the team size.
    pub posts: Vec<String>,
}

impl Default for AgentConfig {
    fn default() -> Self {
        AgentConfig {
            policy: PolicyKind::Intent,
            keep_goal_probability: 0.98,
            learn: true,
            alpha: 0.05,
            beta: 0.05,
            epsilon: 0.2,
            decay: 0.97,
            decay_every: 1000,
            n_step: 1,
            window: 16,
            dtw_band: 3,
            inverse_temperature: 0.5,
            prior: Prior::Uniform,
            switch_margin: 1e-4,
            building_keep_probability: 0.0,
            leaving_cutoff: 1.0,
            movement_cost: 0.0,
            track_recent: 2,
            shared_policy: true,
            eval_epsilon: 0.0,
            rnn: RnnConfig::default(),
            posts: Vec::new(),
        }
    }
}

/// The movement cost per metre of an evaluating intent-aware agent. Learned
/// θ values a building a human heads to above another, so without a cost a
/// robot hops between buildings after every human it sees, and each hop
/// leaves its building unwatched while it flies. A cost of 1/1000 per metre
/// (a 60 m hop costs 0.06, a third of the penalty θ puts on sharing a
/// building) keeps a robot where it is unless another building is clearly
/// better. Chosen on training seeds 1–5 (agent/ALGORITHM.md, "Learning"); the authors
/// used 1/10 000 at test and 1/100 in training.
pub const EVAL_MOVEMENT_COST: f64 = 0.001;

/// The anticipating agent's [`AgentConfig::leaving_cutoff`], in training and
/// evaluation alike. Chosen on seeds 1–10 of the shipped scenes among 0.5–0.9:
/// below 0.7 the testing scene falls off a cliff (a human bound for a building
/// there looks like a leaver for a while), above it fewer leavers are dropped.
/// Held out on seeds 21–25 it put the team above patrol on every seed of both
/// scenes (agent/ALGORITHM.md, "Ending a tracking on a believed leaver").
pub const ANTICIPATE_LEAVING_CUTOFF: f64 = 0.7;

impl AgentConfig {
    /// The authors' training values for `kind`: intent and rnn keep their goal
    /// with probability 0.98 and learn; random and greedy keep it with 0.998
    /// and never learn.
    pub fn training(kind: PolicyKind) -> AgentConfig {
        match kind {
            PolicyKind::Intent => AgentConfig::default(),
            PolicyKind::Rnn => AgentConfig {
                policy: kind,
                ..AgentConfig::default()
            },
            PolicyKind::Anticipate => AgentConfig::anticipate_training(),
            PolicyKind::Random | PolicyKind::Greedy | PolicyKind::Patrol => {
                AgentConfig::baseline(kind)
            }
        }
    }

    /// The evaluation values for `kind`: intent and rnn keep their goal with
    /// probability 0.9 and do not learn (ε = `eval_epsilon` = 0), as the
    /// authors'; intent also weighs a movement cost of 1/1000 per metre in its
    /// choice ([`EVAL_MOVEMENT_COST`]); random, greedy and patrol as in
    /// training (patrol has no keep-goal timer: it looks every tick).
    ///
    /// 0.98 at evaluation too settles more teams on generated towns (79 of
    /// 80 against 66 with α = 0.03) but catches less (0.925 × fixed posts
    /// against 0.940), and a robot that re-decides that rarely may hold a building while a
    /// better one is in view, so settled teams stop being Nash equilibria of
    /// the utility they decide with (README, "Learning").
    pub fn evaluation(kind: PolicyKind) -> AgentConfig {
        match kind {
            PolicyKind::Intent => AgentConfig {
                keep_goal_probability: 0.9,
                learn: false,
                movement_cost: EVAL_MOVEMENT_COST,
                ..AgentConfig::default()
            },
            PolicyKind::Rnn => AgentConfig {
                policy: kind,
                keep_goal_probability: 0.9,
                learn: false,
                ..AgentConfig::default()
            },
            PolicyKind::Anticipate => AgentConfig {
                learn: false,
                ..AgentConfig::anticipate_training()
            },
            PolicyKind::Random | PolicyKind::Greedy | PolicyKind::Patrol => {
                AgentConfig::baseline(kind)
            }
        }
    }

    /// The anticipating agent's training values ([`crate::anticipation`]):
    /// the paper's ε = 0.2, taken at its decisions (a human entering the
    /// camera, a goal ended, a keep time run out), a chain of 8 decisions
    /// (a post's credit has to reach past the hovering that precedes a
    /// tracking and the tracking itself) and α = 0.01 (a step per decision,
    /// about ten times as many as the paper's agent takes). Chosen on
    /// training seeds 1–2, evaluation world seeds 1001–1002: n = 1, 3, 8,
    /// 16, 32 and α = 0.05, 0.01, 0.003. A tracking ends early on a believed
    /// leaver ([`ANTICIPATE_LEAVING_CUTOFF`]).
    fn anticipate_training() -> AgentConfig {
        AgentConfig {
            policy: PolicyKind::Anticipate,
            epsilon: 0.2,
            alpha: 0.01,
            n_step: 8,
            leaving_cutoff: ANTICIPATE_LEAVING_CUTOFF,
            ..AgentConfig::default()
        }
    }

    fn baseline(kind: PolicyKind) -> AgentConfig {
        AgentConfig {
            policy: kind,
            keep_goal_probability: 0.998,
            learn: false,
            ..AgentConfig::default()
        }
    }

    /// Checks ranges; the error names the offending key.
    pub fn validate(&self) -> Result<(), ConfigValidateError> {
        let unit = |key: &'static str, value: f64| {
            if (0.0..=1.0).contains(&value) {
                Ok(())
            } else {
                Err(ConfigValidateError::NotAProbability { key, value })
            }
        };
        unit("keep-goal-probability", self.keep_goal_probability)?;
        unit("epsilon", self.epsilon)?;
        unit("eval-epsilon", self.eval_epsilon)?;
        unit("decay", self.decay)?;
        unit("building-keep-probability", self.building_keep_probability)?;
        unit("leaving-cutoff", self.leaving_cutoff)?;
        unit("rnn.gamma", self.rnn.gamma)?;
        unit("rnn.epsilon", self.rnn.epsilon)?;
        for (key, v) in [
            ("alpha", self.alpha),
            ("beta", self.beta),
            ("inverse-temperature", self.inverse_temperature),
            ("switch-margin", self.switch_margin),
            ("movement-cost", self.movement_cost),
            ("rnn.alpha", self.rnn.alpha),
            ("rnn.beta", self.rnn.beta),
        ] {
            if !(v.is_finite() && v >= 0.0) {
                return Err(ConfigValidateError::Negative { key, value: v });
            }
        }
        if !self.rnn.checkpoints.windows(2).all(|w| w[0] < w[1]) {
            return Err(ConfigValidateError::CheckpointsNotIncreasing(
                self.rnn.checkpoints.clone(),
            ));
        }
        for (key, count) in [
            ("decay-every", self.decay_every),
            ("n-step", self.n_step as u64),
        ] {
            if count == 0 {
                return Err(ConfigValidateError::Zero(key));
            }
        }
        if !(1..=1024).contains(&self.window) {
            return Err(ConfigValidateError::Window(self.window));
        }
        if self.track_recent == 0 {
            return Err(ConfigValidateError::Zero("track-recent"));
        }
        Ok(())
    }

    /// A step size or ε at `tick`: `value · decay^⌊tick / decay_every⌋`.
    pub fn decayed(&self, value: f64, tick: u64) -> f64 {
        let steps = (tick / self.decay_every).min(i32::MAX as u64) as i32;
        value * self.decay.powi(steps)
    }
}

/// Why [`AgentConfig::validate`] refused a config; each names the key, as
/// the config file spells it.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
pub enum ConfigValidateError {
    /// A probability (or a decay factor) outside `[0, 1]`.
    #[error("{key} must be in [0, 1], got {value}")]
    NotAProbability {
        /// The key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// A step size, temperature or cost that is negative or not finite.
    #[error("{key} must be finite and >= 0, got {value}")]
    Negative {
        /// The key.
        key: &'static str,
        /// Its value.
        value: f64,
    },
    /// `rnn.checkpoints` not strictly increasing.
    #[error("rnn.checkpoints must be increasing, got {0:?}")]
    CheckpointsNotIncreasing(Vec<u64>),
    /// A count that must be at least one is zero.
    #[error("{0} must be >= 1")]
    Zero(&'static str),
    /// A belief window beyond what the history keeps.
    #[error("window must be in 1..=1024, got {0}")]
    Window(u64),
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn defaults_are_the_paper_training_config() {
        let c = AgentConfig::default();
        assert_eq!(c, AgentConfig::training(PolicyKind::Intent));
        assert_eq!(c.keep_goal_probability, 0.98);
        assert_eq!((c.alpha, c.beta, c.epsilon), (0.05, 0.05, 0.2));
        assert_eq!((c.n_step, c.window, c.dtw_band), (1, 16, 3));
        assert_eq!(c.inverse_temperature, 0.5);
        assert!(c.learn && c.shared_policy);
        assert_eq!(c.movement_cost, 0.0);
        c.validate().unwrap();
    }

    #[test]
    fn evaluation_and_baselines_use_the_authors_keep_probabilities() {
        let e = AgentConfig::evaluation(PolicyKind::Intent);
        assert_eq!(e.keep_goal_probability, 0.9);
        assert!(!e.learn);
        assert_eq!(e.movement_cost, EVAL_MOVEMENT_COST);
        assert_eq!(AgentConfig::evaluation(PolicyKind::Rnn).movement_cost, 0.0);
        for kind in [PolicyKind::Random, PolicyKind::Greedy] {
            for c in [AgentConfig::training(kind), AgentConfig::evaluation(kind)] {
                assert_eq!(c.keep_goal_probability, 0.998);
                assert_eq!(c.policy, kind);
                assert!(!c.learn);
            }
        }
    }

    #[test]
    fn only_the_anticipating_team_ends_a_tracking_on_a_believed_leaver() {
        for kind in [
            PolicyKind::Intent,
            PolicyKind::Rnn,
            PolicyKind::Random,
            PolicyKind::Greedy,
            PolicyKind::Patrol,
            PolicyKind::Anticipate,
        ] {
            let cutoff = match kind {
                PolicyKind::Anticipate => ANTICIPATE_LEAVING_CUTOFF,
                _ => 1.0,
            };
            for c in [AgentConfig::training(kind), AgentConfig::evaluation(kind)] {
                assert_eq!(c.leaving_cutoff, cutoff, "{kind:?}");
            }
        }
    }

    #[test]
    fn decay_is_stepwise_per_decay_every_ticks() {
        let c = AgentConfig::default();
        assert_eq!(c.decayed(0.05, 999), 0.05);
        assert!((c.decayed(0.05, 1000) - 0.0485).abs() < 1e-12);
        assert!((c.decayed(0.05, 2500) - 0.05 * 0.97 * 0.97).abs() < 1e-12);
    }

    #[test]
    fn config_files_are_kebab_case_with_defaults_and_refuse_unknown_keys() {
        let c: AgentConfig = toml::from_str(
            "policy = \"greedy\"\nkeep-goal-probability = 0.5\nprior = \"own-value\"",
        )
        .unwrap();
        assert_eq!(c.policy, PolicyKind::Greedy);
        assert_eq!(c.keep_goal_probability, 0.5);
        assert_eq!(c.prior, Prior::OwnValue);
        assert_eq!(c.n_step, 1);
        let err = toml::from_str::<AgentConfig>("keep_goal_probability = 0.5").unwrap_err();
        assert!(err.to_string().contains("keep_goal_probability"), "{err}");
    }

    #[test]
    fn the_shipped_config_files_parse_and_validate() {
        let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("configs");
        let mut seen = 0;
        for entry in std::fs::read_dir(&dir).unwrap() {
            let path = entry.unwrap().path();
            let text = std::fs::read_to_string(&path).unwrap();
            let c: AgentConfig =
                toml::from_str(&text).unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            c.validate()
                .unwrap_or_else(|e| panic!("{}: {e}", path.display()));
            seen += 1;
        }
        assert!(seen >= 1, "town.toml");
    }

    #[test]
    fn validate_names_the_bad_key() {
        let c = AgentConfig {
            keep_goal_probability: 1.5,
            ..AgentConfig::default()
        };
        let e = c.validate().unwrap_err();
        assert!(matches!(
            e,
            ConfigValidateError::NotAProbability {
                key: "keep-goal-probability",
                ..
            }
        ));
        assert_eq!(
            e.to_string(),
            "keep-goal-probability must be in [0, 1], got 1.5"
        );
    }
}
