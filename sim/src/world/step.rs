//! The body of [`World::step`], one function per stage of the pinned order
//! (see the module docs of `world`).

use super::humans::Human;
use super::{EntryEvent, Robot, World};
use crate::goal::{Goal, TargetKind};
use crate::ids::{HumanId, RobotId, RobotSet};
use crate::scene::RoadPoint;
use crate::Pos;

impl World {
    /// Step (2): every present robot flies toward its goal.
    pub(super) fn move_robots(&mut self) {
        let speed = self.scene.robot_speed;
        for r in self.robots.iter_mut().filter(|r| r.present) {
            let target = match r.goal {
                None => continue,
                Some(Goal::Monitor(t)) => self.scene.targets[t.index()].pos,
                Some(Goal::Track(h)) => match self.humans.binary_search_by_key(&h, |x| x.id) {
                    Ok(i) => self.humans[i].at.pos,
                    Err(_) => continue,
                },
            };
            let gap = target - r.pos;
            let d = gap.norm();
            if d <= speed {
                r.pos = target;
            } else {
                r.pos += gap * (speed / d);
            }
        }
    }

    /// Whether robot `r` observes a human at `pos`: only inside its camera
    /// disc. Tracking steers a robot; it does not let it see at a distance, or
    /// a robot tracking a human it heard of from a teammate would be paid for
    /// an entry it never saw.
    fn observes(r: &Robot, radius2: f32, pos: Pos) -> bool {
        (pos - r.pos).norm_squared() <= radius2
    }

    /// Step (4): reward every entry into a building.
    pub(super) fn pay_entries(&mut self) {
        let radius2 = self.scene.camera_radius * self.scene.camera_radius;
        for h in self.humans.iter().filter(|h| h.arrived) {
            if self.scene.targets[h.goal.index()].kind != TargetKind::Building {
                continue;
            }
            let mut observers = RobotSet::EMPTY;
            for (i, r) in self.robots.iter().enumerate() {
                if r.present && Self::observes(r, radius2, h.at.pos) {
                    observers.insert(RobotId(i as u16));
                }
            }
            let event = EntryEvent::with_rule(
                self.tick,
                h.id,
                h.goal,
                observers,
                self.present,
                self.scene.rewards,
            );
            self.entered += 1;
            self.captured += u64::from(event.captured());
            self.outcome.pay(event);
        }
    }

    /// Step (5): remove arrived humans; their trackers hover.
    pub(super) fn remove_arrived(&mut self) {
        for h in self.humans.iter().filter(|h| h.arrived) {
            for (i, r) in self.robots.iter_mut().enumerate() {
                if r.goal == Some(Goal::Track(h.id)) {
                    r.goal = None;
                    self.outcome.goal_ended.insert(RobotId(i as u16));
                }
            }
        }
        self.humans.retain(|h| !h.arrived);
    }

    /// Step (6): maybe one new human at an entrance.
    pub(super) fn spawn(&mut self) {
        let since = self.tick.saturating_sub(self.last_spawn_tick);
        let drawn = self
            .spawner
            .draw(&self.scene, &mut self.rng, self.humans.len(), since);
        if let Some((entrance, goal, speed)) = drawn {
            self.humans.push(Human {
                id: HumanId(self.next_human),
                at: RoadPoint {
                    pos: self.scene.targets[entrance.index()].pos,
                    next: entrance,
                },
                goal,
                speed,
                arrived: false,
            });
            self.next_human += 1;
            self.last_spawn_tick = self.tick;
        }
    }

    /// Step (7): every robot's camera list.
    pub(super) fn update_cameras(&mut self) {
        self.grid
            .rebuild(self.humans.iter().map(|h| (h.id, h.at.pos)));
        for slot in 0..self.robots.len() {
            self.update_camera(slot);
        }
    }

    /// The camera list of one slot (empty when absent), in human id order:
    /// the humans of the grid cells near the robot that are inside its disc
    /// (a tracked human too, but only once the robot is close enough to see
    /// it). Uses the grid as of the last
    /// [`World::update_cameras`] (humans only change in `step`, which ends
    /// with one).
    pub(super) fn update_camera(&mut self, slot: usize) {
        let radius = self.scene.camera_radius;
        let radius2 = radius * radius;
        let r = &self.robots[slot];
        let camera = &mut self.cameras[slot];
        camera.clear();
        if !r.present {
            return;
        }
        self.grid.near(r.pos, radius, |id, pos| {
            if (pos - r.pos).norm_squared() <= radius2 {
                camera.push((id, pos));
            }
        });
        if !camera.is_sorted_by_key(|&(id, _)| id) {
            camera.sort_unstable_by_key(|&(id, _)| id);
        }
    }
}
