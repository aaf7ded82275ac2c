//! `imarl chaos`: the kill drill over a realtime evaluation.

use anyhow::{bail, Result};
use imarl_core::errors::bad_input;
use std::io::Write;
use std::path::PathBuf;

use super::args::ChaosArgs;

/// `imarl chaos`.
pub(super) fn chaos(a: ChaosArgs) -> Result<()> {
    let theta = a.theta.or_else(|| {
        let p = PathBuf::from("runs/train/theta.bin");
        p.exists().then_some(p)
    });
    crate::supervise::check_writable(&a.out).map_err(bad_input)?;
    let report = crate::chaos::run(&crate::chaos::Drill {
        theta,
        seconds: a.seconds,
        kills: a.kills,
        sim: a.sim,
        seed: a.seed,
        tick_hz: a.tick_hz,
        out: a.out,
    })?;
    let mut out = std::io::stdout().lock();
    out.write_all(crate::chaos::table(&report).as_bytes())?;
    out.flush()?;
    if report.lost_ledger_entries != 0 {
        bail!("the ledger lost {} entries", report.lost_ledger_entries);
    }
    Ok(())
}
