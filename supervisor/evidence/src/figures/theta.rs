//! Fig. 7 style: the learned value landscape θ as labelled heat maps. Rows are
//! the deciding robot's own goal type k, columns the other agent's goal type l;
//! one panel per (other agent type, same or different target), and the own
//! values θ[self][k][k] of eq. 5.

use super::canvas::{bold, diverging, plot_err, text, Figure};
use anyhow::Result;
use imarl_agent::explain::same_slot_used;
use imarl_agent::{AgentType, Theta};
use imarl_sim::GoalType;
use plotters::coord::Shift;
use plotters::prelude::*;
use plotters::style::text_anchor::{HPos, Pos, VPos};

const CELL_W: i32 = 84;
const CELL_H: i32 = 58;
const LABEL_W: i32 = 92;

/// The value-landscape figure of one θ.
pub struct ThetaFigure {
    /// θ.
    pub theta: Theta,
    /// Where θ came from (shown in the title).
    pub source: String,
}

/// One heat-map panel: a title and a grid of values (`None`: a slot that cannot occur).
struct Panel {
    title: String,
    columns: Vec<&'static str>,
    values: Vec<Vec<Option<f32>>>,
}

impl ThetaFigure {
    fn panels(&self) -> (Panel, Vec<Panel>) {
        let own = Panel {
            title: "own value θ[self][k][k]".into(),
            columns: vec!["own"],
            values: GoalType::ALL
                .iter()
                .map(|&k| vec![Some(self.theta.own_value(k))])
                .collect(),
        };
        let grid = |agent: AgentType, same: bool, title: &str| Panel {
            title: title.into(),
            columns: GoalType::ALL.iter().map(|g| g.label()).collect(),
            values: GoalType::ALL
                .iter()
                .map(|&k| {
                    GoalType::ALL
                        .iter()
                        .map(|&l| {
                            slot_used(agent, k, l, same).then(|| self.theta.get(agent, k, l, same))
                        })
                        .collect()
                })
                .collect(),
        };
        let others = vec![
            grid(AgentType::Robot, false, "(a) other robot, different target"),
            grid(AgentType::Robot, true, "(b) other robot, same target"),
            grid(AgentType::Human, false, "(c) human, different target"),
            grid(AgentType::Human, true, "(d) human, same target"),
        ];
        (own, others)
    }

    fn max_abs(&self) -> f32 {
        self.theta
            .0
            .iter()
            .fold(0.0f32, |m, v| m.max(v.abs()))
            .max(1e-6)
    }
}

/// Whether `θ[agent][k][l]` (same or different target) can ever be non-zero:
/// a human's goals are buildings and entrances only.
fn slot_used(agent: AgentType, k: GoalType, l: GoalType, same: bool) -> bool {
    if same {
        same_slot_used(agent, k, l)
    } else {
        agent != AgentType::Human || matches!(l, GoalType::Building | GoalType::Entrance)
    }
}

fn centred(size: u32) -> TextStyle<'static> {
    text(size).pos(Pos::new(HPos::Center, VPos::Center))
}

fn draw_panel<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    panel: &Panel,
    max: f32,
) -> Result<()> {
    root.draw(&Text::new(panel.title.clone(), (x0, y0), bold(17)))
        .map_err(plot_err)?;
    let gx = x0 + LABEL_W;
    let gy = y0 + 48;
    for (j, c) in panel.columns.iter().enumerate() {
        let cx = gx + j as i32 * CELL_W + CELL_W / 2;
        root.draw(&Text::new(c.to_string(), (cx, gy - 12), centred(14)))
            .map_err(plot_err)?;
    }
    for (i, k) in GoalType::ALL.iter().enumerate() {
        let cy = gy + i as i32 * CELL_H + CELL_H / 2;
        let label = text(14).pos(Pos::new(HPos::Right, VPos::Center));
        root.draw(&Text::new(k.label().to_string(), (gx - 8, cy), label))
            .map_err(plot_err)?;
        for (j, v) in panel.values[i].iter().enumerate() {
            let x = gx + j as i32 * CELL_W;
            let y = gy + i as i32 * CELL_H;
            let (fill, label) = match v {
                Some(v) => (diverging(*v, max), format!("{v:+.3}")),
                None => (RGBColor(225, 225, 225), "—".to_string()),
            };
            root.draw(&Rectangle::new(
                [(x, y), (x + CELL_W, y + CELL_H)],
                fill.filled(),
            ))
            .map_err(plot_err)?;
            root.draw(&Rectangle::new(
                [(x, y), (x + CELL_W, y + CELL_H)],
                WHITE.stroke_width(2),
            ))
            .map_err(plot_err)?;
            let strong = v.is_some_and(|v| v.abs() > 0.6 * max);
            let style = centred(14).color(if strong { &WHITE } else { &BLACK });
            root.draw(&Text::new(label, (x + CELL_W / 2, y + CELL_H / 2), style))
                .map_err(plot_err)?;
        }
    }
    Ok(())
}

fn draw_colour_bar<DB: DrawingBackend>(
    root: &DrawingArea<DB, Shift>,
    (x0, y0): (i32, i32),
    height: i32,
    max: f32,
) -> Result<()> {
    root.draw(&Text::new("θ", (x0, y0 - 28), bold(17)))
        .map_err(plot_err)?;
    for p in 0..height {
        let v = max * (1.0 - 2.0 * p as f32 / height as f32);
        root.draw(&Rectangle::new(
            [(x0, y0 + p), (x0 + 26, y0 + p + 1)],
            diverging(v, max).filled(),
        ))
        .map_err(plot_err)?;
    }
    root.draw(&Rectangle::new(
        [(x0, y0), (x0 + 26, y0 + height)],
        BLACK.stroke_width(1),
    ))
    .map_err(plot_err)?;
    for (frac, v) in [(0.0, max), (0.5, 0.0), (1.0, -max)] {
        let y = y0 + (frac * height as f32) as i32;
        let style = text(14).pos(Pos::new(HPos::Left, VPos::Center));
        root.draw(&Text::new(format!("{v:+.3}"), (x0 + 34, y), style))
            .map_err(plot_err)?;
    }
    Ok(())
}

impl Figure for ThetaFigure {
    fn size(&self) -> (u32, u32) {
        (1340, 900)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let max = self.max_abs();
        root.draw(&Text::new(
            "Learned value landscape θ (cf. Fig. 7)",
            (20, 14),
            bold(24),
        ))
        .map_err(plot_err)?;
        root.draw(&Text::new(self.source.clone(), (20, 46), text(14)))
            .map_err(plot_err)?;
        let (own, others) = self.panels();
        draw_panel(root, (20, 90), &own, max)?;
        let spots = [(250, 90), (720, 90), (250, 430), (720, 430)];
        for (panel, spot) in others.iter().zip(spots) {
            draw_panel(root, spot, panel, max)?;
        }
        draw_colour_bar(root, (1220, 150), 480, max)?;
        let notes = [
            "Each cell θ[a][k][l] (eq. 10): the value influence on the deciding robot pursuing a goal of type k (row)",
            "of an agent of type a (robot or human) intending a goal of type l (column), weighted by the belief p(g_jl | h).",
            "Same target: l is the very target of k (a robot on the same building; a human walking into the building monitored,",
            "or the human tracked). Grey: a slot that can never be non-zero (a human's goals are buildings and entrances). Colour scale symmetric at ±max |θ|.",
        ];
        for (i, line) in notes.iter().enumerate() {
            root.draw(&Text::new(
                line.to_string(),
                (20, 790 + 22 * i as i32),
                text(14),
            ))
            .map_err(plot_err)?;
        }
        Ok(())
    }
}
