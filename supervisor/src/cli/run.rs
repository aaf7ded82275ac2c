//! `imarl train` and `imarl eval`: resolve the spec, run it on the chosen
//! engine (recorded if asked), write the run's files.

use anyhow::{bail, Context, Result};
use imarl_agent::PolicyKind;
use imarl_core::engine::inproc::Engine;
use imarl_core::errors::bad_input;
use imarl_core::report::{RunEnd, Summary, WorldEnd};
use imarl_core::spec::{write_json, EngineKind, Mode, RunSpec};
use imarl_core::town::StopAt;
use imarl_sim::Scene;
use indicatif::{ProgressBar, ProgressStyle};
use std::io::Write;
use std::path::PathBuf;
use std::sync::Arc;
use std::time::Instant;

use super::args::{EvalArgs, HostsArgs, TrainArgs};
use super::spec::{build_spec, policy_kind};

/// `imarl train`: one team, or with `--tries` (the default for
/// `anticipate`) several from different seeds, keeping the one that caught
/// most in its own training. An anticipating team locks into the gates in
/// about one training of three, and its own training capture rate shows it
/// (about 0.60–0.65 against 0.79–0.86), so the choice reads nothing but the
/// training runs.
pub(super) fn train(mut a: TrainArgs) -> Result<()> {
    let default = match policy_kind(a.common.policy) {
        PolicyKind::Anticipate => ANTICIPATE_TRIES,
        _ => 1,
    };
    let tries = a.tries.unwrap_or(default);
    if tries == 1 {
        return train_once(&a);
    }
    if a.common.hosts.listen.is_some() {
        return Err(bad_input(anyhow::anyhow!(
            "--listen: robots on other hosts join one run; pass --tries 1"
        )));
    }
    let out = a.out.clone();
    let seed = a.common.seed;
    let mut best: Option<(f64, PathBuf)> = None;
    let mut rates = Vec::new();
    for i in 0..tries {
        a.common.seed = seed.wrapping_add(i << 32);
        a.out = out.join("tries").join(i.to_string());
        train_once(&a)?;
        let rate = Summary::load(&a.out)?.capture_rate;
        rates.push(serde_json::json!({ "seed": a.common.seed, "capture_rate": rate }));
        if best.as_ref().is_none_or(|(b, _)| rate > *b) {
            best = Some((rate, a.out.clone()));
        }
    }
    let (rate, dir) = best.expect("at least two tries");
    keep(&dir, &out)?;
    write_json(
        &out.join("tries.json"),
        &serde_json::json!({ "kept": dir, "tries": rates }),
    )?;
    println!(
        "kept {} (training capture rate {rate:.3}) in {}",
        dir.display(),
        out.display()
    );
    Ok(())
}

/// How many teams `imarl train --policy anticipate` trains by default: 67 of
/// 180 trainings locked into the gates (tuning seeds 1–16 and 41–60, five
/// each), so eight all lock in about once in 3000 (five did on one seed of 36).
const ANTICIPATE_TRIES: u64 = 8;

/// Copies the files of the kept try `dir` into the run directory `out`,
/// each whole or not at all (a temporary, then a rename).
fn keep(dir: &std::path::Path, out: &std::path::Path) -> Result<()> {
    for entry in std::fs::read_dir(dir).with_context(|| format!("cannot read {}", dir.display()))? {
        let path = entry?.path();
        if path.is_file() {
            let to = out.join(path.file_name().expect("a file has a name"));
            let bytes =
                std::fs::read(&path).with_context(|| format!("cannot read {}", path.display()))?;
            imarl_core::spec::write_atomic(&to, &bytes)?;
        }
    }
    Ok(())
}

/// One training run.
fn train_once(a: &TrainArgs) -> Result<()> {
    let theta_in = a.theta.clone();
    let stop = a
        .common
        .ticks
        .map_or(StopAt::Iterations(a.iterations), StopAt::Ticks);
    let spec = build_spec(Mode::Train, &a.common, stop, a.out.clone(), theta_in)?;
    let engine = a.common.engine;
    let hosts = remote_hosts(&a.common.hosts, &spec, engine)?;
    let record = a.common.record_options();
    imarl_watch::record::around(spec, record, engine, |spec, engine| {
        execute(spec, engine, hosts.as_ref())
    })
}

/// `imarl eval`.
pub(super) fn eval(a: EvalArgs) -> Result<()> {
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
    let hosts = remote_hosts(&a.common.hosts, &spec, engine)?;
    let record = a.common.record_options();
    imarl_watch::record::around(spec, record, engine, |spec, engine| {
        execute(spec, engine, hosts.as_ref())
    })
}

/// The run's remote robots, checked: a robot of the run, each once, on the
/// processes engine, a join timeout the simulator waits for.
fn remote_hosts(
    h: &HostsArgs,
    spec: &RunSpec,
    engine: EngineKind,
) -> Result<Option<imarl_relay::RunHosts>> {
    let Some(listen) = &h.listen else {
        return Ok(None);
    };
    let bad = |what: String| Err(bad_input(anyhow::anyhow!(what)));
    imarl_relay::session::check_endpoint(listen).map_err(|e| bad_input(e.context("--listen")))?;
    if engine != EngineKind::Processes {
        return bad("--listen: robots on other hosts need --engine processes".into());
    }
    let mut remote = h.remote_robots.clone();
    remote.sort_unstable();
    remote.dedup();
    if remote.len() != h.remote_robots.len() {
        return bad(format!(
            "--remote-robots: {:?} names a robot twice",
            h.remote_robots
        ));
    }
    if let Some(r) = remote.iter().find(|&&r| r >= spec.agents) {
        return bad(format!(
            "--remote-robots: robot {r} does not exist: the run has {} robots",
            spec.agents
        ));
    }
    if !(h.join_timeout > 0.0 && h.join_timeout <= 50.0) {
        return bad(format!(
            "--join-timeout: {}, must be in (0, 50] s",
            h.join_timeout
        ));
    }
    Ok(Some(imarl_relay::RunHosts {
        listen: listen.clone(),
        remote,
        join_timeout_s: h.join_timeout,
    }))
}

/// Runs a resolved spec with the chosen engine, writes the run's files and
/// prints the human summary.
fn execute(spec: RunSpec, engine: EngineKind, hosts: Option<&imarl_relay::RunHosts>) -> Result<()> {
    // A run directory holds one run: drop what an earlier run left.
    for stale in [
        "joins.jsonl",
        "world.json",
        "sim.snapshot.json",
        "summary.json",
        "processes.json",
        "join.token",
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
        crate::supervise::run(
            &spec,
            initial,
            &|s| {
                bar.set_position(position(s.iterations, s.entered, s.tick));
            },
            hosts,
        )?
    };
    bar.finish_and_clear();
    if spec.mode == Mode::Train
        && matches!(spec.policy, PolicyKind::Intent | PolicyKind::Anticipate)
    {
        imarl_agent::checkpoint::save_policy_of(&spec.out.join("theta.bin"), spec.policy, &policy)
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
