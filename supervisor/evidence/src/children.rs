//! Child runs: the experiments of Table I are made by invoking the `imarl`
//! binary itself (`train` and `eval`), so what is measured is the real command
//! line, and each child's `summary.json` is read back.

use anyhow::{bail, Context, Result};
use imarl_agent::PolicyKind;
use imarl_core::report::Summary;
use imarl_core::spec::{EngineKind, Mode};
use std::path::PathBuf;
use std::process::Command;

/// One `imarl train` or `imarl eval` invocation.
#[derive(Debug, Clone, PartialEq)]
pub struct ChildRun {
    /// `train` or `eval`.
    pub command: Mode,
    /// `--policy`.
    pub policy: PolicyKind,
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
    pub fn args(&self, engine: EngineKind) -> Vec<String> {
        let stop = match self.command {
            Mode::Train => "--iterations",
            Mode::Eval => "--entries",
        };
        let mut args = vec![
            self.command.to_string(),
            "--policy".into(),
            self.policy.to_string(),
            "--scene".into(),
            self.scene.clone(),
            "--seed".into(),
            self.seed.to_string(),
            stop.into(),
            self.stop.to_string(),
            "--engine".into(),
            engine.to_string(),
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
    engine: EngineKind,
}

impl Runner {
    /// Children of the running binary (`std::env::current_exe`).
    pub fn current(engine: EngineKind) -> Result<Runner> {
        let exe = std::env::current_exe().context("cannot locate the imarl binary")?;
        Ok(Runner { exe, engine })
    }

    /// The engine the children run on.
    pub fn engine(&self) -> EngineKind {
        self.engine
    }

    /// Runs one child to completion and reads its summary; a failed child is
    /// an error carrying its exit status and the end of its stderr.
    pub fn run(&self, child: &ChildRun) -> Result<Summary> {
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
        Summary::load(&child.out)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn an_eval_child_passes_its_theta_and_entries() {
        let child = ChildRun {
            command: Mode::Eval,
            policy: PolicyKind::Intent,
            scene: "testing".into(),
            agents: None,
            seed: 7,
            stop: 300,
            theta: Some(PathBuf::from("t/theta.bin")),
            config: None,
            out: PathBuf::from("o"),
        };
        let args = child.args(EngineKind::Inproc).join(" ");
        assert_eq!(
            args,
            "eval --policy intent --scene testing --seed 7 --entries 300 --engine inproc --out o --theta t/theta.bin"
        );
    }
}
