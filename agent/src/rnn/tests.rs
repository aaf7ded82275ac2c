use super::net::*;
use super::*;
use crate::{Agent, AgentConfig, PolicyKind};
use imarl_sim::{HumanId, Scene};
use std::sync::Arc;

fn fixed_batch() -> (Vec<f32>, Vec<f32>) {
    let sequence: Vec<f32> = (0..3 * OBS_LEN).map(|i| (i % 7) as f32 / 10.0).collect();
    let goals: Vec<f32> = (0..2 * GOAL_LEN).map(|i| (i % 3) as f32 / 5.0).collect();
    (sequence, goals)
}

#[test]
fn a_forward_pass_values_every_goal_with_the_documented_shapes() {
    let net = QNet::from_weights(&initial_weights(1)).unwrap();
    let (sequence, goals) = fixed_batch();
    let q = net.q(&sequence, &goals).unwrap();
    assert_eq!(q.dims(), &[2]);
    let shapes = parameter_shapes();
    let find = |n: &str| shapes.iter().find(|s| s.0 == n).unwrap().1.clone();
    assert_eq!(find("lstm.w_ih_t"), vec![OBS_LEN, 4 * LSTM_HIDDEN]);
    assert_eq!(find("lstm.w_hh_t"), vec![512, 4 * 512]);
    assert_eq!(find("fc1.weight"), vec![128, 512 + GOAL_LEN]);
    assert_eq!(find("fc2.weight"), vec![32, 128]);
    assert_eq!(find("out.weight"), vec![1, 32]);
    assert_eq!(net.parameter_count(), 1_153_985);
    assert!(
        net.q(&sequence[..5], &goals).is_err(),
        "a partial o is refused"
    );
}

/// The batch (the LSTM run once, its state broadcast to every goal's head)
/// gives each goal the value it has alone, within 1e-5 (the head's matrix
/// products may sum in another order for a batch than for one row).
#[test]
fn one_batched_pass_values_every_goal_as_one_pass_per_goal() {
    for seed in [1, 2, 3] {
        let net = QNet::from_weights(&initial_weights(seed)).unwrap();
        let mut rng = Rng::new(seed + 10);
        let sequence: Vec<f32> = (0..16 * OBS_LEN).map(|_| rng.range_f32(0.0, 1.0)).collect();
        let goals: Vec<f32> = (0..40 * GOAL_LEN)
            .map(|_| rng.range_f32(0.0, 1.0))
            .collect();
        let batch = net.q(&sequence, &goals).unwrap().to_vec1::<f32>().unwrap();
        assert_eq!(batch.len(), 40);
        for (g, code) in goals.chunks(GOAL_LEN).enumerate() {
            let alone = net.q(&sequence, code).unwrap().to_vec1::<f32>().unwrap()[0];
            assert!(
                (batch[g] - alone).abs() <= 1e-5,
                "seed {seed} goal {g}: {} batched, {alone} alone",
                batch[g]
            );
        }
    }
}

#[test]
fn the_initial_weights_are_seeded() {
    assert_eq!(initial_weights(3), initial_weights(3));
    assert_ne!(initial_weights(3), initial_weights(4));
}

#[test]
fn one_sarsa_step_lowers_the_td_error_on_a_fixed_batch() {
    let mut net = QNet::from_weights(&initial_weights(2)).unwrap();
    let (sequence, goals) = fixed_batch();
    let goal = &goals[..GOAL_LEN];
    let target = 0.5;
    let before = net
        .sarsa_step(&sequence, goal, target, 0.05, 0.001)
        .unwrap();
    let after = target - net.q(&sequence, goal).unwrap().to_vec1::<f32>().unwrap()[0];
    assert!(after.abs() < before.abs(), "δ {before} → {after}");
}

fn dir(name: &str) -> std::path::PathBuf {
    let d = std::env::temp_dir().join(format!("imarl-rnn-{}-{name}", std::process::id()));
    let _ = std::fs::remove_dir_all(&d);
    std::fs::create_dir_all(&d).unwrap();
    d
}

#[test]
fn a_checkpoint_round_trips_and_bad_ones_are_refused() {
    let path = dir("ckpt").join("rnn.bin");
    let c = RnnCheckpoint {
        weights: initial_weights(5),
        updates: 7,
    };
    save(&path, &c).unwrap();
    assert_eq!(load(&path).unwrap(), c);
    let bytes = std::fs::read(&path).unwrap();
    std::fs::write(&path, &bytes[..bytes.len() - 3]).unwrap();
    assert!(matches!(
        load(&path),
        Err(CheckpointLoadError::Truncated { .. })
    ));
    std::fs::write(&path, &bytes).unwrap();
    assert!(matches!(
        checkpoint::load::<RnnCheckpoint>(&path, RNN_KIND, RNN_LAYOUT_ID ^ 1),
        Err(CheckpointLoadError::WrongLayout { .. })
    ));
    assert!(matches!(
        crate::checkpoint::load_policy(&path),
        Err(CheckpointLoadError::WrongKind { .. })
    ));
    let theta = path.with_extension("theta");
    crate::checkpoint::save_policy(&theta, &crate::Policy::default()).unwrap();
    assert!(matches!(
        load(&theta),
        Err(CheckpointLoadError::WrongKind { .. })
    ));
    // A W of the right kind and layout whose tensors do not fit.
    let mut bad = c.clone();
    bad.weights.pop();
    checkpoint::save(&path, RNN_KIND, RNN_LAYOUT_ID, &bad).unwrap();
    assert!(matches!(
        load(&path),
        Err(CheckpointLoadError::Decode { .. })
    ));
}

#[test]
fn an_rnn_agent_decides_learns_and_ends_episodes() {
    let scene = Arc::new(Scene::builtin("training").unwrap());
    let mut config = AgentConfig::training(PolicyKind::Rnn);
    config.rnn.episode_rewards = 3;
    let mut a = Agent::new(RobotId(0), scene.clone(), config, 9);
    let w0 = a.rnn().unwrap().checkpoint();
    let mut t = 0;
    for step in 0..12u64 {
        for k in 0..5 {
            a.observe_robot(t + k, RobotId(0), Pos::new(20.0 + k as f32, 30.0));
            a.observe_robot(t + k, RobotId(1), Pos::new(60.0, 30.0));
            a.observe_human(t + k, HumanId(4), Pos::new(25.0, 31.0), crate::Source::Own);
        }
        t += 5;
        a.receive_reward(t, if step % 2 == 0 { 1.0 } else { -0.5 });
        let d = a.decide(t);
        assert!(d.update.is_none(), "W is not published");
        assert_eq!(
            a.values().len(),
            scene.targets.len() + 1,
            "targets + the human"
        );
        assert!(a.values().iter().any(|v| v.0 == d.goal));
    }
    let rnn = a.rnn().unwrap();
    assert_eq!(rnn.updates(), 11);
    assert_eq!(rnn.episodes(), 4);
    assert_ne!(rnn.checkpoint().weights, w0.weights, "W changed");
    let clone = a.clone();
    assert_eq!(clone.rnn().unwrap().checkpoint(), rnn.checkpoint());
}

#[test]
fn observations_hold_the_nearest_four_humans_scaled_and_zeros_when_absent() {
    let mut h = History::new(16);
    h.observe_robot(3, RobotId(0), Pos::new(10.0, 10.0));
    h.observe_robot(3, RobotId(1), Pos::new(20.0, 10.0));
    for i in 0..6u32 {
        h.observe_human(3, HumanId(i), Pos::new(10.0 + i as f32, 12.0), true);
    }
    let mut out = Vec::new();
    observation_sequence(&h, RobotId(0), 0.01, 0, 3, &mut out);
    assert_eq!(out.len(), OBS_LEN);
    let close = |a: f32, b: f32| (a - b).abs() < 1e-6;
    assert!(close(out[0], 0.1) && close(out[1], 0.1) && close(out[2], 0.2));
    assert_eq!(&out[4..8], &[0.0; 4], "no third or fourth robot");
    assert!(
        close(out[8], 0.1) && close(out[9], 0.12),
        "nearest human first"
    );
    assert!((out[14] - 0.13).abs() < 1e-6, "the fourth nearest");
    observation_sequence(&h, RobotId(0), 0.01, 4, 3, &mut out);
    assert_eq!(out, vec![0.0; OBS_LEN], "an episode start after the data");
}

#[test]
fn rnn_configs_are_the_authors_values_and_read_from_an_rnn_table() {
    let t = AgentConfig::training(PolicyKind::Rnn);
    assert_eq!(
        (t.policy, t.learn, t.keep_goal_probability),
        (PolicyKind::Rnn, true, 0.98)
    );
    let e = AgentConfig::evaluation(PolicyKind::Rnn);
    assert_eq!(
        (e.policy, e.learn, e.keep_goal_probability),
        (PolicyKind::Rnn, false, 0.9)
    );
    let r = &t.rnn;
    assert_eq!(
        (r.alpha, r.beta, r.gamma, r.epsilon),
        (0.05, 0.001, 0.9, 0.1)
    );
    assert_eq!(r.episode_rewards, 15);
    let c: AgentConfig =
        toml::from_str("policy = \"rnn\"\n[rnn]\nepisode-rewards = 10\ngamma = 0.5").unwrap();
    assert_eq!(
        (c.rnn.episode_rewards, c.rnn.gamma, c.rnn.alpha),
        (10, 0.5, 0.05)
    );
    assert!(toml::from_str::<AgentConfig>("[rnn]\nlr = 1.0").is_err());
    let bad = AgentConfig {
        rnn: crate::RnnConfig {
            gamma: 1.5,
            ..Default::default()
        },
        ..t
    };
    assert!(bad
        .validate()
        .unwrap_err()
        .to_string()
        .contains("rnn.gamma"));
}

#[test]
fn an_rnn_agent_saves_w_once_at_each_checkpoint_the_team_passes() {
    let d = dir("checkpoints");
    let scene = Arc::new(Scene::builtin("training").unwrap());
    let mut config = AgentConfig::training(PolicyKind::Rnn);
    config.rnn.save = Some(d.join("rnn-0.bin"));
    config.rnn.checkpoints = vec![2, 5];
    let mut a = Agent::new(RobotId(0), scene, config, 9);
    a.reached_iterations(1).unwrap();
    assert!(!checkpoint_path(&d.join("rnn-0.bin"), 2).exists());
    // A call can come after several iterations passed: both are saved at once.
    a.reached_iterations(6).unwrap();
    for k in [2, 5] {
        let path = checkpoint_path(&d.join("rnn-0.bin"), k);
        assert_eq!(
            path.file_name().unwrap(),
            format!("rnn-0-at-{k}.bin").as_str()
        );
        assert_eq!(load(&path).unwrap(), a.rnn().unwrap().checkpoint());
    }
    // Passed checkpoints are not written again.
    std::fs::remove_file(checkpoint_path(&d.join("rnn-0.bin"), 2)).unwrap();
    a.reached_iterations(7).unwrap();
    assert!(!checkpoint_path(&d.join("rnn-0.bin"), 2).exists());
    let mut bad = AgentConfig::training(PolicyKind::Rnn);
    bad.rnn.checkpoints = vec![5, 2];
    assert!(matches!(
        bad.validate(),
        Err(crate::ConfigValidateError::CheckpointsNotIncreasing(_))
    ));
    std::fs::remove_dir_all(&d).unwrap();
}
