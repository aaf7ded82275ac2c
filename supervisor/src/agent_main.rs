//! `imarl-agent`: one robot's agent process, the code of `imarl agent` in a
//! binary that links nothing else. An agent's resident memory is mostly the
//! pages of its binary it touches (issue 7, BENCHMARKS.md `rss_mb.agent`).
fn main() -> std::process::ExitCode {
    imarl_supervisor::cli::agent_main()
}
