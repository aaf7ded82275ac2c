//! Helpers for the end-to-end tests: run the real `imarl` binary in a fresh
//! directory and read what it wrote.
#![allow(dead_code)]

pub mod settling;

use serde_json::Value;
use std::path::{Path, PathBuf};
use std::process::{Command, Output};
use std::sync::atomic::{AtomicUsize, Ordering};

/// The binary under test.
pub fn imarl() -> Command {
    let mut cmd = Command::new(env!("CARGO_BIN_EXE_imarl"));
    cmd.env("RUST_LOG", "warn");
    cmd
}

/// A fresh, empty directory for one test run (under cargo's target tmp dir).
pub fn fresh_dir(name: &str) -> PathBuf {
    static COUNTER: AtomicUsize = AtomicUsize::new(0);
    let n = COUNTER.fetch_add(1, Ordering::SeqCst);
    let dir = Path::new(env!("CARGO_TARGET_TMPDIR"))
        .join("e2e")
        .join(format!("{name}-{}-{n}", std::process::id()));
    std::fs::remove_dir_all(&dir).ok();
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs `imarl args…`, panicking with its output when it fails.
pub fn run_ok(args: &[&str]) -> Output {
    let out = imarl().args(args).output().expect("cannot start imarl");
    assert!(
        out.status.success(),
        "imarl {args:?} failed: {}\nstdout: {}\nstderr: {}",
        out.status,
        String::from_utf8_lossy(&out.stdout),
        String::from_utf8_lossy(&out.stderr)
    );
    out
}

/// A run that went as planned says nothing at `RUST_LOG=warn` (a recorded
/// run's end once raced the recorder's leaving and iceoryx2 warned).
pub fn assert_no_warnings(out: &Output) {
    let stderr = String::from_utf8_lossy(&out.stderr);
    let warnings: Vec<&str> = stderr.lines().filter(|l| l.contains("WARN")).collect();
    assert!(warnings.is_empty(), "warnings: {warnings:#?}");
}

/// Reads a JSON file of a run directory.
pub fn json(dir: &Path, name: &str) -> Value {
    let text = std::fs::read_to_string(dir.join(name))
        .unwrap_or_else(|e| panic!("cannot read {}: {e}", dir.join(name).display()));
    serde_json::from_str(&text).unwrap()
}

/// The lines of a JSONL file of a run directory (none before it exists). A
/// live run appends to it: a last line without its newline is still being
/// written and is left out.
pub fn jsonl(dir: &Path, name: &str) -> Vec<Value> {
    let text = std::fs::read_to_string(dir.join(name)).unwrap_or_default();
    let whole = text.rfind('\n').map_or("", |end| &text[..end]);
    whole
        .lines()
        .map(|l| {
            serde_json::from_str(l)
                .unwrap_or_else(|e| panic!("{}: {e}: {l}", dir.join(name).display()))
        })
        .collect()
}

/// The summary without the fields that legitimately differ between runs.
pub fn comparable_summary(dir: &Path) -> Value {
    let mut s = json(dir, "summary.json");
    let o = s.as_object_mut().unwrap();
    o.remove("wall_s");
    o.remove("run_cpu_s");
    o.remove("clock_s");
    o.remove("engine");
    s
}

/// Runs `args` (a command and its flags, without `--engine` and `--out`)
/// as processes and in-process, in fresh directories; returns both.
pub fn run_on_both_engines(name: &str, args: &[&str]) -> (PathBuf, PathBuf) {
    let multi = fresh_dir(&format!("{name}-multi"));
    let inproc = fresh_dir(&format!("{name}-inproc"));
    for (dir, engine) in [(&multi, "processes"), (&inproc, "inproc")] {
        let mut all = args.to_vec();
        all.extend(["--engine", engine, "--out", dir.to_str().unwrap()]);
        run_ok(&all);
    }
    (multi, inproc)
}

/// Asserts that two runs agree: their summaries but for timing, and
/// `files` byte for byte.
pub fn assert_same_run(multi: &Path, inproc: &Path, files: &[&str]) {
    assert_eq!(comparable_summary(multi), comparable_summary(inproc));
    for file in files {
        let a = std::fs::read(multi.join(file)).unwrap();
        let b = std::fs::read(inproc.join(file)).unwrap();
        assert!(a == b, "{file} differs between processes and inproc");
    }
}

/// Asserts a run left nothing behind in shared memory or the iceoryx2 root.
pub fn assert_no_leftovers(dir: &Path) {
    let spec = json(dir, "run.json");
    let prefix = spec["ipc"]["prefix"].as_str().unwrap().to_string();
    let root = PathBuf::from(spec["ipc"]["root"].as_str().unwrap());
    let left: Vec<String> = std::fs::read_dir("/dev/shm")
        .map(|d| {
            d.flatten()
                .map(|e| e.file_name().to_string_lossy().into_owned())
                .filter(|n| n.starts_with(&prefix))
                .collect()
        })
        .unwrap_or_default();
    assert!(left.is_empty(), "left in /dev/shm: {left:?}");
    assert!(
        !root.exists(),
        "iceoryx2 root {} left behind",
        root.display()
    );
}

/// `summary.json`'s capture rate.
pub fn capture_rate(dir: &Path) -> f64 {
    json(dir, "summary.json")["capture_rate"].as_f64().unwrap()
}

/// Writes a hand-made θ checkpoint to `path`: monitoring a building is worth
/// +1, an entrance or a crossroad −1, tracking `track`, and sharing a building
/// with another robot −1.5. For tests about the runtime and about asynchrony,
/// where the equilibrium must not depend on learning.
pub fn hand_theta(path: &Path, track: f32) -> PathBuf {
    use imarl_agent::policy::{theta_index, AgentType};
    use imarl_sim::GoalType::{self, Building, Crossroad, Entrance, Track};
    let mut theta = imarl_agent::Theta::zeros();
    let own = |k: GoalType| theta_index(AgentType::Own, k, k, false);
    theta.0[own(Building)] = 1.0;
    theta.0[own(Entrance)] = -1.0;
    theta.0[own(Crossroad)] = -1.0;
    theta.0[own(Track)] = track;
    theta.0[theta_index(AgentType::Robot, Building, Building, true)] = -1.5;
    let policy = imarl_agent::Policy::from_snapshot(theta, 0.0, 1, 0);
    imarl_agent::checkpoint::save_policy(path, &policy).unwrap();
    path.to_path_buf()
}

/// Every message of a recording, per topic, in order.
pub fn messages(path: &Path) -> std::collections::BTreeMap<String, Vec<Vec<u8>>> {
    let bytes = std::fs::read(path).unwrap();
    let mut out = std::collections::BTreeMap::<String, Vec<Vec<u8>>>::new();
    for m in mcap::MessageStream::new(&bytes).unwrap() {
        let m = m.unwrap();
        out.entry(m.channel.topic.clone())
            .or_default()
            .push(m.data.into_owned());
    }
    out
}

/// A recorded message decoded (CDR, `imarl_watch::cdr`).
pub fn decoded<T: imarl_watch::cdr::Wire>(m: &[u8]) -> T {
    imarl_watch::cdr::decode(m).unwrap()
}

/// The recorder's counts (the `imarl.recording` metadata of a recording).
pub fn recording_stats(path: &Path) -> std::collections::BTreeMap<String, String> {
    imarl_watch::record::read_stats(path).unwrap()
}
