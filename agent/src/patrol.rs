//! The patrol baseline: no intent, no learning. Each robot hovers over a post
//! chosen from the road graph, tracks a human that passes inside its camera
//! until the human enters a building or leaves the town, then flies back.
//!
//! **Post choice** ([`posts`]). Every human walks the shortest road route from
//! the gate it appeared at to its door, so a post sees a route when the route
//! passes within `camera_radius` of it. Each gate-to-building route weighs
//! `P(gate) · P(building)` (gates uniform, buildings by `building_weights`).
//! Posts are picked greedily among every target of the map: each time the one
//! whose seen routes weigh most, a route counting `2^−c` when `c` posts
//! already see it (first sight is what matters, a second one is insurance for
//! the time the first post is away tracking), equal scores (within 1e-9) going
//! to the lower target index. The result depends only on the scene and the
//! team size; robot `i` takes post `i`.
//!
//! **Tracking** ([`next_goal`]). A robot that is not tracking takes the
//! nearest human in its own camera, unless a teammate is on that human
//! (within one flight step of it: a tracker flies to where its human was a
//! tick ago) or nearer to it, so a tracker passing a post keeps its human and
//! the post's robot stays. It keeps tracking while its camera saw the human
//! in the last `track_recent` ticks; the world ends the goal when the human
//! arrives.

use imarl_sim::{Goal, HumanId, Pos, Scene, TargetId};

/// Scores closer than this are equal (the lower target index wins), so sums
/// taken in another order cannot change the posts.
const TIE: f64 = 1e-9;

/// One gate-to-building route: its road polyline and its share of entries.
#[derive(Debug, Clone, PartialEq)]
pub struct Route {
    /// The gate.
    pub from: TargetId,
    /// The building.
    pub to: TargetId,
    /// `P(gate) · P(building)`: its share of the building entries.
    pub weight: f64,
    /// The targets it passes, gate and door included.
    pub nodes: Vec<TargetId>,
}

/// Every gate-to-building shortest route of `scene` (gates, then buildings,
/// in index order). Unreachable pairs are left out.
pub fn routes(scene: &Scene) -> Vec<Route> {
    let buildings: Vec<TargetId> = scene.buildings().map(|t| t.id).collect();
    let weights: Vec<f64> = match &scene.humans.building_weights {
        Some(w) => w.clone(),
        None => vec![1.0; buildings.len()],
    };
    let total: f64 = weights.iter().sum();
    let gates = scene.entrances().count().max(1) as f64;
    let mut out = Vec::new();
    for gate in scene.entrances() {
        for (&b, &w) in buildings.iter().zip(&weights) {
            if !scene.roads.distance(gate.id, b).is_finite() {
                continue;
            }
            let mut nodes = vec![gate.id];
            let mut at = gate.id;
            while let Some(next) = scene.roads.next_hop(at, b) {
                nodes.push(next);
                at = next;
            }
            out.push(Route {
                from: gate.id,
                to: b,
                weight: w / total.max(f64::MIN_POSITIVE) / gates,
                nodes,
            });
        }
    }
    out
}

/// Whether a robot hovering at `post` sees humans walking `route`: some point
/// of the route's polyline lies inside its camera disc.
pub fn sees(scene: &Scene, post: Pos, route: &Route) -> bool {
    let r2 = scene.camera_radius * scene.camera_radius;
    let at = |t: TargetId| scene.roads.position(t);
    if route.nodes.len() == 1 {
        return (at(route.nodes[0]) - post).norm_squared() <= r2;
    }
    route.nodes.windows(2).any(|w| {
        let (a, b) = (at(w[0]), at(w[1]));
        let d = b - a;
        let len2 = d.norm_squared();
        let s = if len2 > 0.0 {
            ((post - a).dot(&d) / len2).clamp(0.0, 1.0)
        } else {
            0.0
        };
        (a + d * s - post).norm_squared() <= r2
    })
}

/// The posts of a team of `robots` on `scene` (module docs): `robots` targets,
/// distinct while the map has enough of them (then they repeat in order).
pub fn posts(scene: &Scene, robots: usize) -> Vec<TargetId> {
    let routes = routes(scene);
    let seen: Vec<Vec<bool>> = scene
        .targets
        .iter()
        .map(|t| routes.iter().map(|r| sees(scene, t.pos, r)).collect())
        .collect();
    let mut times_seen = vec![0i32; routes.len()];
    let mut chosen: Vec<TargetId> = Vec::with_capacity(robots);
    while chosen.len() < robots.min(scene.targets.len()) {
        let mut best: Option<(f64, TargetId)> = None;
        for t in &scene.targets {
            if chosen.contains(&t.id) {
                continue;
            }
            let score: f64 = routes
                .iter()
                .zip(&seen[t.id.index()])
                .zip(&times_seen)
                .filter(|((_, &s), _)| s)
                .map(|((r, _), &c)| r.weight * 0.5f64.powi(c))
                .sum();
            if best.is_none_or(|(b, _)| score > b + TIE) {
                best = Some((score, t.id));
            }
        }
        let Some((_, post)) = best else { break };
        for (c, &s) in times_seen.iter_mut().zip(&seen[post.index()]) {
            *c += i32::from(s);
        }
        chosen.push(post);
    }
    let distinct = chosen.len();
    for i in distinct..robots {
        chosen.push(chosen[i % distinct.max(1)]);
    }
    chosen
}

/// The share of building entries the posts see (a route seen by any post),
/// before any of them leaves to track.
pub fn coverage(scene: &Scene, posts: &[TargetId]) -> f64 {
    routes(scene)
        .iter()
        .filter(|r| {
            posts
                .iter()
                .any(|&p| sees(scene, scene.roads.position(p), r))
        })
        .map(|r| r.weight)
        .sum()
}

/// What a patrolling robot knows at a decision.
#[derive(Debug, Clone, Copy)]
pub struct View<'a> {
    /// Where it is (`None`: no frame yet).
    pub own: Option<Pos>,
    /// The humans in its own camera now.
    pub camera: &'a [(HumanId, Pos)],
    /// Where its teammates are.
    pub teammates: &'a [Pos],
    /// A teammate this close to a human (metres) is on it: the robots'
    /// flight step, since a tracker flies to where its human was a tick ago.
    pub on_it: f32,
}

/// The goal of a patrolling robot (module docs): keep tracking `tracking` (a
/// human it is tracking and its camera still sees), else take the nearest
/// human in its camera that no teammate is on or nearer to (ties: lower
/// id), else go to (or hover over) `post`.
pub fn next_goal(post: TargetId, tracking: Option<HumanId>, view: View) -> Goal {
    if let Some(h) = tracking {
        return Goal::Track(h);
    }
    let Some(own) = view.own else {
        return Goal::Monitor(post);
    };
    let mut best: Option<(f32, HumanId)> = None;
    for &(h, pos) in view.camera {
        let d = (pos - own).norm_squared();
        let taken = |m: Pos| {
            let dm = (pos - m).norm_squared();
            dm < d || dm <= view.on_it * view.on_it
        };
        if view.teammates.iter().copied().any(taken) {
            continue;
        }
        if best.is_none_or(|(bd, bh)| d < bd || (d == bd && h < bh)) {
            best = Some((d, h));
        }
    }
    best.map_or(Goal::Monitor(post), |(_, h)| Goal::Track(h))
}

#[cfg(test)]
mod tests {
    use super::*;

    fn names(scene: &Scene, posts: &[TargetId]) -> Vec<String> {
        posts
            .iter()
            .map(|&p| scene.targets[p.index()].name.clone())
            .collect()
    }

    #[test]
    fn three_robots_on_the_training_scene_take_the_three_squares() {
        let scene = Scene::builtin("training").unwrap();
        let p = posts(&scene, 3);
        assert_eq!(
            names(&scene, &p),
            ["town-hall-cross", "south-junction", "market-square"]
        );
        // Each gate's first square sees all five of its routes.
        assert!((coverage(&scene, &p) - 1.0).abs() < 1e-9);
        // Two of them see 14 of the 15 equally likely routes.
        assert!((coverage(&scene, &p[..2]) - 14.0 / 15.0).abs() < 1e-9);
    }

    #[test]
    fn posts_depend_only_on_the_scene_and_the_team_size() {
        for name in ["training", "testing"] {
            let scene = Scene::builtin(name).unwrap();
            for k in 1..=6 {
                let p = posts(&scene, k);
                assert_eq!(p.len(), k);
                assert_eq!(p, posts(&scene, k));
                // A larger team keeps the smaller team's posts.
                assert_eq!(p[..k - 1], posts(&scene, k - 1)[..]);
            }
        }
    }

    #[test]
    fn routes_weigh_one_in_total_and_end_at_their_door() {
        for name in ["training", "testing"] {
            let scene = Scene::builtin(name).unwrap();
            let r = routes(&scene);
            let gates = scene.entrances().count();
            let buildings = scene.buildings().count();
            assert_eq!(r.len(), gates * buildings);
            assert!((r.iter().map(|r| r.weight).sum::<f64>() - 1.0).abs() < 1e-9);
            assert!(r
                .iter()
                .all(|r| r.nodes[0] == r.from && r.nodes.last() == Some(&r.to)));
        }
    }

    #[test]
    fn a_tracker_keeps_its_human_and_a_free_robot_leaves_the_teammates_human() {
        let post = TargetId(4);
        let (h1, h2) = (HumanId(1), HumanId(2));
        // h1 ahead, h2 behind and farther: a teammate on h1 is not nearer to h2.
        let camera = [(h1, Pos::new(5.0, 0.0)), (h2, Pos::new(-6.0, 0.0))];
        let view = |teammates: &'static [Pos]| View {
            own: Some(Pos::new(0.0, 0.0)),
            camera: &camera,
            teammates,
            on_it: 2.0,
        };
        const ON_H1: &[Pos] = &[Pos::new(5.0, 0.5)];
        const ON_BOTH: &[Pos] = &[Pos::new(5.0, 0.5), Pos::new(-6.0, 0.5)];
        assert_eq!(next_goal(post, Some(h2), view(&[])), Goal::Track(h2));
        assert_eq!(next_goal(post, None, view(&[])), Goal::Track(h1));
        // A teammate on top of h1: h2 is the free robot's.
        assert_eq!(next_goal(post, None, view(ON_H1)), Goal::Track(h2));
        // A tracker a step behind a human walking onto the post is still on it.
        let behind = View {
            own: Some(Pos::new(0.0, 0.0)),
            camera: &[(h1, Pos::new(0.4, 0.0))],
            teammates: &[Pos::new(1.5, 0.0)],
            on_it: 2.0,
        };
        assert_eq!(next_goal(post, None, behind), Goal::Monitor(post));
        // Teammates nearer to both: back to the post.
        assert_eq!(next_goal(post, None, view(ON_BOTH)), Goal::Monitor(post));
        let empty = View {
            own: Some(Pos::new(0.0, 0.0)),
            camera: &[],
            teammates: &[],
            on_it: 2.0,
        };
        assert_eq!(next_goal(post, None, empty), Goal::Monitor(post));
    }
}
