//! The network of the RNN-POMDP baseline, `Q(g, o) = f(o, g; W)` (eq. 13):
//! LSTM(512) over the observation sequence → concat the goal code → FC(128)
//! → ReLU → FC(32) → ReLU → FC(1), the paper's LSTM(512)-FC(128)-FC(32).
//!
//! Built on `candle-core` / `candle-nn` (CPU, no BLAS, no system library):
//! a maintained pure-Rust tensor library with reverse-mode autodiff, so the
//! Sarsa step is `loss.backward()` and a plain SGD update; `burn` was the
//! alternative, with a much larger dependency tree. Cost: candle-core and
//! candle-nn 0.9 (default features off) add ≈ 3.6 CPU-minutes to a clean
//! release build (measured alone: 3 min 37 s user, mostly the `gemm`
//! crates), ≈ 2–3 min of wall time on 2 cores. They are not behind a cargo
//! feature: `cargo test --workspace --release` must cover this baseline, so
//! the feature would be on by default and save nothing there. The LSTM cell is the
//! PyTorch one (gates i, f, g, o; `c' = f·c + i·g`, `h' = o·tanh(c')`) written
//! here on candle tensors rather than `candle_nn::rnn::LSTM`: that one stores
//! `W_hh` as `4H × H` and multiplies by its transpose, and back-propagating
//! through 16 steps of it took ≈ 110 ms here (strided copies of the 1 M-entry
//! gradient); with `W_hh` stored as `H × 4H` it takes ≈ 20–45 ms on this
//! (shared) 2-core machine. Valuing every candidate (a decision without
//! learning, as in evaluation) takes ≈ 2 ms for 16 steps.
//!
//! The goal enters after the LSTM, so the sequence is run once per decision
//! and every candidate goal is valued in one batch through the FC head.

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{linear, Linear, Module, VarBuilder, VarMap};
use imarl_sim::Rng;

/// Robots other than the deciding one in an observation (nearest first).
pub const MAX_OTHER_ROBOTS: usize = 3;
/// Humans in an observation (the authors tracked at most 4; nearest first).
pub const MAX_HUMANS: usize = 4;
/// Length of one tick's observation vector `o_t`: own position, other
/// robots' positions, humans' positions (x, y each, zeros when absent).
pub const OBS_LEN: usize = 2 + 2 * MAX_OTHER_ROBOTS + 2 * MAX_HUMANS;
/// Length of a goal's code: its position (x, y) and a one-hot of its `GoalType`.
pub const GOAL_LEN: usize = 2 + 4;
/// Hidden size of the LSTM.
pub const LSTM_HIDDEN: usize = 512;
/// Width of the first fully connected layer.
pub const FC1: usize = 128;
/// Width of the second fully connected layer.
pub const FC2: usize = 32;
/// At most this many ticks of observations are fed to the LSTM.
pub const MAX_SEQ: usize = 16;

/// What [`RNN_LAYOUT_ID`] hashes: change it when the meaning of W changes.
pub const RNN_LAYOUT: &str = "rnn v1: lstm(gates i,f,g,o; w_ih_t obs x 4h, w_hh_t h x 4h, one bias; obs 16 = own, 3 robots, 4 humans; hidden 512) \
-> concat goal(6 = x, y, one-hot building,entrance,crossroad,track) -> fc 128 relu -> fc 32 relu -> fc 1";

/// The layout id of `rnn-weights` checkpoints (sizes and [`RNN_LAYOUT`]).
pub const RNN_LAYOUT_ID: u32 = ((LSTM_HIDDEN as u32 / 8) << 24)
    ^ (crate::checkpoint::fnv1a64(RNN_LAYOUT.as_bytes()) as u32 & 0x00FF_FFFF);

/// W as plain data: `(name, shape, values)` per tensor, in name order.
pub type Weights = Vec<(String, Vec<usize>, Vec<f32>)>;

/// Why the network failed (a shape error is a bug; a bad checkpoint is not).
pub type NetError = candle_core::Error;

/// Every parameter's name and shape, in name order.
pub fn parameter_shapes() -> Vec<(&'static str, Vec<usize>)> {
    let in_head = LSTM_HIDDEN + GOAL_LEN;
    let mut v = vec![
        ("fc1.bias", vec![FC1]),
        ("fc1.weight", vec![FC1, in_head]),
        ("fc2.bias", vec![FC2]),
        ("fc2.weight", vec![FC2, FC1]),
        ("lstm.bias", vec![4 * LSTM_HIDDEN]),
        ("lstm.w_hh_t", vec![LSTM_HIDDEN, 4 * LSTM_HIDDEN]),
        ("lstm.w_ih_t", vec![OBS_LEN, 4 * LSTM_HIDDEN]),
        ("out.bias", vec![1]),
        ("out.weight", vec![1, FC2]),
    ];
    v.sort_by(|a, b| a.0.cmp(b.0));
    v
}

/// The initial W for `seed`: every entry uniform in `±1/√fan_in` (PyTorch's
/// default for LSTM and linear layers), drawn from imarl's seeded generator,
/// so every robot's copy starts identical.
pub fn initial_weights(seed: u64) -> Weights {
    let mut rng = Rng::for_stream(seed, 0x5E44_0000);
    parameter_shapes()
        .into_iter()
        .map(|(name, shape)| {
            let fan_in = if name.starts_with("lstm") {
                LSTM_HIDDEN
            } else if name.starts_with("fc1") {
                LSTM_HIDDEN + GOAL_LEN
            } else if name.starts_with("fc2") {
                FC1
            } else {
                FC2
            };
            let k = 1.0 / (fan_in as f32).sqrt();
            let n = shape.iter().product();
            let values = (0..n).map(|_| rng.range_f32(-k, k)).collect();
            (name.to_owned(), shape, values)
        })
        .collect()
}

/// The network with its variables W.
pub struct QNet {
    vars: Vec<(String, Var)>,
    w_ih_t: Tensor,
    w_hh_t: Tensor,
    bias: Tensor,
    fc1: Linear,
    fc2: Linear,
    out: Linear,
}

impl std::fmt::Debug for QNet {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "QNet({} tensors)", self.vars.len())
    }
}

impl Clone for QNet {
    /// A deep copy: the clone learns independently.
    fn clone(&self) -> Self {
        QNet::from_weights(&self.weights()).expect("a network's own weights rebuild it")
    }
}

impl QNet {
    /// Builds the network from `weights`; refuses missing or misshapen tensors.
    pub fn from_weights(weights: &Weights) -> Result<QNet, NetError> {
        let dev = Device::Cpu;
        let expected = parameter_shapes();
        if weights.len() != expected.len() {
            candle_core::bail!(
                "W has {} tensors, expected {}",
                weights.len(),
                expected.len()
            );
        }
        let map = VarMap::new();
        let mut vars = Vec::with_capacity(weights.len());
        for ((name, shape, values), (want_name, want_shape)) in weights.iter().zip(&expected) {
            if name != want_name || shape != want_shape {
                candle_core::bail!(
                    "W tensor {name} {shape:?}, expected {want_name} {want_shape:?}"
                );
            }
            let var = Var::from_tensor(&Tensor::from_slice(values, shape.as_slice(), &dev)?)?;
            map.data()
                .lock()
                .expect("a fresh var map")
                .insert(name.clone(), var.clone());
            vars.push((name.clone(), var));
        }
        let vb = VarBuilder::from_varmap(&map, DType::F32, &dev);
        let lstm = vb.pp("lstm");
        let w_ih_t = lstm.get((OBS_LEN, 4 * LSTM_HIDDEN), "w_ih_t")?;
        let w_hh_t = lstm.get((LSTM_HIDDEN, 4 * LSTM_HIDDEN), "w_hh_t")?;
        let bias = lstm.get(4 * LSTM_HIDDEN, "bias")?;
        let fc1 = linear(LSTM_HIDDEN + GOAL_LEN, FC1, vb.pp("fc1"))?;
        let fc2 = linear(FC1, FC2, vb.pp("fc2"))?;
        let out = linear(FC2, 1, vb.pp("out"))?;
        Ok(QNet {
            vars,
            w_ih_t,
            w_hh_t,
            bias,
            fc1,
            fc2,
            out,
        })
    }

    /// W as plain data, in name order.
    pub fn weights(&self) -> Weights {
        self.vars
            .iter()
            .map(|(name, var)| {
                let t = var.as_tensor();
                let values = t
                    .flatten_all()
                    .and_then(|t| t.to_vec1::<f32>())
                    .expect("an f32 variable");
                (name.clone(), t.dims().to_vec(), values)
            })
            .collect()
    }

    /// Number of scalar parameters in W.
    pub fn parameter_count(&self) -> usize {
        self.vars.iter().map(|(_, v)| v.elem_count()).sum()
    }

    /// `Q(g, o)` for every goal: `sequence` is `T × OBS_LEN` (oldest first,
    /// `T ≥ 1`), `goals` is `G × GOAL_LEN`; returns a tensor of shape `(G,)`.
    pub fn q(&self, sequence: &[f32], goals: &[f32]) -> Result<Tensor, NetError> {
        let dev = Device::Cpu;
        let t = sequence.len() / OBS_LEN;
        let g = goals.len() / GOAL_LEN;
        if t == 0 || g == 0 || t * OBS_LEN != sequence.len() || g * GOAL_LEN != goals.len() {
            candle_core::bail!(
                "q: {} sequence and {} goal values",
                sequence.len(),
                goals.len()
            );
        }
        let seq = Tensor::from_slice(sequence, (1, t, OBS_LEN), &dev)?;
        let goals = Tensor::from_slice(goals, (g, GOAL_LEN), &dev)?;
        let h = self.last_hidden(&seq.squeeze(0)?)?;
        let h = h.broadcast_as((g, LSTM_HIDDEN))?.contiguous()?;
        let x = Tensor::cat(&[&h, &goals], 1)?;
        let x = self.fc1.forward(&x)?.relu()?;
        let x = self.fc2.forward(&x)?.relu()?;
        self.out.forward(&x)?.squeeze(1)
    }

    /// The LSTM's hidden state after `seq` (`T × OBS_LEN`), from zero state: `1 × H`.
    fn last_hidden(&self, seq: &Tensor) -> Result<Tensor, NetError> {
        let sigmoid = |x: &Tensor| (x.neg()?.exp()? + 1.0)?.recip();
        let xw = seq.matmul(&self.w_ih_t)?.broadcast_add(&self.bias)?;
        let dev = Device::Cpu;
        let mut h = Tensor::zeros((1, LSTM_HIDDEN), DType::F32, &dev)?;
        let mut c = Tensor::zeros((1, LSTM_HIDDEN), DType::F32, &dev)?;
        for t in 0..seq.dim(0)? {
            let gates = (xw.narrow(0, t, 1)? + h.matmul(&self.w_hh_t)?)?;
            let g = gates.chunk(4, 1)?;
            let (i, f, cell, o) = (
                sigmoid(&g[0])?,
                sigmoid(&g[1])?,
                g[2].tanh()?,
                sigmoid(&g[3])?,
            );
            c = ((f * &c)? + (i * cell)?)?;
            h = (o * c.tanh()?)?;
        }
        Ok(h)
    }

    /// One semi-gradient Sarsa step on `Q(goal, sequence)` towards the fixed
    /// `target`: `W ← W + α·δ·∇Q − α·β·W`, with `δ = target − Q` clipped to
    /// `[−1, 1]` (a Huber loss: a numeric guard for the authors' "diverging"
    /// network). Returns δ before the step (unclipped).
    pub fn sarsa_step(
        &mut self,
        sequence: &[f32],
        goal: &[f32],
        target: f32,
        alpha: f32,
        beta: f32,
    ) -> Result<f32, NetError> {
        let q = self.q(sequence, goal)?;
        let q_value = q.to_vec1::<f32>()?[0];
        let delta = target - q_value;
        let clipped = delta.clamp(-1.0, 1.0);
        // ∇(−clipped·Q) = −clipped·∇Q: descending it adds α·clipped·∇Q.
        let loss = (q.sum_all()? * (-clipped as f64))?;
        let grads = loss.backward()?;
        for (_, var) in &self.vars {
            let w = var.as_tensor();
            let step = match grads.get(w) {
                Some(g) => ((g * alpha as f64)? + (w * (alpha * beta) as f64)?)?,
                None => (w * (alpha * beta) as f64)?,
            };
            var.set(&w.sub(&step)?)?;
        }
        Ok(delta)
    }
}
