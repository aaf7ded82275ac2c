//! The `imarl` command line: the contract users and scripts rely on.

use anyhow::{bail, Context, Result};
use clap::{Args, Parser, Subcommand, ValueEnum};
use imarl_agent::{AgentConfig, PolicyKind};
use imarl_core::engine::inproc::Engine;
use imarl_core::errors::{bad_input, exit_code};
use imarl_core::report::{RunEnd, Summary, WorldEnd};
use imarl_core::spec::{write_json, Clock, EngineKind, Mode, Restart, RestartPolicy, RunSpec};
use imarl_core::town::StopAt;
use imarl_ipc::RunIpc;
use imarl_sim::Scene;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::{Path, PathBuf};
use std::process::ExitCode;
use std::sync::Arc;
use std::time::Instant;

/// Intent-aware multi-agent reinforcement learning (Qi & Zhu, ICRA 2018) as
/// real processes: one simulator, one agent per aerial robot, over iceoryx2.
#[derive(Debug, Parser)]
#[command(name = "imarl", version, about)]
pub struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Debug, Subcommand)]
enum Command {
    /// Learn θ until K reward iterations; writes DIR/theta.bin and DIR/summary.json.
    Train(TrainArgs),
    /// Run with learning off until E humans entered buildings; writes DIR/summary.json.
    Eval(EvalArgs),
    /// Run one robot's agent against a running town (the supervisor starts these;
    /// start one by hand to take over a robot).
    Agent(imarl_nodes::agent::AgentArgs),
    /// Run the simulator of a run (started by the supervisor).
    #[command(hide = true)]
    Sim(SimArgs),
    /// A bounded fault drill: SIGKILL random agents (and with --sim the
    /// simulator) during a realtime evaluation; report what survived.
    Chaos(ChaosArgs),
    /// Print a θ checkpoint as the labelled table of section IV-B.
    Explain {
        /// The checkpoint.
        theta: PathBuf,
    },
    /// Reproduce Table I (runs `imarl train`/`eval` per cell); writes DIR/table1.md, table1.json, figures/.
    Table1(imarl_evidence::Table1Args),
    /// Generate a town by the design rules of sim/SCENES.md; writes a scene file.
    Town(imarl_evidence::towns::TownArgs),
    /// Train and evaluate on generated towns; writes DIR/sweep.md and sweep.json.
    Sweep(imarl_evidence::towns::SweepArgs),
    /// Draw Fig. 7, Fig. 8, the learning curve and the map as PNG and SVG into DIR/figures.
    Figures(imarl_evidence::FiguresArgs),
    /// Record every message of a running town into an MCAP file (DIR/run.mcap).
    Record(imarl_watch::RecordArgs),
    /// Republish a recording on iceoryx2 under a fresh run directory.
    Replay(imarl_watch::ReplayArgs),
    /// A terminal view of a running town (or of a recording's end).
    View(imarl_watch::ViewArgs),
    /// Message rates, tick rate, restarts and memory of a running town.
    Top(imarl_watch::TopArgs),
}

/// Which clock the world runs on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum ClockKind {
    /// As fast as the agents allow, deterministic for a seed.
    Lockstep,
    /// A fixed tick rate (`--tick-hz`).
    Realtime,
}

/// Which decision rule.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
enum PolicyArg {
    /// The paper's intent-aware agent.
    Intent,
    /// A random goal kept for a random time.
    Random,
    /// Track a human whenever one is observed, else random.
    Greedy,
    /// The RNN-POMDP baseline (LSTM Q-network, Sarsa).
    Rnn,
    /// Not in the paper: hover over road-graph posts, track whoever passes, return.
    Patrol,
}

#[derive(Debug, Args)]
struct CommonArgs {
    /// A shipped scene (training, testing) or a path to a scene TOML file.
    #[arg(long, default_value = "training")]
    scene: String,
    /// Number of robots (one agent process each).
    #[arg(long, default_value_t = 3, value_parser = clap::value_parser!(u16).range(1..=64))]
    agents: u16,
    /// Seed of the world and of every agent.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// Decision rule.
    #[arg(long, value_enum, default_value_t = PolicyArg::Intent)]
    policy: PolicyArg,
    /// The world's clock.
    #[arg(long, value_enum, default_value_t = ClockKind::Lockstep)]
    clock: ClockKind,
    /// Ticks per second with `--clock realtime`.
    #[arg(long, default_value_t = 200.0)]
    tick_hz: f64,
    /// Processes (the runtime) or inproc (the same libraries in one process).
    #[arg(long, value_enum, default_value_t = EngineKind::Processes)]
    engine: EngineKind,
    /// Keep-goal probability on a tick without reward: one value for all
    /// agents, or one per agent separated by commas. Default: the policy's.
    #[arg(long, value_delimiter = ',')]
    keep_goal: Vec<f64>,
    /// An agent config file (TOML, keys of AgentConfig) overriding the defaults.
    #[arg(long)]
    config: Option<PathBuf>,
    /// Restart policy for dead children.
    #[arg(long, value_enum, default_value_t = Restart::OnFailure)]
    restart: Restart,
    /// At most this many restarts of one child per restart window.
    #[arg(long, default_value_t = 5)]
    max_restarts: u32,
    /// The restart window, seconds.
    #[arg(long, default_value_t = 60.0)]
    restart_window: f64,
    /// Delay before a restart, seconds (doubles with each restart in a row of a
    /// process that died within 1 s of starting, up to 2 s).
    #[arg(long, default_value_t = 0.05)]
    restart_delay: f64,
    /// The simulator snapshots its state every this many ticks (a restarted
    /// simulator resumes from the latest; each snapshot costs a file write).
    #[arg(long, default_value_t = 2000)]
    snapshot_every: u64,
    /// Stop after this many ticks instead (for scenes without humans, drills).
    #[arg(long)]
    ticks: Option<u64>,
    /// The stall guard: a run that waits for reward iterations (train) or
    /// entries (eval) and sees none for this many ticks ends with exit code 1
    /// (its summary written, `stalled: true`). Not used with `--ticks`.
    #[arg(long, default_value_t = imarl_core::town::DEFAULT_STALL_TICKS,
          value_parser = clap::value_parser!(u64).range(1..))]
    stall_ticks: u64,
    /// Record every message of the run into DIR/run.mcap.
    #[arg(long)]
    record: bool,
    /// The recorder's CPU priority: `idle` costs the run least on a quiet
    /// machine; `normal` keeps a run from crawling when other work fills
    /// every core (an idle recorder then gets almost no CPU, and the
    /// simulator waits for it).
    #[arg(long, value_enum, default_value_t = imarl_watch::Priority::Idle)]
    record_priority: imarl_watch::Priority,
    /// With --record: a recording that lost messages (or whose recorder
    /// died) is a warning, not a failed run (exit 1).
    #[arg(long, requires = "record")]
    record_best_effort: bool,
}

impl CommonArgs {
    /// What `--record` and its options ask for.
    fn record_options(&self) -> Option<imarl_watch::record::RecordOptions> {
        self.record.then_some(imarl_watch::record::RecordOptions {
            priority: self.record_priority,
            best_effort: self.record_best_effort,
        })
    }
}

#[derive(Debug, Args)]
struct TrainArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Stop after this many reward iterations (ticks on which a reward occurred).
    #[arg(long, default_value_t = 1000)]
    iterations: u64,
    /// The run directory.
    #[arg(long, default_value = "runs/train")]
    out: PathBuf,
    /// Continue from this θ checkpoint instead of θ = 0 (`rnn`: an rnn-weights
    /// file every robot starts from instead of the seeded W).
    #[arg(long)]
    theta: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct EvalArgs {
    #[command(flatten)]
    common: CommonArgs,
    /// Stop after this many humans entered buildings.
    #[arg(long, default_value_t = 200)]
    entries: u64,
    /// The run directory.
    #[arg(long, default_value = "runs/eval")]
    out: PathBuf,
    /// The θ checkpoint (needed for `intent`; default runs/train/theta.bin;
    /// `rnn`: the W every robot uses, default runs/train/rnn-0.bin).
    #[arg(long)]
    theta: Option<PathBuf>,
}

#[derive(Debug, Args)]
struct ChaosArgs {
    /// θ to evaluate (default runs/train/theta.bin if present, else the random policy).
    #[arg(long)]
    theta: Option<PathBuf>,
    /// Length of the drill, seconds.
    #[arg(long, default_value_t = 20.0)]
    seconds: f64,
    /// Number of kills.
    #[arg(long, default_value_t = 5)]
    kills: u32,
    /// Kill the simulator too, now and then.
    #[arg(long)]
    sim: bool,
    /// Seed of the run and of the drill.
    #[arg(long, default_value_t = 1)]
    seed: u64,
    /// World ticks per second.
    #[arg(long, default_value_t = 1000.0)]
    tick_hz: f64,
    /// The run directory.
    #[arg(long, default_value = "runs/chaos")]
    out: PathBuf,
}

#[derive(Debug, Args)]
struct SimArgs {
    #[arg(long)]
    run: PathBuf,
    #[arg(long)]
    resume: bool,
    #[arg(long)]
    child: bool,
}

/// Parses the command line, runs, and maps the outcome to an exit code.
pub fn main() -> ExitCode {
    imarl_ipc::init_process();
    let cli = Cli::parse();
    match run(cli) {
        Ok(()) => ExitCode::SUCCESS,
        // A reader that closed its end (`imarl eval … | head -c1`) wanted no
        // more: a quiet success, as ripgrep does.
        Err(e) if imarl_core::errors::is_broken_pipe(&e) => ExitCode::SUCCESS,
        Err(e) => {
            eprintln!("imarl: error: {e:#}");
            ExitCode::from(exit_code(&e))
        }
    }
}

fn run(cli: Cli) -> Result<()> {
    match cli.command {
        Command::Train(a) => {
            let theta_in = a.theta.clone();
            let stop = a
                .common
                .ticks
                .map_or(StopAt::Iterations(a.iterations), StopAt::Ticks);
            let spec = build_spec(Mode::Train, &a.common, stop, a.out, theta_in)?;
            let engine = a.common.engine;
            let record = a.common.record_options();
            imarl_watch::record::around(spec, record, engine, execute)
        }
        Command::Eval(a) => {
            let policy = policy_kind(a.common.policy);
            let theta = match (a.theta.clone(), policy) {
                (Some(t), _) => Some(t),
                (None, PolicyKind::Intent) => {
                    let default = PathBuf::from("runs/train/theta.bin");
                    if !default.exists() {
                        return Err(bad_input(anyhow::anyhow!(
                            "eval --policy intent needs --theta FILE (no runs/train/theta.bin; run `imarl train` first)"
                        )));
                    }
                    Some(default)
                }
                (None, PolicyKind::Rnn) => {
                    let default = PathBuf::from("runs/train/rnn-0.bin");
                    if !default.exists() {
                        return Err(bad_input(anyhow::anyhow!(
                            "eval --policy rnn needs --theta FILE (no runs/train/rnn-0.bin; run `imarl train --policy rnn` first)"
                        )));
                    }
                    Some(default)
                }
                (None, _) => None,
            };
            let spec = build_spec(
                Mode::Eval,
                &a.common,
                a.common
                    .ticks
                    .map_or(StopAt::Entries(a.entries), StopAt::Ticks),
                a.out,
                theta,
            )?;
            let engine = a.common.engine;
            let record = a.common.record_options();
            imarl_watch::record::around(spec, record, engine, execute)
        }
        Command::Agent(a) => imarl_nodes::agent::run(&a.run, a.robot, a.child),
        Command::Sim(a) => {
            imarl_nodes::sim::run(&a.run, a.resume, a.child, imarl_watch::sim_tap::open)
        }
        Command::Table1(a) => imarl_evidence::table1(a),
        Command::Town(a) => imarl_evidence::towns::town_cmd(a),
        Command::Sweep(a) => imarl_evidence::towns::sweep::sweep_cmd(a),
        Command::Figures(a) => imarl_evidence::figures(a),
        Command::Record(a) => imarl_watch::record_cmd(a),
        Command::Replay(a) => imarl_watch::replay_cmd(a),
        Command::View(a) => imarl_watch::view_cmd(a),
        Command::Top(a) => imarl_watch::top_cmd(a),
        Command::Chaos(a) => {
            let theta = a.theta.or_else(|| {
                let p = PathBuf::from("runs/train/theta.bin");
                p.exists().then_some(p)
            });
            crate::supervise::check_writable(&a.out).map_err(bad_input)?;
            let report = crate::chaos::run(&crate::chaos::Drill {
                theta,
                seconds: a.seconds,
                kills: a.kills,
                sim: a.sim,
                seed: a.seed,
                tick_hz: a.tick_hz,
                out: a.out,
            })?;
            let mut out = std::io::stdout().lock();
            out.write_all(crate::chaos::table(&report).as_bytes())?;
            out.flush()?;
            if report.lost_ledger_entries != 0 {
                bail!("the ledger lost {} entries", report.lost_ledger_entries);
            }
            Ok(())
        }
        Command::Explain { theta } => {
            let policy = imarl_agent::checkpoint::load_policy(&theta).map_err(bad_input)?;
            let text = imarl_agent::explain::markdown(&policy.theta, 0.01);
            let mut out = std::io::stdout().lock();
            out.write_all(text.as_bytes())?;
            out.flush()?;
            Ok(())
        }
    }
}

fn policy_kind(p: PolicyArg) -> PolicyKind {
    match p {
        PolicyArg::Intent => PolicyKind::Intent,
        PolicyArg::Random => PolicyKind::Random,
        PolicyArg::Greedy => PolicyKind::Greedy,
        PolicyArg::Rnn => PolicyKind::Rnn,
        PolicyArg::Patrol => PolicyKind::Patrol,
    }
}

/// Resolves and validates everything before any process starts: bad input is
/// refused here with exit code 2 and nothing is written.
fn build_spec(
    mode: Mode,
    c: &CommonArgs,
    stop: StopAt,
    out: PathBuf,
    theta_in: Option<PathBuf>,
) -> Result<RunSpec> {
    let agents = c.agents as usize;
    let scene_arg = if Scene::builtin_names().contains(&c.scene.as_str()) {
        c.scene.clone()
    } else {
        let path = Path::new(&c.scene);
        std::fs::canonicalize(path)
            .map_err(|e| bad_input(anyhow::anyhow!("scene file {}: {e}", path.display())))?
            .to_string_lossy()
            .into_owned()
    };
    // A run that waits for entries or reward iterations on a scene that can
    // have none would never end: refused up front.
    let scene = match stop {
        StopAt::Ticks(_) => Scene::load(&scene_arg),
        StopAt::Iterations(_) | StopAt::Entries(_) => Scene::load_for_entries(&scene_arg),
    }
    .map_err(bad_input)?;
    let policy = policy_kind(c.policy);
    let mut base = match mode {
        Mode::Train => AgentConfig::training(policy),
        Mode::Eval => AgentConfig::evaluation(policy),
    };
    if let Some(path) = &c.config {
        base = load_agent_config(path, &base).map_err(bad_input)?;
        base.policy = policy;
        base.learn = mode == Mode::Train && matches!(policy, PolicyKind::Intent | PolicyKind::Rnn);
    }
    if !c.keep_goal.is_empty() && c.keep_goal.len() != 1 && c.keep_goal.len() != agents {
        return Err(bad_input(anyhow::anyhow!(
            "--keep-goal takes one value or one per agent ({agents}), got {}",
            c.keep_goal.len()
        )));
    }
    if policy == PolicyKind::Patrol {
        resolve_posts(&mut base, &scene, agents, c.config.as_deref()).map_err(bad_input)?;
    }
    let mut agent_configs = Vec::with_capacity(agents);
    for i in 0..agents {
        let mut config = base.clone();
        if let Some(&p) = c.keep_goal.get(i).or(c.keep_goal.first()) {
            if !(0.0..=1.0).contains(&p) || !p.is_finite() {
                return Err(bad_input(anyhow::anyhow!(
                    "--keep-goal {p}: a probability must be in [0, 1]"
                )));
            }
            config.keep_goal_probability = p;
        }
        config
            .validate()
            .map_err(|problem| bad_input(anyhow::anyhow!("agent {i}: {problem}")))?;
        agent_configs.push(config);
    }
    let clock = match c.clock {
        ClockKind::Lockstep => Clock::Lockstep,
        ClockKind::Realtime => {
            if !(c.tick_hz.is_finite() && c.tick_hz > 0.0 && c.tick_hz <= 100_000.0) {
                return Err(bad_input(anyhow::anyhow!(
                    "--tick-hz {}: must be in (0, 100000]",
                    c.tick_hz
                )));
            }
            Clock::Realtime { tick_hz: c.tick_hz }
        }
    };
    if mode == Mode::Eval && policy == PolicyKind::Intent && theta_in.is_none() {
        return Err(bad_input(anyhow::anyhow!(
            "eval --policy intent needs --theta FILE"
        )));
    }
    // The RNN's W is per robot, loaded by each agent (not the team's θ).
    let (theta_in, rnn_in) = match (policy, theta_in) {
        (PolicyKind::Rnn, Some(path)) => (None, Some(path)),
        (_, t) => (t, None),
    };
    if let Some(path) = &theta_in {
        imarl_agent::checkpoint::load_policy(path).map_err(|e| bad_input(anyhow::Error::new(e)))?;
    }
    if let Some(path) = &rnn_in {
        imarl_agent::rnn::load(path).map_err(|e| bad_input(anyhow::Error::new(e)))?;
    }
    crate::supervise::check_writable(&out).map_err(bad_input)?;
    let out = std::fs::canonicalize(&out)?;
    if policy == PolicyKind::Rnn {
        let weights = rnn_in.map(|p| std::fs::canonicalize(&p).unwrap_or(p));
        for (i, config) in agent_configs.iter_mut().enumerate() {
            config.rnn.init_seed = c.seed;
            config.rnn.weights = weights.clone();
            config.rnn.save = (mode == Mode::Train).then(|| out.join(format!("rnn-{i}.bin")));
        }
    }
    let run_id = format!(
        "{:x}{:x}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64 & 0xffff_ffff)
            .unwrap_or(0)
    );
    Ok(RunSpec {
        mode,
        scene: scene_arg,
        agents,
        seed: c.seed,
        policy,
        stop,
        stall_ticks: c.stall_ticks,
        clock,
        agent_configs,
        theta_in: theta_in.map(|p| std::fs::canonicalize(&p).unwrap_or(p)),
        out,
        ipc: RunIpc::fresh(&run_id, agents),
        restart: RestartPolicy {
            restart: c.restart,
            max_restarts: c.max_restarts,
            window_s: c.restart_window,
            delay_s: c.restart_delay,
            max_delay_s: 2.0,
        },
        snapshot_every: c.snapshot_every,
        supervisor_pid: std::process::id(),
    })
}

/// The patrol posts: those the agent config file names (each must be a
/// target of the scene), else the road-graph rule of [`imarl_agent::patrol`].
fn resolve_posts(
    config: &mut AgentConfig,
    scene: &Scene,
    agents: usize,
    file: Option<&Path>,
) -> Result<()> {
    if config.posts.is_empty() {
        config.posts = imarl_agent::patrol::posts(scene, agents)
            .into_iter()
            .map(|t| scene.targets[t.index()].name.clone())
            .collect();
        return Ok(());
    }
    let file = file.map_or("the agent config".into(), |p| p.display().to_string());
    for name in &config.posts {
        if scene.target_by_name(name).is_none() {
            bail!(
                "agent config {file}: posts: {name:?} is no target of scene {}",
                scene.name
            );
        }
    }
    Ok(())
}

/// Reads an agent config file (TOML, kebab-case keys of `AgentConfig`): keys
/// it names override the command's defaults; unknown keys are refused.
fn load_agent_config(path: &Path, base: &AgentConfig) -> Result<AgentConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("cannot read agent config {}", path.display()))?;
    let overrides: toml::Table =
        toml::from_str(&text).with_context(|| format!("agent config {}", path.display()))?;
    let mut merged = toml::Table::try_from(base)?;
    for (k, v) in overrides {
        merged.insert(k, v);
    }
    let config: AgentConfig = merged
        .try_into()
        .with_context(|| format!("agent config {}", path.display()))?;
    if let Err(problem) = config.validate() {
        bail!("agent config {}: {problem}", path.display());
    }
    Ok(config)
}

/// Runs a resolved spec with the chosen engine, writes the run's files and
/// prints the human summary.
fn execute(spec: RunSpec, engine: EngineKind) -> Result<()> {
    // A run directory holds one run: drop what an earlier run left.
    for stale in [
        "joins.jsonl",
        "world.json",
        "sim.snapshot.json",
        "summary.json",
        "processes.json",
    ] {
        std::fs::remove_file(spec.out.join(stale)).ok();
    }
    write_json(&RunSpec::path(&spec.out), &spec)?;
    let initial = imarl_nodes::agent::initial_policy(&spec).map_err(bad_input)?;
    let target = match spec.stop {
        StopAt::Iterations(k) | StopAt::Entries(k) | StopAt::Ticks(k) => k,
    };
    let bar = ProgressBar::new(target);
    bar.set_style(
        ProgressStyle::with_template("{prefix} [{bar:30}] {pos}/{len} {msg} ({elapsed})")
            .unwrap_or_else(|_| ProgressStyle::default_bar()),
    );
    bar.set_prefix(match spec.stop {
        StopAt::Iterations(_) => "iterations",
        StopAt::Entries(_) => "entries",
        StopAt::Ticks(_) => "ticks",
    });
    let position = |iterations: u64, entered: u64, tick: u64| match spec.stop {
        StopAt::Iterations(_) => iterations,
        StopAt::Entries(_) => entered,
        StopAt::Ticks(_) => tick,
    };
    let (summary, policy) = if engine == EngineKind::Inproc {
        let started = Instant::now();
        let cpu = imarl_core::report::CpuSince::now(false);
        let scene = Arc::new(Scene::load(&spec.scene).map_err(bad_input)?);
        let mut e = Engine::new(&spec, scene, initial, true)?;
        e.run(|town| {
            let w = town.world();
            if w.tick() % 256 == 0 {
                bar.set_position(position(town.stats().iterations, w.entered(), w.tick()));
            }
        })?;
        for agent in e.agents() {
            agent.save_rnn().context("cannot write the RNN's W")?;
        }
        let world = WorldEnd::of(e.town(), spec.agents, 0);
        write_json(&WorldEnd::path(&spec.out), &world)?;
        let end = RunEnd {
            world,
            restarts: 0,
            average_reward: Some(e.policy().average_reward),
            rejected: 0,
            wall_s: started.elapsed().as_secs_f64(),
            run_cpu_s: cpu.seconds(),
        };
        (
            Summary::of(&spec, EngineKind::Inproc, &end)?,
            e.policy().clone(),
        )
    } else {
        crate::supervise::run(&spec, initial, &|s| {
            bar.set_position(position(s.iterations, s.entered, s.tick));
        })?
    };
    bar.finish_and_clear();
    if spec.mode == Mode::Train && spec.policy == PolicyKind::Intent {
        imarl_agent::checkpoint::save_policy(&spec.out.join("theta.bin"), &policy)
            .context("cannot write theta.bin")?;
    }
    summary.write(&spec.out)?;
    if summary.stalled {
        let waited = match spec.stop {
            StopAt::Iterations(_) => "reward iteration",
            StopAt::Entries(_) | StopAt::Ticks(_) => "building entry",
        };
        bail!(
            "the run stalled: no {waited} for {} ticks (--stall-ticks), stopped at tick {} short of its goal; {}; summary in {}",
            spec.stall_ticks,
            summary.ticks,
            summary.human(),
            spec.out.join("summary.json").display()
        );
    }
    let mut out = std::io::stdout().lock();
    writeln!(out, "{}", summary.human())?;
    writeln!(out, "run directory: {}", spec.out.display())?;
    out.flush()?;
    Ok(())
}
