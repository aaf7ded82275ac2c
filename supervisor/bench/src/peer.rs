//! The other side of a two-process measurement: this binary started again
//! with `--role …`, and the isolated iceoryx2 run both sides share.

use anyhow::{anyhow, bail, Context, Result};
use clap::{Args, ValueEnum};
use imarl_ipc::resources::remove_run_resources;
use imarl_ipc::RunIpc;
use std::io::Read;
use std::path::PathBuf;
use std::process::{Child, Command, ExitStatus, Stdio};
use std::sync::atomic::{AtomicU32, Ordering};
use std::thread::JoinHandle;
use std::time::{Duration, Instant};

/// A peer's command line (hidden from `--help`).
#[derive(Debug, Clone, Args)]
pub struct PeerArgs {
    /// Run as this peer.
    #[arg(long, value_enum, hide = true)]
    pub role: Option<Role>,
    /// The measurement's iceoryx2 run id.
    #[arg(long, hide = true)]
    pub id: Option<String>,
    /// Which subscriber this peer is.
    #[arg(long, hide = true, default_value_t = 0)]
    pub index: usize,
    /// Pin to this core (busy-poll only).
    #[arg(long, hide = true)]
    pub core: Option<usize>,
    /// The Unix socket to connect to.
    #[arg(long, hide = true)]
    pub socket: Option<PathBuf>,
    /// Sleep in the event listener itself instead of a WaitSet.
    #[arg(long, hide = true)]
    pub blocking: bool,
}

/// What a peer does.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum Role {
    /// Answers pings over iceoryx2, sleeping on a WaitSet between them.
    IceEventPong,
    /// Answers pings over iceoryx2, busy-polling on a pinned core.
    IcePollPong,
    /// Answers pings over a Unix socket.
    UdsPong,
    /// One sleeping subscriber of the iceoryx2 fan-out.
    IceFanoutSub,
    /// One sleeping subscriber of the Unix-socket fan-out.
    UdsFanoutSub,
}

/// Runs this process as a peer.
pub fn run(role: Role, args: &PeerArgs) -> Result<()> {
    let id = || args.id.clone().ok_or_else(|| anyhow!("--id is required"));
    let socket = || {
        args.socket
            .clone()
            .ok_or_else(|| anyhow!("--socket is required"))
    };
    match role {
        Role::IceEventPong => crate::ipc_event::pong(&id()?),
        Role::IcePollPong => crate::ipc_poll::pong(&id()?, args.core.unwrap_or(1)),
        Role::UdsPong => crate::ipc_uds::pong(&socket()?),
        Role::IceFanoutSub => crate::fanout_ice::subscriber(&id()?, args.index, args.blocking),
        Role::UdsFanoutSub => crate::fanout_uds::subscriber(&socket()?),
    }
}

/// How long a peer may go without hearing from the measurement before it
/// gives up (so no peer outlives a crashed bench for long).
pub const PEER_IDLE: Duration = Duration::from_secs(10);

/// A running peer process; killed if dropped while still running.
pub struct Peer {
    child: Child,
    stdout: Option<JoinHandle<String>>,
}

impl Peer {
    /// Starts this binary as `role` with `extra` arguments; its stdout is collected.
    pub fn spawn(role: Role, extra: &[&str]) -> Result<Peer> {
        let exe = std::env::current_exe().context("cannot find this binary")?;
        let name = role
            .to_possible_value()
            .map(|v| v.get_name().to_string())
            .ok_or_else(|| anyhow!("role {role:?} has no name"))?;
        let mut child = Command::new(exe)
            .arg("--role")
            .arg(name)
            .args(extra)
            .stdin(Stdio::null())
            .stdout(Stdio::piped())
            .stderr(Stdio::inherit())
            .spawn()
            .with_context(|| format!("cannot start peer {role:?}"))?;
        let mut out = child
            .stdout
            .take()
            .ok_or_else(|| anyhow!("peer has no stdout"))?;
        let stdout = std::thread::spawn(move || {
            let mut text = String::new();
            out.read_to_string(&mut text).ok();
            text
        });
        Ok(Peer {
            child,
            stdout: Some(stdout),
        })
    }

    /// Fails if the peer has exited (it should still be running).
    pub fn check_running(&mut self) -> Result<()> {
        match self.child.try_wait()? {
            Some(status) => bail!("peer exited early ({status})"),
            None => Ok(()),
        }
    }

    /// Waits up to `timeout` for the peer to exit successfully; returns its stdout.
    pub fn finish(mut self, timeout: Duration) -> Result<String> {
        let status = self.wait(timeout)?;
        let text = self
            .stdout
            .take()
            .map(|h| h.join().unwrap_or_default())
            .unwrap_or_default();
        if !status.success() {
            bail!("peer failed ({status})");
        }
        Ok(text)
    }

    fn wait(&mut self, timeout: Duration) -> Result<ExitStatus> {
        let deadline = Instant::now() + timeout;
        loop {
            if let Some(status) = self.child.try_wait()? {
                return Ok(status);
            }
            if Instant::now() > deadline {
                self.child.kill().ok();
                self.child.wait().ok();
                bail!("peer did not exit within {timeout:?}");
            }
            std::thread::sleep(Duration::from_millis(2));
        }
    }
}

impl Drop for Peer {
    fn drop(&mut self) {
        if let Ok(None) = self.child.try_wait() {
            self.child.kill().ok();
            self.child.wait().ok();
        }
    }
}

/// An isolated iceoryx2 run for one measurement; its shared memory and
/// files are removed when dropped.
pub struct BenchIpc {
    /// The run id (give it to the peers with `--id`).
    pub id: String,
    /// The isolation.
    pub ipc: RunIpc,
}

impl BenchIpc {
    /// A fresh run id for measurement `kind` with room for `robots` peers.
    /// Its root holds this process's pid as `supervisor.pid`, so that if the
    /// bench is killed, the next `imarl` run cleans what it left.
    pub fn fresh(kind: &str, robots: usize) -> Result<BenchIpc> {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let nanos = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map_or(0, |d| d.subsec_nanos());
        let id = format!("bench{kind}{:x}{n}{:x}", std::process::id(), nanos & 0xfff);
        let ipc = RunIpc::fresh(&id, robots);
        std::fs::create_dir_all(&ipc.root)
            .with_context(|| format!("cannot create {}", ipc.root.display()))?;
        std::fs::write(
            ipc.root.join("supervisor.pid"),
            std::process::id().to_string(),
        )?;
        Ok(BenchIpc { id, ipc })
    }

    /// A peer's view of the run `id` (same prefix and root).
    pub fn join(id: &str, robots: usize) -> RunIpc {
        RunIpc::fresh(id, robots)
    }
}

impl Drop for BenchIpc {
    fn drop(&mut self) {
        remove_run_resources(&self.ipc);
    }
}

/// A fresh Unix-socket path for measurement `kind` (removed when dropped).
pub struct SocketPath(pub PathBuf);

impl SocketPath {
    /// A path in the temp directory unique to this process and call.
    pub fn fresh(kind: &str) -> SocketPath {
        static COUNTER: AtomicU32 = AtomicU32::new(0);
        let n = COUNTER.fetch_add(1, Ordering::Relaxed);
        let path = std::env::temp_dir().join(format!(
            "imarl-bench-{kind}-{}-{n}.sock",
            std::process::id()
        ));
        std::fs::remove_file(&path).ok();
        SocketPath(path)
    }

    /// The path as a peer argument.
    pub fn arg(&self) -> Result<&str> {
        self.0
            .to_str()
            .ok_or_else(|| anyhow!("socket path {} is not UTF-8", self.0.display()))
    }
}

impl Drop for SocketPath {
    fn drop(&mut self) {
        std::fs::remove_file(&self.0).ok();
    }
}
