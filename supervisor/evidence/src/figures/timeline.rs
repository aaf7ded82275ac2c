//! Fig. 8 style: each robot's goal over a run, one row per robot and one colour
//! per goal, with a strip marking the ticks on which the team hovers over
//! pairwise different buildings. The whole run on top, its start below.

use super::canvas::{bold, goal_colour, goal_legend, plot_err, text, Figure};
use super::goals::Timeline;
use anyhow::Result;
use imarl_sim::Scene;
use plotters::coord::ranged1d::SegmentValue;
use plotters::coord::Shift;
use plotters::prelude::*;

/// Colour of the "on distinct buildings" strip.
const DISTINCT: RGBColor = RGBColor(60, 170, 90);

/// The goal-timeline figure of one run.
pub struct TimelineFigure {
    /// The run's scene.
    pub scene: Scene,
    /// The run's goals.
    pub timeline: Timeline,
    /// Per tick, whether the team was on pairwise different buildings (from the replay).
    pub distinct: Option<Vec<bool>>,
    /// The run's equilibrium tick (summary.json).
    pub equilibrium_tick: Option<u64>,
    /// Ticks shown in the lower, zoomed panel.
    pub window: u64,
    /// Where the run came from (shown in the title).
    pub source: String,
}

impl TimelineFigure {
    fn rows(&self) -> i32 {
        self.timeline.robots() as i32 + i32::from(self.distinct.is_some())
    }

    /// Chart row of robot `r` (robot 0 on top).
    fn row_of(&self, r: usize) -> i32 {
        self.rows() - 1 - r as i32
    }

    fn row_label(&self, row: i32) -> String {
        let robot = self.rows() - 1 - row;
        if (robot as usize) < self.timeline.robots() {
            format!("robot {robot}")
        } else {
            "on distinct buildings".into()
        }
    }

    fn panel<DB: DrawingBackend>(
        &self,
        area: &DrawingArea<DB, Shift>,
        until: u64,
        caption: String,
    ) -> Result<()> {
        let rows = self.rows();
        let until = until.min(self.timeline.end).max(1);
        let mut chart = ChartBuilder::on(area)
            .caption(caption, bold(17))
            .margin(10)
            .x_label_area_size(36)
            .y_label_area_size(170)
            .build_cartesian_2d(0f64..until as f64, (0..rows - 1).into_segmented())
            .map_err(plot_err)?;
        chart
            .configure_mesh()
            .disable_y_mesh()
            .x_desc("tick")
            .x_label_formatter(&|x| format!("{x:.0}"))
            .label_style(text(14))
            .axis_desc_style(text(14))
            .y_labels(rows as usize)
            .y_label_formatter(&|v| match v {
                SegmentValue::CenterOf(row) => self.row_label(*row),
                _ => String::new(),
            })
            .draw()
            .map_err(plot_err)?;
        for r in 0..self.timeline.robots() {
            let row = self.row_of(r);
            let bars = self
                .timeline
                .segments(r, until)
                .into_iter()
                .map(|(from, to, label)| {
                    Rectangle::new(
                        [
                            (from as f64, SegmentValue::Exact(row)),
                            (to as f64, SegmentValue::Exact(row + 1)),
                        ],
                        goal_colour(&self.scene, label).filled(),
                    )
                });
            chart.draw_series(bars).map_err(plot_err)?;
        }
        if let Some(distinct) = &self.distinct {
            let runs = true_runs(distinct, until);
            chart
                .draw_series(runs.into_iter().map(|(a, b)| {
                    Rectangle::new(
                        [
                            (a as f64, SegmentValue::Exact(0)),
                            (b as f64, SegmentValue::Exact(1)),
                        ],
                        DISTINCT.filled(),
                    )
                }))
                .map_err(plot_err)?;
        }
        for row in 1..rows {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![
                        (0.0, SegmentValue::Exact(row)),
                        (until as f64, SegmentValue::Exact(row)),
                    ],
                    WHITE.stroke_width(3),
                )))
                .map_err(plot_err)?;
        }
        if let Some(t) = self.equilibrium_tick.filter(|&t| t < until) {
            chart
                .draw_series(std::iter::once(PathElement::new(
                    vec![
                        (t as f64, SegmentValue::Exact(0)),
                        (t as f64, SegmentValue::Last),
                    ],
                    BLACK.stroke_width(2),
                )))
                .map_err(plot_err)?;
        }
        Ok(())
    }

    fn legend<DB: DrawingBackend>(&self, area: &DrawingArea<DB, Shift>) -> Result<()> {
        let mut items = goal_legend(&self.scene);
        if self.distinct.is_some() {
            items.push(("all robots over different buildings".into(), DISTINCT));
        }
        let (mut x, mut y) = (20, 10);
        for (label, colour) in items {
            let width = 34 + 8 * label.chars().count() as i32;
            if x + width > 1280 {
                x = 20;
                y += 26;
            }
            area.draw(&Rectangle::new([(x, y), (x + 22, y + 16)], colour.filled()))
                .map_err(plot_err)?;
            area.draw(&Text::new(label, (x + 28, y), text(14)))
                .map_err(plot_err)?;
            x += width;
        }
        let eq = match self.equilibrium_tick {
            Some(t) => format!("black line: the run's equilibrium tick {t} (summary.json)"),
            None => "no equilibrium in this run (summary.json)".into(),
        };
        area.draw(&Text::new(eq, (20, y + 30), text(14)))
            .map_err(plot_err)?;
        Ok(())
    }
}

/// `[from, to)` runs of `true` in `flags[..until]`.
fn true_runs(flags: &[bool], until: u64) -> Vec<(u64, u64)> {
    let end = (until as usize).min(flags.len());
    let mut out = Vec::new();
    let mut start = None;
    for (t, &f) in flags[..end].iter().enumerate() {
        match (f, start) {
            (true, None) => start = Some(t as u64),
            (false, Some(s)) => {
                out.push((s, t as u64));
                start = None;
            }
            _ => {}
        }
    }
    if let Some(s) = start {
        out.push((s, end as u64));
    }
    out
}

impl Figure for TimelineFigure {
    fn size(&self) -> (u32, u32) {
        (1300, 800)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (title, rest) = root.split_vertically(56);
        title
            .draw(&Text::new(
                "Each robot's goal over the run (cf. Fig. 8)",
                (20, 8),
                bold(22),
            ))
            .map_err(plot_err)?;
        title
            .draw(&Text::new(self.source.clone(), (20, 34), text(13)))
            .map_err(plot_err)?;
        let (top, rest) = rest.split_vertically(330);
        let (bottom, legend) = rest.split_vertically(330);
        let end = self.timeline.end;
        self.panel(&top, end, format!("the whole run: ticks 0–{end}"))?;
        let window = self.window.min(end);
        self.panel(&bottom, window, format!("the start: ticks 0–{window}"))?;
        self.legend(&legend)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn true_runs_are_half_open_and_clipped() {
        let flags = [false, true, true, false, true, true, true];
        assert_eq!(true_runs(&flags, 100), vec![(1, 3), (4, 7)]);
        assert_eq!(true_runs(&flags, 5), vec![(1, 3), (4, 5)]);
    }
}
