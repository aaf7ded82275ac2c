//! The paper's numbers: Table I of Qi & Zhu (ICRA 2018), "Surveillance capture
//! rate", in percent. Columns: the training scene after 100, 200, 300, 500 and
//! 1000 training iterations, then the testing scene with the 1000-iteration model.

use imarl_agent::PolicyKind;

/// Training iterations of Table I's training-scene columns.
pub const ITERATIONS: [u64; 5] = [100, 200, 300, 500, 1000];

/// The number of Table I columns: five training-scene columns and the testing scene.
pub const COLUMNS: usize = ITERATIONS.len() + 1;

/// The methods of Table I, in its row order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum Method {
    /// A random goal kept for a random time (section V-C 1).
    Random,
    /// Track a human whenever one is observed, else random (section V-C 2).
    Greedy,
    /// The RNN-POMDP baseline (section V-C 3, eq. 13).
    RnnPomdp,
    /// The intent-aware agent.
    Ours,
    /// Not in the paper: robots on road-graph posts track whoever passes
    /// (`imarl_agent::patrol`), so the table says where the paper's method
    /// stands against a hand-made rule.
    Patrol,
    /// Not in the paper: the intent-aware agent extended with anticipating
    /// features and n-step credit over decisions (`imarl_agent::anticipation`).
    Anticipate,
}

impl Method {
    /// Every method in Table I's row order.
    pub const ALL: [Method; 6] = [
        Method::Random,
        Method::Greedy,
        Method::RnnPomdp,
        Method::Ours,
        Method::Patrol,
        Method::Anticipate,
    ];

    /// The row label, as in the paper.
    pub fn label(self) -> &'static str {
        match self {
            Method::Random => "random",
            Method::Greedy => "greedy",
            Method::RnnPomdp => "RNN-POMDP",
            Method::Ours => "ours",
            Method::Patrol => "patrol",
            Method::Anticipate => "ours + anticipation",
        }
    }

    /// The `--policy` of `imarl train`/`eval` that runs it.
    pub fn policy(self) -> PolicyKind {
        match self {
            Method::Random => PolicyKind::Random,
            Method::Greedy => PolicyKind::Greedy,
            Method::RnnPomdp => PolicyKind::Rnn,
            Method::Ours => PolicyKind::Intent,
            Method::Patrol => PolicyKind::Patrol,
            Method::Anticipate => PolicyKind::Anticipate,
        }
    }

    /// Whether the method learns (its training-scene columns differ).
    pub fn learns(self) -> bool {
        matches!(self, Method::RnnPomdp | Method::Ours | Method::Anticipate)
    }

    /// The paper's capture rates (%) of this row, Table I (`None`: not a
    /// row of the paper).
    pub fn paper(self) -> Option<[f64; COLUMNS]> {
        match self {
            Method::Random => Some([29.7, 29.7, 29.7, 29.7, 29.7, 34.4]),
            Method::Greedy => Some([31.4, 31.4, 31.4, 31.4, 31.4, 35.2]),
            Method::RnnPomdp => Some([17.3, 22.9, 20.8, 21.0, 23.6, 14.3]),
            Method::Ours => Some([13.8, 19.1, 60.3, 62.4, 59.3, 77.3]),
            Method::Patrol | Method::Anticipate => None,
        }
    }
}
