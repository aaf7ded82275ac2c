//! The runs behind Table I: for each seed, the intent-aware team trained for
//! 100 … 1000 iterations (separate runs, as is its anticipating extension) and each θ evaluated with learning off;
//! the 1000-iteration θ also on the testing scene; the RNN-POMDP team trained
//! once, its W saved at each column; random, greedy and patrol evaluated once
//! per scene (they do not learn). Every run is a child `imarl` process.

use super::children::{ChildRun, Runner};
use super::paper::{Method, ITERATIONS};
use anyhow::{Context, Result};
use imarl_core::report::Summary;
use imarl_core::spec::Mode;
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::time::Instant;

/// What to run.
#[derive(Debug, Clone, PartialEq)]
pub struct Settings {
    /// The output directory (children write under `DIR/runs/`).
    pub out: PathBuf,
    /// Training seeds.
    pub seeds: Vec<u64>,
    /// Building entries per evaluation.
    pub entries: u64,
    /// Whether this is the reduced `--quick` setting.
    pub quick: bool,
    /// The rows to run, in Table I's order.
    pub methods: Vec<Method>,
    /// Reuse a child run whose directory already holds a `summary.json`.
    pub reuse: bool,
    /// The RNN-POMDP row runs on the first this many seeds only.
    pub rnn_seeds: u64,
}

impl Settings {
    /// Whether `method` runs for the seed at `index` of `seeds`.
    pub fn runs(&self, method: Method, index: usize) -> bool {
        self.methods.contains(&method)
            && (method != Method::RnnPomdp || (index as u64) < self.rnn_seeds)
    }
}

/// The world seed of the evaluations of training seed `seed`: held out from
/// every training world, and shared by all methods so they meet the same humans.
pub fn eval_seed(seed: u64) -> u64 {
    1000 + seed
}

/// The run directory of the intent-aware team trained `iterations` with `seed`.
pub fn train_dir(out: &Path, seed: u64, iterations: u64) -> PathBuf {
    train_dir_of(out, seed, Method::Ours, iterations)
}

/// The training run directory of a learner (`train-1000`, `train-rnn-1000`).
fn train_dir_of(out: &Path, seed: u64, method: Method, iterations: u64) -> PathBuf {
    let name = match method {
        Method::Ours => format!("train-{iterations}"),
        _ => format!("train-{}-{iterations}", method.policy()),
    };
    seed_dir(out, seed).join(name)
}

/// The run directory of an evaluation of `method` on `scene` (for ours, of the
/// θ trained `iterations`).
pub fn eval_dir(
    out: &Path,
    seed: u64,
    method: Method,
    iterations: Option<u64>,
    scene: &str,
) -> PathBuf {
    let name = match iterations {
        Some(k) => format!("{}-{k}-{scene}", method.policy()),
        None => format!("{}-{scene}", method.policy()),
    };
    seed_dir(out, seed).join(name)
}

fn seed_dir(out: &Path, seed: u64) -> PathBuf {
    out.join("runs").join(format!("seed-{seed}"))
}

/// One evaluation, with the training run that made its θ (ours).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct RunRecord {
    /// Table I's row label.
    pub method: String,
    /// The training seed this row is listed under.
    pub seed: u64,
    /// The evaluation world's seed.
    pub eval_seed: u64,
    /// `training` or `testing`.
    pub scene: String,
    /// Training iterations of the evaluated θ (ours).
    pub iterations: Option<u64>,
    /// The training run directory, relative to the output directory (ours).
    pub train_dir: Option<String>,
    /// The training run's summary (ours).
    pub train: Option<Summary>,
    /// The evaluation run directory, relative to the output directory.
    pub dir: String,
    /// The evaluation's summary.
    pub eval: Summary,
}

/// The Table I columns a learner's model is evaluated in: every iteration
/// count on the training scene, and the 1000-iteration model on the testing one.
fn columns() -> impl Iterator<Item = (u64, &'static str)> {
    ITERATIONS
        .iter()
        .map(|&k| (k, "training"))
        .chain(std::iter::once((1000, "testing")))
}

/// Child runs of one method for one seed.
fn runs_per_seed(method: Method) -> usize {
    match method {
        // One training run per column, then one evaluation per column.
        Method::Ours | Method::Anticipate => ITERATIONS.len() + columns().count(),
        // One training run that saves W at every column.
        Method::RnnPomdp => 1 + columns().count(),
        Method::Random | Method::Greedy | Method::Patrol => 2,
    }
}

/// The agent config of the RNN's training run: save W at each column's iterations.
fn rnn_config(out: &Path) -> Result<PathBuf> {
    let path = out.join("runs").join("rnn-checkpoints.toml");
    let below: Vec<String> = ITERATIONS
        .iter()
        .filter(|&&k| k < 1000)
        .map(|k| k.to_string())
        .collect();
    let text = format!("[rnn]\ncheckpoints = [{}]\n", below.join(", "));
    std::fs::create_dir_all(out.join("runs"))?;
    imarl_core::spec::write_atomic(&path, text.as_bytes())?;
    Ok(path)
}

/// Runs every selected method for every seed, printing one progress line per child run.
pub fn run(settings: &Settings, runner: &Runner) -> Result<Vec<RunRecord>> {
    let total = (0..settings.seeds.len())
        .flat_map(|i| {
            Method::ALL
                .into_iter()
                .filter(move |&m| settings.runs(m, i))
        })
        .map(runs_per_seed)
        .sum();
    let mut seeds = Seeds {
        settings,
        runner,
        done: 0,
        total,
        records: Vec::new(),
    };
    for (i, &seed) in settings.seeds.iter().enumerate() {
        for method in Method::ALL.into_iter().filter(|&m| settings.runs(m, i)) {
            match method {
                Method::Ours | Method::RnnPomdp | Method::Anticipate => {
                    seeds.learner(seed, method)?
                }
                Method::Random | Method::Greedy | Method::Patrol => seeds.baseline(seed, method)?,
            }
        }
    }
    Ok(seeds.records)
}

/// The runs made so far, and how to make the next.
struct Seeds<'a> {
    settings: &'a Settings,
    runner: &'a Runner,
    done: usize,
    total: usize,
    records: Vec<RunRecord>,
}

impl Seeds<'_> {
    /// Trains a learner and evaluates its model in every column. Ours trains
    /// one run per column (about a second each, so each column is exactly a
    /// K-iteration run); the RNN trains once for 1000 iterations and saves W
    /// as the team passes each column's iterations (about 16 minutes per seed).
    fn learner(&mut self, seed: u64, method: Method) -> Result<()> {
        let out = self.settings.out.clone();
        let policy = method.policy();
        let trainings: Vec<u64> = match method {
            Method::RnnPomdp => vec![1000],
            _ => ITERATIONS.to_vec(),
        };
        let config = match method {
            Method::RnnPomdp => Some(rnn_config(&out)?),
            _ => None,
        };
        let mut trained = Vec::new();
        for &k in &trainings {
            let dir = train_dir_of(&out, seed, method, k);
            let summary = self.step(
                &format!("seed {seed}: train {policy} {k} iterations"),
                &ChildRun {
                    command: Mode::Train,
                    policy,
                    scene: "training".into(),
                    agents: None,
                    seed,
                    stop: k,
                    theta: None,
                    config: config.clone(),
                    out: dir.clone(),
                },
            )?;
            trained.push((k, dir, summary));
        }
        for (k, scene) in columns() {
            let (_, tdir, train) = trained
                .iter()
                .find(|(t, _, _)| *t == k)
                .or(trained.last())
                .context("no training run")?;
            let model = match method {
                Method::RnnPomdp if k < 1000 => {
                    imarl_agent::rnn::checkpoint_path(&tdir.join("rnn-0.bin"), k)
                }
                Method::RnnPomdp => tdir.join("rnn-0.bin"),
                _ => tdir.join("theta.bin"),
            };
            let trained_by = Some((relative(&out, tdir), train.clone()));
            self.eval(seed, method, Some(k), scene, Some(model), trained_by)?;
        }
        Ok(())
    }

    /// Evaluates a baseline that does not learn, once per scene.
    fn baseline(&mut self, seed: u64, method: Method) -> Result<()> {
        for scene in ["training", "testing"] {
            self.eval(seed, method, None, scene, None, None)?;
        }
        Ok(())
    }

    /// One evaluation of `method` (the model `theta`, trained `iterations` by
    /// the run `trained_by`) on `scene`, recorded as a [`RunRecord`].
    fn eval(
        &mut self,
        seed: u64,
        method: Method,
        iterations: Option<u64>,
        scene: &'static str,
        theta: Option<PathBuf>,
        trained_by: Option<(String, Summary)>,
    ) -> Result<()> {
        let out = self.settings.out.clone();
        let policy = method.policy();
        let es = eval_seed(seed);
        let dir = eval_dir(&out, seed, method, iterations, scene);
        let at = iterations.map_or(String::new(), |k| format!("@{k}"));
        let eval = self.step(
            &format!("seed {seed}: eval {policy}{at} on {scene}"),
            &ChildRun {
                command: Mode::Eval,
                policy,
                scene: scene.into(),
                agents: None,
                seed: es,
                stop: self.settings.entries,
                theta,
                config: None,
                out: dir.clone(),
            },
        )?;
        let (train_dir, train) = trained_by.unzip();
        self.records.push(RunRecord {
            method: method.label().into(),
            seed,
            eval_seed: es,
            scene: scene.into(),
            iterations,
            train_dir,
            train,
            dir: relative(&out, &dir),
            eval,
        });
        Ok(())
    }

    /// One child run, or (`--reuse`) the summary an earlier one left.
    fn step(&mut self, what: &str, child: &ChildRun) -> Result<Summary> {
        self.done += 1;
        let width = self.total.to_string().len();
        let started = Instant::now();
        let reused = self
            .settings
            .reuse
            .then(|| Summary::load(&child.out).ok())
            .flatten();
        let (summary, how) = match reused {
            Some(s) => (s, ", reused"),
            None => (
                self.runner
                    .run(child)
                    .with_context(|| format!("table1 run {}/{}: {what}", self.done, self.total))?,
                "",
            ),
        };
        println!(
            "[{:>width$}/{}] {what}: captured {}/{} = {:.1} % ({:.1} s{how})",
            self.done,
            self.total,
            summary.captured,
            summary.entered,
            100.0 * summary.capture_rate,
            started.elapsed().as_secs_f64(),
        );
        Ok(summary)
    }
}

fn relative(base: &Path, path: &Path) -> String {
    path.strip_prefix(base)
        .unwrap_or(path)
        .display()
        .to_string()
}
