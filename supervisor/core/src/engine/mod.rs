//! Engines that run a whole town: the in-process engine (the same libraries
//! with no IPC: the reference for tests and benchmarks) and, in
//! [`crate::nodes`], the multi-process runtime.

pub mod inproc;
pub mod replica;

/// An agent's seed: the run's seed mixed with its robot id, so agents of one
/// run draw different keep-goal times and explorations.
pub fn agent_seed(run_seed: u64, robot: usize) -> u64 {
    imarl_sim::Rng::for_stream(run_seed, 1 + robot as u64).next_u64()
}

/// Whether an observation made at `obs_tick` can matter to a call at
/// `call_tick` with a belief window of `window` ticks. Both engines drop
/// everything else before it reaches an agent, so what an agent knows never
/// depends on how long a sample waited in a buffer.
pub fn in_window(obs_tick: u64, call_tick: u64, window: u64) -> bool {
    obs_tick <= call_tick && obs_tick + window > call_tick
}
