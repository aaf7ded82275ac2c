//! `table1.json`: Table I reproduced, with every per-seed number, the means and
//! spreads, and the paper's numbers next to them.

use super::experiment::{RunRecord, Settings};
use super::paper::{Method, COLUMNS, ITERATIONS};
use super::stats::Spread;
use anyhow::Result;
use imarl_core::spec::write_json;
use imarl_core::spec::EngineKind;
use serde::{Deserialize, Serialize};
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A column of Table I.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Column {
    /// The header (`100` … `1000`, `testing`).
    pub label: String,
    /// The scene evaluated on.
    pub scene: String,
    /// Training iterations of the evaluated θ.
    pub iterations: u64,
}

/// One cell: a method's capture rate (%) in one column.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Cell {
    /// The capture rate of each seed, in [`Table1::seeds`] order, percent.
    pub per_seed_percent: Vec<f64>,
    /// Mean, sample standard deviation and range over the seeds, percent.
    pub spread_percent: Option<Spread>,
    /// Table I's number, percent (`None`: a row the paper does not have).
    pub paper_percent: Option<f64>,
}

/// One row of Table I.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Row {
    /// The method (the paper's row label).
    pub method: String,
    /// `measured`, or `not run` (left out with `--methods`).
    pub status: String,
    /// One cell per column.
    pub cells: Vec<Cell>,
}

/// What made the numbers.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Versions {
    /// The imarl crate version.
    pub imarl: String,
    /// The wire schema version of the runtime.
    pub schema: u32,
    /// The θ layout id of the checkpoints.
    pub theta_layout: u32,
    /// Each scene's content fingerprint, hex.
    pub scenes: BTreeMap<String, String>,
}

impl Versions {
    /// The versions of this build.
    pub fn current() -> Result<Versions> {
        let mut scenes = BTreeMap::new();
        for name in ["training", "testing"] {
            let scene = imarl_sim::Scene::builtin(name)?;
            scenes.insert(name.to_string(), format!("{:016x}", scene.fingerprint()));
        }
        Ok(Versions {
            imarl: env!("CARGO_PKG_VERSION").into(),
            schema: imarl_schemas::SCHEMA_VERSION,
            theta_layout: imarl_agent::THETA_LAYOUT_ID,
            scenes,
        })
    }
}

/// Table I as measured (`table1.json`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Table1 {
    /// The columns, in the paper's order.
    pub columns: Vec<Column>,
    /// The rows, in the paper's order.
    pub rows: Vec<Row>,
    /// Training seeds.
    pub seeds: Vec<u64>,
    /// The evaluation world seed of each training seed.
    pub eval_seeds: Vec<u64>,
    /// Building entries per evaluation (the n_e of the capture rate).
    pub entries: u64,
    /// Robots per team.
    pub agents: usize,
    /// `processes` or `inproc`.
    pub engine: EngineKind,
    /// Whether this is the reduced `--quick` setting.
    pub quick: bool,
    /// The RNN-POMDP row's seeds: the first this many of `seeds`.
    pub rnn_seeds: u64,
    /// What made the numbers.
    pub versions: Versions,
    /// Every run behind the cells.
    pub runs: Vec<RunRecord>,
}

/// The columns of Table I.
pub fn columns() -> Vec<Column> {
    let mut out: Vec<Column> = ITERATIONS
        .iter()
        .map(|&k| Column {
            label: k.to_string(),
            scene: "training".into(),
            iterations: k,
        })
        .collect();
    out.push(Column {
        label: "testing".into(),
        scene: "testing".into(),
        iterations: 1000,
    });
    out
}

/// Whether a run gives the number of `method` in `column` (a baseline's one
/// evaluation per scene fills every column of that scene).
fn belongs(run: &RunRecord, method: Method, column: &Column) -> bool {
    run.method == method.label()
        && run.scene == column.scene
        && (!method.learns() || run.iterations == Some(column.iterations))
}

impl Table1 {
    /// Assembles the table from the runs.
    pub fn assemble(
        settings: &Settings,
        engine: EngineKind,
        agents: usize,
        runs: Vec<RunRecord>,
    ) -> Result<Table1> {
        let columns = columns();
        let rows = Method::ALL
            .iter()
            .map(|&method| {
                let cells = columns
                    .iter()
                    .zip(method.paper().map_or([None; COLUMNS], |p| p.map(Some)))
                    .map(|(column, paper)| {
                        let per_seed: Vec<f64> = settings
                            .seeds
                            .iter()
                            .filter_map(|&seed| {
                                runs.iter()
                                    .find(|r| r.seed == seed && belongs(r, method, column))
                                    .map(|r| 100.0 * r.eval.capture_rate)
                            })
                            .collect();
                        Cell {
                            spread_percent: Spread::of(&per_seed),
                            per_seed_percent: per_seed,
                            paper_percent: paper,
                        }
                    })
                    .collect();
                Row {
                    method: method.label().into(),
                    status: if runs.iter().any(|r| r.method == method.label()) {
                        "measured"
                    } else {
                        "not run"
                    }
                    .into(),
                    cells,
                }
            })
            .collect();
        debug_assert_eq!(columns.len(), COLUMNS);
        Ok(Table1 {
            columns,
            rows,
            seeds: settings.seeds.clone(),
            eval_seeds: settings
                .seeds
                .iter()
                .map(|&s| super::experiment::eval_seed(s))
                .collect(),
            entries: settings.entries,
            agents,
            engine,
            quick: settings.quick,
            rnn_seeds: settings.rnn_seeds,
            versions: Versions::current()?,
            runs,
        })
    }

    /// The row of a method.
    pub fn row(&self, method: Method) -> Option<&Row> {
        self.rows.iter().find(|r| r.method == method.label())
    }

    /// Where a table lives in an output directory.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("table1.json")
    }

    /// Writes `DIR/table1.json`.
    pub fn write(&self, dir: &Path) -> Result<()> {
        write_json(&Self::path(dir), self)
    }

    /// Reads a `table1.json`.
    pub fn load(path: &Path) -> Result<Table1> {
        imarl_core::spec::read_json(path)
    }
}
