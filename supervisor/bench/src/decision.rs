//! `decision_us` and `belief_update_us`: one agent on the training scene, in
//! process, fed a full window of synthetic observations of R − 1 other robots
//! (half hovering over a target, half flying a road toward one) and H humans
//! (walking from a gate toward a building or a gate). Each repetition times
//! [`Agent::update_beliefs`] (eq. 11–12 over every known agent) and then
//! [`Agent::choose_goal`] (the utility of every candidate goal from those
//! beliefs, eq. 5–6 and 10, and the ε-greedy choice, eq. 4).
//!
//! `rnn.decision_us` times the RNN-POMDP agent's decision on the 3×10 input;
//! `rnn.weight_reads_us` the floor under it: reading the LSTM's recurrent
//! weights once per step of the window, and nothing else.
//!
//! The criterion benches in `agent/benches/` time the same calls on the same
//! kind of input, one function at a time.

use crate::results::Results;
use crate::stats::Spread;
use crate::Size;
use anyhow::{Context, Result};
use imarl_agent::{Agent, PolicyKind};
use imarl_sim::Scene;
use std::sync::Arc;
use std::time::Instant;

/// Robots × humans measured, with their key.
const SIZES: [(u16, u32, &str); 3] = [(3, 10, "3x10"), (16, 50, "16x50"), (64, 200, "64x200")];

/// Timings of one size.
struct Timing {
    beliefs_us: Vec<f64>,
    decisions_us: Vec<f64>,
    candidates: usize,
}

/// Measures every size and records the figures.
pub fn measure(size: Size, results: &mut Results) -> Result<()> {
    let scene = Arc::new(Scene::builtin("training").context("training scene")?);
    for (robots, humans, key) in SIZES {
        let reps = size.pick(1000, 5000);
        let t = time(&scene, robots, humans, reps)?;
        let d = Spread::of(&t.decisions_us).context("no decision timed")?;
        let b = Spread::of(&t.beliefs_us).context("no belief update timed")?;
        let limit = match key {
            "3x10" => Some(50.0),
            "64x200" => Some(1000.0),
            _ => None,
        };
        results.figure(&format!("decision_us.{key}.p50"), d.p50, 2, "", None);
        match limit {
            Some(l) => results.figure(
                &format!("decision_us.{key}.p99"),
                d.p99,
                2,
                &format!("≤ {l} µs"),
                Some(d.p99 <= l),
            ),
            None => results.figure(&format!("decision_us.{key}.p99"), d.p99, 2, "report", None),
        }
        results.figure(
            &format!("belief_update_us.{key}"),
            b.p50,
            1,
            "report (p50)",
            None,
        );
        results.set(
            &format!("belief_update_p99_us.{key}"),
            crate::results::number(b.p99),
        );
        results.set(&format!("decision_candidates.{key}"), t.candidates);
        results.set(&format!("decision_repetitions.{key}"), reps);
    }
    rnn(&scene, size, results)
}

/// `rnn.decision_us`: one RNN-POMDP decision (the LSTM over the window, then
/// every candidate goal's head in one batch) by an agent with the seeded
/// initial W on the 3×10 input, learning off.
fn rnn(scene: &Arc<Scene>, size: Size, results: &mut Results) -> Result<()> {
    let (mut agent, tick) =
        imarl_agent::synthetic::agent_of_kind_knowing(PolicyKind::Rnn, scene, 3, 10)
            .with_context(|| format!("scene {} has no gate or no goal", scene.name))?;
    let reps = size.pick(100, 500);
    let mut us = Vec::with_capacity(reps);
    for i in 0..reps + 5 {
        let start = Instant::now();
        std::hint::black_box(agent.choose_goal(tick));
        if i >= 5 {
            us.push(start.elapsed().as_secs_f64() * 1e6);
        }
    }
    let d = Spread::of(&us).context("no rnn decision timed")?;
    results.figure("rnn.decision_us.p50", d.p50, 1, "report (3x10)", None);
    results.set("rnn.decision_us.p99", crate::results::number(d.p99));
    results.set("rnn.decision_candidates", agent.values().len());
    let floor = Spread::of(&weight_reads_us(size.pick(50, 200))).context("no reads timed")?;
    results.figure(
        "rnn.weight_reads_us.p50",
        floor.p50,
        1,
        "report (the decision's memory floor)",
        None,
    );
    Ok(())
}

/// A decision's LSTM reads `W_hh` (`H × 4H` f32: 4 MiB, larger than this
/// machine's L2) once per step of the window. This times exactly those
/// reads, summed with enough independent accumulators (AVX2 where the CPU
/// has it) that the loads, not the adds, are the limit.
fn weight_reads_us(reps: usize) -> Vec<f64> {
    use imarl_agent::rnn::net::{LSTM_HIDDEN, MAX_SEQ};
    let w: Vec<f32> = (0..LSTM_HIDDEN * 4 * LSTM_HIDDEN)
        .map(|i| (i % 13) as f32)
        .collect();
    (0..reps + 5)
        .map(|_| {
            let start = Instant::now();
            let mut total = 0.0;
            for _ in 0..MAX_SEQ {
                total += sum(std::hint::black_box(&w));
            }
            std::hint::black_box(total);
            start.elapsed().as_secs_f64() * 1e6
        })
        .skip(5)
        .collect()
}

fn sum(w: &[f32]) -> f32 {
    #[inline(always)]
    fn lanes(w: &[f32]) -> f32 {
        let mut acc = [0f32; 64];
        for chunk in w.chunks_exact(64) {
            for (a, x) in acc.iter_mut().zip(chunk) {
                *a += x;
            }
        }
        acc.iter().sum()
    }
    #[cfg(target_arch = "x86_64")]
    {
        #[target_feature(enable = "avx2")]
        unsafe fn avx(w: &[f32]) -> f32 {
            lanes(w)
        }
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2, checked just above.
            return unsafe { avx(w) };
        }
    }
    lanes(w)
}

/// `reps` timed repetitions (after 50 untimed ones) at one size.
fn time(scene: &Arc<Scene>, robots: u16, humans: u32, reps: usize) -> Result<Timing> {
    let (mut agent, tick) = setup(scene, robots, humans)?;
    let mut t = Timing {
        beliefs_us: Vec::with_capacity(reps),
        decisions_us: Vec::with_capacity(reps),
        candidates: 0,
    };
    for i in 0..reps + 50 {
        let start = Instant::now();
        agent.update_beliefs(tick);
        let mid = Instant::now();
        std::hint::black_box(agent.choose_goal(tick));
        let end = Instant::now();
        if i >= 50 {
            t.beliefs_us.push((mid - start).as_secs_f64() * 1e6);
            t.decisions_us.push((end - mid).as_secs_f64() * 1e6);
        }
    }
    t.candidates = agent.values().len();
    Ok(t)
}

/// Robot 0's agent on `scene` after a full window of synthetic observations
/// (see [`imarl_agent::synthetic`]), with the tick of the last observation.
pub fn setup(scene: &Arc<Scene>, robots: u16, humans: u32) -> Result<(Agent, u64)> {
    imarl_agent::synthetic::agent_knowing(scene, robots, humans)
        .with_context(|| format!("scene {} has no gate or no goal", scene.name))
}
