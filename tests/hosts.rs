//! Robots on other hosts, on one machine: the run and `imarl join` each have
//! their own iceoryx2 domain (prefix and root) and talk only over zenoh on
//! tcp/127.0.0.1 with scouting off. Every wait is bounded by a watchdog.

mod support;

use std::path::{Path, PathBuf};
use std::process::{Child, ExitStatus, Stdio};
use std::time::{Duration, Instant};
use support::*;

/// Longest a test's process may take before the watchdog kills it.
const WATCHDOG: Duration = Duration::from_secs(180);

/// A port nobody listens on now (the kernel's pick), so parallel tests
/// never share one.
fn free_port() -> u16 {
    std::net::TcpListener::bind("127.0.0.1:0")
        .unwrap()
        .local_addr()
        .unwrap()
        .port()
}

/// `imarl args…` in the background, its stderr into `log`.
fn spawn(args: &[&str], log: &Path) -> Child {
    imarl()
        .args(args)
        // Warnings only, but how each host came and went: a leave or a loss.
        .env(
            "RUST_LOG",
            "warn,imarl_supervisor::hosts=info,imarl_relay=info",
        )
        .stdout(Stdio::null())
        .stderr(std::fs::File::create(log).unwrap())
        .spawn()
        .expect("cannot start imarl")
}

/// Waits for `child` under the watchdog; its status and stderr.
fn finish(mut child: Child, log: &Path) -> (ExitStatus, String) {
    let deadline = Instant::now() + WATCHDOG;
    loop {
        if let Some(status) = child.try_wait().unwrap() {
            return (status, std::fs::read_to_string(log).unwrap_or_default());
        }
        if Instant::now() > deadline {
            child.kill().ok();
            child.wait().ok();
            panic!(
                "watchdog: still running after {WATCHDOG:?}: {}",
                std::fs::read_to_string(log).unwrap_or_default()
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
}

/// Waits (bounded) for a file a process writes.
fn await_file(path: &Path) {
    let deadline = Instant::now() + Duration::from_secs(20);
    while !path.exists() {
        assert!(
            Instant::now() < deadline,
            "{} never appeared",
            path.display()
        );
        std::thread::sleep(Duration::from_millis(20));
    }
}

/// A listening `imarl train` into `run` (stderr in `run/stderr.log`) with
/// the `remote` robots on other hosts and `extra` arguments; its endpoint and
/// process once it wrote the join secret (it listens by then).
fn listening_train(run: &Path, remote: &str, extra: &[&str]) -> (String, Child) {
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let runner = {
        let mut args = vec![
            "train",
            "--out",
            run.to_str().unwrap(),
            "--listen",
            &endpoint,
            "--remote-robots",
            remote,
        ];
        args.extend(extra);
        spawn(&args, &run.join("stderr.log"))
    };
    await_file(&run.join("join.token"));
    (endpoint, runner)
}

/// A lockstep train of 3 robots with `remote` on joined hosts, one per
/// entry of `hosts` (its `--robots`); returns the run's directory after
/// every process succeeded.
fn train_across_hosts(name: &str, remote: &str, hosts: &[&str], seed: &str) -> PathBuf {
    let run = fresh_dir(&format!("{name}-run"));
    let run_log = run.join("stderr.log");
    let (endpoint, runner) =
        listening_train(&run, remote, &["--iterations", "150", "--seed", seed]);
    // The control of the plain-run test: listening, the run holds a socket.
    assert!(
        tcp_sockets(runner.id()) > 0,
        "a listening run holds no TCP socket"
    );
    let joiners: Vec<(PathBuf, Child)> = hosts
        .iter()
        .enumerate()
        .map(|(i, robots)| {
            let host = fresh_dir(&format!("{name}-host{i}"));
            let joiner = join_robots(&endpoint, &run, robots, &host);
            (host, joiner)
        })
        .collect();
    let (status, log) = finish(runner, &run_log);
    assert!(status.success(), "run: {status}\n{log}");
    // A run that went as planned says nothing at RUST_LOG=warn, zenoh included.
    assert!(!log.contains("WARN"), "run warned:\n{log}");
    // Each host left in order once the run's stop reached it, also when
    // that was before the supervisor saw the simulator end.
    let left = log.matches("the host left: its agents ended").count();
    assert_eq!(left, hosts.len(), "hosts that left in order:\n{log}");
    for (host, joiner) in joiners {
        let (status, log) = finish(joiner, &host.join("stderr.log"));
        assert!(status.success(), "join: {status}\n{log}");
        assert!(!log.contains("WARN"), "join warned:\n{log}");
        assert_no_leftovers(&host);
    }
    assert_no_leftovers(&run);
    run
}

#[test]
fn a_realtime_run_works_across_hosts() {
    let run = fresh_dir("hosts-realtime-run");
    let host = fresh_dir("hosts-realtime-host");
    let (endpoint, runner) = listening_train(
        &run,
        "1",
        &["--clock", "realtime", "--tick-hz", "100", "--ticks", "300"],
    );
    let joiner = join_host(&endpoint, &run, &host);
    let (status, log) = finish(runner, &run.join("stderr.log"));
    assert!(status.success(), "run: {status}\n{log}");
    let (status, log) = finish(joiner, &host.join("stderr.log"));
    assert!(status.success(), "join: {status}\n{log}");
    let summary = json(&run, "summary.json");
    assert_eq!(summary["ticks"], 300);
    assert_eq!(summary["relay_gaps"], 0);
    // The remote robot took part: it chose goals, from its host.
    let goals = std::fs::read_to_string(run.join("goals.jsonl")).unwrap();
    assert!(
        goals
            .lines()
            .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
            .any(|g| g["robot"] == 1),
        "robot 1 never chose a goal"
    );
    assert_eq!(joins_of(&host, 1).len(), 1);
    assert_no_leftovers(&run);
    assert_no_leftovers(&host);
}

/// Asserts a run equals the in-process engine on the same arguments.
fn assert_equals_inproc(run: &Path, seed: &str) {
    let inproc = fresh_dir("hosts-inproc");
    run_ok(&[
        "train",
        "--iterations",
        "150",
        "--seed",
        seed,
        "--engine",
        "inproc",
        "--out",
        inproc.to_str().unwrap(),
    ]);
    let mut across = comparable_summary(run);
    let gaps = across
        .as_object_mut()
        .unwrap()
        .remove("relay_gaps")
        .expect("summary.json has relay_gaps");
    let bytes = across.as_object_mut().unwrap().remove("relay_bytes");
    assert!(
        bytes.and_then(|b| b.as_u64()).is_some_and(|b| b > 0),
        "summary.json counts the bytes relayed"
    );
    assert_eq!(gaps, 0, "the link skipped messages while up");
    assert_eq!(across, comparable_summary(&inproc));
    for file in ["ledger.jsonl", "goals.jsonl", "theta.bin"] {
        let a = std::fs::read(run.join(file)).unwrap();
        let b = std::fs::read(inproc.join(file)).unwrap();
        assert!(a == b, "{file} differs between hosts and inproc");
    }
}

#[test]
fn lockstep_with_one_robot_on_another_host_equals_inproc() {
    let run = train_across_hosts("hosts-one", "1", &["1"], "11");
    assert_equals_inproc(&run, "11");
}

#[test]
fn lockstep_with_every_robot_on_another_host_equals_inproc() {
    let run = train_across_hosts("hosts-all", "0,1,2", &["0,1,2"], "12");
    assert_equals_inproc(&run, "12");
}

#[test]
fn lockstep_with_robots_on_two_hosts_equals_inproc() {
    let run = train_across_hosts("hosts-two", "0,2", &["2", "0"], "13");
    assert_equals_inproc(&run, "13");
}

#[test]
fn a_host_with_a_wrong_token_is_refused_and_the_run_gives_up_in_time() {
    let run = fresh_dir("hosts-token-run");
    let host = fresh_dir("hosts-token-host");
    let run_log = run.join("stderr.log");
    let (endpoint, runner) =
        listening_train(&run, "2", &["--iterations", "50", "--join-timeout", "4"]);
    let wrong = host.join("wrong.token");
    std::fs::write(&wrong, "0123456789abcdef0123456789abcdef\n").unwrap();
    let out = imarl()
        .args(["join", "--connect", &endpoint, "--robots", "2"])
        .args(["--token-file", wrong.to_str().unwrap()])
        .args(["--dir", host.to_str().unwrap()])
        .output()
        .unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(stderr.contains("refused this host"), "{stderr}");
    assert!(stderr.contains("--token-file"), "{stderr}");
    // Nobody joined: the run ends on its join timeout, saying why.
    let (status, log) = finish(runner, &run_log);
    assert_eq!(status.code(), Some(1), "{log}");
    assert!(log.contains("no host joined within 4 s"), "{log}");
    assert_no_leftovers(&run);
}

#[test]
fn a_listening_run_receives_on_one_zenoh_thread() {
    // zenoh's acceptor and application runtimes hand over to its rx runtime
    // (`session::choose_runtimes`): a received batch wakes one thread, not
    // the socket's reactor and then rx. (Threads are named by runtime, the
    // workers and the blocking pool alike, so rx's workers are not counted.)
    let run = fresh_dir("hosts-threads");
    let run_log = run.join("stderr.log");
    let (_endpoint, runner) =
        listening_train(&run, "1", &["--iterations", "50", "--join-timeout", "2"]);
    let pid = runner.id();
    let mut threads = Vec::new();
    // Its session is open before its relay thread waits for hosts.
    wait_until("the run's relay thread", || {
        threads = thread_names(pid);
        threads.iter().any(|t| t == "relay")
    });
    let (status, log) = finish(runner, &run_log);
    assert_eq!(status.code(), Some(1), "nobody joined: {log}");
    assert!(
        !threads
            .iter()
            .any(|t| t.starts_with("acc-") || t.starts_with("app-")),
        "zenoh's acceptor or application runtime has threads: {threads:?}"
    );
    assert!(
        threads.iter().any(|t| t.starts_with("rx-")),
        "no zenoh rx thread accepts: {threads:?}"
    );
    assert_no_leftovers(&run);
}

#[test]
fn a_run_of_another_schema_version_is_refused_naming_both_versions() {
    use imarl_relay::zenoh::Wait;
    let dir = fresh_dir("hosts-schema");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let token = dir.join("join.token");
    let users = dir.join("users");
    imarl_relay::session::make_secret(&token, &users).unwrap();
    // A run of the next schema version: its greeting says so first.
    let other = imarl_schemas::SCHEMA_VERSION + 1;
    let session = imarl_relay::session::listen(&endpoint, &users).unwrap();
    let key = imarl_relay::keys::greeting("next");
    let reply_key = key.clone();
    let queryable = session
        .declare_queryable(&key)
        .callback(move |q| {
            let answer = format!(r#"{{"schema_version": {other}, "run_id": "next"}}"#);
            q.reply(&reply_key, answer).wait().ok();
        })
        .wait()
        .unwrap();
    let out = imarl()
        .args(["join", "--connect", &endpoint, "--robots", "0"])
        .args(["--token-file", token.to_str().unwrap()])
        .args(["--dir", dir.join("host").to_str().unwrap()])
        .output()
        .unwrap();
    drop(queryable);
    imarl_relay::session::close(&session);
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "{stderr}");
    assert!(
        stderr.contains(&format!("the run speaks schema version {other}")),
        "{stderr}"
    );
    assert!(
        stderr.contains(&format!(
            "this host speaks schema version {}",
            imarl_schemas::SCHEMA_VERSION
        )),
        "{stderr}"
    );
}

/// TCP sockets process `pid` holds: its socket descriptors found in the
/// kernel's TCP tables.
fn tcp_sockets(pid: u32) -> usize {
    let inodes: Vec<String> = std::fs::read_dir(format!("/proc/{pid}/fd"))
        .map(|d| {
            d.flatten()
                .filter_map(|e| std::fs::read_link(e.path()).ok())
                .filter_map(|l| {
                    let l = l.to_string_lossy().into_owned();
                    l.strip_prefix("socket:[")?
                        .strip_suffix(']')
                        .map(str::to_string)
                })
                .collect()
        })
        .unwrap_or_default();
    let mut tcp = 0;
    for table in ["/proc/net/tcp", "/proc/net/tcp6"] {
        let text = std::fs::read_to_string(table).unwrap_or_default();
        for line in text.lines().skip(1) {
            // The inode is the tenth column.
            if let Some(inode) = line.split_whitespace().nth(9) {
                tcp += inodes.iter().filter(|i| *i == inode).count();
            }
        }
    }
    tcp
}

/// The names of process `pid`'s threads.
fn thread_names(pid: u32) -> Vec<String> {
    std::fs::read_dir(format!("/proc/{pid}/task"))
        .map(|d| {
            d.flatten()
                .filter_map(|t| std::fs::read_to_string(t.path().join("comm")).ok())
                .map(|n| n.trim().to_string())
                .collect()
        })
        .unwrap_or_default()
}

#[test]
fn without_listen_a_run_opens_no_socket_and_no_relay_thread() {
    let dir = fresh_dir("hosts-none");
    let log = dir.join("stderr.log");
    let child = spawn(
        &[
            "train",
            "--iterations",
            "300",
            "--out",
            dir.to_str().unwrap(),
        ],
        &log,
    );
    let pid = child.id();
    // Look while it runs (processes.json is written once its children started).
    await_file(&dir.join("processes.json"));
    let (sockets, threads) = (tcp_sockets(pid), thread_names(pid));
    let (status, log) = finish(child, &log);
    assert!(status.success(), "{log}");
    assert!(!threads.is_empty(), "never saw the run's threads");
    assert_eq!(sockets, 0, "TCP sockets in a run without --listen");
    assert!(
        !threads.iter().any(|t| t.starts_with("relay")),
        "relay threads without --listen: {threads:?}"
    );
}

/// A ledger's lines.
fn ledger(dir: &Path) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("ledger.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str(l).unwrap())
        .collect()
}

/// Every entry is in the ledger once, and the summary counts the ledger.
fn assert_ledger_whole(dir: &Path) {
    let lines = ledger(dir);
    let summary = json(dir, "summary.json");
    assert_eq!(summary["entered"].as_u64(), Some(lines.len() as u64));
    let captured = lines.iter().filter(|l| l["captured"] == true).count() as u64;
    assert_eq!(summary["captured"].as_u64(), Some(captured));
    let mut humans: Vec<u64> = lines.iter().map(|l| l["human"].as_u64().unwrap()).collect();
    humans.sort_unstable();
    humans.dedup();
    assert_eq!(humans.len(), lines.len(), "a human entered twice");
}

/// Waits (bounded) until `cond` holds: a watchdog, not a timing assertion.
fn wait_until(what: &str, mut cond: impl FnMut() -> bool) {
    let deadline = Instant::now() + Duration::from_secs(120);
    while !cond() {
        assert!(Instant::now() < deadline, "timed out waiting for {what}");
        std::thread::sleep(Duration::from_millis(10));
    }
}

/// The pid of child `index` in a directory's processes.json.
fn pid_of(dir: &Path, index: usize) -> Option<u32> {
    let v: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("processes.json")).ok()?).ok()?;
    v["children"][index]["pid"].as_u64().map(|p| p as u32)
}

fn kill9(pid: u32) {
    // SAFETY: signalling a process of this test.
    unsafe { libc::kill(pid as i32, libc::SIGKILL) };
}

/// The lines of a directory's joins.jsonl for `robot`.
fn joins_of(dir: &Path, robot: u64) -> Vec<serde_json::Value> {
    std::fs::read_to_string(dir.join("joins.jsonl"))
        .unwrap_or_default()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|j| j["robot"] == robot)
        .collect()
}

/// Starts a 3-robot lockstep train of `iterations` with robot 1 remote, and
/// its host; returns (run dir, endpoint, run, host dir, host).
fn start_with_robot_1_remote(
    name: &str,
    iterations: &str,
) -> (PathBuf, String, Child, PathBuf, Child) {
    let run = fresh_dir(&format!("{name}-run"));
    let host = fresh_dir(&format!("{name}-host"));
    let (endpoint, runner) = listening_train(&run, "1", &["--iterations", iterations]);
    let joiner = join_host(&endpoint, &run, &host);
    (run, endpoint, runner, host, joiner)
}

/// `imarl join` robot 1 of the run in `run` into `host`.
fn join_host(endpoint: &str, run: &Path, host: &Path) -> Child {
    join_robots(endpoint, run, "1", host)
}

/// `imarl join` robots `robots` of the run in `run` into `host`.
fn join_robots(endpoint: &str, run: &Path, robots: &str, host: &Path) -> Child {
    spawn(
        &[
            "join",
            "--connect",
            endpoint,
            "--robots",
            robots,
            "--token-file",
            run.join("join.token").to_str().unwrap(),
            "--dir",
            host.to_str().unwrap(),
        ],
        &host.join("stderr.log"),
    )
}

#[test]
fn a_remote_agent_killed_is_restarted_by_its_host_and_nothing_is_lost() {
    let (run, _, runner, host, joiner) = start_with_robot_1_remote("hosts-kill-agent", "2000");
    wait_until("training under way", || ledger(&run).len() >= 150);
    let victim = pid_of(&host, 0).expect("the host's processes.json");
    kill9(victim);
    wait_until("a new agent for robot 1 on its host", || {
        pid_of(&host, 0).is_some_and(|p| p != victim)
    });
    let (status, log) = finish(runner, &run.join("stderr.log"));
    assert!(status.success(), "run: {status}\n{log}");
    let (status, log) = finish(joiner, &host.join("stderr.log"));
    assert!(status.success(), "join: {status}\n{log}");
    let summary = json(&run, "summary.json");
    assert_eq!(summary["iterations"], 2000);
    assert_eq!(summary["relay_gaps"], 0);
    assert_ledger_whole(&run);
    // Restarted by its host from the team's θ, not from zero.
    let starts = joins_of(&host, 1);
    assert_eq!(starts.len(), 2, "{starts:?}");
    assert!(
        starts[1]["updates_applied"].as_u64().unwrap() > 0,
        "{starts:?}"
    );
    assert_no_leftovers(&run);
    assert_no_leftovers(&host);
}

#[test]
fn a_lost_host_is_a_robot_down_the_run_goes_on_and_a_rejoin_is_taken_back() {
    // Long enough that the run outlasts a rejoin (0.2–0.9 s) after the loss:
    // the rest of the run is local and fast, and 3000 iterations sometimes
    // ended before the new host was taken back.
    let (run, endpoint, runner, host, joiner) = start_with_robot_1_remote("hosts-lost", "8000");
    wait_until("training under way", || ledger(&run).len() >= 150);
    // Robot-down: the lockstep run goes on without robot 1.
    let back_at = lose_host(&run, joiner, &host);
    let again = fresh_dir("hosts-lost-rejoin");
    let rejoined = join_host(&endpoint, &run, &again);
    let (status, log) = finish(runner, &run.join("stderr.log"));
    assert!(status.success(), "run: {status}\n{log}");
    let (status, rejoin_log) = finish(rejoined, &again.join("stderr.log"));
    assert!(status.success(), "rejoin: {status}\n{rejoin_log}");
    let summary = json(&run, "summary.json");
    assert_eq!(summary["iterations"], 8000);
    assert_eq!(summary["relay_gaps"], 0);
    assert_ledger_whole(&run);
    // The lockstep run went on (it waits for a live robot's report): the
    // supervisor declared robot 1 down on losing its host.
    assert!(log.contains("lost the host of these robots"), "{log}");
    // Taken back: robot 1 decided again after the rejoin, from the team's θ.
    assert!(
        decisions_of(&run, 1).iter().any(|&t| t > back_at),
        "robot 1 never decided after the rejoin"
    );
    assert_rejoined_from_the_teams_theta(&again);
    assert_no_leftovers(&run);
}

/// SIGKILLs a host supervisor and waits until the run has gone 100 ledger
/// entries on without it; the tick of the last entry by then.
fn lose_host(run: &Path, joiner: Child, host: &Path) -> u64 {
    kill9(joiner.id());
    let (status, _) = finish(joiner, &host.join("stderr.log"));
    assert!(!status.success());
    let before = ledger(run).len();
    wait_until("the run going on without the host", || {
        ledger(run).len() >= before + 100
    });
    ledger(run).last().unwrap()["tick"].as_u64().unwrap()
}

/// The rejoined host in `again` started robot 1's agent once, from the
/// team's θ (it applied updates it never took part in).
fn assert_rejoined_from_the_teams_theta(again: &Path) {
    let starts = joins_of(again, 1);
    assert_eq!(starts.len(), 1, "{starts:?}");
    assert!(
        starts[0]["updates_applied"].as_u64().unwrap() > 0,
        "{starts:?}"
    );
}

/// The ticks at which `robot` chose a goal.
fn decisions_of(dir: &Path, robot: u64) -> Vec<u64> {
    std::fs::read_to_string(dir.join("goals.jsonl"))
        .unwrap()
        .lines()
        .map(|l| serde_json::from_str::<serde_json::Value>(l).unwrap())
        .filter(|g| g["robot"] == robot)
        .map(|g| g["tick"].as_u64().unwrap())
        .collect()
}

/// `imarl join --robots robots` to the run in `run`, run to its end: its
/// exit code and stderr.
fn join_refused(endpoint: &str, run: &Path, robots: &str, dir: &Path) -> (Option<i32>, String) {
    let out = imarl()
        .args(["join", "--connect", endpoint, "--robots", robots])
        .args(["--token-file", run.join("join.token").to_str().unwrap()])
        .args(["--dir", dir.to_str().unwrap()])
        .output()
        .unwrap();
    (
        out.status.code(),
        String::from_utf8_lossy(&out.stderr).into_owned(),
    )
}

#[test]
fn one_of_two_hosts_lost_downs_its_robots_only_and_is_taken_back() {
    let run = fresh_dir("hosts-two-lost-run");
    let (endpoint, runner) = listening_train(&run, "1,2", &["--iterations", "3000"]);
    let (host1, host2) = (
        fresh_dir("hosts-two-lost-h1"),
        fresh_dir("hosts-two-lost-h2"),
    );
    let joiner1 = join_robots(&endpoint, &run, "1", &host1);
    let joiner2 = join_robots(&endpoint, &run, "2", &host2);
    wait_until("training under way", || ledger(&run).len() >= 150);
    // A third host may bring no robot another live host has, nor one the
    // run runs itself: refused at the greeting, exit 2, saying why.
    let (code, stderr) = join_refused(&endpoint, &run, "2", &fresh_dir("hosts-two-lost-h3"));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(
        stderr.contains("robots [2] already run on another host"),
        "{stderr}"
    );
    let (code, stderr) = join_refused(&endpoint, &run, "0", &fresh_dir("hosts-two-lost-h4"));
    assert_eq!(code, Some(2), "{stderr}");
    assert!(stderr.contains("not [0]"), "{stderr}");
    let down_at = lose_host(&run, joiner1, &host1);
    let again = fresh_dir("hosts-two-lost-rejoin");
    let rejoined = join_robots(&endpoint, &run, "1", &again);
    let (status, log) = finish(runner, &run.join("stderr.log"));
    assert!(status.success(), "run: {status}\n{log}");
    let (status, rejoin_log) = finish(rejoined, &again.join("stderr.log"));
    assert!(status.success(), "rejoin: {status}\n{rejoin_log}");
    let (status, log2) = finish(joiner2, &host2.join("stderr.log"));
    assert!(status.success(), "host 2: {status}\n{log2}");
    let summary = json(&run, "summary.json");
    assert_eq!(summary["iterations"], 3000);
    assert_eq!(summary["relay_gaps"], 0);
    assert_ledger_whole(&run);
    // Robot-down for host 1's robot only.
    let lost: Vec<&str> = log
        .lines()
        .filter(|l| l.contains("lost the host of these robots"))
        .collect();
    assert_eq!(lost.len(), 1, "{log}");
    assert!(lost[0].contains("[1]"), "{}", lost[0]);
    // Host 2 never noticed: its agent ran from start to end, deciding on
    // both sides of the loss; robot 1 decided again after the rejoin.
    assert_eq!(joins_of(&host2, 2).len(), 1);
    let (two, one) = (decisions_of(&run, 2), decisions_of(&run, 1));
    assert!(two.iter().any(|&t| t > down_at), "robot 2 stopped deciding");
    assert!(
        one.iter().any(|&t| t > down_at),
        "robot 1 never decided after the rejoin"
    );
    assert_rejoined_from_the_teams_theta(&again);
    assert_no_leftovers(&run);
    assert_no_leftovers(&host2);
    assert_no_leftovers(&again);
}
