//! `hosts.*`: robots on another host, with both "hosts" on this machine
//! (two iceoryx2 domains, zenoh on tcp/127.0.0.1, scouting off).
//!
//! - `train_wall_s.{same_host,one_remote,all_remote}`: the default `imarl
//!   train` (3 robots, 1000 iterations, lockstep) with no robot, robot 1, and
//!   every robot run by an `imarl join`; spawn of the run to its exit (the
//!   join is started as soon as the run's token exists), alternating, median.
//! - `call_one_way_us`: one agent call (sample, then wake) published in one
//!   domain until its agent's wake fires in the other, through the two relay
//!   halves the runtime uses; one process, both clocks the same.
//! - `bytes_per_tick`: `summary.json`'s `relay_bytes` over its ticks.
//! - `detect_lost_link_s`: a join stopped (SIGSTOP: its TCP stays open and
//!   silent, the path-cut case) until the run logs the robot down;
//!   `detect_killed_host_s` the same for a SIGKILLed join (its socket closes).
//! - `rejoin_s`: a new join started until the run logs it taken back.
//! - `gaps_while_up`: `summary.json`'s `relay_gaps`, summed over the runs.
//! - `rss_mb.join`: the join process's peak resident memory (VmHWM).

use crate::peer::BenchIpc;
use crate::results::{number, Results};
use crate::runs::{read_json, Scratch};
use crate::stats::{median, Spread};
use crate::Size;
use anyhow::{bail, Context, Result};
use imarl_core::spec::RunSpec;
use imarl_ipc::resources::remove_run_resources;
use imarl_ipc::{self as ipc, Isolation as _};
use imarl_relay::keys::RunKeys;
use imarl_relay::pump::Pump;
use imarl_relay::route::{routes, Direction};
use imarl_relay::session;
use imarl_schemas::{services, AgentCall};
use std::io::{BufRead, BufReader};
use std::path::{Path, PathBuf};
use std::process::{Child, Command, Stdio};
use std::sync::mpsc;
use std::time::{Duration, Instant};

/// What the run logs when it loses a host and when it takes one back
/// (`imarl_supervisor::hosts`).
const LOST: &str = "lost the host of these robots";
const JOINED: &str = "robots joined from another host";
/// The run's log filter: warnings, and the host events.
const RUN_LOG: &str = "warn,imarl_supervisor::hosts=info";

/// Runs and records `hosts.*`.
pub fn measure(size: Size, imarl: &Path, results: &mut Results) -> Result<()> {
    let scratch = Scratch::new("hosts")?;
    let reps = size.pick(2, 3);
    let mut walls: [Vec<f64>; 3] = Default::default();
    let (mut gaps, mut bytes_per_tick, mut rss) = (0u64, Vec::new(), Vec::new());
    for i in 0..reps {
        for (k, remote) in [None, Some("1"), Some("0,1,2")].into_iter().enumerate() {
            let out = scratch.run_dir(&format!("train-{k}-{i}"));
            let o = train(imarl, &out, remote)?;
            eprintln!(
                "  {}: {:.2} s",
                ["same host", "one remote", "all remote"][k],
                o.wall_s
            );
            walls[k].push(o.wall_s);
            if remote.is_some() {
                let s = read_json(&out.join("summary.json")).context("no summary.json")?;
                gaps += s["relay_gaps"].as_u64().context("no relay_gaps")?;
                let ticks = s["ticks"].as_u64().context("no ticks")?;
                let b = s["relay_bytes"].as_u64().context("no relay_bytes")?;
                if k == 2 {
                    bytes_per_tick.push(b as f64 / ticks as f64);
                }
                rss.extend(o.join_hwm_mb);
            }
        }
    }
    let [same, one, all] = walls.clone().map(|w| median(&w).unwrap_or(f64::NAN));
    results.figure("hosts.train_wall_s.same_host", same, 3, "report", None);
    results.figure("hosts.train_wall_s.one_remote", one, 3, "report", None);
    results.figure("hosts.train_wall_s.all_remote", all, 3, "report", None);
    let ratio = all / same;
    results.figure(
        "hosts.ratio_all_remote",
        ratio,
        2,
        "≤ 3 (all_remote / same_host)",
        Some(ratio <= 3.0),
    );
    for (key, w) in ["same_host", "one_remote", "all_remote"].iter().zip(&walls) {
        results.set(
            &format!("hosts.train_wall_s.{key}_runs"),
            w.iter().map(|&v| number(v)).collect::<Vec<_>>(),
        );
    }
    results.figure("hosts.gaps_while_up", gaps as f64, 0, "0", Some(gaps == 0));
    if let Some(b) = median(&bytes_per_tick) {
        results.figure("hosts.bytes_per_tick", b, 0, "report (all remote)", None);
    }
    if let Some(r) = rss.iter().copied().reduce(f64::max) {
        results.figure("rss_mb.join", r, 1, "report", None);
    }

    let calls = call_one_way(size.pick(500, 3000))?;
    let spread = Spread::of(&calls).context("no call measured")?;
    results.figure("hosts.call_one_way_us.p50", spread.p50, 1, "report", None);
    results.figure("hosts.call_one_way_us.p99", spread.p99, 1, "report", None);

    let (mut lost, mut killed, mut rejoin) = (Vec::new(), Vec::new(), Vec::new());
    for i in 0..size.pick(1, 3) {
        let f = faults(imarl, &scratch.run_dir(&format!("faults-{i}")))?;
        eprintln!(
            "  lost link seen in {:.2} s, killed host in {:.2} s, rejoined in {:.2} s",
            f.lost_s, f.killed_s, f.rejoin_s
        );
        lost.push(f.lost_s);
        killed.push(f.killed_s);
        rejoin.push(f.rejoin_s);
    }
    let worst = |v: &[f64]| v.iter().copied().fold(f64::NAN, f64::max);
    let d = worst(&lost);
    results.figure(
        "hosts.detect_lost_link_s",
        d,
        2,
        "≤ 2 s (worst of the runs)",
        Some(d <= 2.0),
    );
    let k = worst(&killed);
    results.figure(
        "hosts.detect_killed_host_s",
        k,
        2,
        "≤ 2 s (worst of the runs)",
        Some(k <= 2.0),
    );
    results.figure(
        "hosts.rejoin_s",
        median(&rejoin).unwrap_or(f64::NAN),
        2,
        "report",
        None,
    );
    Ok(())
}

/// A port the kernel just gave out (free now).
fn free_port() -> Result<u16> {
    Ok(std::net::TcpListener::bind("127.0.0.1:0")?
        .local_addr()?
        .port())
}

/// Waits (bounded) for a file to appear.
fn await_file(path: &Path, within: Duration) -> Result<()> {
    let deadline = Instant::now() + within;
    while !path.exists() {
        if Instant::now() > deadline {
            bail!("{} never appeared", path.display());
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    Ok(())
}

/// A process whose stderr lines are timestamped as they come.
struct Logged {
    child: Child,
    lines: mpsc::Receiver<(Instant, String)>,
    tail: Vec<String>,
}

impl Logged {
    fn spawn(cmd: &mut Command) -> Result<Logged> {
        let mut child = cmd
            .stdin(Stdio::null())
            .stdout(Stdio::null())
            .stderr(Stdio::piped())
            .spawn()
            .context("cannot start imarl")?;
        let stderr = child.stderr.take().context("no stderr")?;
        let (tx, lines) = mpsc::channel();
        std::thread::spawn(move || {
            for line in BufReader::new(stderr).lines().map_while(Result::ok) {
                if tx.send((Instant::now(), line)).is_err() {
                    break;
                }
            }
        });
        Ok(Logged {
            child,
            lines,
            tail: Vec::new(),
        })
    }

    /// When a line containing `what` comes, within `within`.
    fn await_line(&mut self, what: &str, within: Duration) -> Result<Instant> {
        let deadline = Instant::now() + within;
        loop {
            let left = deadline.saturating_duration_since(Instant::now());
            match self.lines.recv_timeout(left) {
                Ok((at, line)) => {
                    let found = line.contains(what);
                    self.keep(line);
                    if found {
                        return Ok(at);
                    }
                }
                Err(_) => bail!(
                    "no {what:?} within {within:?}; its stderr ends:\n{}",
                    self.tail.join("\n")
                ),
            }
        }
    }

    fn keep(&mut self, line: String) {
        self.tail.push(line);
        if self.tail.len() > 20 {
            self.tail.remove(0);
        }
    }

    /// Waits (bounded: then killed, an error) for the exit; true on success.
    fn finish(&mut self, within: Duration) -> Result<bool> {
        let deadline = Instant::now() + within;
        loop {
            while let Ok((_, line)) = self.lines.try_recv() {
                self.keep(line);
            }
            if let Some(status) = self.child.try_wait()? {
                std::thread::sleep(Duration::from_millis(20));
                while let Ok((_, line)) = self.lines.try_recv() {
                    self.keep(line);
                }
                return Ok(status.success());
            }
            if Instant::now() > deadline {
                self.child.kill().ok();
                self.child.wait().ok();
                bail!(
                    "still running after {within:?}; its stderr ends:\n{}",
                    self.tail.join("\n")
                );
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

fn signal(pid: u32, sig: libc::c_int) {
    // SAFETY: kill has no memory preconditions; `pid` is our own child.
    unsafe {
        libc::kill(pid as libc::pid_t, sig);
    }
}

/// A process's peak resident memory, MiB.
fn hwm_mb(pid: u32) -> Option<f64> {
    let text = std::fs::read_to_string(format!("/proc/{pid}/status")).ok()?;
    let kb: f64 = text
        .lines()
        .find(|l| l.starts_with("VmHWM:"))?
        .split_whitespace()
        .nth(1)?
        .parse()
        .ok()?;
    Some(kb / 1024.0)
}

fn run_command(imarl: &Path, out: &Path, listen: Option<(&str, &str)>, extra: &[&str]) -> Command {
    let mut cmd = Command::new(imarl);
    cmd.env("RUST_LOG", RUN_LOG)
        .arg("train")
        .arg("--out")
        .arg(out)
        .args(extra);
    if let Some((endpoint, remote)) = listen {
        cmd.args(["--listen", endpoint, "--remote-robots", remote]);
    }
    cmd
}

fn join_command(imarl: &Path, endpoint: &str, robots: &str, run: &Path, dir: &Path) -> Command {
    let mut cmd = Command::new(imarl);
    cmd.env("RUST_LOG", "warn")
        .args(["join", "--connect", endpoint, "--robots", robots])
        .arg("--token-file")
        .arg(run.join("join.token"))
        .arg("--dir")
        .arg(dir);
    cmd
}

/// Removes what a killed join left in shared memory.
fn clean_host(dir: &Path) {
    if let Ok(spec) = RunSpec::load(dir) {
        remove_run_resources(&spec.ipc);
    }
}

/// One default train.
struct Trained {
    wall_s: f64,
    join_hwm_mb: Option<f64>,
}

fn train(imarl: &Path, out: &Path, remote: Option<&str>) -> Result<Trained> {
    std::fs::remove_dir_all(out).ok();
    std::fs::create_dir_all(out).with_context(|| format!("cannot create {}", out.display()))?;
    let host = out.with_extension("host");
    std::fs::create_dir_all(&host)?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let start = Instant::now();
    let mut run = Logged::spawn(&mut run_command(
        imarl,
        out,
        remote.map(|r| (endpoint.as_str(), r)),
        &[],
    ))?;
    let mut join = None;
    if let Some(r) = remote {
        await_file(&out.join("join.token"), Duration::from_secs(20))?;
        join = Some(Logged::spawn(&mut join_command(
            imarl, &endpoint, r, out, &host,
        ))?);
    }
    let mut hwm = None;
    let cap = Duration::from_secs(120);
    while run.child.try_wait()?.is_none() {
        if let Some(j) = &join {
            hwm = hwm_mb(j.child.id()).or(hwm);
        }
        if start.elapsed() > cap {
            break;
        }
        std::thread::sleep(Duration::from_millis(5));
    }
    let ok = run.finish(Duration::from_secs(5))?;
    let wall_s = start.elapsed().as_secs_f64();
    if !ok {
        // The join's words too: a run that waited for it in vain says only that.
        let join_tail = join
            .as_mut()
            .map(|j| {
                j.finish(Duration::from_secs(10)).ok();
                j.tail.join("\n")
            })
            .unwrap_or_default();
        bail!(
            "imarl train failed:\n{}\nits join's stderr ends:\n{join_tail}",
            run.tail.join("\n")
        );
    }
    if let Some(mut j) = join {
        let ok = j.finish(Duration::from_secs(10));
        clean_host(&host);
        if !ok? {
            bail!("imarl join failed:\n{}", j.tail.join("\n"));
        }
    }
    Ok(Trained {
        wall_s,
        join_hwm_mb: hwm,
    })
}

/// What one fault run measured.
struct Faults {
    lost_s: f64,
    killed_s: f64,
    rejoin_s: f64,
}

/// Robot 1 remote: its join SIGKILLed (robot down), a new join (taken
/// back), that one SIGSTOPped (robot down by the lease), then the run
/// stopped with SIGTERM.
fn faults(imarl: &Path, out: &Path) -> Result<Faults> {
    std::fs::create_dir_all(out)?;
    let hosts: Vec<PathBuf> = (0..2).map(|i| out.join(format!("host{i}"))).collect();
    for h in &hosts {
        std::fs::create_dir_all(h)?;
    }
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let mut run = Logged::spawn(&mut run_command(
        imarl,
        out,
        Some((&endpoint, "1")),
        &["--iterations", "1000000"],
    ))?;
    let result = (|| -> Result<Faults> {
        await_file(&out.join("join.token"), Duration::from_secs(20))?;
        let mut first = Logged::spawn(&mut join_command(imarl, &endpoint, "1", out, &hosts[0]))?;
        run.await_line(JOINED, Duration::from_secs(30))?;
        std::thread::sleep(Duration::from_millis(500));
        let killed_at = Instant::now();
        signal(first.child.id(), libc::SIGKILL);
        let seen = run.await_line(LOST, Duration::from_secs(10))?;
        first.finish(Duration::from_secs(5)).ok();
        let killed_s = (seen - killed_at).as_secs_f64();
        // Its agents die with it; what they left goes now.
        std::thread::sleep(Duration::from_millis(200));
        clean_host(&hosts[0]);
        let started = Instant::now();
        let mut second = Logged::spawn(&mut join_command(imarl, &endpoint, "1", out, &hosts[1]))?;
        let back = run.await_line(JOINED, Duration::from_secs(30))?;
        let rejoin_s = (back - started).as_secs_f64();
        std::thread::sleep(Duration::from_millis(500));
        let stopped_at = Instant::now();
        signal(second.child.id(), libc::SIGSTOP);
        let seen = run.await_line(LOST, Duration::from_secs(10));
        signal(second.child.id(), libc::SIGKILL);
        second.finish(Duration::from_secs(5)).ok();
        let lost_s = (seen? - stopped_at).as_secs_f64();
        std::thread::sleep(Duration::from_millis(200));
        clean_host(&hosts[1]);
        Ok(Faults {
            lost_s,
            killed_s,
            rejoin_s,
        })
    })();
    signal(run.child.id(), libc::SIGTERM);
    let ended = run.finish(Duration::from_secs(30));
    for h in &hosts {
        clean_host(h);
    }
    let f = result?;
    ended?;
    Ok(f)
}

/// `n` agent calls relayed from one domain to another, microseconds each.
fn call_one_way(n: usize) -> Result<Vec<f64>> {
    let scratch = Scratch::new("hosts-call")?;
    let (run, host) = (BenchIpc::fresh("rc", 1)?, BenchIpc::fresh("hc", 1)?);
    let (token, users) = (scratch.run_dir("join.token"), scratch.run_dir("users"));
    let secret = session::make_secret(&token, &users)?;
    let endpoint = format!("tcp/127.0.0.1:{}", free_port()?);
    let listening = session::listen(&endpoint, &users)?;
    let connected = session::connect(&endpoint, &secret)?;
    let keys = RunKeys::new(&run.id);
    let remote = [0];
    let host_pump = Pump::start(
        &connected,
        &host.ipc,
        &keys.host_stream(&remote),
        routes(1, &remote, Direction::ToRun),
        routes(1, &remote, Direction::ToHost),
        "bench-relay-host",
    )?;
    let run_pump = Pump::start(
        &listening,
        &run.ipc,
        &keys.run_stream(&remote),
        routes(1, &remote, Direction::ToHost),
        routes(1, &remote, Direction::ToRun),
        "bench-relay-run",
    )?;
    let measured = (|| -> Result<Vec<f64>> {
        let call = services::call(0);
        let qos = routes(1, &remote, Direction::ToHost)
            .samples
            .into_iter()
            .find(|s| s.topic == call)
            .context("the call does not cross")?
            .qos;
        let sim = run.ipc.node("bench-sim")?;
        let publisher = ipc::publisher::<AgentCall>(&run.ipc, &sim, &call, qos)?;
        let notifier = ipc::notifier(&run.ipc, &sim, &services::wake(0))?;
        let agent = host.ipc.node("bench-agent")?;
        let subscriber = ipc::subscriber::<AgentCall>(&host.ipc, &agent, &call, qos)?;
        let listener = ipc::listener(&host.ipc, &agent, &services::wake(0))?;
        let one = |tick: u64| -> Result<Option<f64>> {
            let sent = Instant::now();
            publisher
                .send_copy(AgentCall {
                    tick,
                    ..AgentCall::default()
                })
                .context("publish")?;
            notifier.notify().context("notify")?;
            let woke = listener
                .timed_wait(|_| {}, Duration::from_millis(200))
                .context("wait")?;
            if woke == 0 {
                return Ok(None);
            }
            let at = sent.elapsed();
            let mut got = None;
            while let Some(s) = subscriber.receive().context("receive")? {
                got = Some(s.payload().tick);
            }
            if got != Some(tick) {
                bail!("woken for call {tick} but found {got:?}");
            }
            Ok(Some(at.as_secs_f64() * 1e6))
        };
        // Until the zenoh publishers have matched the other side.
        let deadline = Instant::now() + Duration::from_secs(10);
        let mut tick = 0;
        loop {
            tick += 1;
            match one(tick) {
                Ok(Some(_)) => break,
                _ if Instant::now() < deadline => {
                    while subscriber.receive().ok().flatten().is_some() {}
                }
                other => bail!("no relayed call arrived within 10 s: {other:?}"),
            }
        }
        for _ in 0..50 {
            tick += 1;
            one(tick)?.context("a warm-up call was lost")?;
        }
        let mut us = Vec::with_capacity(n);
        for _ in 0..n {
            tick += 1;
            us.push(one(tick)?.context("a call was lost")?);
            // A call per decision tick, not a flood.
            std::thread::sleep(Duration::from_micros(500));
        }
        Ok(us)
    })();
    run_pump.stop()?;
    host_pump.stop()?;
    session::close(&connected);
    session::close(&listening);
    measured
}
