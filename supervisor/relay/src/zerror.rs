//! zenoh's errors with their cause kept. `zenoh::Error` is a boxed
//! `dyn Error`, which anyhow's `Context` does not take; flattened into a
//! message, its source chain is lost. This keeps it, so a user reads what
//! the relay was doing, then what zenoh said and why.

use std::fmt::Display;

/// `context` for zenoh's results.
pub(crate) trait ZenohContext<T> {
    /// Wraps zenoh's error in `what`, keeping it as the cause.
    fn zenoh_context<C: Display + Send + Sync + 'static>(self, what: C) -> anyhow::Result<T>;
    /// As [`ZenohContext::zenoh_context`], `what` made only on an error.
    fn with_zenoh_context<C: Display + Send + Sync + 'static>(
        self,
        what: impl FnOnce() -> C,
    ) -> anyhow::Result<T>;
}

impl<T> ZenohContext<T> for Result<T, zenoh::Error> {
    fn zenoh_context<C: Display + Send + Sync + 'static>(self, what: C) -> anyhow::Result<T> {
        self.map_err(|e| anyhow::Error::from_boxed(e).context(what))
    }

    fn with_zenoh_context<C: Display + Send + Sync + 'static>(
        self,
        what: impl FnOnce() -> C,
    ) -> anyhow::Result<T> {
        self.map_err(|e| anyhow::Error::from_boxed(e).context(what()))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_cause_stays_under_the_context() {
        let zenoh: Result<(), zenoh::Error> = Err("connection refused".into());
        let e = zenoh.zenoh_context("cannot connect").unwrap_err();
        assert_eq!(e.to_string(), "cannot connect");
        let chain: Vec<String> = e.chain().map(|c| c.to_string()).collect();
        assert_eq!(chain, ["cannot connect", "connection refused"]);
        assert_eq!(format!("{e:#}"), "cannot connect: connection refused");
    }
}
