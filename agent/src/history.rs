//! The observation history `h` (section III, Fig. 2): for every other agent the
//! robot knows, its observed positions over a bounded window of ticks.
//!
//! Only ticks in `(t − window, t]` are kept, `t` being the newest tick seen, at
//! most one observation per tick per agent. Each agent owns a fixed ring of
//! `window` slots where tick `τ` lives in slot `τ mod window`: the `window`
//! ticks of the window map to distinct slots, so a read walks them in tick
//! order with no sort, and an observation older than the window can never
//! overwrite a newer one. The visible state is therefore the same whatever
//! the order (and repetition) of the observation calls: that is what lets a
//! robot mix its own camera, teammates' late batches and world frames.
//! Duplicates of one tick are merged deterministically (the smaller position
//! bit pattern wins; they are equal in practice, the world's position).
//!
//! Memory is bounded: 64 robot rings, and one ring per human slot; a human
//! with nothing in the window is forgotten and its slot reused, so steady
//! state allocates nothing.

use crate::Sighting;
use imarl_sim::{HumanId, Pos, RobotId, RobotSet, MAX_ROBOTS};

/// One observed position of an agent.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Observation {
    /// The tick it was observed at.
    pub tick: u64,
    /// Where, metres.
    pub pos: Pos,
}

/// A stable handle on a known human's ring (valid until [`History::prune`]).
pub type HumanSlot = usize;

#[derive(Debug, Clone, Copy)]
struct Entry {
    tick: u64,
    pos: Pos,
    /// Seen by this robot's own camera (to be shared with teammates).
    own: bool,
}

const EMPTY: Entry = Entry {
    tick: u64::MAX,
    pos: Pos::new(0.0, 0.0),
    own: false,
};

/// The bounded history of every known robot and human.
#[derive(Debug, Clone)]
pub struct History {
    window: u64,
    now: Option<u64>,
    robots: Vec<Entry>,
    /// Bit `r`: robot `r`'s ring has held an observation since the last
    /// [`History::clear`], so [`History::robots`] scans only those rings.
    robots_seen: RobotSet,
    humans: Vec<Entry>,
    /// `(id, slot)` of every known human, sorted by id.
    index: Vec<(HumanId, HumanSlot)>,
    free: Vec<HumanSlot>,
}

impl History {
    /// An empty history keeping `window` ticks (≥ 1).
    pub fn new(window: u64) -> History {
        assert!(window >= 1, "history window must be at least 1 tick");
        History {
            window,
            now: None,
            robots: vec![EMPTY; MAX_ROBOTS * window as usize],
            robots_seen: RobotSet::EMPTY,
            humans: Vec::new(),
            index: Vec::new(),
            free: Vec::new(),
        }
    }

    /// The window length in ticks.
    pub fn window(&self) -> u64 {
        self.window
    }

    /// The newest tick seen, `None` before any observation.
    pub fn now(&self) -> Option<u64> {
        self.now
    }

    /// Forgets everything (the simulator restarted from a snapshot: ticks may go back).
    pub fn clear(&mut self) {
        self.now = None;
        self.robots.fill(EMPTY);
        self.robots_seen = RobotSet::EMPTY;
        self.humans.fill(EMPTY);
        self.free.clear();
        self.free
            .extend((0..self.humans.len() / self.window as usize).rev());
        self.index.clear();
    }

    fn in_window(&self, tick: u64) -> bool {
        match self.now {
            Some(now) => tick <= now && tick + self.window > now,
            None => false,
        }
    }

    /// Records `robot` at `pos` at `tick`.
    pub fn observe_robot(&mut self, tick: u64, robot: RobotId, pos: Pos) {
        if robot.index() >= MAX_ROBOTS || !self.advance(tick) {
            return;
        }
        let w = self.window as usize;
        let ring = &mut self.robots[robot.index() * w..(robot.index() + 1) * w];
        put(ring, tick, pos, false);
        self.robots_seen.insert(robot);
    }

    /// Records `human` at `pos` at `tick`; `own`: seen by this robot's camera.
    pub fn observe_human(&mut self, tick: u64, human: HumanId, pos: Pos, own: bool) {
        if !self.advance(tick) {
            return;
        }
        let w = self.window as usize;
        let slot = match self.index.binary_search_by_key(&human, |e| e.0) {
            Ok(i) => self.index[i].1,
            Err(i) => {
                let slot = match self.free.pop() {
                    Some(slot) => slot,
                    None => {
                        self.humans.extend(std::iter::repeat_n(EMPTY, w));
                        self.humans.len() / w - 1
                    }
                };
                self.humans[slot * w..(slot + 1) * w].fill(EMPTY);
                self.index.insert(i, (human, slot));
                slot
            }
        };
        put(&mut self.humans[slot * w..(slot + 1) * w], tick, pos, own);
    }

    /// Moves `now` forward to `tick` if newer; `false` when `tick` is already
    /// outside the window (the observation is dropped).
    fn advance(&mut self, tick: u64) -> bool {
        match self.now {
            Some(now) if tick + self.window <= now => false,
            Some(now) if tick <= now => true,
            _ => {
                self.now = Some(tick);
                true
            }
        }
    }

    /// Forgets one human now (it left the town: its tracking goal ended).
    pub fn forget_human(&mut self, human: HumanId) {
        if let Ok(i) = self.index.binary_search_by_key(&human, |e| e.0) {
            let (_, slot) = self.index.remove(i);
            let w = self.window as usize;
            self.humans[slot * w..(slot + 1) * w].fill(EMPTY);
            self.free.push(slot);
        }
    }

    /// Forgets the humans with no observation inside the window (their slots are reused).
    pub fn prune(&mut self) {
        let w = self.window as usize;
        let mut i = 0;
        while i < self.index.len() {
            let slot = self.index[i].1;
            if !self.any_in(&self.humans[slot * w..(slot + 1) * w]) {
                self.free.push(slot);
                self.index.remove(i);
            } else {
                i += 1;
            }
        }
    }

    // The reads below walk the ring slot by slot from one `%` instead of
    // taking `tick % window` per tick: a belief update reads every ring, and
    // a 64-bit division per entry was a good part of its cost with few agents.

    fn latest_in(&self, ring: &[Entry]) -> Option<Observation> {
        let now = self.now?;
        let oldest = (now + 1).saturating_sub(self.window);
        let mut slot = (now % self.window) as usize;
        for t in (oldest..=now).rev() {
            let e = ring[slot];
            if e.tick == t {
                return Some(Observation {
                    tick: t,
                    pos: e.pos,
                });
            }
            slot = slot.checked_sub(1).unwrap_or(ring.len() - 1);
        }
        None
    }

    /// Whether `ring` holds an observation inside the window: tick `τ` is
    /// only ever stored in slot `τ mod window`, so any entry with a tick in
    /// the window is one (an empty slot's tick, `u64::MAX`, never is).
    fn any_in(&self, ring: &[Entry]) -> bool {
        let Some(now) = self.now else { return false };
        let oldest = (now + 1).saturating_sub(self.window);
        ring.iter().any(|e| (oldest..=now).contains(&e.tick))
    }

    fn track_in(&self, ring: &[Entry], out: &mut Vec<Observation>) {
        out.clear();
        let Some(now) = self.now else { return };
        let oldest = (now + 1).saturating_sub(self.window);
        let mut slot = (oldest % self.window) as usize;
        for t in oldest..=now {
            let e = ring[slot];
            if e.tick == t {
                out.push(Observation {
                    tick: t,
                    pos: e.pos,
                });
            }
            slot += 1;
            if slot == ring.len() {
                slot = 0;
            }
        }
    }

    fn robot_ring(&self, robot: RobotId) -> &[Entry] {
        let w = self.window as usize;
        &self.robots[robot.index() * w..(robot.index() + 1) * w]
    }

    fn human_ring(&self, slot: HumanSlot) -> &[Entry] {
        let w = self.window as usize;
        &self.humans[slot * w..(slot + 1) * w]
    }

    /// The robots with at least one observation in the window, ascending.
    pub fn robots(&self) -> impl Iterator<Item = RobotId> + '_ {
        self.robots_seen
            .iter()
            .filter(|&r| self.any_in(self.robot_ring(r)))
    }

    /// The known humans `(id, slot)`, ascending by id (call [`History::prune`]
    /// first to leave out those with nothing left in the window).
    pub fn humans(&self) -> &[(HumanId, HumanSlot)] {
        &self.index
    }

    /// The slot of a known human.
    pub fn human_slot(&self, human: HumanId) -> Option<HumanSlot> {
        self.index
            .binary_search_by_key(&human, |e| e.0)
            .ok()
            .map(|i| self.index[i].1)
    }

    /// `Γ_o` of a robot: its observations in the window, oldest first.
    pub fn robot_track(&self, robot: RobotId, out: &mut Vec<Observation>) {
        self.track_in(self.robot_ring(robot), out);
    }

    /// `Γ_o` of a human: its observations in the window, oldest first.
    pub fn human_track(&self, slot: HumanSlot, out: &mut Vec<Observation>) {
        self.track_in(self.human_ring(slot), out);
    }

    /// A robot's newest observation in the window.
    pub fn latest_robot(&self, robot: RobotId) -> Option<Observation> {
        if robot.index() >= MAX_ROBOTS {
            return None;
        }
        self.latest_in(self.robot_ring(robot))
    }

    /// A human's newest observation in the window.
    pub fn latest_human(&self, slot: HumanSlot) -> Option<Observation> {
        self.latest_in(self.human_ring(slot))
    }

    /// Appends this robot's own-camera sightings with tick in `(after, through]`
    /// inside the window, ordered by (tick, human).
    pub fn own_sightings(&self, after: Option<u64>, through: u64, out: &mut Vec<Sighting>) {
        let Some(now) = self.now else { return };
        let oldest = (now + 1).saturating_sub(self.window);
        let from = after.map_or(oldest, |a| (a + 1).max(oldest));
        for t in from..=through.min(now) {
            for &(human, slot) in &self.index {
                let e = self.human_ring(slot)[(t % self.window) as usize];
                if e.tick == t && e.own {
                    out.push(Sighting {
                        tick: t,
                        human,
                        pos: e.pos,
                    });
                }
            }
        }
    }

    /// Whether `tick` is inside the current window.
    pub fn contains_tick(&self, tick: u64) -> bool {
        self.in_window(tick)
    }
}

/// Stores `(tick, pos)` in its ring slot, merging duplicates deterministically.
fn put(ring: &mut [Entry], tick: u64, pos: Pos, own: bool) {
    let e = &mut ring[(tick % ring.len() as u64) as usize];
    if e.tick == tick {
        if bits(pos) < bits(e.pos) {
            e.pos = pos;
        }
        e.own |= own;
    } else if e.tick == u64::MAX || e.tick < tick {
        *e = Entry { tick, pos, own };
    }
    // else: the slot holds a newer tick, so `tick` is out of the window.
}

fn bits(p: Pos) -> (u32, u32) {
    (p.x.to_bits(), p.y.to_bits())
}

#[cfg(test)]
mod tests {
    use super::*;

    fn p(x: f32) -> Pos {
        Pos::new(x, 0.0)
    }

    fn track(h: &History, human: u32) -> Vec<(u64, f32)> {
        let mut out = Vec::new();
        h.human_track(h.human_slot(HumanId(human)).unwrap(), &mut out);
        out.iter().map(|o| (o.tick, o.pos.x)).collect()
    }

    #[test]
    fn keeps_the_window_latest_ticks_sorted_and_deduplicated() {
        let mut h = History::new(4);
        for t in [5u64, 1, 3, 2, 6, 4, 6, 3] {
            h.observe_human(t, HumanId(9), p(t as f32), false);
        }
        assert_eq!(track(&h, 9), vec![(3, 3.0), (4, 4.0), (5, 5.0), (6, 6.0)]);
    }

    #[test]
    fn state_is_independent_of_call_order() {
        let obs: Vec<(u64, u32, f32, bool)> = (0..40)
            .map(|i| ((i * 7 % 23) as u64, (i % 3) as u32, i as f32, i % 2 == 0))
            .collect();
        let mut a = History::new(8);
        let mut b = History::new(8);
        for &(t, id, x, own) in &obs {
            a.observe_human(t, HumanId(id), p(x), own);
        }
        for &(t, id, x, own) in obs.iter().rev() {
            b.observe_human(t, HumanId(id), p(x), own);
            b.observe_human(t, HumanId(id), p(x), own);
        }
        for id in 0..3 {
            assert_eq!(track(&a, id), track(&b, id));
        }
        let (mut sa, mut sb) = (Vec::new(), Vec::new());
        a.own_sightings(None, 100, &mut sa);
        b.own_sightings(None, 100, &mut sb);
        assert_eq!(sa, sb);
    }

    #[test]
    fn humans_outside_the_window_are_forgotten_and_slots_reused() {
        let mut h = History::new(4);
        h.observe_human(1, HumanId(1), p(1.0), true);
        h.observe_human(2, HumanId(2), p(2.0), true);
        h.observe_robot(5, RobotId(0), p(0.0));
        h.prune();
        assert_eq!(h.humans(), &[(HumanId(2), 1)]);
        h.observe_human(5, HumanId(3), p(3.0), false);
        assert_eq!(h.humans(), &[(HumanId(2), 1), (HumanId(3), 0)]);
        h.observe_robot(9, RobotId(0), p(0.0));
        assert_eq!(h.robots().collect::<Vec<_>>(), vec![RobotId(0)]);
        h.observe_robot(20, RobotId(1), p(0.0));
        h.prune();
        assert!(h.humans().is_empty());
        assert_eq!(h.robots().collect::<Vec<_>>(), vec![RobotId(1)]);
    }

    #[test]
    fn own_sightings_are_those_after_the_last_share() {
        let mut h = History::new(16);
        h.observe_human(3, HumanId(1), p(1.0), true);
        h.observe_human(4, HumanId(1), p(2.0), false);
        h.observe_human(5, HumanId(0), p(3.0), true);
        h.observe_human(5, HumanId(1), p(4.0), true);
        let mut out = Vec::new();
        h.own_sightings(Some(3), 5, &mut out);
        let got: Vec<(u64, u32)> = out.iter().map(|s| (s.tick, s.human.0)).collect();
        assert_eq!(got, vec![(5, 0), (5, 1)]);
    }
}
