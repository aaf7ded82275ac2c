//! The learning curve: the intent-aware team's capture rate on the training
//! scene against training iterations (100 … 1000), its range over seeds, the
//! non-learning baselines as horizontal lines, and Table I's numbers dashed.

use super::canvas::{bold, draw_legend, plot_err, text, Figure, QUALITATIVE};
use crate::paper::{Method, ITERATIONS};
use crate::table1::Table1;
use anyhow::{Context, Result};
use plotters::coord::types::RangedCoordf64;
use plotters::coord::Shift;
use plotters::prelude::*;

/// The learning-curve figure of a `table1.json`.
pub struct CurveFigure {
    /// The measured table.
    pub table: Table1,
}

const OURS: RGBColor = QUALITATIVE[3];
const RANDOM: RGBColor = QUALITATIVE[0];
const GREEDY: RGBColor = QUALITATIVE[2];

/// One training-scene column of a method: iterations, then percent.
struct Point {
    iterations: f64,
    mean: f64,
    min: f64,
    max: f64,
    per_seed: Vec<f64>,
}

impl CurveFigure {
    /// A method's training-scene columns that have numbers.
    fn points(&self, method: Method) -> Result<Vec<Point>> {
        let row = self
            .table
            .row(method)
            .with_context(|| format!("table1.json has no {} row", method.label()))?;
        Ok(row
            .cells
            .iter()
            .zip(ITERATIONS)
            .filter_map(|(c, k)| {
                c.spread_percent.map(|s| Point {
                    iterations: k as f64,
                    mean: s.mean,
                    min: s.min,
                    max: s.max,
                    per_seed: c.per_seed_percent.clone(),
                })
            })
            .collect())
    }

    fn testing_note(&self) -> String {
        let parts: Vec<String> = [Method::Ours, Method::Random, Method::Greedy]
            .iter()
            .filter_map(|&m| {
                let cell = self.table.row(m)?.cells.last()?;
                let mean = cell
                    .spread_percent
                    .map_or("—".into(), |s| format!("{:.1}", s.mean));
                let paper = cell.paper_percent?;
                Some(format!("{} {mean} % (paper {paper:.1})", m.label()))
            })
            .collect();
        format!(
            "Testing scene with the 1000-iteration θ: {}",
            parts.join(", ")
        )
    }
}

impl Figure for CurveFigure {
    fn size(&self) -> (u32, u32) {
        (1000, 680)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (plot, footer) = root.split_vertically(630);
        let n = self.table.seeds.len();
        let mut chart = axes(&plot, n)?;
        let ours = self.points(Method::Ours)?;
        if !ours.is_empty() {
            draw_seeds(&mut chart, &ours, n)?;
        }
        draw_paper(&mut chart)?;
        chart
            .draw_series(
                ours.iter()
                    .map(|p| Circle::new((p.iterations, p.mean), 5, OURS.filled())),
            )
            .map_err(plot_err)?;
        for (method, colour) in [(Method::Random, RANDOM), (Method::Greedy, GREEDY)] {
            self.draw_baseline(&mut chart, method, colour)?;
        }
        draw_legend(&mut chart, SeriesLabelPosition::UpperLeft)?;
        footer
            .draw(&Text::new(self.testing_note(), (80, 10), text(14)))
            .map_err(plot_err)?;
        Ok(())
    }
}

/// The curve's chart: iterations against percent.
type CurveChart<'a, DB> = ChartContext<'a, DB, Cartesian2d<RangedCoordf64, RangedCoordf64>>;

/// The chart with its caption and axes drawn.
fn axes<DB: DrawingBackend>(
    plot: &DrawingArea<DB, Shift>,
    seeds: usize,
) -> Result<CurveChart<'_, DB>> {
    let mut chart = ChartBuilder::on(plot)
        .caption(
            format!("Capture rate on the training scene vs training iterations ({seeds} seed(s))"),
            bold(20),
        )
        .margin(16)
        .x_label_area_size(48)
        .y_label_area_size(60)
        .build_cartesian_2d(0f64..1050f64, 0f64..100f64)
        .map_err(plot_err)?;
    chart
        .configure_mesh()
        .x_desc("training iterations (reward ticks)")
        .y_desc("capture rate (%)")
        .x_label_formatter(&|v| format!("{v:.0}"))
        .y_label_formatter(&|v| format!("{v:.0}"))
        .label_style(text(15))
        .axis_desc_style(text(16))
        .light_line_style(RGBColor(235, 235, 235))
        .draw()
        .map_err(plot_err)?;
    Ok(chart)
}

/// Ours over the seeds: the band from the lowest to the highest seed, each
/// seed's dot and the mean's line.
fn draw_seeds<DB: DrawingBackend>(
    chart: &mut CurveChart<'_, DB>,
    ours: &[Point],
    n: usize,
) -> Result<()> {
    let mut band: Vec<(f64, f64)> = ours.iter().map(|p| (p.iterations, p.max)).collect();
    band.extend(ours.iter().rev().map(|p| (p.iterations, p.min)));
    chart
        .draw_series(std::iter::once(Polygon::new(band, OURS.mix(0.18).filled())))
        .map_err(plot_err)?
        .label(format!("ours: range over {n} seed(s)"))
        .legend(|(x, y)| Rectangle::new([(x, y - 6), (x + 20, y + 6)], OURS.mix(0.18).filled()));
    chart
        .draw_series(ours.iter().flat_map(|p| {
            p.per_seed
                .iter()
                .map(move |&v| Circle::new((p.iterations, v), 3, OURS.mix(0.6).filled()))
        }))
        .map_err(plot_err)?;
    chart
        .draw_series(LineSeries::new(
            ours.iter().map(|p| (p.iterations, p.mean)),
            OURS.stroke_width(3),
        ))
        .map_err(plot_err)?
        .label("ours: mean (dots: each seed)")
        .legend(|(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], OURS.stroke_width(3)));
    Ok(())
}

/// Table I's numbers for ours, dashed with triangles.
fn draw_paper<DB: DrawingBackend>(chart: &mut CurveChart<'_, DB>) -> Result<()> {
    let paper: Vec<(f64, f64)> = ITERATIONS
        .iter()
        .zip(Method::Ours.paper().unwrap_or_default())
        .map(|(&k, v)| (k as f64, v))
        .collect();
    chart
        .draw_series(DashedLineSeries::new(
            paper.clone(),
            8,
            6,
            OURS.mix(0.7).stroke_width(2),
        ))
        .map_err(plot_err)?
        .label("ours: paper (Table I, triangles)")
        .legend(|(x, y)| {
            PathElement::new(vec![(x, y), (x + 20, y)], OURS.mix(0.7).stroke_width(1))
        });
    chart
        .draw_series(
            paper
                .iter()
                .map(|&p| TriangleMarker::new(p, 7, OURS.mix(0.7).stroke_width(2))),
        )
        .map_err(plot_err)?;
    Ok(())
}

impl CurveFigure {
    /// A baseline that does not learn: its measured rate as a line and the
    /// paper's dashed.
    fn draw_baseline<DB: DrawingBackend>(
        &self,
        chart: &mut CurveChart<'_, DB>,
        method: Method,
        colour: RGBColor,
    ) -> Result<()> {
        if let Some(p) = self.points(method)?.first() {
            let mean = p.mean;
            chart
                .draw_series(LineSeries::new(
                    [(0.0, mean), (1050.0, mean)],
                    colour.stroke_width(2),
                ))
                .map_err(plot_err)?
                .label(format!("{}: {mean:.1} % (does not learn)", method.label()))
                .legend(move |(x, y)| {
                    PathElement::new(vec![(x, y), (x + 20, y)], colour.stroke_width(2))
                });
        }
        let Some(pv) = method.paper().map(|p| p[0]) else {
            return Ok(());
        };
        chart
            .draw_series(DashedLineSeries::new(
                [(0.0, pv), (1050.0, pv)],
                4,
                6,
                colour.mix(0.6).stroke_width(1),
            ))
            .map_err(plot_err)?
            .label(format!("{}: paper {pv:.1} %", method.label()))
            .legend(move |(x, y)| {
                PathElement::new(vec![(x, y), (x + 20, y)], colour.mix(0.6).stroke_width(1))
            });
        Ok(())
    }
}
