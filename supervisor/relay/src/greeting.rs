//! The greeting: a host asks the run (a zenoh query) for what it needs to
//! run its robots' agents, the run spec and the scene, instead of sharing a
//! directory. Both sides say their schema version first and refuse a peer
//! of another one by naming both.

use imarl_core::spec::RunSpec;
use imarl_schemas::SCHEMA_VERSION;
use serde::{Deserialize, Serialize};

/// What a host says when it asks.
#[derive(Debug, Clone, PartialEq, Eq, Serialize, Deserialize)]
pub struct Ask {
    /// The host's schema version.
    pub schema_version: u32,
    /// The robots it brings.
    pub robots: Vec<usize>,
}

/// The first fields of every greeting, whatever its version: read before
/// the rest, which another version may lay out differently.
#[derive(Debug, Clone, PartialEq, Eq, Deserialize)]
pub struct Head {
    /// The run's schema version.
    pub schema_version: u32,
}

/// The run's answer.
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct Greeting {
    /// The run's schema version.
    pub schema_version: u32,
    /// The run id (its keys' second segment).
    pub run_id: String,
    /// The run spec, as the run's own children read it.
    pub spec: RunSpec,
    /// The scene file's text when the scene is a file (a host has none).
    pub scene_text: Option<String>,
}

/// Why a peer is refused, in words for its user.
pub fn version_mismatch(run: u32, host: u32) -> String {
    format!(
        "schema version mismatch: the run speaks schema version {run}, this host speaks schema version {host}; run the same imarl on both"
    )
}

/// The run's verdict on an ask, given the robots whose agents run elsewhere
/// (`remote`) and those a live host already brings (`taken`): a host brings
/// some of the remote robots, none another host has. `Err` is the refusal's
/// text.
pub fn judge(ask: &Ask, remote: &[usize], taken: &[usize]) -> Result<(), String> {
    if ask.schema_version != SCHEMA_VERSION {
        return Err(version_mismatch(SCHEMA_VERSION, ask.schema_version));
    }
    let mut asked = ask.robots.clone();
    asked.sort_unstable();
    let mut wanted = remote.to_vec();
    wanted.sort_unstable();
    let foreign: Vec<usize> = asked
        .iter()
        .copied()
        .filter(|r| !wanted.contains(r))
        .collect();
    if asked.is_empty() || !foreign.is_empty() {
        return Err(format!(
            "this run waits for robots {wanted:?} on other hosts, not {foreign:?} (--robots must be some of the run's --remote-robots)"
        ));
    }
    let busy: Vec<usize> = asked
        .iter()
        .copied()
        .filter(|r| taken.contains(r))
        .collect();
    if !busy.is_empty() {
        return Err(format!(
            "robots {busy:?} already run on another host of this run (each robot on one host; the run waits for {:?})",
            wanted.iter().filter(|r| !taken.contains(r)).collect::<Vec<_>>()
        ));
    }
    Ok(())
}

/// A host's verdict on the run's answer: `Err` is the refusal's text.
pub fn check_answer(bytes: &[u8]) -> Result<Greeting, String> {
    let head: Head = serde_json::from_slice(bytes)
        .map_err(|e| format!("the run's greeting is not one imarl understands: {e}"))?;
    if head.schema_version != SCHEMA_VERSION {
        return Err(version_mismatch(head.schema_version, SCHEMA_VERSION));
    }
    serde_json::from_slice(bytes).map_err(|e| format!("malformed greeting from the run: {e}"))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_peer_of_another_schema_is_refused_naming_both_versions() {
        let ask = Ask {
            schema_version: SCHEMA_VERSION + 1,
            robots: vec![1],
        };
        let refusal = judge(&ask, &[1], &[]).unwrap_err();
        assert!(refusal.contains(&format!("run speaks schema version {SCHEMA_VERSION}")));
        assert!(refusal.contains(&format!(
            "host speaks schema version {}",
            SCHEMA_VERSION + 1
        )));
        let old = format!(
            r#"{{"schema_version": {}, "layout": "older"}}"#,
            SCHEMA_VERSION - 1
        );
        let refusal = check_answer(old.as_bytes()).unwrap_err();
        assert!(refusal.contains(&format!("run speaks schema version {}", SCHEMA_VERSION - 1)));
        assert!(refusal.contains(&format!("host speaks schema version {SCHEMA_VERSION}")));
    }

    #[test]
    fn a_host_brings_some_remote_robots_that_no_other_host_has() {
        let ask = |robots: Vec<usize>| Ask {
            schema_version: SCHEMA_VERSION,
            robots,
        };
        assert!(judge(&ask(vec![2, 0]), &[0, 2], &[]).is_ok());
        assert!(judge(&ask(vec![0]), &[0, 2], &[]).is_ok());
        assert!(judge(&ask(vec![2]), &[0, 2], &[0]).is_ok());
        let foreign = judge(&ask(vec![0, 1, 2]), &[0, 2], &[]).unwrap_err();
        assert!(foreign.contains("not [1]"), "{foreign}");
        assert!(judge(&ask(vec![]), &[0, 2], &[]).is_err());
        let taken = judge(&ask(vec![0, 2]), &[0, 2], &[2]).unwrap_err();
        assert!(
            taken.contains("robots [2] already run on another host"),
            "{taken}"
        );
    }
}
