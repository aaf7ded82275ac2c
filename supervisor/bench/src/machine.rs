//! The machine the figures come from (`nproc`, CPU model name, kernel).

use serde::Serialize;

/// What the figures depend on.
#[derive(Debug, Clone, Serialize)]
pub struct Machine {
    /// Cores this process may run on (`nproc`).
    pub nproc: usize,
    /// The CPU's model name (`lscpu`'s "Model name").
    pub cpu: String,
    /// The kernel release (`uname -r`).
    pub kernel: String,
    /// Load average over the last minute when the run started (other work on
    /// the machine shows here).
    pub load_1min: Option<f64>,
}

impl Machine {
    /// Reads /proc.
    pub fn probe() -> Machine {
        let read = |p: &str| std::fs::read_to_string(p).unwrap_or_default();
        let cpu = read("/proc/cpuinfo")
            .lines()
            .find(|l| l.starts_with("model name"))
            .and_then(|l| l.split_once(':'))
            .map(|(_, v)| v.trim().to_string())
            .unwrap_or_else(|| "unknown".into());
        Machine {
            nproc: std::thread::available_parallelism().map_or(1, |n| n.get()),
            cpu,
            kernel: read("/proc/sys/kernel/osrelease").trim().to_string(),
            load_1min: load_1min(),
        }
    }
}

/// The load average over the last minute (`/proc/loadavg`).
pub fn load_1min() -> Option<f64> {
    std::fs::read_to_string("/proc/loadavg")
        .ok()?
        .split_whitespace()
        .next()?
        .parse()
        .ok()
}

/// The machine's CPU time so far (`/proc/stat`, all cores, in ticks): what
/// was stolen by the hypervisor, and everything.
#[derive(Debug, Clone, Copy)]
pub struct CpuTimes {
    steal: u64,
    total: u64,
}

impl CpuTimes {
    /// Reads `/proc/stat`.
    pub fn now() -> Option<CpuTimes> {
        let text = std::fs::read_to_string("/proc/stat").ok()?;
        let fields: Vec<u64> = text
            .lines()
            .next()?
            .split_whitespace()
            .skip(1)
            .filter_map(|v| v.parse().ok())
            .collect();
        Some(CpuTimes {
            steal: *fields.get(7)?,
            total: fields.iter().take(8).sum(),
        })
    }

    /// The share of the machine's CPU time since `earlier` that the
    /// hypervisor gave to other guests: on a shared host, what makes wall
    /// times of the same work differ from run to run.
    pub fn steal_since(&self, earlier: &CpuTimes) -> f64 {
        let total = self.total.saturating_sub(earlier.total);
        self.steal.saturating_sub(earlier.steal) as f64 / total.max(1) as f64
    }
}
