//! Engines that run a whole town: the in-process engine (the same libraries
//! with no IPC: the reference for tests and benchmarks) and, in
//! [`crate::nodes`], the multi-process runtime.

pub mod inproc;
pub mod replica;
pub mod window;

/// An agent's seed: the run's seed mixed with its robot id, so agents of one
/// run draw different keep-goal times and explorations.
pub fn agent_seed(run_seed: u64, robot: usize) -> u64 {
    imarl_sim::Rng::for_stream(run_seed, 1 + robot as u64).next_u64()
}
