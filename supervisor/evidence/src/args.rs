//! The command-line arguments of `imarl table1` and `imarl figures`.

use clap::Args;
use imarl_core::spec::EngineKind;
use std::path::PathBuf;

/// `imarl table1`.
#[derive(Debug, Args)]
pub struct Table1Args {
    /// The output directory: table1.md, table1.json, runs/, figures/.
    #[arg(long, default_value = "runs/table1")]
    pub out: PathBuf,
    /// Train with seeds 1..=N [default: 5, or 2 with --quick].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub seeds: Option<u64>,
    /// Building entries per evaluation [default: 300, or 100 with --quick].
    #[arg(long, value_parser = clap::value_parser!(u64).range(1..))]
    pub entries: Option<u64>,
    /// Fewer seeds and entries: a quick look, not the evidence.
    #[arg(long)]
    pub quick: bool,
    /// Processes (the runtime) or inproc (the same libraries in one process).
    #[arg(long, value_enum, default_value_t = EngineKind::Processes)]
    pub engine: EngineKind,
    /// Do not draw the figures at the end.
    #[arg(long)]
    pub no_figures: bool,
    /// The rows to run, by policy name [default: all: random, greedy, rnn, intent, patrol, anticipate].
    #[arg(long, value_delimiter = ',', value_parser = ["random", "greedy", "rnn", "intent", "patrol", "anticipate"])]
    pub methods: Vec<String>,
    /// Run the RNN-POMDP row on the first N seeds only (it takes about 25
    /// minutes per seed on 2 cores) [default: every seed, none with --quick].
    #[arg(long, value_parser = clap::value_parser!(u64).range(0..=1000))]
    pub rnn_seeds: Option<u64>,
    /// Reuse every child run whose directory already holds a summary.json
    /// (resume an interrupted table, or add a row to one).
    #[arg(long)]
    pub reuse: bool,
}

/// `imarl figures`.
#[derive(Debug, Args)]
pub struct FiguresArgs {
    /// An `imarl table1` output directory: the inputs default to its files
    /// (seed 1's 1000-iteration θ and its evaluation, table1.json) and the
    /// figures go to DIR/figures.
    #[arg(long, default_value = "runs/table1")]
    pub out: PathBuf,
    /// The θ checkpoint of Fig. 7.
    #[arg(long)]
    pub theta: Option<PathBuf>,
    /// The evaluation run directory of Fig. 8 and the map.
    #[arg(long)]
    pub run: Option<PathBuf>,
    /// The table1.json of the learning curve.
    #[arg(long)]
    pub table: Option<PathBuf>,
    /// Ticks of the run's start shown in the zoomed timeline and on the map.
    #[arg(long, default_value_t = 1500, value_parser = clap::value_parser!(u64).range(1..))]
    pub ticks: u64,
}
