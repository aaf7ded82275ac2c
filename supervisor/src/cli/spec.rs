//! From parsed arguments to a resolved [`RunSpec`]: everything is checked here,
//! before any process starts or any file is written.

use anyhow::{bail, Context, Result};
use imarl_agent::{AgentConfig, PolicyKind};
use imarl_core::errors::bad_input;
use imarl_core::spec::{Clock, Mode, RestartPolicy, RunSpec};
use imarl_core::town::StopAt;
use imarl_ipc::RunIpc;
use imarl_sim::Scene;
use std::path::{Path, PathBuf};

use super::args::{ClockKind, CommonArgs, PolicyArg};

pub(super) fn policy_kind(p: PolicyArg) -> PolicyKind {
    match p {
        PolicyArg::Intent => PolicyKind::Intent,
        PolicyArg::Random => PolicyKind::Random,
        PolicyArg::Greedy => PolicyKind::Greedy,
        PolicyArg::Rnn => PolicyKind::Rnn,
        PolicyArg::Patrol => PolicyKind::Patrol,
        PolicyArg::Anticipate => PolicyKind::Anticipate,
    }
}

/// Resolves and validates everything before any process starts: bad input is
/// refused here with exit code 2 and nothing is written.
pub(super) fn build_spec(
    mode: Mode,
    c: &CommonArgs,
    stop: StopAt,
    out: PathBuf,
    theta_in: Option<PathBuf>,
) -> Result<RunSpec> {
    let agents = c.agents as usize;
    let (scene_arg, scene) = resolve_scene(&c.scene, stop)?;
    let policy = policy_kind(c.policy);
    let mut agent_configs = agent_configs(mode, c, policy, &scene)?;
    let clock = resolve_clock(c)?;
    let (theta_in, rnn_in) = checkpoints(mode, policy, theta_in)?;
    crate::supervise::check_writable(&out).map_err(bad_input)?;
    let out = std::fs::canonicalize(&out)?;
    if policy == PolicyKind::Rnn {
        give_rnn_files(&mut agent_configs, mode, c.seed, rnn_in, &out);
    }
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
        ipc: RunIpc::fresh(&run_id(), agents),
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

/// The scene as the processes will name it (a built-in name, or the file's
/// canonical path) and the scene itself. A run that waits for entries or
/// reward iterations on a scene that can have none would never end: refused
/// up front.
fn resolve_scene(arg: &str, stop: StopAt) -> Result<(String, Scene)> {
    let scene_arg = if Scene::builtin_names().contains(&arg) {
        arg.to_owned()
    } else {
        let path = Path::new(arg);
        std::fs::canonicalize(path)
            .map_err(|e| {
                bad_input(anyhow::Error::new(e).context(format!("scene file {}", path.display())))
            })?
            .to_string_lossy()
            .into_owned()
    };
    let scene = match stop {
        StopAt::Ticks(_) => Scene::load(&scene_arg),
        StopAt::Iterations(_) | StopAt::Entries(_) => Scene::load_for_entries(&scene_arg),
    }
    .map_err(bad_input)?;
    Ok((scene_arg, scene))
}

/// One validated config per agent: the mode's defaults for the policy, the
/// agent config file over them, the patrol posts, and `--keep-goal` (one
/// value for all, or one per agent).
fn agent_configs(
    mode: Mode,
    c: &CommonArgs,
    policy: PolicyKind,
    scene: &Scene,
) -> Result<Vec<AgentConfig>> {
    let agents = c.agents as usize;
    let mut base = match mode {
        Mode::Train => AgentConfig::training(policy),
        Mode::Eval => AgentConfig::evaluation(policy),
    };
    if let Some(path) = &c.config {
        base = load_agent_config(path, &base).map_err(bad_input)?;
        base.policy = policy;
        base.learn = mode == Mode::Train
            && matches!(
                policy,
                PolicyKind::Intent | PolicyKind::Rnn | PolicyKind::Anticipate
            );
    }
    if !c.keep_goal.is_empty() && c.keep_goal.len() != 1 && c.keep_goal.len() != agents {
        return Err(bad_input(anyhow::anyhow!(
            "--keep-goal takes one value or one per agent ({agents}), got {}",
            c.keep_goal.len()
        )));
    }
    if policy == PolicyKind::Patrol {
        resolve_posts(&mut base, scene, agents, c.config.as_deref()).map_err(bad_input)?;
    }
    let mut configs = Vec::with_capacity(agents);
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
        configs.push(config);
    }
    Ok(configs)
}

/// The clock: lockstep, or real time at a tick rate a `Duration` can hold.
fn resolve_clock(c: &CommonArgs) -> Result<Clock> {
    Ok(match c.clock {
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
    })
}

/// The team's θ and the RNN's W (`--theta` names W for the RNN policy: it is
/// per robot, loaded by each agent), each loaded once here so that a bad
/// file is refused before anything starts. Evaluating a learned policy needs
/// its θ.
fn checkpoints(
    mode: Mode,
    policy: PolicyKind,
    theta_in: Option<PathBuf>,
) -> Result<(Option<PathBuf>, Option<PathBuf>)> {
    if mode == Mode::Eval
        && matches!(policy, PolicyKind::Intent | PolicyKind::Anticipate)
        && theta_in.is_none()
    {
        return Err(bad_input(anyhow::anyhow!(
            "eval --policy {policy} needs --theta FILE"
        )));
    }
    let (theta_in, rnn_in) = match (policy, theta_in) {
        (PolicyKind::Rnn, Some(path)) => (None, Some(path)),
        (_, t) => (t, None),
    };
    if let Some(path) = &theta_in {
        imarl_agent::checkpoint::load_policy_of(path, policy)
            .map_err(|e| bad_input(anyhow::Error::new(e)))?;
    }
    if let Some(path) = &rnn_in {
        imarl_agent::rnn::load(path).map_err(|e| bad_input(anyhow::Error::new(e)))?;
    }
    Ok((theta_in, rnn_in))
}

/// Each RNN agent's files: the seed of its initial W, the W it starts from
/// and, when training, where it saves its own.
fn give_rnn_files(
    configs: &mut [AgentConfig],
    mode: Mode,
    seed: u64,
    rnn_in: Option<PathBuf>,
    out: &Path,
) {
    let weights = rnn_in.map(|p| std::fs::canonicalize(&p).unwrap_or(p));
    for (i, config) in configs.iter_mut().enumerate() {
        config.rnn.init_seed = seed;
        config.rnn.weights = weights.clone();
        config.rnn.save = (mode == Mode::Train).then(|| out.join(format!("rnn-{i}.bin")));
    }
}

/// A name for this run's IPC resources that no other run on the host has:
/// the supervisor's pid and the low bits of the clock.
fn run_id() -> String {
    format!(
        "{:x}{:x}",
        std::process::id(),
        std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_nanos() as u64 & 0xffff_ffff)
            .unwrap_or(0)
    )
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
