//! [`Scene::fingerprint`]: a stable 64-bit FNV-1a hash of a scene's content,
//! so a snapshot is never restored onto another map.
//!
//! Floats are hashed by their bits, integers little-endian, strings with their
//! length first (so `"ab","c"` and `"a","bc"` differ).

use super::Scene;
use crate::goal::TargetKind;

/// Bumped whenever the hashed layout below changes.
const TAG: &str = "imarl-scene-v1";

const OFFSET: u64 = 0xcbf2_9ce4_8422_2325;
const PRIME: u64 = 0x0000_0100_0000_01b3;

/// FNV-1a, 64 bits, of `bytes`: the one FNV of imarl (scene fingerprints
/// here, checkpoint checksums and layout ids in the agent).
pub const fn fnv1a64(bytes: &[u8]) -> u64 {
    fnv1a64_from(OFFSET, bytes)
}

/// FNV-1a continued from the state `h`.
const fn fnv1a64_from(mut h: u64, bytes: &[u8]) -> u64 {
    let mut i = 0;
    while i < bytes.len() {
        h ^= bytes[i] as u64;
        h = h.wrapping_mul(PRIME);
        i += 1;
    }
    h
}

struct Fnv1a(u64);

impl Fnv1a {
    fn bytes(&mut self, bytes: &[u8]) {
        self.0 = fnv1a64_from(self.0, bytes);
    }
    fn u64(&mut self, v: u64) {
        self.bytes(&v.to_le_bytes());
    }
    fn f32(&mut self, v: f32) {
        self.bytes(&v.to_bits().to_le_bytes());
    }
    fn f64(&mut self, v: f64) {
        self.bytes(&v.to_bits().to_le_bytes());
    }
    fn str(&mut self, s: &str) {
        self.u64(s.len() as u64);
        self.bytes(s.as_bytes());
    }
}

/// The fingerprint of `scene`.
pub(super) fn of(scene: &Scene) -> u64 {
    let mut h = Fnv1a(OFFSET);
    h.str(TAG);
    h.str(&scene.name);
    h.f32(scene.width);
    h.f32(scene.height);
    h.f32(scene.camera_radius);
    if scene.rewards == crate::RewardRule::Team {
        h.f32(1.0);
    }
    h.f32(scene.robot_speed);
    h.u64(scene.robot_start.len() as u64);
    for p in &scene.robot_start {
        h.f32(p.x);
        h.f32(p.y);
    }
    let hp = &scene.humans;
    h.u64(hp.max_alive as u64);
    h.u64(hp.spawn_gap);
    h.f64(hp.spawn_probability);
    h.f64(hp.building_probability);
    h.f32(hp.speed_min);
    h.f32(hp.speed_max);
    match &hp.building_weights {
        None => h.u64(0),
        Some(w) => {
            h.u64(1 + w.len() as u64);
            for &x in w {
                h.f64(x);
            }
        }
    }
    h.u64(scene.targets.len() as u64);
    for t in &scene.targets {
        h.str(&t.name);
        h.bytes(&[match t.kind {
            TargetKind::Building => 0,
            TargetKind::Entrance => 1,
            TargetKind::Crossroad => 2,
        }]);
        h.f32(t.pos.x);
        h.f32(t.pos.y);
    }
    let roads = scene.roads.roads();
    h.u64(roads.len() as u64);
    for &(a, b) in roads {
        h.bytes(&a.0.to_le_bytes());
        h.bytes(&b.0.to_le_bytes());
    }
    h.0
}
