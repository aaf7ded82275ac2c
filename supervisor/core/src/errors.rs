//! Exit codes, and the marker that makes an error "bad input" (exit code 2).
//!
//! | code | meaning |
//! |---|---|
//! | 0 | success |
//! | 1 | runtime failure (a process died beyond its restart policy, IPC failed) |
//! | 2 | bad input: command line, scene, config, checkpoint, output directory |

/// Exit code of a successful run.
pub const SUCCESS: u8 = 0;
/// Exit code of a runtime failure.
pub const RUNTIME_FAILURE: u8 = 1;
/// Exit code of bad input.
pub const BAD_INPUT: u8 = 2;

/// Wraps an error caused by the user's input; the CLI exits with code 2.
#[derive(Debug, thiserror::Error)]
#[error("{0:#}")]
pub struct BadInput(pub anyhow::Error);

/// Marks any error as bad input.
pub fn bad_input(e: impl Into<anyhow::Error>) -> anyhow::Error {
    anyhow::Error::new(BadInput(e.into()))
}

/// Whether the error comes from writing to a closed pipe (anywhere in its chain).
pub fn is_broken_pipe(e: &anyhow::Error) -> bool {
    e.chain().any(|c| {
        c.downcast_ref::<std::io::Error>()
            .is_some_and(|io| io.kind() == std::io::ErrorKind::BrokenPipe)
    })
}

/// The exit code for an error.
pub fn exit_code(e: &anyhow::Error) -> u8 {
    if e.chain().any(|c| c.is::<BadInput>()) {
        BAD_INPUT
    } else {
        RUNTIME_FAILURE
    }
}
