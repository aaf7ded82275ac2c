//! What every imarl process sets up first: logging and iceoryx2's global
//! config.

/// Logs to stderr (`RUST_LOG`, default `warn`) and sets iceoryx2's global
/// config up quietly.
pub fn init_process() {
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new("warn"))
        // A run that listens for robot hosts is a zenoh peer with gossip off,
        // and zenoh warns at every start that it then cannot de-duplicate
        // data crossing between peer regions. Robot hosts are the run's
        // clients, never peers of each other, so there is one path and
        // nothing to de-duplicate: the warning says nothing about the run.
        .add_directive(
            "zenoh::net::routing::hat::peer=error"
                .parse()
                .expect("a valid log directive"),
        );
    tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .init();
    // iceoryx2 falls back to its global config where a node's own is not
    // known (cleaning a dead node whose details are gone) and then warns,
    // once, that no config file was loaded. Every node of ours carries the
    // run's config, so that fallback says nothing about the run: set it up
    // here, quietly.
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Error);
    let _ = iceoryx2::config::Config::global_config();
    iceoryx2::prelude::set_log_level(iceoryx2::prelude::LogLevel::Warn);
}
