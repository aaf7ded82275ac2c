//! The zenoh sessions of a link: the run listens on the one address it is
//! given and accepts only hosts that present its join secret (zenoh's own
//! user/password authentication); a host connects there. Scouting is off on
//! both: no multicast, no gossip, nothing but the named address.

use crate::zerror::ZenohContext as _;
use anyhow::{anyhow, Context, Result};
use std::path::Path;
use std::time::Duration;
use zenoh::{Config, Session, Wait};

/// The user name hosts authenticate as; the secret is the password.
pub const USER: &str = "imarl";

/// A link that has not carried a keep-alive for this long is closed, so a
/// host whose network path is cut is seen gone within it (zenoh's 10 s
/// default is longer than the robot-down promise of 2 s).
pub const LEASE: Duration = Duration::from_millis(1000);

/// Where zenoh's runtimes are chosen: its environment variable, read once
/// at its first use (there is no API for it).
const RUNTIME_ENV: &str = "ZENOH_RUNTIME";

/// The runtimes a relaying process wants. A TCP link's socket is registered
/// with the reactor of the runtime that opened it (zenoh's acceptor on the
/// run, its application runtime on a host), while the receiving task runs
/// on the rx runtime: every batch received woke two threads, the reactor's
/// and rx's. Handing both over to rx makes that one. One rx worker: this
/// process relays a few streams, and a second worker is only woken to steal
/// work from the first.
const RUNTIMES: &str = "(app: (handover: rx), acc: (handover: rx), rx: (worker_threads: 1))";

/// Chooses zenoh's runtimes ([`RUNTIMES`]) unless the user set
/// `ZENOH_RUNTIME`. Call it first thing in a process that will relay, while
/// it has one thread: the environment is not safe to write beside readers.
pub fn choose_runtimes() {
    if std::env::var_os(RUNTIME_ENV).is_none() {
        std::env::set_var(RUNTIME_ENV, RUNTIMES);
    }
}

fn set(config: &mut Config, key: &str, json5: &str) -> Result<()> {
    config
        .insert_json5(key, json5)
        .with_zenoh_context(|| format!("zenoh config {key} = {json5}"))
}

fn common(mode: &str) -> Result<Config> {
    let mut c = Config::default();
    set(&mut c, "mode", &format!("{mode:?}"))?;
    set(&mut c, "scouting/multicast/enabled", "false")?;
    set(&mut c, "scouting/gossip/enabled", "false")?;
    set(
        &mut c,
        "transport/link/tx/lease",
        &LEASE.as_millis().to_string(),
    )?;
    set(&mut c, "transport/link/tx/keep_alive", "4")?;
    // The low-latency transport writes a put to the socket on the caller's
    // thread instead of handing it to zenoh's tx thread: one wake less per
    // batch. It has no priorities (qos off), and we use one; it does not
    // fragment, so batches stay under 64 KiB (`wire::MAX_BATCH_BYTES`).
    set(&mut c, "transport/unicast/qos/enabled", "false")?;
    set(&mut c, "transport/unicast/lowlatency", "true")?;
    Ok(c)
}

/// A `tcp/HOST:PORT` endpoint, checked before zenoh sees it.
pub fn check_endpoint(endpoint: &str) -> Result<()> {
    let addr = endpoint
        .strip_prefix("tcp/")
        .ok_or_else(|| anyhow!("{endpoint:?}: an endpoint is tcp/HOST:PORT"))?;
    let (host, port) = addr
        .rsplit_once(':')
        .ok_or_else(|| anyhow!("{endpoint:?}: an endpoint is tcp/HOST:PORT"))?;
    if host.is_empty() || port.parse::<u16>().is_err() {
        return Err(anyhow!("{endpoint:?}: an endpoint is tcp/HOST:PORT"));
    }
    Ok(())
}

/// The run's session: listens on `endpoint` only, authenticates hosts
/// against the user file `users` (`imarl:<secret>`).
pub fn listen(endpoint: &str, users: &Path) -> Result<Session> {
    check_endpoint(endpoint)?;
    let mut c = common("peer")?;
    set(&mut c, "listen/endpoints", &format!("[{endpoint:?}]"))?;
    // Connect to nobody: hosts come to the run.
    set(&mut c, "connect/endpoints", "[]")?;
    set(
        &mut c,
        "transport/auth/usrpwd/dictionary_file",
        &format!("{:?}", users.to_string_lossy()),
    )?;
    zenoh::open(c)
        .wait()
        .with_zenoh_context(|| format!("cannot listen on {endpoint}"))
}

/// A host's session to the run at `endpoint`, presenting `secret`. Fails at
/// once when the run is not there or refuses the secret.
pub fn connect(endpoint: &str, secret: &str) -> Result<Session> {
    check_endpoint(endpoint)?;
    let mut c = common("client")?;
    set(&mut c, "connect/endpoints", &format!("[{endpoint:?}]"))?;
    set(&mut c, "listen/endpoints", "[]")?;
    set(&mut c, "transport/auth/usrpwd/user", &format!("{USER:?}"))?;
    set(
        &mut c,
        "transport/auth/usrpwd/password",
        &format!("{secret:?}"),
    )?;
    zenoh::open(c)
        .wait()
        .with_zenoh_context(|| format!("cannot connect to the run at {endpoint}"))
}

/// Closes a session, sending what it still holds.
pub fn close(session: &Session) {
    session.close().wait().ok();
}

/// Makes a fresh join secret, writes it to `token` and the run's user file
/// `users`, both readable by their owner only.
pub fn make_secret(token: &Path, users: &Path) -> Result<String> {
    let mut bytes = [0u8; 16];
    std::fs::File::open("/dev/urandom")
        .and_then(|mut f| std::io::Read::read_exact(&mut f, &mut bytes))
        .context("cannot read /dev/urandom for a join secret")?;
    let secret: String = bytes.iter().map(|b| format!("{b:02x}")).collect();
    write_private(token, format!("{secret}\n").as_bytes())?;
    write_private(users, format!("{USER}:{secret}\n").as_bytes())?;
    Ok(secret)
}

/// Reads a join secret written by [`make_secret`].
pub fn read_secret(token: &Path) -> Result<String> {
    let text = std::fs::read_to_string(token)
        .with_context(|| format!("cannot read the join token {}", token.display()))?;
    let secret = text.trim();
    if secret.is_empty() || secret.contains(char::is_whitespace) {
        return Err(anyhow!(
            "join token {}: one word expected (the run writes DIR/join.token)",
            token.display()
        ));
    }
    Ok(secret.to_string())
}

/// Writes a file only its owner can read, atomically.
fn write_private(path: &Path, bytes: &[u8]) -> Result<()> {
    use std::io::Write;
    use std::os::unix::fs::OpenOptionsExt;
    let tmp = path.with_extension("tmp");
    let mut f = std::fs::OpenOptions::new()
        .write(true)
        .create(true)
        .truncate(true)
        .mode(0o600)
        .open(&tmp)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    f.write_all(bytes)
        .with_context(|| format!("cannot write {}", tmp.display()))?;
    std::fs::rename(&tmp, path).with_context(|| format!("cannot write {}", path.display()))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_tcp_host_port_endpoints_pass() {
        assert!(check_endpoint("tcp/127.0.0.1:7447").is_ok());
        for bad in [
            "127.0.0.1:7447",
            "udp/1.2.3.4:5",
            "tcp/:5",
            "tcp/host:x",
            "tcp/host",
        ] {
            assert!(check_endpoint(bad).is_err(), "{bad}");
        }
    }
}
