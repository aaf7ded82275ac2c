//! `imarl-agent`: one robot's agent process, the code of `imarl agent` in a
//! binary that links imarl-nodes and what it depends on, nothing else (an
//! agent's resident memory is mostly the pages of its binary it touches:
//! BENCHMARKS.md `rss_mb.agent`).
fn main() -> std::process::ExitCode {
    imarl_nodes::agent::main()
}
