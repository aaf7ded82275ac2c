//! The crate split as the binaries see it: the agent binary holds the agent's
//! code and nothing of the view, plotting, recording or zenoh crates. Read from the
//! binaries' own line tables (the release profile keeps them), with the
//! `imarl` binary, which links every crate, as the control.

/// Crates an agent never runs: the view, plotting, recording, and zenoh
/// (only the `imarl` binary relays between hosts; `imarl join` starts the
/// same `imarl-agent` on a robot host).
const NOT_IN_AN_AGENT: [&str; 6] = [
    "ratatui",
    "crossterm",
    "mcap",
    "plotters",
    "indicatif",
    "zenoh",
];

/// Whether the binary's bytes name a source file of the crate `name`
/// (`…/name-1.2.3/src/…` in cargo's registry).
fn names_crate(binary: &[u8], name: &str) -> bool {
    let needle = format!("/{name}-");
    binary.windows(needle.len()).enumerate().any(|(i, w)| {
        w == needle.as_bytes()
            && binary
                .get(i + needle.len())
                .is_some_and(|c| c.is_ascii_digit())
    })
}

#[test]
fn the_agent_binary_links_no_view_plotting_recording_or_zenoh_crate() {
    let agent = std::fs::read(env!("CARGO_BIN_EXE_imarl-agent")).unwrap();
    let imarl = std::fs::read(env!("CARGO_BIN_EXE_imarl")).unwrap();
    // The control: the full binary names them all, and the agent names the
    // crates it does run, so a binary without line tables cannot pass.
    for name in NOT_IN_AN_AGENT {
        assert!(names_crate(&imarl, name), "imarl names no {name}");
    }
    assert!(
        names_crate(&agent, "iceoryx2"),
        "imarl-agent names no iceoryx2"
    );
    for name in NOT_IN_AN_AGENT {
        assert!(!names_crate(&agent, name), "imarl-agent links {name}");
    }
}
