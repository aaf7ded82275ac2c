//! The paper's figures from a reproduction's files, as PNG and SVG: the value
//! landscape θ (Fig. 7), the learning curve of Table I, each robot's goal over
//! a run (Fig. 8), the scene's map with the robots' paths, and the map of a
//! robot leaving its post to follow a human and coming back (when the run has one).

mod canvas;
mod curve;
mod goals;
mod intercept;
mod map;
mod recording;
mod theta;
mod timeline;

pub use canvas::{register_fonts, Figure};
pub use goals::Timeline;
pub use recording::{record, Recording};

use super::table1::Table1;
use anyhow::{Context, Result};
use imarl_core::errors::bad_input;
use imarl_core::report::Summary;
use imarl_core::spec::RunSpec;
use std::path::{Path, PathBuf};

/// Every figure's input; a figure whose input is `None` is not drawn.
#[derive(Debug, Clone, PartialEq)]
pub struct Inputs {
    /// A θ checkpoint (Fig. 7).
    pub theta: Option<PathBuf>,
    /// An evaluation run directory (Fig. 8, the map).
    pub run: Option<PathBuf>,
    /// A `table1.json` (the learning curve).
    pub table: Option<PathBuf>,
    /// Ticks of the run's start shown in the zoomed timeline and the map.
    pub window: u64,
}

/// Where the figures of an output directory go.
pub fn figures_dir(out: &Path) -> PathBuf {
    out.join("figures")
}

fn source(label: &str, path: &Path) -> String {
    format!("{label}: {}", path.display())
}

/// Draws every figure whose input is given into `dir`; returns the files written.
pub fn render(inputs: &Inputs, dir: &Path) -> Result<Vec<PathBuf>> {
    let mut written = Vec::new();
    if let Some(path) = &inputs.theta {
        let policy = imarl_agent::checkpoint::load_policy(path)
            .map_err(|e| bad_input(anyhow::Error::new(e)))
            .with_context(|| format!("cannot draw Fig. 7 from {}", path.display()))?;
        let figure = theta::ThetaFigure {
            theta: policy.theta,
            source: source("θ", path),
        };
        written.extend(canvas::save(&figure, dir, "fig7_theta")?);
    }
    if let Some(path) = &inputs.table {
        let table = Table1::load(path).map_err(bad_input)?;
        written.extend(canvas::save(
            &curve::CurveFigure { table },
            dir,
            "learning_curve",
        )?);
    }
    if let Some(run) = &inputs.run {
        written.extend(run_figures(run, inputs.window, dir)?);
    }
    Ok(written)
}

/// Fig. 8 and the map of one evaluation run.
fn run_figures(run: &Path, window: u64, dir: &Path) -> Result<Vec<PathBuf>> {
    let summary = Summary::load(run).map_err(bad_input)?;
    let spec = RunSpec::load(run).map_err(bad_input)?;
    let timeline = Timeline::load(run, spec.agents, summary.ticks).map_err(bad_input)?;
    let recording = record(run, &timeline, window, 2)
        .with_context(|| format!("cannot replay {}", run.display()))?;
    if recording.goal_mismatches > 0 {
        println!(
            "note: the replay of {} differs from its goals.jsonl on {} ticks",
            run.display(),
            recording.goal_mismatches
        );
    }
    let mut written = Vec::new();
    let figure = timeline::TimelineFigure {
        scene: (*recording.scene).clone(),
        timeline,
        distinct: Some(recording.distinct.clone()),
        equilibrium_tick: summary.equilibrium_tick,
        window,
        source: source("run", run),
    };
    written.extend(canvas::save(&figure, dir, "fig8_timeline")?);
    let figure = map::MapFigure {
        recording,
        source: source("run", run),
    };
    written.extend(canvas::save(&figure, dir, "map_paths")?);
    if let Some(figure) = intercept::find(run, source("run", run))? {
        written.extend(canvas::save(&figure, dir, "map_interception")?);
    }
    Ok(written)
}
