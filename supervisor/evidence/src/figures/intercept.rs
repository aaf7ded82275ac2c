//! One interception on the map: a robot over its post leaves it to follow a
//! human until the human enters a building or leaves the town, then flies
//! back to the same post (the option of `--policy anticipate`, and what
//! `--policy patrol` does by rule). Found in an in-process replay of the run.

use super::canvas::{draw_heading, draw_notes, plot_err, robot_colour, text, Figure};
use super::map::{axes, draw_roads, draw_targets};
use super::recording::replay;
use anyhow::Result;
use imarl_sim::{Goal, HumanId, Pos, Scene, TargetId};
use plotters::coord::Shift;
use plotters::prelude::*;
use std::collections::VecDeque;
use std::path::Path;
use std::sync::Arc;

/// Ticks of path shown before the robot leaves and after it is back.
const MARGIN: u64 = 20;

/// A robot over a target is this close to it, metres.
const OVER: f32 = 0.5;

/// One robot's post, chase and return, by tick.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Episode {
    /// The robot.
    pub robot: usize,
    /// The post it left and came back to.
    pub post: TargetId,
    /// The human it followed.
    pub human: HumanId,
    /// The first tick it followed the human.
    pub left: u64,
    /// The first tick it no longer did (the human entered or left).
    pub ended: u64,
    /// The first tick it was over its post again.
    pub back: u64,
}

/// Where one robot is in an episode, tick by tick.
#[derive(Debug, Clone, Copy, PartialEq)]
enum Phase {
    /// Not over a post it was sent to.
    Away,
    /// Over its post.
    AtPost(TargetId),
    /// Following a human from its post.
    Following(TargetId, HumanId, u64),
    /// Flying back to its post after the human was gone.
    Returning(TargetId, HumanId, u64, u64),
}

/// Finds the first complete episode of any robot from the goals and
/// positions of each tick.
#[derive(Debug, Clone, Default)]
pub struct Finder {
    phases: Vec<Option<Phase>>,
    /// The first complete episode.
    pub found: Option<Episode>,
}

impl Finder {
    /// Looks at robot `robot` at `tick`: its goal and how far it is from its
    /// goal's target (`None` when the goal is no target).
    pub fn see(&mut self, tick: u64, robot: usize, goal: Option<Goal>, off_target: Option<f32>) {
        if self.found.is_some() {
            return;
        }
        if self.phases.len() <= robot {
            self.phases.resize(robot + 1, None);
        }
        let phase = self.phases[robot].unwrap_or(Phase::Away);
        let over = off_target.is_some_and(|d| d <= OVER);
        let next = match (phase, goal) {
            (Phase::AtPost(p), Some(Goal::Track(h))) => Phase::Following(p, h, tick),
            (Phase::Following(p, h, left), Some(Goal::Track(g))) if g == h => {
                Phase::Following(p, h, left)
            }
            // The world clears a goal whose human is gone: the robot hovers
            // until its next decision sends it back.
            (Phase::Following(p, h, left), None) => Phase::Returning(p, h, left, tick),
            (Phase::Following(p, h, left), Some(Goal::Monitor(q))) if q == p => {
                Phase::Returning(p, h, left, tick)
            }
            (Phase::Returning(..), None) => phase,
            (Phase::Returning(p, h, left, ended), Some(Goal::Monitor(q))) if q == p => {
                if over {
                    self.found = Some(Episode {
                        robot,
                        post: p,
                        human: h,
                        left,
                        ended,
                        back: tick,
                    });
                }
                Phase::Returning(p, h, left, ended)
            }
            (_, Some(Goal::Monitor(q))) if over => Phase::AtPost(q),
            _ => Phase::Away,
        };
        self.phases[robot] = Some(next);
    }

    /// The first tick of the earliest episode still open, or `now`: what a
    /// caller keeping each tick's positions must keep from.
    fn open_since(&self, now: u64) -> u64 {
        self.phases
            .iter()
            .filter_map(|p| match p {
                Some(Phase::Following(_, _, left) | Phase::Returning(_, _, left, _)) => Some(*left),
                _ => None,
            })
            .fold(now, u64::min)
    }
}

/// What a replay saw at one tick.
struct Seen {
    tick: u64,
    robots: Vec<(usize, (f32, f32))>,
    humans: Vec<(HumanId, Pos)>,
}

/// The interception figure of one run.
pub struct InterceptFigure {
    /// The run's scene.
    pub scene: Arc<Scene>,
    /// What happened.
    pub episode: Episode,
    /// The robot's path from [`MARGIN`] ticks before it left until it was back.
    pub robot_path: Vec<(f32, f32)>,
    /// The human's path over the same ticks while it was in the town.
    pub human_path: Vec<(f32, f32)>,
    /// Where the robot was when the human was gone.
    pub at_end: (f32, f32),
    /// Where the run came from (shown in the title).
    pub source: String,
}

/// Replays the run in `run_dir` and draws its first interception, if any.
pub fn find(run_dir: &Path, source: String) -> Result<Option<InterceptFigure>> {
    let mut finder = Finder::default();
    // The robot and human positions of the ticks an episode may still show
    // (from MARGIN ticks before the earliest open one), to cut it out after.
    let mut ticks: VecDeque<Seen> = VecDeque::new();
    let (scene, _) = replay(run_dir, |town| {
        let world = town.world();
        let tick = world.tick();
        if finder.found.is_some() || ticks.back().is_some_and(|s| s.tick >= tick) {
            return;
        }
        let mut robots = Vec::new();
        for (robot, pos) in world.robots() {
            let goal = world.goal(robot);
            let off = match goal {
                Some(Goal::Monitor(t)) => Some((world.scene().targets[t.index()].pos - pos).norm()),
                _ => None,
            };
            finder.see(tick, robot.index(), goal, off);
            robots.push((robot.index(), (pos.x, pos.y)));
        }
        let humans = world.truth_humans().map(|h| (h.id, h.pos)).collect();
        ticks.push_back(Seen {
            tick,
            robots,
            humans,
        });
        let keep_from = finder.open_since(tick).saturating_sub(MARGIN);
        while ticks.front().is_some_and(|s| s.tick < keep_from) {
            ticks.pop_front();
        }
    })?;
    let Some(e) = finder.found else {
        return Ok(None);
    };
    let shown = |s: &&Seen| s.tick + MARGIN >= e.left && s.tick <= e.back;
    let robot_at = |s: &Seen| {
        s.robots
            .iter()
            .find(|(r, _)| *r == e.robot)
            .map(|(_, p)| *p)
    };
    let robot_path = ticks.iter().filter(shown).filter_map(robot_at).collect();
    let human_path = ticks
        .iter()
        .filter(shown)
        .filter_map(|s| {
            let (_, p) = s.humans.iter().find(|(id, _)| *id == e.human)?;
            Some((p.x, p.y))
        })
        .collect();
    let at_end = ticks
        .iter()
        .find(|s| s.tick == e.ended)
        .and_then(robot_at)
        .unwrap_or_default();
    Ok(Some(InterceptFigure {
        scene,
        episode: e,
        robot_path,
        human_path,
        at_end,
        source,
    }))
}

const PLOT: u32 = 820;
const HUMAN: RGBColor = RGBColor(40, 40, 40);

impl Figure for InterceptFigure {
    fn size(&self) -> (u32, u32) {
        let h = (PLOT as f32 * self.scene.height / self.scene.width.max(1.0)) as u32;
        (PLOT + 120, h + 190)
    }

    fn draw<DB: DrawingBackend>(&self, root: &DrawingArea<DB, Shift>) -> Result<()> {
        let (title, rest) = root.split_vertically(60);
        self.draw_title(&title)?;
        let (plot, footer) = rest.split_vertically(rest.dim_in_pixel().1 - 70);
        let mut chart = axes(&plot, &self.scene)?;
        draw_roads(&mut chart, &self.scene)?;
        let colour = robot_colour(self.episode.robot);
        chart
            .draw_series(LineSeries::new(
                self.human_path.iter().copied(),
                HUMAN.stroke_width(2),
            ))
            .map_err(plot_err)?;
        chart
            .draw_series(LineSeries::new(
                self.robot_path.iter().copied(),
                colour.mix(0.7).stroke_width(4),
            ))
            .map_err(plot_err)?;
        draw_targets(&mut chart, &self.scene)?;
        let area = chart.plotting_area();
        let post = self.scene.targets[self.episode.post.index()].pos;
        area.draw(&Circle::new((post.x, post.y), 14, colour.stroke_width(3)))
            .map_err(plot_err)?;
        if let Some(&start) = self.human_path.first() {
            area.draw(&Cross::new(start, 6, HUMAN.stroke_width(2)))
                .map_err(plot_err)?;
        }
        let end = EmptyElement::at(self.at_end)
            + Circle::new((0, 0), 6, colour.filled())
            + Text::new("human gone", (9, 4), text(13).color(&colour));
        area.draw(&end).map_err(plot_err)?;
        self.draw_footer(&footer)
    }
}

impl InterceptFigure {
    fn draw_title<DB: DrawingBackend>(&self, title: &DrawingArea<DB, Shift>) -> Result<()> {
        let e = &self.episode;
        let post = &self.scene.targets[e.post.index()].name;
        let line = format!(
            "robot {} leaves its post {post} at tick {} to follow human {}, and is back at tick {}",
            e.robot, e.left, e.human.0, e.back
        );
        draw_heading(title, line, 20, &self.source)
    }

    fn draw_footer<DB: DrawingBackend>(&self, footer: &DrawingArea<DB, Shift>) -> Result<()> {
        let e = &self.episode;
        let notes = [
            format!(
                "Thick: the robot from tick {} until it is over its post (ring) again; thin black: the human (x: where it is at tick {}).",
                e.left.saturating_sub(MARGIN),
                e.left.saturating_sub(MARGIN)
            ),
            format!(
                "The human is gone (entered a building or left) at tick {}; positions from an in-process replay of the run.",
                e.ended
            ),
        ];
        draw_notes(footer, &notes, 12)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn feed(finder: &mut Finder, steps: &[(Option<Goal>, Option<f32>)]) {
        for (t, &(goal, off)) in steps.iter().enumerate() {
            finder.see(t as u64, 0, goal, off);
        }
    }

    const POST: Option<Goal> = Some(Goal::Monitor(TargetId(3)));
    const OTHER: Option<Goal> = Some(Goal::Monitor(TargetId(4)));
    const TRACK: Option<Goal> = Some(Goal::Track(HumanId(7)));

    #[test]
    fn a_post_a_chase_and_the_flight_back_make_an_episode() {
        let mut f = Finder::default();
        feed(
            &mut f,
            &[
                (POST, Some(30.0)),
                (POST, Some(0.0)),
                (TRACK, None),
                (TRACK, None),
                (None, None),
                (POST, Some(12.0)),
                (POST, Some(2.0)),
                (POST, Some(0.1)),
            ],
        );
        let e = f.found.expect("an episode");
        assert_eq!((e.post, e.human), (TargetId(3), HumanId(7)));
        assert_eq!((e.left, e.ended, e.back), (2, 4, 7));
    }

    #[test]
    fn positions_are_kept_from_the_earliest_open_chase() {
        let mut f = Finder::default();
        feed(&mut f, &[(POST, Some(0.0)), (POST, Some(0.0))]);
        assert_eq!(f.open_since(9), 9, "nothing open: keep only from now");
        f.see(2, 0, TRACK, None);
        assert_eq!(f.open_since(9), 2, "the chase began at tick 2");
        f.see(3, 0, OTHER, Some(0.0));
        assert_eq!(f.open_since(9), 9, "a chase ended elsewhere is closed");
    }

    #[test]
    fn a_chase_that_does_not_start_over_a_post_or_ends_elsewhere_is_none() {
        // Sent to a post but never over it before following the human.
        let mut f = Finder::default();
        feed(
            &mut f,
            &[(POST, Some(9.0)), (TRACK, None), (POST, Some(0.0))],
        );
        assert_eq!(f.found, None);
        // Back to another target than the one it left.
        let mut f = Finder::default();
        feed(
            &mut f,
            &[(POST, Some(0.0)), (TRACK, None), (OTHER, Some(0.0))],
        );
        assert_eq!(f.found, None);
    }
}
