//! Bad input gets a clear message naming the file or field, exit code 2, and
//! no half-written file.

mod support;

use support::*;

fn expect_bad_input(args: &[&str], needle: &str) {
    let out = imarl().args(args).output().unwrap();
    let stderr = String::from_utf8_lossy(&out.stderr);
    assert_eq!(out.status.code(), Some(2), "imarl {args:?}: {stderr}");
    assert!(
        stderr.contains(needle),
        "imarl {args:?}: message does not mention {needle:?}: {stderr}"
    );
    assert!(!stderr.contains("panicked"), "{stderr}");
}

#[test]
fn unknown_cli_values_are_refused() {
    expect_bad_input(&["train", "--policy", "clever"], "clever");
    expect_bad_input(&["train", "--agents", "0"], "agents");
    expect_bad_input(&["train", "--keep-goal", "1.5"], "keep-goal");
    expect_bad_input(
        &["train", "--agents", "3", "--keep-goal", "0.9,0.9"],
        "keep-goal",
    );
    expect_bad_input(
        &["train", "--clock", "realtime", "--tick-hz", "0"],
        "tick-hz",
    );
}

#[test]
fn a_sweep_refuses_a_bad_agent_config_before_any_run() {
    let dir = fresh_dir("bad-sweep-config");
    let config = dir.join("learner.toml");
    std::fs::write(&config, "alpha = -1.0\n").unwrap();
    let out = dir.join("sweep");
    for flag in ["--train-config", "--eval-config"] {
        expect_bad_input(
            &[
                "sweep",
                flag,
                config.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            "alpha",
        );
    }
    let missing = dir.join("missing.toml");
    expect_bad_input(
        &[
            "sweep",
            "--train-config",
            missing.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        "missing.toml",
    );
    assert!(!out.join("sweep.json").exists());
}

#[test]
fn a_malformed_scene_is_refused_naming_the_file() {
    let dir = fresh_dir("bad-scene");
    let scene = dir.join("town.toml");
    std::fs::write(&scene, "[map]\nwidth = 100.0\nheight = 100.0\ncolour = 3\n").unwrap();
    let out = dir.join("out");
    expect_bad_input(
        &[
            "train",
            "--scene",
            scene.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        "town.toml",
    );
    expect_bad_input(&["train", "--scene", "/no/such/scene.toml"], "scene.toml");
}

#[test]
fn a_corrupt_or_truncated_checkpoint_is_refused() {
    let dir = fresh_dir("bad-theta");
    let train = dir.join("train");
    run_ok(&[
        "train",
        "--iterations",
        "5",
        "--engine",
        "inproc",
        "--out",
        train.to_str().unwrap(),
    ]);
    let theta = std::fs::read(train.join("theta.bin")).unwrap();
    let truncated = dir.join("truncated.bin");
    std::fs::write(&truncated, &theta[..theta.len() / 2]).unwrap();
    let mut flipped = theta.clone();
    let last = flipped.len() - 1;
    flipped[last] ^= 0xff;
    let corrupt = dir.join("corrupt.bin");
    std::fs::write(&corrupt, &flipped).unwrap();
    let garbage = dir.join("garbage.bin");
    std::fs::write(&garbage, b"not a checkpoint at all").unwrap();
    for (file, needle) in [
        (&truncated, "truncated"),
        (&corrupt, "checksum"),
        (&garbage, "garbage.bin"),
    ] {
        let out = dir.join("eval");
        expect_bad_input(
            &[
                "eval",
                "--theta",
                file.to_str().unwrap(),
                "--out",
                out.to_str().unwrap(),
            ],
            needle,
        );
    }
    expect_bad_input(&["explain", truncated.to_str().unwrap()], "truncated");
}

#[test]
fn an_unwritable_output_directory_is_refused() {
    let dir = fresh_dir("unwritable");
    let file = dir.join("a-file");
    std::fs::write(&file, b"x").unwrap();
    let out = file.join("out");
    expect_bad_input(
        &["train", "--out", out.to_str().unwrap()],
        "output directory",
    );
}

#[test]
fn a_scene_under_which_no_entry_can_happen_is_refused_naming_file_and_key() {
    let dir = fresh_dir("no-entry-scene");
    let training = include_str!("../sim/scenes/training.toml");
    for (key, from, to) in [
        (
            "humans.spawn_probability",
            "spawn_probability = 0.025",
            "spawn_probability = 0",
        ),
        (
            "humans.building_probability",
            "building_probability = 0.9",
            "building_probability = 0.0",
        ),
    ] {
        let scene = dir.join(format!("{key}.toml"));
        std::fs::write(&scene, training.replacen(from, to, 1)).unwrap();
        let out = dir.join(format!("out-{key}"));
        for command in ["train", "eval"] {
            let mut args = vec![
                command,
                "--scene",
                scene.to_str().unwrap(),
                "--policy",
                "random",
                "--out",
                out.to_str().unwrap(),
            ];
            expect_bad_input(&args, &format!("{key} is 0"));
            expect_bad_input(&args, scene.to_str().unwrap());
            // Bounded in ticks, the same scene is a valid experiment.
            args.extend(["--ticks", "50", "--engine", "inproc"]);
            run_ok(&args);
        }
    }
}

#[test]
fn a_patrol_post_that_is_no_target_is_refused_naming_the_field() {
    let dir = fresh_dir("bad-posts");
    let config = dir.join("posts.toml");
    std::fs::write(&config, "posts = [\"market-square\", \"nowhere\"]\n").unwrap();
    let out = dir.join("out");
    expect_bad_input(
        &[
            "eval",
            "--policy",
            "patrol",
            "--config",
            config.to_str().unwrap(),
            "--out",
            out.to_str().unwrap(),
        ],
        "posts: \"nowhere\"",
    );
    assert!(!out.join("summary.json").exists());
}
