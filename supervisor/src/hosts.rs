//! Robots on other hosts, from the run's side: the supervisor spawns no
//! agent for them, waits (bounded) for hosts to bring all of them (one host
//! or several, each some of them), and treats a lost host as it treats a
//! dead agent: its robots down, the run goes on, they come back when a host
//! rejoins with them.

use anyhow::{bail, Result};
use imarl_core::spec::RunSpec;
use imarl_relay::{LinkEvent, RunHosts, RunLink};
use std::time::{Duration, Instant};
use tracing::{info, warn};

/// How long the end of a run waits for the hosts to stop their agents and
/// leave, so that they hear the simulator's stop before the links close.
const LEAVE_TIMEOUT: Duration = Duration::from_secs(3);

/// The run's links to the hosts of its remote robots.
pub(crate) struct Remote {
    link: RunLink,
    robots: Vec<usize>,
    listen: String,
    timeout_s: f64,
    join_by: Option<Instant>,
    /// The remote robots whose host is there now.
    present: Vec<usize>,
}

/// The run id of a spec: what names its iceoryx2 prefix (`imarl_<run>_`).
pub(crate) fn run_id(spec: &RunSpec) -> &str {
    spec.ipc
        .prefix
        .trim_start_matches("imarl_")
        .trim_end_matches('_')
}

impl Remote {
    /// Listens for the host when the run has remote robots.
    pub(crate) fn start(hosts: Option<&RunHosts>, spec: &RunSpec) -> Result<Option<Remote>> {
        let Some(h) = hosts else { return Ok(None) };
        let link = RunLink::listen(h, spec, run_id(spec))?;
        Ok(Some(Remote {
            link,
            robots: h.remote.clone(),
            listen: h.listen.clone(),
            timeout_s: h.join_timeout_s,
            join_by: Some(Instant::now() + Duration::from_secs_f64(h.join_timeout_s)),
            present: Vec::new(),
        }))
    }

    /// Whether robot `r` runs on another host.
    pub(crate) fn has(remote: &Option<Remote>, r: usize) -> bool {
        remote.as_ref().is_some_and(|m| m.robots.contains(&r))
    }

    /// The robots whose host was lost since the last call; an error when
    /// the hosts did not bring every remote robot in time.
    pub(crate) fn lost(&mut self, spec: &RunSpec) -> Result<Vec<usize>> {
        let mut lost = Vec::new();
        for event in self.link.poll()? {
            match event {
                LinkEvent::Joined(robots) => {
                    info!(?robots, "robots joined from another host");
                    self.present.extend(robots);
                    if self.robots.iter().all(|r| self.present.contains(r)) {
                        self.join_by = None;
                    }
                }
                LinkEvent::Lost(robots) => {
                    warn!(?robots, "lost the host of these robots");
                    self.present.retain(|r| !robots.contains(r));
                    lost.extend(robots);
                }
                // Their agents ended on the run's stop, which can reach a
                // host before this loop sees the simulator exit.
                LinkEvent::Left(robots) => {
                    info!(?robots, "the host of these robots left");
                    self.present.retain(|r| !robots.contains(r));
                }
            }
        }
        if self.join_by.is_some_and(|t| Instant::now() > t) {
            let missing: Vec<String> = self
                .robots
                .iter()
                .filter(|r| !self.present.contains(r))
                .map(usize::to_string)
                .collect();
            bail!(
                "no host joined within {} s (--join-timeout) to run robots {}: start `imarl join --connect {} --robots {} --token-file {}` on it (or several, each with some of them)",
                self.timeout_s,
                missing.join(","),
                self.listen,
                missing.join(","),
                imarl_relay::token_path(spec).display()
            );
        }
        Ok(lost)
    }

    /// Ends the links once the hosts left (or a short wait passed); returns
    /// the batches their streams skipped and the bytes relayed.
    pub(crate) fn finish(mut self) -> Result<(u64, u64)> {
        let present = std::mem::take(&mut self.present);
        if !present.is_empty() && !self.link.await_leave(LEAVE_TIMEOUT, present) {
            warn!(
                "a host did not leave within {} s of the run's end",
                LEAVE_TIMEOUT.as_secs()
            );
        }
        let (gaps, bytes) = (self.link.gaps(), self.link.bytes());
        self.link.close()?;
        Ok((gaps, bytes))
    }
}
