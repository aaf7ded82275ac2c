//! Two bounds beside every capture rate, computed from a run's own entries.
//! Humans never react to robots, so a world seed gives the same entries under
//! every policy and both bounds say what was possible in *this* run.
//!
//! - [`monitor_bound`]: the entries k robots would have seen hovering from
//!   tick 0 over the best fixed set of k distinct doors (a door sees the entries
//!   of every door within one camera radius of it).
//! - [`clairvoyant_bound`]: the most entries k robots could have seen knowing
//!   every entry in advance. Exact for a relaxation of the world, so an upper
//!   bound on any policy: a robot may be anywhere in the camera disc of an
//!   entry it sees, so from one seen entry to the next it needs
//!   `max(0, |door_i − door_j| − 2r)` metres of flight in `t_j − t_i` ticks at the
//!   scene's speed, and `max(0, |start − door_i| − r)` in `t_i` ticks for its
//!   first. The most entries on k vertex-disjoint paths through that DAG is a
//!   min-cost flow (each entry a unit node worth −1), solved exactly by
//!   successive shortest paths. Long runs are cut into blocks of
//!   [`BLOCK`] entries in which the robots may start anywhere, which can
//!   only raise the figure.

use imarl_sim::Pos;
use std::cmp::Reverse;
use std::collections::BinaryHeap;

/// Entries per block of the clairvoyant flow: the flow graph has a quadratic
/// number of edges, and 600 entries (about 180 000 edges) solve in
/// milliseconds; a 300-entry evaluation is one block.
pub const BLOCK: usize = 600;

/// Slack on a flight's length, metres: the world moves robots in `f32`, so
/// this keeps the bound from refusing a flight the world allowed.
const SLACK: f32 = 1e-3;

/// One building entry: when, and where the door is.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Entry {
    /// Tick of the entry (robots have flown `tick` steps by then).
    pub tick: u64,
    /// Index of the building, into the `doors` of [`monitor_bound`].
    pub building: usize,
    /// Its door.
    pub door: Pos,
}

/// The most entries `k` robots hovering over `k` distinct doors from tick 0
/// would have seen. Exact: with doors farther than `radius` apart (as the
/// design rules ask) the `k` busiest doors; otherwise every set of `k` doors.
pub fn monitor_bound(doors: &[Pos], radius: f32, entries: &[Entry], k: usize) -> u64 {
    let n = doors.len();
    let mut per_door = vec![0u64; n];
    for e in entries {
        per_door[e.building] += 1;
    }
    if k >= n {
        return entries.len() as u64;
    }
    let sees = |a: usize, b: usize| (doors[a] - doors[b]).norm() <= radius;
    let overlapping = (0..n).any(|a| (0..n).any(|b| a != b && sees(a, b)));
    if !overlapping {
        per_door.sort_unstable_by(|a, b| b.cmp(a));
        return per_door[..k].iter().sum();
    }
    let mut best = 0;
    let mut chosen = Vec::with_capacity(k);
    subsets(n, k, 0, &mut chosen, &mut |set| {
        let seen: u64 = (0..n)
            .filter(|&b| set.iter().any(|&a| sees(a, b)))
            .map(|b| per_door[b])
            .sum();
        best = best.max(seen);
    });
    best
}

fn subsets(n: usize, k: usize, from: usize, chosen: &mut Vec<usize>, f: &mut dyn FnMut(&[usize])) {
    if chosen.len() == k {
        f(chosen);
        return;
    }
    for i in from..n {
        if n - i < k - chosen.len() {
            break;
        }
        chosen.push(i);
        subsets(n, k, i + 1, chosen, f);
        chosen.pop();
    }
}

/// The most of `entries` robots starting at `starts` (one point per robot)
/// could have seen, flying at `speed` metres per tick with cameras of
/// `radius` (see the module docs for the relaxation).
pub fn clairvoyant_bound(entries: &[Entry], starts: &[Pos], speed: f32, radius: f32) -> u64 {
    clairvoyant_in_blocks(entries, starts, speed, radius, BLOCK)
}

fn clairvoyant_in_blocks(
    entries: &[Entry],
    starts: &[Pos],
    speed: f32,
    radius: f32,
    block: usize,
) -> u64 {
    let mut sorted = entries.to_vec();
    sorted.sort_by_key(|e| e.tick);
    sorted
        .chunks(block.max(1))
        .enumerate()
        .map(|(i, chunk)| {
            let from = (i == 0).then_some(starts);
            paths(chunk, from, starts.len(), speed, radius)
        })
        .sum()
}

/// The flow graph: adjacency lists of residual edges.
struct Graph {
    edges: Vec<Edge>,
    out: Vec<Vec<usize>>,
}

#[derive(Clone, Copy)]
struct Edge {
    to: usize,
    cap: i64,
    cost: i64,
}

impl Graph {
    fn new(nodes: usize) -> Graph {
        Graph {
            edges: Vec::new(),
            out: vec![Vec::new(); nodes],
        }
    }

    /// An edge and its residual twin (at index `e ^ 1`).
    fn add(&mut self, from: usize, to: usize, cap: i64, cost: i64) {
        self.out[from].push(self.edges.len());
        self.edges.push(Edge { to, cap, cost });
        self.out[to].push(self.edges.len());
        self.edges.push(Edge {
            to: from,
            cap: 0,
            cost: -cost,
        });
    }
}

/// The most entries of one block (sorted by tick) on `robots` paths; `starts`
/// `None`: the robots may start anywhere.
fn paths(entries: &[Entry], starts: Option<&[Pos]>, robots: usize, speed: f32, radius: f32) -> u64 {
    if entries.is_empty() || robots == 0 {
        return 0;
    }
    // Launch points with how many robots start at each.
    let mut launch: Vec<(Option<Pos>, i64)> = Vec::new();
    match starts {
        None => launch.push((None, robots as i64)),
        Some(points) => {
            for &p in points {
                match launch.iter_mut().find(|(q, _)| *q == Some(p)) {
                    Some((_, c)) => *c += 1,
                    None => launch.push((Some(p), 1)),
                }
            }
        }
    }
    // Node ids in topological order: source, launch points, (in, out) per
    // entry, sink. Every edge goes from a lower id to a higher one.
    let n = entries.len();
    let source = 0;
    let first_entry = 1 + launch.len();
    let sink = first_entry + 2 * n;
    let (inn, out) = (
        |i: usize| first_entry + 2 * i,
        |i: usize| first_entry + 2 * i + 1,
    );
    let mut g = Graph::new(sink + 1);
    for (m, &(at, count)) in launch.iter().enumerate() {
        g.add(source, 1 + m, count, 0);
        for (i, e) in entries.iter().enumerate() {
            let reachable = at.is_none_or(|s| {
                ((s - e.door).norm() - radius).max(0.0) <= speed * e.tick as f32 + SLACK
            });
            if reachable {
                g.add(1 + m, inn(i), 1, 0);
            }
        }
    }
    for (i, a) in entries.iter().enumerate() {
        g.add(inn(i), out(i), 1, -1);
        g.add(out(i), sink, 1, 0);
        for (j, b) in entries.iter().enumerate().skip(i + 1) {
            let flight = ((a.door - b.door).norm() - 2.0 * radius).max(0.0);
            if flight <= speed * (b.tick - a.tick) as f32 + SLACK {
                g.add(out(i), inn(j), 1, 0);
            }
        }
    }
    min_cost_paths(&mut g, source, sink, robots as i64)
}

/// Successive shortest paths with Johnson potentials: at most `units` units of
/// flow, each only while it lowers the cost; returns minus the total cost.
fn min_cost_paths(g: &mut Graph, source: usize, sink: usize, units: i64) -> u64 {
    let nodes = g.out.len();
    const INF: i64 = i64::MAX / 4;
    // Initial potentials: shortest distances on the DAG, in id order.
    let mut h = vec![INF; nodes];
    h[source] = 0;
    for u in 0..nodes {
        if h[u] == INF {
            continue;
        }
        for &e in &g.out[u] {
            let edge = g.edges[e];
            if edge.cap > 0 && h[u] + edge.cost < h[edge.to] {
                h[edge.to] = h[u] + edge.cost;
            }
        }
    }
    for p in &mut h {
        if *p == INF {
            *p = 0; // never reached: no edge into it will ever carry flow
        }
    }
    let mut total = 0i64;
    let mut dist = vec![INF; nodes];
    let mut via = vec![usize::MAX; nodes];
    for _ in 0..units {
        dist.fill(INF);
        via.fill(usize::MAX);
        dist[source] = 0;
        let mut heap = BinaryHeap::new();
        heap.push(Reverse((0i64, source)));
        while let Some(Reverse((d, u))) = heap.pop() {
            if d > dist[u] {
                continue;
            }
            for &e in &g.out[u] {
                let edge = g.edges[e];
                if edge.cap <= 0 {
                    continue;
                }
                let nd = d + edge.cost + h[u] - h[edge.to];
                if nd < dist[edge.to] {
                    dist[edge.to] = nd;
                    via[edge.to] = e;
                    heap.push(Reverse((nd, edge.to)));
                }
            }
        }
        if dist[sink] == INF {
            break;
        }
        let cost = dist[sink] + h[sink] - h[source];
        if cost >= 0 {
            break;
        }
        for u in 0..nodes {
            if dist[u] < INF {
                h[u] += dist[u];
            }
        }
        let mut v = sink;
        while v != source {
            let e = via[v];
            g.edges[e].cap -= 1;
            g.edges[e ^ 1].cap += 1;
            v = g.edges[e ^ 1].to;
        }
        total += cost;
    }
    (-total) as u64
}

#[cfg(test)]
mod tests {
    use super::*;
    use imarl_sim::Rng;

    /// The relaxed world checked directly: robot `r` sees `seq` (ascending
    /// entry indices) in order from its start.
    fn feasible(seq: &[usize], e: &[Entry], start: Pos, speed: f32, radius: f32) -> bool {
        let mut at: Option<usize> = None;
        for &i in seq {
            let ok = match at {
                None => {
                    ((start - e[i].door).norm() - radius).max(0.0)
                        <= speed * e[i].tick as f32 + SLACK
                }
                Some(p) => {
                    ((e[p].door - e[i].door).norm() - 2.0 * radius).max(0.0)
                        <= speed * (e[i].tick - e[p].tick) as f32 + SLACK
                }
            };
            if !ok {
                return false;
            }
            at = Some(i);
        }
        true
    }

    /// Tries every assignment of entries to robots (or to nobody).
    fn brute_force(e: &[Entry], starts: &[Pos], speed: f32, radius: f32) -> u64 {
        let k = starts.len();
        let n = e.len();
        let mut best = 0;
        let combos = (k + 1).pow(n as u32);
        for code in 0..combos {
            let mut c = code;
            let mut seqs = vec![Vec::new(); k];
            let mut seen = 0;
            for i in 0..n {
                let r = c % (k + 1);
                c /= k + 1;
                if r < k {
                    seqs[r].push(i);
                    seen += 1;
                }
            }
            if seen > best
                && seqs
                    .iter()
                    .zip(starts)
                    .all(|(s, &p)| feasible(s, e, p, speed, radius))
            {
                best = seen;
            }
        }
        best
    }

    fn random_case(rng: &mut Rng) -> (Vec<Entry>, Vec<Pos>) {
        let doors: Vec<Pos> = (0..4)
            .map(|_| Pos::new(rng.range_f32(0.0, 120.0), rng.range_f32(0.0, 120.0)))
            .collect();
        let n = 1 + rng.below(7) as usize;
        let mut entries: Vec<Entry> = (0..n)
            .map(|_| {
                let b = rng.below(4) as usize;
                Entry {
                    tick: rng.below(60),
                    building: b,
                    door: doors[b],
                }
            })
            .collect();
        entries.sort_by_key(|e| e.tick);
        let k = 1 + rng.below(3) as usize;
        let starts = (0..k)
            .map(|i| {
                if i > 0 && rng.chance(0.5) {
                    Pos::new(60.0, 60.0)
                } else {
                    Pos::new(rng.range_f32(0.0, 120.0), rng.range_f32(0.0, 120.0))
                }
            })
            .collect();
        (entries, starts)
    }

    #[test]
    fn the_clairvoyant_flow_matches_brute_force_on_small_cases() {
        for seed in [1, 2, 3] {
            let mut rng = Rng::new(seed);
            for case in 0..150 {
                let (entries, starts) = random_case(&mut rng);
                let exact = brute_force(&entries, &starts, 2.0, 12.0);
                let flow = clairvoyant_bound(&entries, &starts, 2.0, 12.0);
                assert_eq!(
                    flow, exact,
                    "seed {seed} case {case}: {entries:?} from {starts:?}"
                );
            }
        }
    }

    #[test]
    fn blocks_only_raise_the_clairvoyant_figure() {
        let mut rng = Rng::new(9);
        for _ in 0..100 {
            let (entries, starts) = random_case(&mut rng);
            let whole = clairvoyant_in_blocks(&entries, &starts, 2.0, 12.0, 100);
            let cut = clairvoyant_in_blocks(&entries, &starts, 2.0, 12.0, 2);
            assert!(cut >= whole, "{cut} < {whole}");
        }
    }

    #[test]
    fn one_robot_cannot_be_at_two_far_doors_at_once() {
        let a = Pos::new(0.0, 0.0);
        let b = Pos::new(100.0, 0.0);
        let e = |tick, building, door| Entry {
            tick,
            building,
            door,
        };
        let entries = [e(50, 0, a), e(50, 1, b), e(51, 0, a)];
        let start = Pos::new(50.0, 0.0);
        assert_eq!(clairvoyant_bound(&entries, &[start], 2.0, 12.0), 2);
        assert_eq!(clairvoyant_bound(&entries, &[start, start], 2.0, 12.0), 3);
        // Monitoring: one robot holds the busier door.
        assert_eq!(monitor_bound(&[a, b], 12.0, &entries, 1), 2);
        assert_eq!(monitor_bound(&[a, b], 12.0, &entries, 2), 3);
    }

    #[test]
    fn a_door_within_a_camera_radius_is_seen_from_its_neighbour() {
        let doors = [
            Pos::new(0.0, 0.0),
            Pos::new(10.0, 0.0),
            Pos::new(100.0, 0.0),
        ];
        let e = |building: usize| Entry {
            tick: 1,
            building,
            door: doors[building],
        };
        let entries = [e(0), e(1), e(1), e(2), e(2)];
        // Over door 0 or 1 a robot sees both; the best single door is still
        // door 2 with 2 entries versus 3 for the pair: 3.
        assert_eq!(monitor_bound(&doors, 12.0, &entries, 1), 3);
        assert_eq!(monitor_bound(&doors, 12.0, &entries, 2), 5);
    }
}
