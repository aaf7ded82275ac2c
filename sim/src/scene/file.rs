//! The scene file as written: plain serde structs mirroring the TOML layout
//! documented in `sim/SCENES.md`. Nothing here is checked beyond what serde
//! checks (types, unknown keys, missing required keys); `validate.rs` turns a
//! [`SceneFile`] into a [`crate::Scene`] or says what is wrong.

use serde::Deserialize;

/// The whole file.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct SceneFile {
    /// Defaults to the file stem.
    pub name: Option<String>,
    pub map: MapSection,
    #[serde(default)]
    pub robots: RobotsSection,
    #[serde(default)]
    pub humans: HumansSection,
    #[serde(default)]
    pub rewards: RewardsSection,
    #[serde(default, rename = "building")]
    pub buildings: Vec<TargetEntry>,
    #[serde(default, rename = "entrance")]
    pub entrances: Vec<TargetEntry>,
    #[serde(default, rename = "crossroad")]
    pub crossroads: Vec<TargetEntry>,
    #[serde(default, rename = "road")]
    pub roads: Vec<RoadEntry>,
}

/// `[map]`: the extent, metres.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct MapSection {
    pub width: f64,
    pub height: f64,
}

/// `[rewards]`.
#[derive(Debug, Default, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RewardsSection {
    pub pay: crate::RewardRule,
}

/// `[robots]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct RobotsSection {
    pub camera_radius: f64,
    pub speed: f64,
    /// `None`: the map centre.
    pub start: Option<Vec<[f64; 2]>>,
}

impl Default for RobotsSection {
    fn default() -> Self {
        RobotsSection {
            camera_radius: 12.0,
            speed: 2.0,
            start: None,
        }
    }
}

/// `[humans]`: defaults are the authors' released code (REFERENCE.md §1).
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields, default)]
pub(super) struct HumansSection {
    pub max_alive: usize,
    pub spawn_gap: u64,
    pub spawn_probability: f64,
    pub building_probability: f64,
    pub speed: [f64; 2],
    pub building_weights: Option<Vec<f64>>,
}

impl Default for HumansSection {
    fn default() -> Self {
        HumansSection {
            max_alive: 10,
            spawn_gap: 40,
            spawn_probability: 1.0 / 40.0,
            building_probability: 0.9,
            speed: [0.8, 1.2],
            building_weights: None,
        }
    }
}

/// `[[building]]`, `[[entrance]]`, `[[crossroad]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct TargetEntry {
    pub name: String,
    pub pos: [f64; 2],
}

/// `[[road]]`.
#[derive(Debug, Deserialize)]
#[serde(deny_unknown_fields)]
pub(super) struct RoadEntry {
    pub between: [String; 2],
}

/// Parses TOML text into a [`SceneFile`]; the error says where (line and
/// column) and keeps serde's message, which names the offending key.
pub(super) fn parse(text: &str) -> Result<SceneFile, String> {
    toml::from_str(text).map_err(|e| {
        let message = e.message().trim_end();
        match e.span() {
            Some(span) => {
                let (line, column) = line_column(text, span.start);
                format!("line {line}, column {column}: {message}")
            }
            None => message.to_string(),
        }
    })
}

/// 1-based line and column (in characters) of byte offset `at` in `text`.
fn line_column(text: &str, at: usize) -> (usize, usize) {
    let mut at = at.min(text.len());
    while !text.is_char_boundary(at) {
        at -= 1;
    }
    let before = &text[..at];
    let line = before.matches('\n').count() + 1;
    let line_start = before.rfind('\n').map_or(0, |i| i + 1);
    (line, before[line_start..].chars().count() + 1)
}
