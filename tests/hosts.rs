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

/// A lockstep train of 3 robots with `remote` on a joined host; returns the
/// run's directory after both processes succeeded.
fn train_across_hosts(name: &str, remote: &str, seed: &str) -> PathBuf {
    let run = fresh_dir(&format!("{name}-run"));
    let host = fresh_dir(&format!("{name}-host"));
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let run_log = run.join("stderr.log");
    let host_log = host.join("stderr.log");
    let runner = spawn(
        &[
            "train",
            "--iterations",
            "150",
            "--seed",
            seed,
            "--out",
            run.to_str().unwrap(),
            "--listen",
            &endpoint,
            "--remote-robots",
            remote,
        ],
        &run_log,
    );
    let token = run.join("join.token");
    await_file(&token);
    // The control of the plain-run test: listening, the run holds a socket.
    assert!(
        tcp_sockets(runner.id()) > 0,
        "a listening run holds no TCP socket"
    );
    let joiner = spawn(
        &[
            "join",
            "--connect",
            &endpoint,
            "--robots",
            remote,
            "--token-file",
            token.to_str().unwrap(),
            "--dir",
            host.to_str().unwrap(),
        ],
        &host_log,
    );
    let (status, log) = finish(runner, &run_log);
    assert!(status.success(), "run: {status}\n{log}");
    let (status, log) = finish(joiner, &host_log);
    assert!(status.success(), "join: {status}\n{log}");
    assert_no_leftovers(&run);
    assert_no_leftovers(&host);
    run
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
    let run = train_across_hosts("hosts-one", "1", "11");
    assert_equals_inproc(&run, "11");
}

#[test]
fn lockstep_with_every_robot_on_another_host_equals_inproc() {
    let run = train_across_hosts("hosts-all", "0,1,2", "12");
    assert_equals_inproc(&run, "12");
}

#[test]
fn a_host_with_a_wrong_token_is_refused_and_the_run_gives_up_in_time() {
    let run = fresh_dir("hosts-token-run");
    let host = fresh_dir("hosts-token-host");
    let endpoint = format!("tcp/127.0.0.1:{}", free_port());
    let run_log = run.join("stderr.log");
    let runner = spawn(
        &[
            "train",
            "--iterations",
            "50",
            "--out",
            run.to_str().unwrap(),
            "--listen",
            &endpoint,
            "--remote-robots",
            "2",
            "--join-timeout",
            "4",
        ],
        &run_log,
    );
    await_file(&run.join("join.token"));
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
