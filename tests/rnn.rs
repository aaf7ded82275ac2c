//! The RNN-POMDP baseline end to end (`--policy rnn`, section V-C 3): short
//! training runs in-process and as processes change W and write it; an
//! evaluation loads it; a θ file is refused as W.

mod support;

use imarl_agent::rnn;
use support::*;

fn train(engine: &str, name: &str) -> std::path::PathBuf {
    let dir = fresh_dir(name);
    let out = dir.to_str().unwrap();
    run_ok(&[
        "train",
        "--policy",
        "rnn",
        "--iterations",
        "20",
        "--engine",
        engine,
        "--seed",
        "3",
        "--out",
        out,
    ]);
    let s = json(&dir, "summary.json");
    assert_eq!(s["policy"], "rnn");
    assert_eq!(s["iterations"], 20);
    dir
}

fn assert_w_learned(dir: &std::path::Path) {
    let initial = rnn::net::initial_weights(3);
    let mut learned = 0;
    for i in 0..3 {
        let c = rnn::load(&dir.join(format!("rnn-{i}.bin"))).unwrap();
        if c.updates > 0 {
            learned += 1;
            assert_ne!(
                c.weights, initial,
                "robot {i} took steps but W is unchanged"
            );
        }
    }
    assert!(learned > 0, "no robot took a Sarsa step in 20 iterations");
}

#[test]
fn rnn_training_in_process_changes_w_and_eval_loads_it() {
    let dir = train("inproc", "rnn-inproc");
    assert_w_learned(&dir);
    assert!(!dir.join("theta.bin").exists(), "no θ for rnn");
    let eval = fresh_dir("rnn-eval");
    let w = dir.join("rnn-0.bin");
    run_ok(&[
        "eval",
        "--policy",
        "rnn",
        "--theta",
        w.to_str().unwrap(),
        "--entries",
        "3",
        "--engine",
        "inproc",
        "--out",
        eval.to_str().unwrap(),
    ]);
    assert_eq!(json(&eval, "summary.json")["policy"], "rnn");
}

#[test]
fn rnn_training_as_processes_changes_w() {
    let dir = train("processes", "rnn-processes");
    assert_w_learned(&dir);
    assert_no_leftovers(&dir);
}

#[test]
fn a_theta_checkpoint_is_refused_as_w() {
    let dir = fresh_dir("rnn-bad");
    let theta = dir.join("theta.bin");
    imarl_agent::checkpoint::save_policy(&theta, &imarl_agent::Policy::default()).unwrap();
    let out = imarl()
        .args([
            "eval",
            "--policy",
            "rnn",
            "--theta",
            theta.to_str().unwrap(),
            "--out",
            dir.join("eval").to_str().unwrap(),
        ])
        .output()
        .unwrap();
    assert_eq!(out.status.code(), Some(2), "bad input");
    let err = String::from_utf8_lossy(&out.stderr);
    assert!(err.contains("theta.bin"), "{err}");
}
