//! The runs behind Table I: for each seed, the intent-aware team trained for
//! 100 … 1000 iterations (separate runs) and each θ evaluated with learning off;
//! the 1000-iteration θ also on the testing scene; random and greedy evaluated
//! once per scene (they do not learn). Every run is a child `imarl` process.

use super::children::{ChildRun, ChildSummary, Runner};
use super::paper::{Method, ITERATIONS};
use anyhow::{Context, Result};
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
}

/// The world seed of the evaluations of training seed `seed`: held out from
/// every training world, and shared by all methods so they meet the same humans.
pub fn eval_seed(seed: u64) -> u64 {
    1000 + seed
}

/// The run directory of the intent-aware team trained `iterations` with `seed`.
pub fn train_dir(out: &Path, seed: u64, iterations: u64) -> PathBuf {
    seed_dir(out, seed).join(format!("train-{iterations}"))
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
        Some(k) => format!("{}-{k}-{scene}", method.policy().unwrap_or("none")),
        None => format!("{}-{scene}", method.policy().unwrap_or("none")),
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
    pub train: Option<ChildSummary>,
    /// The evaluation run directory, relative to the output directory.
    pub dir: String,
    /// The evaluation's summary.
    pub eval: ChildSummary,
}

/// Runs everything, printing one progress line per child run.
pub fn run(settings: &Settings, runner: &Runner) -> Result<Vec<RunRecord>> {
    let per_seed = ITERATIONS.len() * 2 + 1 + 4;
    let total = per_seed * settings.seeds.len();
    let mut progress = Progress { done: 0, total };
    let mut records = Vec::with_capacity(total);
    let out = &settings.out;
    for &seed in &settings.seeds {
        let es = eval_seed(seed);
        for k in ITERATIONS {
            let tdir = train_dir(out, seed, k);
            let train = progress.step(
                runner,
                &format!("seed {seed}: train intent {k} iterations"),
                &ChildRun {
                    command: "train",
                    policy: "intent",
                    scene: "training",
                    seed,
                    stop: k,
                    theta: None,
                    out: tdir.clone(),
                },
            )?;
            let theta = tdir.join("theta.bin");
            let scenes: &[&'static str] = if k == 1000 {
                &["training", "testing"]
            } else {
                &["training"]
            };
            for &scene in scenes {
                let dir = eval_dir(out, seed, Method::Ours, Some(k), scene);
                let eval = progress.step(
                    runner,
                    &format!("seed {seed}: eval θ@{k} on {scene}"),
                    &ChildRun {
                        command: "eval",
                        policy: "intent",
                        scene,
                        seed: es,
                        stop: settings.entries,
                        theta: Some(theta.clone()),
                        out: dir.clone(),
                    },
                )?;
                records.push(RunRecord {
                    method: Method::Ours.label().into(),
                    seed,
                    eval_seed: es,
                    scene: scene.into(),
                    iterations: Some(k),
                    train_dir: Some(relative(out, &tdir)),
                    train: Some(train.clone()),
                    dir: relative(out, &dir),
                    eval,
                });
            }
        }
        for method in [Method::Random, Method::Greedy] {
            let policy = method.policy().unwrap_or("random");
            for scene in ["training", "testing"] {
                let dir = eval_dir(out, seed, method, None, scene);
                let eval = progress.step(
                    runner,
                    &format!("seed {seed}: eval {policy} on {scene}"),
                    &ChildRun {
                        command: "eval",
                        policy,
                        scene,
                        seed: es,
                        stop: settings.entries,
                        theta: None,
                        out: dir.clone(),
                    },
                )?;
                records.push(RunRecord {
                    method: method.label().into(),
                    seed,
                    eval_seed: es,
                    scene: scene.into(),
                    iterations: None,
                    train_dir: None,
                    train: None,
                    dir: relative(out, &dir),
                    eval,
                });
            }
        }
    }
    Ok(records)
}

fn relative(base: &Path, path: &Path) -> String {
    path.strip_prefix(base)
        .unwrap_or(path)
        .display()
        .to_string()
}

struct Progress {
    done: usize,
    total: usize,
}

impl Progress {
    fn step(&mut self, runner: &Runner, what: &str, child: &ChildRun) -> Result<ChildSummary> {
        self.done += 1;
        let width = self.total.to_string().len();
        let started = Instant::now();
        let summary = runner
            .run(child)
            .with_context(|| format!("table1 run {}/{}: {what}", self.done, self.total))?;
        println!(
            "[{:>width$}/{}] {what}: captured {}/{} = {:.1} % ({:.1} s)",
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
