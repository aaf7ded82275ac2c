//! The road graph: targets are its nodes, roads its straight edges. Humans walk
//! shortest routes on it; agents predict human trajectories with the same code
//! (eq. 12's Γ_p), so world movement and prediction cannot drift apart.
//!
//! Everything a walk needs is precomputed in [`RoadGraph::new`] (Floyd–Warshall
//! over the few targets): a step of a walk allocates nothing and costs a few
//! table look-ups.

use crate::ids::TargetId;
use crate::Pos;

/// Marks "no next hop" in the next-hop table (`at == goal`, or unreachable).
const NO_HOP: u16 = u16::MAX;

/// Where a walker is on the roads: its position and the node it is walking to
/// in a straight line. From `next` it follows next hops to its goal.
///
/// A walker standing on a node has `pos == position(next)` exactly.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct RoadPoint {
    /// Where the walker is, on a road (or on a node).
    pub pos: Pos,
    /// The node it walks to next in a straight line.
    pub next: TargetId,
}

/// One road as a segment, with what the nearest-point search needs.
#[derive(Debug, Clone, PartialEq)]
struct Segment {
    a: TargetId,
    b: TargetId,
    pa: Pos,
    /// `pb - pa`.
    d: nalgebra::Vector2<f32>,
    /// `|d|²`.
    len2: f32,
}

/// Roads between targets with all-pairs shortest routes precomputed.
#[derive(Debug, Clone, PartialEq)]
pub struct RoadGraph {
    nodes: Vec<Pos>,
    roads: Vec<(TargetId, TargetId)>,
    segments: Vec<Segment>,
    /// `dist[i * n + j]`: shortest road distance, `INFINITY` when unreachable.
    dist: Vec<f32>,
    /// `next[i * n + j]`: the node after `i` on the shortest route to `j`.
    next: Vec<u16>,
}

impl RoadGraph {
    /// Builds the graph over nodes at `nodes` (node `i` is `TargetId(i)`) with
    /// straight `roads` between them, and precomputes all shortest routes
    /// (Floyd–Warshall in `f64`, ties keep the route found first, so the tables
    /// depend only on the input order).
    ///
    /// Panics if a road names a node `>= nodes.len()` or there are more than
    /// 65 535 nodes; [`crate::Scene`] validation refuses both before this.
    pub fn new(nodes: Vec<Pos>, roads: Vec<(TargetId, TargetId)>) -> RoadGraph {
        let n = nodes.len();
        assert!(n < NO_HOP as usize, "too many road nodes: {n}");
        let mut dist = vec![f64::INFINITY; n * n];
        let mut next = vec![NO_HOP; n * n];
        for i in 0..n {
            dist[i * n + i] = 0.0;
        }
        let mut segments = Vec::with_capacity(roads.len());
        for &(a, b) in &roads {
            let (pa, pb) = (nodes[a.index()], nodes[b.index()]);
            let d = pb - pa;
            segments.push(Segment {
                a,
                b,
                pa,
                d,
                len2: d.norm_squared(),
            });
            let len = (f64::from(d.x).powi(2) + f64::from(d.y).powi(2)).sqrt();
            for (u, v) in [(a.index(), b.index()), (b.index(), a.index())] {
                if u != v && len < dist[u * n + v] {
                    dist[u * n + v] = len;
                    next[u * n + v] = v as u16;
                }
            }
        }
        for k in 0..n {
            for i in 0..n {
                let dik = dist[i * n + k];
                if !dik.is_finite() {
                    continue;
                }
                for j in 0..n {
                    let via = dik + dist[k * n + j];
                    if via < dist[i * n + j] {
                        dist[i * n + j] = via;
                        next[i * n + j] = next[i * n + k];
                    }
                }
            }
        }
        RoadGraph {
            nodes,
            roads,
            segments,
            dist: dist.into_iter().map(|d| d as f32).collect(),
            next,
        }
    }

    /// How many nodes (targets) the graph has.
    pub fn node_count(&self) -> usize {
        self.nodes.len()
    }

    /// Where node `t` is.
    pub fn position(&self, t: TargetId) -> Pos {
        self.nodes[t.index()]
    }

    /// The roads, as given to [`RoadGraph::new`].
    pub fn roads(&self) -> &[(TargetId, TargetId)] {
        &self.roads
    }

    /// Road length of the shortest route between two targets (`INFINITY` when
    /// no route joins them, which a validated scene never has).
    pub fn distance(&self, from: TargetId, to: TargetId) -> f32 {
        self.dist[from.index() * self.nodes.len() + to.index()]
    }

    /// The next target on the shortest route from `at` to `goal` (`goal` itself when adjacent), `None` when `at == goal`.
    pub fn next_hop(&self, at: TargetId, goal: TargetId) -> Option<TargetId> {
        match self.next[at.index() * self.nodes.len() + goal.index()] {
            NO_HOP => None,
            hop => Some(TargetId(hop)),
        }
    }

    /// The closest point to `p` on any road, with the index of that road and
    /// the parameter `t ∈ [0, 1]` along it (`0` at its first node). The first
    /// road wins ties. `None` when there are no roads.
    fn nearest(&self, p: Pos) -> Option<(usize, f32, Pos)> {
        let mut best: Option<(usize, f32, Pos, f32)> = None;
        for (i, s) in self.segments.iter().enumerate() {
            let t = if s.len2 > 0.0 {
                ((p - s.pa).dot(&s.d) / s.len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            // Exact end points at t = 0 and t = 1, so a walker on a node is
            // exactly on it.
            let q = if t <= 0.0 {
                s.pa
            } else if t >= 1.0 {
                self.nodes[s.b.index()]
            } else {
                s.pa + s.d * t
            };
            let d2 = (p - q).norm_squared();
            if best.is_none_or(|(_, _, _, bd2)| d2 < bd2) {
                best = Some((i, t, q, d2));
            }
        }
        best.map(|(i, t, q, _)| (i, t, q))
    }

    /// Distance from `p` to the nearest road (`INFINITY` when there are no roads).
    pub fn distance_to_road(&self, p: Pos) -> f32 {
        self.nearest(p)
            .map_or(f32::INFINITY, |(_, _, q)| (p - q).norm())
    }

    /// Puts a walker found at `p` and heading for `goal` onto the roads: snaps
    /// `p` to the closest point of the nearest road, then picks the end of that
    /// road that minimises (distance to it along the road + road distance from
    /// it to `goal`); the first end wins ties. A point that snaps onto a node
    /// stands on that node. With no roads at all, the walker goes straight for
    /// `goal`.
    pub fn snap(&self, p: Pos, goal: TargetId) -> RoadPoint {
        self.snap_nearest(&self.nearest_road(p), goal)
    }

    /// The nearest-road search of [`RoadGraph::snap`], which does not depend
    /// on the goal: done once, it snaps one walker toward every goal
    /// ([`RoadGraph::snap_nearest`]).
    pub fn nearest_road(&self, p: Pos) -> NearestRoad {
        NearestRoad {
            p,
            hit: self.nearest(p),
        }
    }

    /// [`RoadGraph::snap`] from its nearest-road search: the same point.
    pub fn snap_nearest(&self, near: &NearestRoad, goal: TargetId) -> RoadPoint {
        let Some((i, t, q)) = near.hit else {
            return RoadPoint {
                pos: near.p,
                next: goal,
            };
        };
        let s = &self.segments[i];
        if t <= 0.0 {
            return RoadPoint { pos: q, next: s.a };
        }
        if t >= 1.0 {
            return RoadPoint { pos: q, next: s.b };
        }
        let via_a = (q - s.pa).norm() + self.distance(s.a, goal);
        let via_b = (self.nodes[s.b.index()] - q).norm() + self.distance(s.b, goal);
        let next = if via_b < via_a { s.b } else { s.a };
        RoadPoint { pos: q, next }
    }

    /// Walks `distance` metres from `at` toward `goal`: straight to `at.next`,
    /// then along next hops, stopping exactly on `goal`. Returns whether the
    /// walker stands on `goal` afterwards. This is how the world moves humans
    /// (one call per tick with the human's speed) and what [`predict_walk`]
    /// repeats, so both give bit-identical positions. A walker whose goal is
    /// unreachable stops at the last node it can reach.
    ///
    /// [`predict_walk`]: RoadGraph::predict_walk
    pub fn walk_toward(&self, at: &mut RoadPoint, goal: TargetId, distance: f32) -> bool {
        let mut remaining = distance.max(0.0);
        loop {
            let target = self.nodes[at.next.index()];
            let d = (target - at.pos).norm();
            if d > remaining {
                at.pos += (target - at.pos) * (remaining / d);
                return false;
            }
            at.pos = target;
            remaining -= d;
            if at.next == goal {
                return true;
            }
            match self.next_hop(at.next, goal) {
                Some(hop) => at.next = hop,
                None => return false,
            }
        }
    }

    /// Positions of a walker starting at `start` (snapped onto its nearest road)
    /// heading for `goal` along the shortest route, after walking `0, step, 2·step, …`
    /// metres: `out[k]` is the position after `k·step`; it stays at `goal` once there.
    ///
    /// Allocation-free: `out` is the only storage. It is [`snap`] followed by
    /// repeated [`walk_toward`]`(step)`, which is exactly how the world moves a
    /// human whose true goal is `goal` and whose speed is `step`.
    ///
    /// [`snap`]: RoadGraph::snap
    /// [`walk_toward`]: RoadGraph::walk_toward
    pub fn predict_walk(&self, start: Pos, goal: TargetId, step: f32, out: &mut [Pos]) {
        self.predict_walk_from(&self.nearest_road(start), goal, step, out);
    }

    /// [`RoadGraph::predict_walk`] from the start's nearest-road search (one
    /// search for every goal of the same walker): the same positions.
    pub fn predict_walk_from(
        &self,
        start: &NearestRoad,
        goal: TargetId,
        step: f32,
        out: &mut [Pos],
    ) {
        let Some((first, rest)) = out.split_first_mut() else {
            return;
        };
        let mut at = self.snap_nearest(start, goal);
        *first = at.pos;
        let mut arrived = false;
        for slot in rest {
            if !arrived {
                arrived = self.walk_toward(&mut at, goal, step);
            }
            *slot = at.pos;
        }
    }
}

impl RoadGraph {
    /// [`RoadGraph::predict_walk_from`] toward each of `goals` (at most `L`)
    /// at once: `out[k][g]` is the position after `k·step` toward `goals[g]`
    /// (lanes past `goals.len()` are left as they are). The same positions,
    /// bit for bit: each lane runs [`RoadGraph::walk_toward`]'s operations in
    /// its order. The walks go in lock step, a lane per goal, so the square
    /// roots and divisions of a step are taken for every lane at once (SIMD)
    /// instead of one dependent chain after another.
    #[inline(always)] // into the caller's SIMD-dispatched code
    pub fn predict_walks<const L: usize>(
        &self,
        start: &NearestRoad,
        goals: &[TargetId],
        step: f32,
        out: &mut [[Pos; L]],
    ) {
        assert!(goals.len() <= L, "at most {L} goals at once");
        assert!(L <= 64, "a lane mask has 64 bits");
        let Some((first, rest)) = out.split_first_mut() else {
            return;
        };
        let (mut x, mut y) = ([0.0f32; L], [0.0f32; L]);
        // The node each lane walks to (`next`) and where that node is.
        let (mut tx, mut ty) = ([0.0f32; L], [0.0f32; L]);
        let mut next = [0usize; L];
        let mut goal = [0usize; L];
        // A lane walks while false: lanes past the goals never do.
        let mut stopped = [true; L];
        for (g, &to) in goals.iter().enumerate() {
            let at = self.snap_nearest(start, to);
            (x[g], y[g], next[g], goal[g]) = (at.pos.x, at.pos.y, at.next.index(), to.index());
            (tx[g], ty[g]) = (self.nodes[next[g]].x, self.nodes[next[g]].y);
            stopped[g] = false;
            first[g] = at.pos;
        }
        let n = self.nodes.len();
        for slot in rest {
            let mut remaining = [step.max(0.0); L];
            // Lanes still walking this step (past nodes until `remaining`
            // ends), as all-ones masks: bool arrays kept the loops scalar.
            let mut walking = [0u32; L];
            for g in 0..L {
                walking[g] = if stopped[g] { 0 } else { u32::MAX };
            }
            while walking.iter().fold(0, |any, &w| any | w) != 0 {
                // `(target − pos).norm()` and `remaining / d` of walk_toward,
                // then its two outcomes selected per lane with no branch:
                // stop short of the node, or stand on it and go on. Plain
                // loops over the lanes, every value computed for every lane,
                // so that each loop is one SIMD operation.
                let (mut dx, mut dy, mut d) = ([0.0f32; L], [0.0f32; L], [0.0f32; L]);
                let (mut short_x, mut short_y) = ([0.0f32; L], [0.0f32; L]);
                for g in 0..L {
                    dx[g] = tx[g] - x[g];
                    dy[g] = ty[g] - y[g];
                    d[g] = (dx[g] * dx[g] + dy[g] * dy[g]).sqrt();
                    let r = remaining[g] / d[g];
                    short_x[g] = x[g] + dx[g] * r;
                    short_y[g] = y[g] + dy[g] * r;
                }
                let mut passes = [0u32; L];
                for g in 0..L {
                    let beyond = if d[g] > remaining[g] { u32::MAX } else { 0 };
                    let short = walking[g] & beyond;
                    passes[g] = walking[g] & !beyond;
                    x[g] = if short != 0 { short_x[g] } else { x[g] };
                    y[g] = if short != 0 { short_y[g] } else { y[g] };
                    x[g] = if passes[g] != 0 { tx[g] } else { x[g] };
                    y[g] = if passes[g] != 0 { ty[g] } else { y[g] };
                    remaining[g] = if passes[g] != 0 {
                        remaining[g] - d[g]
                    } else {
                        remaining[g]
                    };
                }
                walking = passes;
                // On a node: the goal, or on to the next hop (rare: per lane).
                let mut on_node = passes
                    .iter()
                    .enumerate()
                    .fold(0u64, |mask, (g, &p)| mask | ((p & 1) as u64) << g);
                while on_node != 0 {
                    let g = on_node.trailing_zeros() as usize;
                    on_node &= on_node - 1;
                    if next[g] == goal[g] {
                        (stopped[g], walking[g]) = (true, 0);
                        continue;
                    }
                    match self.next[next[g] * n + goal[g]] {
                        NO_HOP => walking[g] = 0,
                        hop => {
                            next[g] = hop as usize;
                            (tx[g], ty[g]) = (self.nodes[next[g]].x, self.nodes[next[g]].y);
                        }
                    }
                }
            }
            for g in 0..goals.len() {
                slot[g] = Pos::new(x[g], y[g]);
            }
        }
    }
}

/// Where a point is found on the roads ([`RoadGraph::nearest_road`]), whatever
/// the goal of whoever stands there.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct NearestRoad {
    p: Pos,
    /// The nearest road, the parameter along it and the closest point.
    hit: Option<(usize, f32, Pos)>,
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A tiny graph: a 3-4-5 right triangle plus a spur.
    ///
    /// ```text
    ///   2 (0,4)
    ///   |  \
    ///   |    \ 5 m
    ///   |      \
    ///   0 (0,0)-1 (3,0)---3 (10,0)
    /// ```
    fn tiny() -> RoadGraph {
        let nodes = vec![
            Pos::new(0.0, 0.0),
            Pos::new(3.0, 0.0),
            Pos::new(0.0, 4.0),
            Pos::new(10.0, 0.0),
        ];
        let t = TargetId;
        RoadGraph::new(
            nodes,
            vec![(t(0), t(1)), (t(0), t(2)), (t(1), t(2)), (t(1), t(3))],
        )
    }

    fn close(a: Pos, b: Pos) -> bool {
        (a - b).norm() < 1e-5
    }

    #[test]
    fn distances_and_next_hops_follow_shortest_routes() {
        let g = tiny();
        let t = TargetId;
        assert_eq!(g.distance(t(0), t(3)), 10.0);
        assert_eq!(g.distance(t(2), t(3)), 12.0); // 2 -> 1 (5) -> 3 (7)
        assert_eq!(g.next_hop(t(2), t(3)), Some(t(1)));
        assert_eq!(g.next_hop(t(0), t(2)), Some(t(2)));
        assert_eq!(g.next_hop(t(3), t(3)), None);
        assert_eq!(g.distance(t(3), t(3)), 0.0);
    }

    #[test]
    fn unreachable_nodes_have_no_route() {
        let g = RoadGraph::new(
            vec![Pos::new(0.0, 0.0), Pos::new(1.0, 0.0), Pos::new(5.0, 5.0)],
            vec![(TargetId(0), TargetId(1))],
        );
        assert_eq!(g.distance(TargetId(0), TargetId(2)), f32::INFINITY);
        assert_eq!(g.next_hop(TargetId(0), TargetId(2)), None);
    }

    #[test]
    fn predict_walk_from_a_node_follows_next_hops() {
        let g = tiny();
        let mut out = [Pos::origin(); 5];
        // From node 2 to node 3: along the hypotenuse to 1, then east.
        g.predict_walk(Pos::new(0.0, 4.0), TargetId(3), 2.5, &mut out);
        assert_eq!(out[0], Pos::new(0.0, 4.0));
        assert!(close(out[1], Pos::new(1.5, 2.0)), "{:?}", out[1]);
        assert!(close(out[2], Pos::new(3.0, 0.0)), "{:?}", out[2]);
        assert!(close(out[3], Pos::new(5.5, 0.0)), "{:?}", out[3]);
        assert!(close(out[4], Pos::new(8.0, 0.0)), "{:?}", out[4]);
    }

    #[test]
    fn predict_walk_mid_edge_snaps_and_picks_the_cheaper_end() {
        let g = tiny();
        let mut out = [Pos::origin(); 3];
        // (1, 0.5) snaps to (1, 0) on road 0-1. To reach 2, going back to 0
        // costs 1 + 4 = 5, going on to 1 costs 2 + 5 = 7: walk west.
        g.predict_walk(Pos::new(1.0, 0.5), TargetId(2), 2.0, &mut out);
        assert_eq!(out[0], Pos::new(1.0, 0.0));
        assert!(close(out[1], Pos::new(0.0, 1.0)), "{:?}", out[1]);
        assert!(close(out[2], Pos::new(0.0, 3.0)), "{:?}", out[2]);
        // The same point heading for 3 walks east.
        g.predict_walk(Pos::new(1.0, 0.5), TargetId(3), 2.0, &mut out);
        assert!(close(out[1], Pos::new(3.0, 0.0)), "{:?}", out[1]);
        assert!(close(out[2], Pos::new(5.0, 0.0)), "{:?}", out[2]);
    }

    #[test]
    fn predict_walk_clamps_at_the_goal() {
        let g = tiny();
        let mut out = [Pos::origin(); 6];
        g.predict_walk(Pos::new(0.0, 0.0), TargetId(1), 2.0, &mut out);
        assert!(close(out[1], Pos::new(2.0, 0.0)));
        for p in &out[2..] {
            assert_eq!(*p, Pos::new(3.0, 0.0), "stays exactly on the goal");
        }
        // Starting on the goal: never moves.
        g.predict_walk(Pos::new(3.0, 0.0), TargetId(1), 2.0, &mut out);
        assert!(out.iter().all(|p| *p == Pos::new(3.0, 0.0)));
    }

    #[test]
    fn predict_walk_of_an_empty_buffer_does_nothing() {
        tiny().predict_walk(Pos::new(1.0, 1.0), TargetId(3), 1.0, &mut []);
    }

    #[test]
    fn walk_toward_matches_predict_walk_bit_for_bit() {
        let g = tiny();
        let mut out = [Pos::origin(); 20];
        g.predict_walk(Pos::new(0.0, 4.0), TargetId(3), 0.9, &mut out);
        let mut at = g.snap(Pos::new(0.0, 4.0), TargetId(3));
        for p in &out[1..] {
            g.walk_toward(&mut at, TargetId(3), 0.9);
            assert_eq!(at.pos, *p);
        }
    }

    #[test]
    fn one_nearest_road_search_snaps_toward_every_goal_as_snap_does() {
        let g = tiny();
        for p in [Pos::new(1.0, 0.5), Pos::new(0.0, 4.0), Pos::new(6.0, -2.0)] {
            let near = g.nearest_road(p);
            for goal in (0..4).map(TargetId) {
                assert_eq!(g.snap_nearest(&near, goal), g.snap(p, goal));
                let (mut a, mut b) = ([Pos::origin(); 8], [Pos::origin(); 8]);
                g.predict_walk(p, goal, 1.3, &mut a);
                g.predict_walk_from(&near, goal, 1.3, &mut b);
                assert_eq!(a, b);
            }
        }
    }

    #[test]
    fn walks_toward_several_goals_at_once_are_the_single_walks() {
        let g = tiny();
        let goals: Vec<TargetId> = (0..4).map(TargetId).collect();
        for p in [Pos::new(1.0, 0.5), Pos::new(0.0, 4.0), Pos::new(6.0, -2.0)] {
            let mut all = [[Pos::new(-1.0, -1.0); 5]; 9];
            g.predict_walks(&g.nearest_road(p), &goals, 0.7, &mut all);
            for (k, &goal) in goals.iter().enumerate() {
                let mut one = [Pos::origin(); 9];
                g.predict_walk(p, goal, 0.7, &mut one);
                assert!(one.iter().zip(&all).all(|(a, b)| *a == b[k]), "goal {k}");
            }
            assert!(all.iter().all(|lanes| lanes[4] == Pos::new(-1.0, -1.0)));
        }
    }

    #[test]
    fn distance_to_road_measures_to_the_nearest_segment() {
        let g = tiny();
        assert!((g.distance_to_road(Pos::new(5.0, 2.0)) - 2.0).abs() < 1e-6);
        assert_eq!(g.distance_to_road(Pos::new(0.0, 2.0)), 0.0);
    }
}
