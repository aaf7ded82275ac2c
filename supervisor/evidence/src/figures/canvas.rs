//! What every figure shares: the embedded font (DejaVu Sans from the `dejavu`
//! crate, so text renders on a machine with no system fonts), saving one
//! drawing as PNG and SVG, and the colours.

use anyhow::{anyhow, Context, Result};
use imarl_sim::{Scene, TargetKind};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::path::{Path, PathBuf};
use std::sync::OnceLock;

/// The font family every figure's text uses.
pub const FONT: &str = "sans-serif";

/// Registers the embedded font with plotters (once per process).
pub fn register_fonts() -> Result<()> {
    static REGISTERED: OnceLock<Result<(), String>> = OnceLock::new();
    REGISTERED
        .get_or_init(|| {
            let fonts = [
                (FontStyle::Normal, dejavu::sans::regular()),
                (FontStyle::Bold, dejavu::sans::bold()),
                (FontStyle::Italic, dejavu::sans::oblique()),
            ];
            for (style, bytes) in fonts {
                plotters::style::register_font(FONT, style, bytes)
                    .map_err(|_| "the embedded DejaVu Sans font is invalid".to_string())?;
            }
            Ok(())
        })
        .clone()
        .map_err(|e| anyhow!(e))
}

/// The legend of a chart's labelled series, boxed on white in the corner
/// `position`, in the figures' legend font.
pub fn draw_legend<'a, DB: DrawingBackend + 'a, CT: CoordTranslate>(
    chart: &mut ChartContext<'a, DB, CT>,
    position: SeriesLabelPosition,
) -> Result<()> {
    chart
        .configure_series_labels()
        .position(position)
        .background_style(WHITE.mix(0.9))
        .border_style(RGBColor(180, 180, 180))
        .label_font(text(14))
        .draw()
        .map_err(plot_err)?;
    Ok(())
}

/// A drawing error of any backend, as an error of this crate.
pub fn plot_err<E: std::fmt::Display>(e: E) -> anyhow::Error {
    anyhow!("drawing failed: {e}")
}

/// A figure that can be drawn on any plotters backend.
pub trait Figure {
    /// Width and height in pixels.
    fn size(&self) -> (u32, u32);
    /// Draws on a white canvas of [`Figure::size`].
    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()>;
}

/// Writes `DIR/STEM.png` and `DIR/STEM.svg`; returns their paths.
pub fn save<F: Figure>(figure: &F, dir: &Path, stem: &str) -> Result<Vec<PathBuf>> {
    register_fonts()?;
    std::fs::create_dir_all(dir).with_context(|| format!("cannot create {}", dir.display()))?;
    let png = dir.join(format!("{stem}.png"));
    {
        let root = BitMapBackend::new(&png, figure.size()).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        figure.draw(&root)?;
        root.present()
            .map_err(plot_err)
            .with_context(|| format!("cannot write {}", png.display()))?;
    }
    let svg = dir.join(format!("{stem}.svg"));
    {
        let root = SVGBackend::new(&svg, figure.size()).into_drawing_area();
        root.fill(&WHITE).map_err(plot_err)?;
        figure.draw(&root)?;
        root.present()
            .map_err(plot_err)
            .with_context(|| format!("cannot write {}", svg.display()))?;
    }
    Ok(vec![png, svg])
}

/// A text style of the figures' font.
pub fn text(size: u32) -> TextStyle<'static> {
    (FONT, size).into_font().into()
}

/// A bold text style.
pub fn bold(size: u32) -> TextStyle<'static> {
    (FONT, size, FontStyle::Bold).into_font().into()
}

/// Ten distinguishable colours (matplotlib's tab10).
pub const QUALITATIVE: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of robot `i`.
pub fn robot_colour(i: usize) -> RGBColor {
    QUALITATIVE[i % QUALITATIVE.len()]
}

/// Colour of an entrance goal.
pub const ENTRANCE: RGBColor = RGBColor(170, 170, 170);
/// Colour of a crossroad goal.
pub const CROSSROAD: RGBColor = RGBColor(222, 203, 164);
/// Colour of tracking a human.
pub const TRACK: RGBColor = RGBColor(40, 40, 40);

/// The colour of a goal label (`building:library`, `entrance:…`, `track:17`):
/// each building of the scene its own, one colour per other goal type.
pub fn goal_colour(scene: &Scene, label: &str) -> RGBColor {
    let (kind, name) = label.split_once(':').unwrap_or((label, ""));
    match kind {
        "building" => scene
            .buildings()
            .position(|b| b.name == name)
            .map_or(QUALITATIVE[7], |i| QUALITATIVE[i % QUALITATIVE.len()]),
        "entrance" => ENTRANCE,
        "crossroad" => CROSSROAD,
        "track" => TRACK,
        _ => WHITE,
    }
}

/// The legend of [`goal_colour`]: every building of the scene, then the other goal types.
pub fn goal_legend(scene: &Scene) -> Vec<(String, RGBColor)> {
    let mut out: Vec<(String, RGBColor)> = scene
        .targets_of(TargetKind::Building)
        .map(|b| {
            (
                format!("building {}", b.name),
                goal_colour(scene, &format!("building:{}", b.name)),
            )
        })
        .collect();
    out.push(("an entrance".into(), ENTRANCE));
    out.push(("a crossroad".into(), CROSSROAD));
    out.push(("tracking a human".into(), TRACK));
    out
}

/// A diverging colour for `v` on `[-max, max]`: blue below zero, white at zero, red above.
pub fn diverging(v: f32, max: f32) -> RGBColor {
    let t = if max > 0.0 {
        (v / max).clamp(-1.0, 1.0)
    } else {
        0.0
    };
    let (end, t) = if t >= 0.0 {
        ((178.0, 24.0, 43.0), t)
    } else {
        ((33.0, 102.0, 172.0), -t)
    };
    let mix = |e: f32| (255.0 + (e - 255.0) * t).round() as u8;
    RGBColor(mix(end.0), mix(end.1), mix(end.2))
}

/// A figure's title in bold and, under it, where its data came from.
pub fn draw_heading<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    title: String,
    size: u32,
    source: &str,
) -> Result<()> {
    area.draw(&Text::new(title, (20, 8), bold(size)))
        .map_err(plot_err)?;
    area.draw(&Text::new(source.to_string(), (20, 36), text(13)))
        .map_err(plot_err)?;
    Ok(())
}

/// Lines of notes under a figure, one below the other from `top` pixels.
pub fn draw_notes<DB: DrawingBackend>(
    area: &DrawingArea<DB, Shift>,
    lines: &[String],
    top: i32,
) -> Result<()> {
    for (i, line) in lines.iter().enumerate() {
        area.draw(&Text::new(
            line.clone(),
            (20, top + 22 * i as i32),
            text(13),
        ))
        .map_err(plot_err)?;
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn diverging_is_white_at_zero_and_saturates() {
        assert_eq!(diverging(0.0, 1.0), RGBColor(255, 255, 255));
        assert_eq!(diverging(2.0, 1.0), RGBColor(178, 24, 43));
        assert_eq!(diverging(-1.0, 1.0), RGBColor(33, 102, 172));
    }

    #[test]
    fn each_building_has_its_own_colour() {
        let scene = Scene::builtin("training").unwrap();
        let legend = goal_legend(&scene);
        assert_eq!(legend.len(), scene.buildings().count() + 3);
        let mut colours: Vec<_> = legend.iter().map(|(_, c)| (c.0, c.1, c.2)).collect();
        colours.sort();
        colours.dedup();
        assert_eq!(colours.len(), legend.len());
    }
}
