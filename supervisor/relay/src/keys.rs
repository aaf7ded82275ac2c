//! zenoh key expressions of a run: every relayed stream's key carries the
//! run id, the schema version and the host (`imarl/<run>/s<V>/stream/<host>/…`),
//! so a peer of another run or schema never matches one and each host gets
//! only its own stream; only the greeting, which must reach a peer of another
//! version to refuse it by name, carries no version.

use crate::pump::Stream;
use imarl_schemas::SCHEMA_VERSION;

/// The keys of one run at this build's schema version.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunKeys {
    /// The run id (the part of the iceoryx2 prefix that names the run).
    pub run_id: String,
}

/// The name of a host in keys: its robots, sorted, joined by `-` (hosts of
/// one run bring disjoint robots, so this names one host).
fn host_name(robots: &[usize]) -> String {
    let mut sorted = robots.to_vec();
    sorted.sort_unstable();
    let list: Vec<String> = sorted.iter().map(usize::to_string).collect();
    list.join("-")
}

impl RunKeys {
    /// The keys of run `run_id`.
    pub fn new(run_id: &str) -> Self {
        RunKeys {
            run_id: run_id.to_string(),
        }
    }

    /// `imarl/<run>/s<V>`: the root of every versioned key.
    fn root(&self) -> String {
        format!("imarl/{}/s{SCHEMA_VERSION}", self.run_id)
    }

    /// The key the run's batches to the host of `robots` travel on: one key
    /// per host, so a host receives only what its own robots need.
    pub fn to_host(&self, robots: &[usize]) -> String {
        format!("{}/stream/{}/to-host", self.root(), host_name(robots))
    }

    /// The key the batches of the host of `robots` to the run travel on.
    pub fn to_run(&self, robots: &[usize]) -> String {
        format!("{}/stream/{}/to-run", self.root(), host_name(robots))
    }

    /// The run's side of the link to the host of `robots`.
    pub fn run_stream(&self, robots: &[usize]) -> Stream {
        Stream {
            out: self.to_host(robots),
            into: self.to_run(robots),
        }
    }

    /// The host's side of its link to the run.
    pub fn host_stream(&self, robots: &[usize]) -> Stream {
        Stream {
            out: self.to_run(robots),
            into: self.to_host(robots),
        }
    }

    /// The liveliness token of the host that runs `robots`.
    pub fn host(&self, robots: &[usize]) -> String {
        format!("{}/host/{}", self.root(), host_name(robots))
    }

    /// The token the host of `robots` declares just before it goes because
    /// its agents ended: its going is then a leave, not a loss.
    pub fn host_leaving(&self, robots: &[usize]) -> String {
        format!("{}/leaving", self.host(robots))
    }

    /// Every host's tokens, both kinds: one subscriber sees them in the
    /// order a host declared them.
    pub fn any_host(&self) -> String {
        format!("{}/host/**", self.root())
    }

    /// The robots of a leaving token made by [`RunKeys::host_leaving`].
    pub fn leaving_of(&self, key: &str) -> Option<Vec<usize>> {
        self.robots_of(key.strip_suffix("/leaving")?)
    }

    /// The robots of a host token made by [`RunKeys::host`].
    pub fn robots_of(&self, key: &str) -> Option<Vec<usize>> {
        let prefix = format!("{}/host/", self.root());
        key.strip_prefix(&prefix)?
            .split('-')
            .map(|r| r.parse().ok())
            .collect()
    }

    /// The run's liveliness token for the host that runs `robots`: declared
    /// once the run relays for them, gone when the run is.
    pub fn link(&self, robots: &[usize]) -> String {
        format!("{}/link/{}", self.root(), host_name(robots))
    }
}

/// The greeting of any run: not versioned, so that a host of another schema
/// still reaches it and is told both versions.
pub fn greeting(run_id: &str) -> String {
    format!("imarl/{run_id}/greeting")
}

/// The greeting of whichever run listens where a host connects.
pub const ANY_GREETING: &str = "imarl/*/greeting";

/// The run id of a greeting key.
pub fn run_of_greeting(key: &str) -> Option<&str> {
    key.strip_prefix("imarl/")?.strip_suffix("/greeting")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keys_carry_the_run_the_schema_and_the_host_and_give_back_what_they_name() {
        let k = RunKeys::new("ab12");
        assert_eq!(
            k.to_host(&[2, 0]),
            format!("imarl/ab12/s{SCHEMA_VERSION}/stream/0-2/to-host")
        );
        let (run, host) = (k.run_stream(&[1]), k.host_stream(&[1]));
        assert_eq!(
            (run.out.as_str(), run.into.as_str()),
            (host.into.as_str(), host.out.as_str())
        );
        assert_ne!(k.to_run(&[1]), k.to_run(&[2]));
        assert_ne!(k.to_run(&[1]), RunKeys::new("other").to_run(&[1]));
        assert_eq!(k.robots_of(&k.host(&[2, 0])), Some(vec![0, 2]));
        assert_eq!(k.leaving_of(&k.host_leaving(&[2, 0])), Some(vec![0, 2]));
        assert_eq!(k.robots_of(&k.host_leaving(&[2, 0])), None);
        assert_eq!(k.leaving_of(&k.host(&[2, 0])), None);
        assert_eq!(run_of_greeting(&greeting("ab12")), Some("ab12"));
    }
}
