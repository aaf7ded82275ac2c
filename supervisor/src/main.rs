//! `imarl`: train and evaluate intent-aware robot teams as real processes.
fn main() -> std::process::ExitCode {
    imarl_supervisor::cli::main()
}
