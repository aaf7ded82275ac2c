//! The scene's map (roads, buildings, entrances and crossroads with their
//! names) with the robots' paths over the start of a run.

use super::canvas::{
    bold, draw_heading, draw_legend, draw_notes, plot_err, robot_colour, text, Figure,
};
use super::recording::Recording;
use anyhow::Result;
use imarl_sim::{Scene, TargetKind};
use plotters::coord::types::RangedCoordf32;
use plotters::coord::Shift;
use plotters::prelude::*;

const ROAD: RGBColor = RGBColor(200, 200, 200);
const BUILDING: RGBColor = RGBColor(120, 30, 30);
const ENTRANCE: RGBColor = RGBColor(30, 110, 50);
const CROSSROAD: RGBColor = RGBColor(110, 110, 110);

/// The map-and-paths figure of one replayed run.
pub struct MapFigure {
    /// What the replay saw.
    pub recording: Recording,
    /// Where the run came from (shown in the title).
    pub source: String,
}

const PLOT: u32 = 820;

impl Figure for MapFigure {
    fn size(&self) -> (u32, u32) {
        let s = &self.recording.scene;
        let h = (PLOT as f32 * s.height / s.width.max(1.0)) as u32;
        (PLOT + 120, h + 210)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let rec = &self.recording;
        let (title, rest) = root.split_vertically(60);
        self.draw_title(&title)?;
        let (plot, footer) = rest.split_vertically(rest.dim_in_pixel().1 - 90);
        let mut chart = axes(&plot, &rec.scene)?;
        draw_roads(&mut chart, &rec.scene)?;
        draw_paths(&mut chart, &rec.paths)?;
        draw_targets(&mut chart, &rec.scene)?;
        draw_ends(&mut chart, &rec.paths)?;
        draw_legend(&mut chart, SeriesLabelPosition::UpperRight)?;
        self.draw_footer(&footer)
    }
}

/// The map's chart: metres on both axes, no grid.
pub(super) type MapChart<'a, DB> =
    ChartContext<'a, DB, Cartesian2d<RangedCoordf32, RangedCoordf32>>;

impl MapFigure {
    /// The scene and the ticks the paths cover, and where the run came from.
    fn draw_title<DB: DrawingBackend>(&self, title: &DrawingArea<DB, Shift>) -> Result<()> {
        let rec = &self.recording;
        let line = format!(
            "{} scene: the robots' paths over ticks 0–{}",
            rec.scene.name, rec.window
        );
        draw_heading(title, line, 22, &self.source)
    }

    /// The legend of the markers and how the paths were obtained.
    fn draw_footer<DB: DrawingBackend>(&self, footer: &DrawingArea<DB, Shift>) -> Result<()> {
        let rec = &self.recording;
        let notes = [
            format!(
                "Squares: buildings of interest (doors), triangles: entrances, dots: crossroads; grey: roads. Paths sampled every {} ticks;",
                rec.every
            ),
            format!(
                "x: where the robots start, filled dot: where each is at tick {}. Positions from an in-process replay of the run{}.",
                rec.window,
                if rec.goal_mismatches == 0 {
                    " (its goals equal goals.jsonl at every tick)".to_string()
                } else {
                    format!(" (goals differ from goals.jsonl on {} ticks)", rec.goal_mismatches)
                }
            ),
        ];
        draw_notes(footer, &notes, 14)
    }
}

/// The chart over the scene, in metres, with its axes drawn.
pub(super) fn axes<'a, DB: DrawingBackend>(
    plot: &'a DrawingArea<DB, Shift>,
    scene: &Scene,
) -> Result<MapChart<'a, DB>> {
    let mut chart = ChartBuilder::on(plot)
        .margin(14)
        .x_label_area_size(34)
        .y_label_area_size(50)
        .build_cartesian_2d(0f32..scene.width, 0f32..scene.height)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .disable_mesh()
        .x_desc("x (m)")
        .y_desc("y (m)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(text(13))
        .axis_desc_style(text(14))
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

/// The road graph, one grey segment per road.
pub(super) fn draw_roads<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    scene: &Scene,
) -> Result<()> {
    let at = |t: imarl_sim::TargetId| {
        let p = scene.targets[t.index()].pos;
        (p.x, p.y)
    };
    chart
        .draw_series(
            scene
                .roads
                .roads()
                .iter()
                .map(|&(a, b)| PathElement::new(vec![at(a), at(b)], ROAD.stroke_width(6))),
        )
        .map_err(plot_err)?;
    Ok(())
}

/// Each robot's path, in its colour, with its legend entry.
fn draw_paths<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    paths: &[Vec<(f32, f32)>],
) -> Result<()> {
    for (i, path) in paths.iter().enumerate() {
        let colour = robot_colour(i);
        chart
            .draw_series(LineSeries::new(
                path.iter().copied(),
                colour.mix(0.55).stroke_width(2),
            ))
            .map_err(plot_err)?
            .label(format!("robot {i}"))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(3))
            });
    }
    Ok(())
}

/// The targets by kind (square, triangle, dot) with their names.
pub(super) fn draw_targets<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    scene: &Scene,
) -> Result<()> {
    for t in &scene.targets {
        let p = (t.pos.x, t.pos.y);
        let (colour, label) = match t.kind {
            TargetKind::Building => (BUILDING, bold(14).color(&BUILDING)),
            TargetKind::Entrance => (ENTRANCE, text(13).color(&ENTRANCE)),
            TargetKind::Crossroad => (CROSSROAD, text(12).color(&CROSSROAD)),
        };
        let marker = EmptyElement::at(p)
            + match t.kind {
                TargetKind::Building => {
                    Rectangle::new([(-7, -7), (7, 7)], colour.filled()).into_dyn()
                }
                TargetKind::Entrance => TriangleMarker::new((0, 0), 8, colour.filled()).into_dyn(),
                TargetKind::Crossroad => Circle::new((0, 0), 4, colour.filled()).into_dyn(),
            }
            + Text::new(t.name.clone(), (9, -18), label);
        chart.plotting_area().draw(&marker).map_err(plot_err)?;
    }
    Ok(())
}

/// Where each robot starts (a cross) and where it is at the end (a dot
/// labelled with its id).
fn draw_ends<DB: DrawingBackend>(
    chart: &mut MapChart<'_, DB>,
    paths: &[Vec<(f32, f32)>],
) -> Result<()> {
    for (i, path) in paths.iter().enumerate() {
        let colour = robot_colour(i);
        if let Some(&start) = path.first() {
            chart
                .plotting_area()
                .draw(&Cross::new(start, 6, colour.stroke_width(2)))
                .map_err(plot_err)?;
        }
        if let Some(&end) = path.last() {
            let marker = EmptyElement::at(end)
                + Circle::new((0, 0), 7, colour.filled())
                + Text::new(
                    format!("r{i}"),
                    (9, 16 * i as i32 - 8),
                    bold(14).color(&colour),
                );
            chart.plotting_area().draw(&marker).map_err(plot_err)?;
        }
    }
    Ok(())
}
