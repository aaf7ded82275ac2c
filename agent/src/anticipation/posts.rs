//! Where each teammate hovers, inferred from its observed trajectory.
//!
//! A robot that monitors a target flies to it and then holds still over it,
//! so a robot seen at the same point on two successive ticks, over a target,
//! has that target as its post. It keeps it as its post while it is away
//! following a human (its trajectory then heads for the human, and the
//! beliefs of eq. 11 say "tracking", not where it will come back to): the
//! post is what the last stillness showed. Nothing here reads a goal; it is
//! what a camera on the ground would conclude from the positions.

use crate::history::History;
use imarl_sim::{Pos, RobotId, Scene, TargetId};

/// Within this distance (metres) of a target, a still robot is over it.
const OVER: f32 = 0.5;

/// Each robot's last post and last position.
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Posts {
    post: Vec<Option<TargetId>>,
    last: Vec<Option<Pos>>,
}

impl Posts {
    /// Reads this tick's latest positions from `history`.
    pub fn watch(&mut self, scene: &Scene, history: &History) {
        for r in history.robots() {
            let i = r.index();
            if self.post.len() <= i {
                self.post.resize(i + 1, None);
                self.last.resize(i + 1, None);
            }
            let Some(now) = history.latest_robot(r).map(|o| o.pos) else {
                continue;
            };
            let still = self.last[i].is_some_and(|p| (p - now).norm_squared() <= 1e-6);
            if still {
                if let Some(t) = scene
                    .targets
                    .iter()
                    .find(|t| (t.pos - now).norm_squared() <= OVER * OVER)
                {
                    self.post[i] = Some(t.id);
                }
            }
            self.last[i] = Some(now);
        }
    }

    /// Robot `r`'s last post, if it was ever seen holding one.
    pub fn of(&self, r: RobotId) -> Option<TargetId> {
        self.post.get(r.index()).copied().flatten()
    }

    /// Forgets everything (the simulator restarted).
    pub fn clear(&mut self) {
        self.post.clear();
        self.last.clear();
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_robot_still_over_a_target_holds_it_as_post_while_it_flies_away() {
        let scene = Scene::builtin("training").unwrap();
        let t = &scene.targets[3];
        let mut h = History::new(16);
        let mut posts = Posts::default();
        let r = RobotId(1);
        h.observe_robot(1, r, t.pos);
        posts.watch(&scene, &h);
        assert_eq!(posts.of(r), None, "one sighting is no stillness");
        h.observe_robot(2, r, t.pos);
        posts.watch(&scene, &h);
        assert_eq!(posts.of(r), Some(t.id));
        h.observe_robot(3, r, Pos::new(t.pos.x + 5.0, t.pos.y));
        posts.watch(&scene, &h);
        assert_eq!(posts.of(r), Some(t.id), "kept while away");
        posts.clear();
        assert_eq!(posts.of(r), None);
    }
}
