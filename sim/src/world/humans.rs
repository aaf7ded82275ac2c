//! Humans: how they appear (the authors' spawn rule, REFERENCE.md §1) and how
//! they walk (the road graph's [`RoadGraph::walk_toward`], the very function
//! agents predict with).

use crate::goal::TargetKind;
use crate::ids::{HumanId, TargetId};
use crate::rng::Rng;
use crate::scene::{RoadGraph, RoadPoint, Scene};

/// A human in the world, true goal included.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Human {
    pub id: HumanId,
    /// Position and the node it walks to next.
    pub at: RoadPoint,
    /// Its true goal: a building to enter or an entrance to leave by.
    pub goal: TargetId,
    /// Metres per tick.
    pub speed: f32,
    /// Set during a step when it reached its goal; removed the same step.
    pub arrived: bool,
}

impl Human {
    /// Walks one tick along the roads; returns whether it arrived.
    pub fn walk(&mut self, roads: &RoadGraph) -> bool {
        self.arrived = roads.walk_toward(&mut self.at, self.goal, self.speed);
        self.arrived
    }
}

/// What the spawn rule needs from the scene, precomputed once.
#[derive(Debug, Clone)]
pub(super) struct Spawner {
    entrances: Vec<TargetId>,
    buildings: Vec<TargetId>,
    /// Cumulative building weights, `None` for uniform.
    cumulative: Option<Vec<f64>>,
}

impl Spawner {
    pub fn new(scene: &Scene) -> Spawner {
        let ids = |kind| scene.targets_of(kind).map(|t| t.id).collect::<Vec<_>>();
        let cumulative = scene.humans.building_weights.as_ref().map(|w| {
            w.iter()
                .scan(0.0, |sum, &x| {
                    *sum += x;
                    Some(*sum)
                })
                .collect()
        });
        Spawner {
            entrances: ids(TargetKind::Entrance),
            buildings: ids(TargetKind::Building),
            cumulative,
        }
    }

    /// The spawn rule of one tick. A spawn is possible when fewer than
    /// `max_alive` humans are in town and more than `spawn_gap` ticks passed
    /// since the last spawn (or tick 0); it then happens with probability
    /// `spawn_probability`. RNG draws, in this fixed order and only when
    /// reached: spawn chance; entrance index; building-or-leave chance; goal
    /// index; speed. Returns the new human's entrance, goal and speed.
    pub fn draw(
        &self,
        scene: &Scene,
        rng: &mut Rng,
        alive: usize,
        ticks_since_last: u64,
    ) -> Option<(TargetId, TargetId, f32)> {
        let p = &scene.humans;
        if alive >= p.max_alive || ticks_since_last <= p.spawn_gap {
            return None;
        }
        if self.entrances.is_empty() || !rng.chance(p.spawn_probability) {
            return None;
        }
        let from = rng.below(self.entrances.len() as u64) as usize;
        let to_building = rng.chance(p.building_probability);
        let goal = if to_building && !self.buildings.is_empty() {
            self.buildings[self.pick_building(rng)]
        } else if self.entrances.len() > 1 {
            let other = rng.below(self.entrances.len() as u64 - 1) as usize;
            self.entrances[if other >= from { other + 1 } else { other }]
        } else {
            // An unvalidated scene with one entrance and no building: the
            // walker turns round where it came in.
            self.entrances[from]
        };
        let speed = rng.range_f32(p.speed_min, p.speed_max);
        Some((self.entrances[from], goal, speed))
    }

    /// A building index: uniform, or by the cumulative weights (one draw
    /// either way).
    fn pick_building(&self, rng: &mut Rng) -> usize {
        match &self.cumulative {
            None => rng.below(self.buildings.len() as u64) as usize,
            Some(cum) => {
                let total = cum.last().copied().unwrap_or(0.0);
                let u = rng.next_f64() * total;
                let i = cum.iter().position(|&c| c > u).unwrap_or_else(|| {
                    // u rounded up to the total: the last building with weight.
                    (0..cum.len())
                        .rev()
                        .find(|&i| cum[i] > if i == 0 { 0.0 } else { cum[i - 1] })
                        .unwrap_or(0)
                });
                i.min(self.buildings.len() - 1)
            }
        }
    }
}
