//! Child runs: the experiments of Table I are made by invoking the `imarl`
//! binary itself (`train` and `eval`), so what is measured is the real command
//! line, and each child's `summary.json` is read back.

use anyhow::{bail, Context, Result};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};
use std::process::Command;

/// The fields of a child's `summary.json` that the evidence uses (the file has more).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct ChildSummary {
    /// Ticks simulated.
    pub ticks: u64,
    /// Reward iterations.
    pub iterations: u64,
    /// Humans that entered buildings.
    pub entered: u64,
    /// Entries observed.
    pub captured: u64,
    /// captured / entered.
    pub capture_rate: f64,
    /// First tick of the team's equilibrium, if any.
    pub equilibrium_tick: Option<u64>,
    /// Share of ticks on distinct buildings after the equilibrium.
    pub distinct_fraction: Option<f64>,
    /// Wall time of the run, seconds.
    pub wall_s: f64,
    /// See [`imarl_core::report::Summary::monitor_bound`] (absent in older runs).
    #[serde(default)]
    pub monitor_bound: Option<f64>,
    /// See [`imarl_core::report::Summary::clairvoyant_bound`].
    #[serde(default)]
    pub clairvoyant_bound: Option<f64>,
    /// Each robot's goal at the end.
    #[serde(default)]
    pub final_goals: Vec<String>,
}

impl ChildSummary {
    /// Reads `DIR/summary.json`.
    pub fn load(dir: &Path) -> Result<ChildSummary> {
        let path = dir.join("summary.json");
        let text = std::fs::read_to_string(&path)
            .with_context(|| format!("cannot read {}", path.display()))?;
        serde_json::from_str(&text).with_context(|| format!("malformed {}", path.display()))
    }
}

/// One `imarl train` or `imarl eval` invocation.
#[derive(Debug, Clone, PartialEq)]
pub struct ChildRun {
    /// `train` or `eval`.
    pub command: &'static str,
    /// `--policy`.
    pub policy: &'static str,
    /// `--scene`: a shipped name or a scene file.
    pub scene: String,
    /// `--agents` (`None`: the command's default).
    pub agents: Option<usize>,
    /// `--seed`.
    pub seed: u64,
    /// `--iterations K` (train) or `--entries E` (eval).
    pub stop: u64,
    /// `--theta` (the evaluated θ or W).
    pub theta: Option<PathBuf>,
    /// `--config` (an agent config file).
    pub config: Option<PathBuf>,
    /// `--out`.
    pub out: PathBuf,
}

impl ChildRun {
    /// The command-line arguments after the binary.
    pub fn args(&self, engine: &str) -> Vec<String> {
        let stop = if self.command == "train" {
            "--iterations"
        } else {
            "--entries"
        };
        let mut args = vec![
            self.command.to_string(),
            "--policy".into(),
            self.policy.into(),
            "--scene".into(),
            self.scene.clone(),
            "--seed".into(),
            self.seed.to_string(),
            stop.into(),
            self.stop.to_string(),
            "--engine".into(),
            engine.into(),
            "--out".into(),
            self.out.display().to_string(),
        ];
        if let Some(k) = self.agents {
            args.push("--agents".into());
            args.push(k.to_string());
        }
        if let Some(theta) = &self.theta {
            args.push("--theta".into());
            args.push(theta.display().to_string());
        }
        if let Some(config) = &self.config {
            args.push("--config".into());
            args.push(config.display().to_string());
        }
        args
    }
}

/// Runs child invocations of one `imarl` binary with one engine.
#[derive(Debug, Clone)]
pub struct Runner {
    exe: PathBuf,
    engine: &'static str,
}

impl Runner {
    /// Children of the running binary (`std::env::current_exe`).
    pub fn current(engine: &'static str) -> Result<Runner> {
        let exe = std::env::current_exe().context("cannot locate the imarl binary")?;
        Ok(Runner { exe, engine })
    }

    /// The engine the children run on.
    pub fn engine(&self) -> &'static str {
        self.engine
    }

    /// Runs one child to completion and reads its summary; a failed child is
    /// an error carrying its exit status and the end of its stderr.
    pub fn run(&self, child: &ChildRun) -> Result<ChildSummary> {
        std::fs::create_dir_all(&child.out)
            .with_context(|| format!("cannot create {}", child.out.display()))?;
        let args = child.args(self.engine);
        let output = Command::new(&self.exe)
            .args(&args)
            .output()
            .with_context(|| format!("cannot start {}", self.exe.display()))?;
        if !output.status.success() {
            let stderr = String::from_utf8_lossy(&output.stderr);
            let tail: Vec<&str> = stderr.lines().rev().take(8).collect();
            let tail: Vec<&str> = tail.into_iter().rev().collect();
            bail!(
                "`imarl {}` failed ({}):\n{}",
                args.join(" "),
                output.status,
                tail.join("\n")
            );
        }
        ChildSummary::load(&child.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_eval_child_passes_its_theta_and_entries() {
        let child = ChildRun {
            command: "eval",
            policy: "intent",
            scene: "testing".into(),
            agents: None,
            seed: 7,
            stop: 300,
            theta: Some(PathBuf::from("t/theta.bin")),
            config: None,
            out: PathBuf::from("o"),
        };
        let args = child.args("inproc").join(" ");
        assert_eq!(
            args,
            "eval --policy intent --scene testing --seed 7 --entries 300 --engine inproc --out o --theta t/theta.bin"
        );
    }
}
