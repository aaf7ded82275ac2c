//! zenoh key expressions of a run: every relayed service's key carries the
//! run id and the schema version (`imarl/<run>/s<V>/<service>`), so a peer of
//! another run or schema never matches one; only the greeting, which must
//! reach a peer of another version to refuse it by name, carries no version.

use imarl_schemas::SCHEMA_VERSION;

/// The keys of one run at this build's schema version.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct RunKeys {
    /// The run id (the part of the iceoryx2 prefix that names the run).
    pub run_id: String,
}

/// Every iceoryx2 service name starts with this; it is left out of keys.
const SERVICE_PREFIX: &str = "imarl/";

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

    /// The key a service's samples or notifications travel on.
    pub fn service(&self, service: &str) -> String {
        let tail = service.strip_prefix(SERVICE_PREFIX).unwrap_or(service);
        format!("{}/svc/{tail}", self.root())
    }

    /// The service of a key made by [`RunKeys::service`].
    pub fn service_of(&self, key: &str) -> Option<String> {
        let prefix = format!("{}/svc/", self.root());
        key.strip_prefix(&prefix)
            .map(|tail| format!("{SERVICE_PREFIX}{tail}"))
    }

    /// Everything one side of a link subscribes to.
    pub fn all_services(&self) -> String {
        format!("{}/svc/**", self.root())
    }

    /// The liveliness token of the host that runs `robots`.
    pub fn host(&self, robots: &[usize]) -> String {
        let list: Vec<String> = robots.iter().map(usize::to_string).collect();
        format!("{}/host/{}", self.root(), list.join("-"))
    }

    /// Every host's liveliness token.
    pub fn any_host(&self) -> String {
        format!("{}/host/*", self.root())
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
        let list: Vec<String> = robots.iter().map(usize::to_string).collect();
        format!("{}/link/{}", self.root(), list.join("-"))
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
    fn keys_carry_the_run_and_the_schema_and_give_back_what_they_name() {
        let k = RunKeys::new("ab12");
        let key = k.service("imarl/robot/2/call");
        assert_eq!(
            key,
            format!("imarl/ab12/s{SCHEMA_VERSION}/svc/robot/2/call")
        );
        assert_eq!(k.service_of(&key).as_deref(), Some("imarl/robot/2/call"));
        assert_eq!(RunKeys::new("other").service_of(&key), None);
        assert_eq!(k.robots_of(&k.host(&[0, 2])), Some(vec![0, 2]));
        assert_eq!(run_of_greeting(&greeting("ab12")), Some("ab12"));
    }
}
