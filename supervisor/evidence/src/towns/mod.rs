//! Generated towns: `imarl town` writes one (the layout is
//! [`imarl_sim::scene::generate`]), `imarl sweep` trains and evaluates teams on
//! many and says, run by run, how close they came to the bounds and why not.
//!
//! The one call a user makes first: `imarl town --seed 1 --out my-town.toml`.

pub mod classify;
pub mod sweep;
pub mod sweep_md;

pub use sweep::SweepArgs;

use anyhow::{Context, Result};
use clap::Args;
use imarl_core::errors::bad_input;
use imarl_sim::scene::{generate, TownParams};
use std::path::PathBuf;

/// `imarl town`.
#[derive(Debug, Args)]
pub struct TownArgs {
    /// The layout's seed (the same arguments give the same file).
    #[arg(long)]
    pub seed: u64,
    /// Buildings (doors humans enter).
    #[arg(long, default_value_t = 5)]
    pub buildings: usize,
    /// Entrances on the border.
    #[arg(long, default_value_t = 3)]
    pub entrances: usize,
    /// Crossroads.
    #[arg(long, default_value_t = 3)]
    pub crossroads: usize,
    /// Map width, metres.
    #[arg(long, default_value_t = 200.0)]
    pub width: f32,
    /// Map height, metres.
    #[arg(long, default_value_t = 200.0)]
    pub height: f32,
    /// The scene file to write.
    #[arg(long)]
    pub out: PathBuf,
}

impl TownArgs {
    /// The generator's parameters.
    pub fn params(&self) -> TownParams {
        TownParams {
            seed: self.seed,
            buildings: self.buildings,
            entrances: self.entrances,
            crossroads: self.crossroads,
            width: self.width,
            height: self.height,
        }
    }
}

/// `imarl town`: generates the town and writes it atomically.
pub fn town_cmd(args: TownArgs) -> Result<()> {
    let town = generate(&args.params()).map_err(bad_input)?;
    imarl_core::spec::write_atomic(&args.out, town.toml.as_bytes())
        .with_context(|| format!("cannot write the town to {}", args.out.display()))
        .map_err(bad_input)?;
    let s = &town.scene;
    println!(
        "town {}: {} buildings, {} entrances, {} crossroads, {} roads on {} × {} m; wrote {}",
        s.name,
        s.buildings().count(),
        s.entrances().count(),
        s.targets_of(imarl_sim::TargetKind::Crossroad).count(),
        s.roads.roads().len(),
        s.width,
        s.height,
        args.out.display()
    );
    Ok(())
}
