//! `imarl sweep`: trains and evaluates teams on generated towns through the
//! real command line (child `imarl train` and `imarl eval`, as `imarl table1`
//! does), and writes per run the capture rate beside both bounds, whether and
//! when the team settled, and a failure class when it fell short.

use super::classify::{classify, goal_change_rate, FailureClass};
use crate::children::{ChildRun, Runner};
use anyhow::{Context, Result};
use clap::Args;
use imarl_agent::PolicyKind;
use imarl_core::errors::bad_input;
use imarl_core::report::Summary;
use imarl_core::spec::{EngineKind, Mode};
use imarl_sim::scene::{generate, TownParams};
use indicatif::{ProgressBar, ProgressStyle};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// Below this share of the fixed-post bound a run counts as failed even if it
/// settled (the floor: no run below 0.8 × monitor_bound).
pub const FLOOR: f64 = 0.8;

/// The policies a sweep compares on generated towns.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Serialize, Deserialize, clap::ValueEnum)]
#[serde(rename_all = "lowercase")]
pub enum SweepPolicy {
    /// The paper's intent-aware agent: trained on the town, then evaluated.
    #[default]
    Intent,
    /// The anticipating extension: trained on the town, then evaluated.
    Anticipate,
    /// The hand-made patrol: nothing to train, evaluated as it is.
    Patrol,
}

impl SweepPolicy {
    /// The `--policy` value.
    pub fn name(self) -> &'static str {
        self.kind().name()
    }

    fn kind(self) -> PolicyKind {
        match self {
            SweepPolicy::Intent => PolicyKind::Intent,
            SweepPolicy::Anticipate => PolicyKind::Anticipate,
            SweepPolicy::Patrol => PolicyKind::Patrol,
        }
    }

    /// Only the paper's team is meant to settle on distinct buildings; the
    /// others scout and follow humans for ever.
    fn settles(self) -> bool {
        self == SweepPolicy::Intent
    }
}

/// `imarl sweep`.
#[derive(Debug, Clone, Args)]
pub struct SweepArgs {
    /// The policy to train (if it learns) and evaluate on every town.
    #[arg(long, value_enum, default_value_t = SweepPolicy::Intent)]
    pub policy: SweepPolicy,
    /// Towns per building count: town seeds FIRST..FIRST+N (`--first-town`).
    #[arg(long, default_value_t = 5, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub towns: u64,
    /// The first town seed.
    #[arg(long, default_value_t = 1)]
    pub first_town: u64,
    /// Training seeds 1..=M per town and team size (evaluation world seed 1000 + seed).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u64).range(1..=1000))]
    pub seeds: u64,
    /// Team sizes; a team is run only on towns with more buildings than robots.
    #[arg(long, num_args = 1.., value_delimiter = ',', default_values_t = [3])]
    pub agents: Vec<usize>,
    /// Buildings per town.
    #[arg(long, num_args = 1.., value_delimiter = ',', default_values_t = [5])]
    pub buildings: Vec<usize>,
    /// Entrances per town.
    #[arg(long, default_value_t = 3)]
    pub entrances: usize,
    /// Crossroads per town.
    #[arg(long, default_value_t = 3)]
    pub crossroads: usize,
    /// Training length, reward iterations.
    #[arg(long, default_value_t = 1000, value_parser = clap::value_parser!(u64).range(1..))]
    pub iterations: u64,
    /// Evaluation length, building entries.
    #[arg(long, default_value_t = 200, value_parser = clap::value_parser!(u64).range(1..))]
    pub entries: u64,
    /// Processes (the runtime) or inproc (the same libraries in one process).
    #[arg(long, value_enum, default_value_t = EngineKind::Processes)]
    pub engine: EngineKind,
    /// The output directory: sweep.md, sweep.json, towns/, runs/.
    #[arg(long, default_value = "runs/sweep")]
    pub out: PathBuf,
    /// Reuse every child run whose directory already holds a summary.json.
    #[arg(long)]
    pub reuse: bool,
    /// An agent config file for every training run (keys over the training
    /// defaults), to compare a learner's settings across many towns.
    #[arg(long)]
    pub train_config: Option<PathBuf>,
    /// An agent config file for every evaluation run (keys over the
    /// evaluation defaults).
    #[arg(long)]
    pub eval_config: Option<PathBuf>,
}

/// One (town, team, seed): trained on the town, evaluated on it.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepRun {
    /// Town seed.
    pub town: u64,
    /// Buildings of the town.
    pub buildings: usize,
    /// Robots.
    pub agents: usize,
    /// Training seed.
    pub seed: u64,
    /// Evaluation world seed.
    pub eval_seed: u64,
    /// The town's scene file, relative to the output directory.
    pub scene: String,
    /// The evaluation run directory, relative to the output directory.
    pub dir: String,
    /// Evaluation capture rate.
    pub capture_rate: f64,
    /// Its fixed-post bound.
    pub monitor_bound: Option<f64>,
    /// Its clairvoyant bound.
    pub clairvoyant_bound: Option<f64>,
    /// capture_rate / monitor_bound.
    pub of_monitor: Option<f64>,
    /// Whether the evaluation reached an equilibrium.
    pub settled: bool,
    /// Its first tick.
    pub equilibrium_tick: Option<u64>,
    /// Share of ticks on distinct buildings from then on.
    pub distinct_fraction: Option<f64>,
    /// Building-to-building goal changes per robot per 1000 ticks in the evaluation.
    pub goal_changes_per_1000: f64,
    /// Each robot's goal at the end of the evaluation.
    pub final_goals: Vec<String>,
    /// Why the run fell short (below [`FLOOR`], or an intent team unsettled).
    pub failure: Option<FailureClass>,
    /// The training run's summary (none for a policy that does not learn).
    pub train: Option<Summary>,
}

/// Over the whole sweep.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct SweepSummary {
    /// Runs.
    pub runs: usize,
    /// Runs that settled.
    pub settled: usize,
    /// Mean capture rate.
    #[serde(default)]
    pub mean_capture: f64,
    /// Mean of capture / monitor_bound.
    pub mean_of_monitor: Option<f64>,
    /// Lowest capture / monitor_bound.
    pub min_of_monitor: Option<f64>,
    /// Runs below [`FLOOR`] × monitor_bound.
    pub below_floor: usize,
    /// Runs per failure class.
    pub failures: Vec<(FailureClass, usize)>,
}

impl SweepSummary {
    /// The summary of `runs`.
    pub fn of(runs: &[SweepRun]) -> SweepSummary {
        let ratios: Vec<f64> = runs.iter().filter_map(|r| r.of_monitor).collect();
        let mut failures: Vec<(FailureClass, usize)> = Vec::new();
        for f in runs.iter().filter_map(|r| r.failure) {
            match failures.iter_mut().find(|(c, _)| *c == f) {
                Some((_, n)) => *n += 1,
                None => failures.push((f, 1)),
            }
        }
        SweepSummary {
            runs: runs.len(),
            settled: runs.iter().filter(|r| r.settled).count(),
            mean_capture: runs.iter().map(|r| r.capture_rate).sum::<f64>()
                / runs.len().max(1) as f64,
            mean_of_monitor: (!ratios.is_empty())
                .then(|| ratios.iter().sum::<f64>() / ratios.len() as f64),
            min_of_monitor: ratios.iter().copied().reduce(f64::min),
            below_floor: ratios.iter().filter(|&&r| r < FLOOR).count(),
            failures,
        }
    }

    /// One line: settle rate, capture / monitor_bound, failures.
    pub fn line(&self) -> String {
        let f = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{v:.3}"));
        let failures: Vec<String> = self
            .failures
            .iter()
            .map(|(c, n)| format!("{n} {}", c.label()))
            .collect();
        format!(
            "{} runs: capture {:.1} %, {} settled ({:.0} %), capture / fixed posts mean {} min {}, {} below {FLOOR}; failures: {}",
            self.runs,
            100.0 * self.mean_capture,
            self.settled,
            100.0 * self.settled as f64 / self.runs.max(1) as f64,
            f(self.mean_of_monitor),
            f(self.min_of_monitor),
            self.below_floor,
            if failures.is_empty() {
                "none".into()
            } else {
                failures.join(", ")
            }
        )
    }
}

/// `sweep.json`.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Sweep {
    /// The policy swept.
    #[serde(default)]
    pub policy: SweepPolicy,
    /// Town seeds.
    pub towns: Vec<u64>,
    /// Training seeds.
    pub seeds: Vec<u64>,
    /// Team sizes.
    pub agents: Vec<usize>,
    /// Building counts.
    pub buildings: Vec<usize>,
    /// Entrances per town.
    pub entrances: usize,
    /// Crossroads per town.
    pub crossroads: usize,
    /// Training iterations.
    pub iterations: u64,
    /// Entries per evaluation.
    pub entries: u64,
    /// `processes` or `inproc`.
    pub engine: EngineKind,
    /// The training runs' agent config file, if any (`--train-config`).
    #[serde(default)]
    pub train_config: Option<PathBuf>,
    /// The evaluation runs' agent config file, if any (`--eval-config`).
    #[serde(default)]
    pub eval_config: Option<PathBuf>,
    /// Every run.
    pub runs: Vec<SweepRun>,
    /// Over all runs.
    pub summary: SweepSummary,
}

impl Sweep {
    /// Where it lives in an output directory.
    pub fn path(dir: &Path) -> PathBuf {
        dir.join("sweep.json")
    }

    /// Reads a `sweep.json`.
    pub fn load(path: &Path) -> Result<Sweep> {
        imarl_core::spec::read_json(path)
    }
}

/// One cell of the sweep before it runs.
struct Cell {
    town: u64,
    buildings: usize,
    agents: usize,
    seed: u64,
}

/// `imarl sweep`: runs every cell, writes `sweep.json` and `sweep.md`.
pub fn sweep_cmd(args: SweepArgs) -> Result<()> {
    let max = imarl_schemas::MAX_ROBOTS;
    if args.agents.iter().any(|&k| !(1..=max).contains(&k)) {
        return Err(bad_input(anyhow::anyhow!(
            "--agents: each must be 1..={max}"
        )));
    }
    for (flag, path) in [
        ("--train-config", &args.train_config),
        ("--eval-config", &args.eval_config),
    ] {
        if let Some(path) = path {
            check_agent_config(flag, path).map_err(bad_input)?;
        }
    }
    std::fs::create_dir_all(args.out.join("towns"))
        .with_context(|| format!("cannot create the output directory {}", args.out.display()))
        .map_err(bad_input)?;
    let out = std::fs::canonicalize(&args.out).map_err(bad_input)?;
    let towns: Vec<u64> = (args.first_town..args.first_town + args.towns).collect();
    let seeds: Vec<u64> = (1..=args.seeds).collect();
    let mut cells = Vec::new();
    for &b in &args.buildings {
        for &t in &towns {
            let params = TownParams {
                seed: t,
                buildings: b,
                entrances: args.entrances,
                crossroads: args.crossroads,
                ..TownParams::default()
            };
            let town = generate(&params).map_err(bad_input)?;
            imarl_core::spec::write_atomic(&town_path(&out, t, b), town.toml.as_bytes())?;
            for &k in args.agents.iter().filter(|&&k| k < b) {
                for &s in &seeds {
                    cells.push(Cell {
                        town: t,
                        buildings: b,
                        agents: k,
                        seed: s,
                    });
                }
            }
        }
    }
    if cells.is_empty() {
        return Err(bad_input(anyhow::anyhow!(
            "no run: every team size of --agents needs a town with more buildings (--buildings)"
        )));
    }
    let runner = Runner::current(args.engine)?;
    println!(
        "sweep: {} runs ({} towns × {:?} buildings, teams {:?}, {} seeds), engine {}, into {}",
        cells.len(),
        towns.len(),
        args.buildings,
        args.agents,
        seeds.len(),
        runner.engine(),
        out.display()
    );
    let bar = ProgressBar::new(cells.len() as u64);
    bar.set_style(
        ProgressStyle::with_template("sweep [{bar:30}] {pos}/{len} ({elapsed}, eta {eta})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    let mut runs = Vec::with_capacity(cells.len());
    for cell in &cells {
        let run = one(&args, &out, &runner, cell)?;
        // A hidden bar (no terminal) prints nothing, so the line goes to stdout.
        if bar.is_hidden() {
            println!("{}", run_line(&run, args.policy));
        } else {
            bar.println(run_line(&run, args.policy));
        }
        bar.inc(1);
        runs.push(run);
    }
    bar.finish_and_clear();
    let summary = SweepSummary::of(&runs);
    let sweep = Sweep {
        policy: args.policy,
        towns,
        seeds,
        agents: args.agents.clone(),
        buildings: args.buildings.clone(),
        entrances: args.entrances,
        crossroads: args.crossroads,
        iterations: args.iterations,
        entries: args.entries,
        engine: runner.engine(),
        train_config: args.train_config.clone(),
        eval_config: args.eval_config.clone(),
        runs,
        summary,
    };
    imarl_core::spec::write_json(&Sweep::path(&out), &sweep)?;
    let md = super::sweep_md::render(&sweep);
    imarl_core::spec::write_atomic(&out.join("sweep.md"), md.as_bytes())?;
    println!("{}", sweep.summary.line());
    println!(
        "wrote {} and {}",
        out.join("sweep.md").display(),
        Sweep::path(&out).display()
    );
    Ok(())
}

/// Refuses an agent config file before the first child run would: every
/// run of the sweep would fail on it, one after the other.
fn check_agent_config(flag: &str, path: &Path) -> Result<()> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("{flag}: cannot read agent config {}", path.display()))?;
    let config: imarl_agent::AgentConfig = toml::from_str(&text)
        .with_context(|| format!("{flag}: agent config {}", path.display()))?;
    config
        .validate()
        .map_err(|problem| anyhow::anyhow!("{flag}: agent config {}: {problem}", path.display()))
}

fn town_path(out: &Path, town: u64, buildings: usize) -> PathBuf {
    out.join("towns")
        .join(format!("town-{town}-b{buildings}.toml"))
}

fn relative(base: &Path, path: &Path) -> String {
    path.strip_prefix(base)
        .unwrap_or(path)
        .display()
        .to_string()
}

/// Trains and evaluates one cell (or, with `--reuse`, reads what an earlier
/// sweep left), and classifies it.
fn one(args: &SweepArgs, out: &Path, runner: &Runner, c: &Cell) -> Result<SweepRun> {
    let scene = town_path(out, c.town, c.buildings);
    let dir = out
        .join("runs")
        .join(format!("town-{}-b{}", c.town, c.buildings))
        .join(match args.policy {
            // The paper's runs keep the directories they always had.
            SweepPolicy::Intent => format!("k{}-seed-{}", c.agents, c.seed),
            p => format!("{}-k{}-seed-{}", p.name(), c.agents, c.seed),
        });
    let what = format!(
        "town {} ({} buildings), {} robots, seed {}",
        c.town, c.buildings, c.agents, c.seed
    );
    let step = |child: ChildRun| -> Result<Summary> {
        if args.reuse {
            if let Ok(s) = Summary::load(&child.out) {
                return Ok(s);
            }
        }
        runner.run(&child).with_context(|| format!("sweep: {what}"))
    };
    let train_dir = dir.join("train");
    let learns = args.policy != SweepPolicy::Patrol;
    let train = learns
        .then(|| {
            step(ChildRun {
                command: Mode::Train,
                policy: args.policy.kind(),
                scene: scene.display().to_string(),
                agents: Some(c.agents),
                seed: c.seed,
                stop: args.iterations,
                theta: None,
                config: args.train_config.clone(),
                out: train_dir.clone(),
            })
        })
        .transpose()?;
    let eval_dir = dir.join("eval");
    let eval_seed = crate::experiment::eval_seed(c.seed);
    let eval = step(ChildRun {
        command: Mode::Eval,
        policy: args.policy.kind(),
        scene: scene.display().to_string(),
        agents: Some(c.agents),
        seed: eval_seed,
        stop: args.entries,
        theta: learns.then(|| train_dir.join("theta.bin")),
        config: args.eval_config.clone(),
        out: eval_dir.clone(),
    })?;
    let goals = std::fs::read_to_string(eval_dir.join("goals.jsonl")).unwrap_or_default();
    let rate = goal_change_rate(&goals, c.agents, eval.ticks);
    let of_monitor = eval
        .monitor_bound
        .filter(|&m| m > 0.0)
        .map(|m| eval.capture_rate / m);
    let settled = eval.equilibrium_tick.is_some();
    let short = (args.policy.settles() && !settled) || of_monitor.is_some_and(|r| r < FLOOR);
    Ok(SweepRun {
        town: c.town,
        buildings: c.buildings,
        agents: c.agents,
        seed: c.seed,
        eval_seed,
        scene: relative(out, &scene),
        dir: relative(out, &eval_dir),
        capture_rate: eval.capture_rate,
        monitor_bound: eval.monitor_bound,
        clairvoyant_bound: eval.clairvoyant_bound,
        of_monitor,
        settled,
        equilibrium_tick: eval.equilibrium_tick,
        distinct_fraction: eval.distinct_fraction,
        goal_changes_per_1000: rate,
        failure: short.then(|| classify(&eval.final_goals, rate, settled)),
        final_goals: eval.final_goals,
        train,
    })
}

/// The progress line of one run of `policy` (whether it settled only for a
/// policy meant to settle).
pub fn run_line(r: &SweepRun, policy: SweepPolicy) -> String {
    let p = |v: Option<f64>| v.map_or("n/a".into(), |v| format!("{:.1} %", 100.0 * v));
    format!(
        "town {} b{} k{} seed {}: captured {:.1} % (fixed posts {}, clairvoyant {}), {}{}",
        r.town,
        r.buildings,
        r.agents,
        r.seed,
        100.0 * r.capture_rate,
        p(r.monitor_bound),
        p(r.clairvoyant_bound),
        match r.equilibrium_tick {
            _ if !policy.settles() => "not meant to settle".into(),
            Some(t) => format!("settled at tick {t}"),
            None => "not settled".into(),
        },
        r.failure
            .map_or(String::new(), |f| format!(", failure: {}", f.label()))
    )
}
