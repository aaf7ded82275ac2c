//! The JSON form of every wire message, for MCAP recordings: one mirror struct
//! per `#[repr(C)]` type holding its valid entries only (`[..count]`), and a
//! JSON Schema per type. Encoding then decoding gives back the same message
//! (padding fields are zero on the wire and not recorded).

use anyhow::{bail, Context, Result};
use iceoryx2::prelude::ZeroCopySend;
use imarl_schemas::{
    AgentCall, AgentReport, Camera, Control, Frame, HumanSeen, HumanTruthWire, PolicySnapshot,
    PolicyUpdateMsg, RobotPose, SharedSighting, SightingBatch, Status, Truth, WireGoal, MAX_HUMANS,
    MAX_ROBOTS, MAX_SEEN, MAX_SHARED, PHI_BLOCK, THETA_LEN,
};
use serde::{de::DeserializeOwned, Deserialize, Serialize};
use serde_json::{json, Value};
use std::fmt::Debug;

/// The MCAP schema name of a channel's kind: its type's [`Wire::schema`].
pub fn schema_name(kind: imarl_ipc::channels::Kind) -> &'static str {
    imarl_ipc::with_wire_type!(kind, T => <T as Wire>::schema())
}

/// The kind of an MCAP schema name.
pub fn kind_of_schema(name: &str) -> Option<imarl_ipc::channels::Kind> {
    imarl_ipc::channels::Kind::ALL
        .into_iter()
        .find(|&k| schema_name(k) == name)
}

/// A wire message that can be recorded as JSON and replayed.
pub trait Wire: Copy + Debug + Default + ZeroCopySend + 'static {
    /// The iceoryx2 type name (`#[type_name]` in schemas), also the MCAP
    /// schema name: one name for a type on both.
    fn schema() -> &'static str {
        // SAFETY: only reads the name the derive gave the type; the layout
        // guarantee the call's contract is about is the derive's.
        unsafe { <Self as ZeroCopySend>::type_name() }
    }
    /// Its JSON mirror.
    type Json: Serialize + DeserializeOwned;
    /// The mirror of a message.
    fn to_json(&self) -> Self::Json;
    /// The message of a mirror (refused when an array would overflow).
    fn from_json(j: Self::Json) -> Result<Self>;
    /// The JSON Schema (draft 2020-12) of the mirror.
    fn json_schema() -> Value;
    /// `(epoch, tick)` of messages published once per tick (or every k ticks),
    /// used to count samples lost to a full buffer.
    fn clock(&self) -> Option<(u32, u64)> {
        None
    }
    /// Whether this message says the run is over (the simulator's last status).
    fn finished(&self) -> bool {
        false
    }
}

/// Encodes a message as its JSON bytes into `out` (cleared first; reusing
/// one buffer spares the recorder an allocation and its growth copies per sample).
pub fn encode_into<T: Wire>(m: &T, out: &mut Vec<u8>) {
    out.clear();
    serde_json::to_writer(&mut *out, &m.to_json()).expect("wire mirrors always serialise");
}

/// Decodes a message from its JSON bytes.
pub fn decode<T: Wire>(data: &[u8]) -> Result<T> {
    let j: T::Json = serde_json::from_slice(data)
        .with_context(|| format!("malformed {} message", T::schema()))?;
    T::from_json(j)
}

fn fill<T: Copy, const N: usize>(dst: &mut [T; N], src: Vec<T>, what: &str) -> Result<u32> {
    if src.len() > N {
        bail!("{what}: {} entries, at most {N}", src.len());
    }
    dst[..src.len()].copy_from_slice(&src);
    Ok(src.len() as u32)
}

fn object(title: &str, props: Value) -> Value {
    let required: Vec<String> = props
        .as_object()
        .map(|o| o.keys().cloned().collect())
        .unwrap_or_default();
    json!({
        "$schema": "https://json-schema.org/draft/2020-12/schema",
        "title": title,
        "type": "object",
        "properties": props,
        "required": required,
    })
}

fn array(items: Value, max: usize) -> Value {
    json!({ "type": "array", "items": items, "maxItems": max })
}

const INT: fn() -> Value = || json!({ "type": "integer", "minimum": 0 });
const NUM: fn() -> Value = || json!({ "type": "number" });

fn goal_schema() -> Value {
    json!({
        "type": "object",
        "description": "kind 0 none (hover), 1 monitor target id, 2 track human id",
        "properties": { "kind": INT(), "id": INT() },
        "required": ["kind", "id"],
    })
}

/// A goal.
#[derive(Debug, Clone, Copy, Serialize, Deserialize, PartialEq)]
pub struct GoalJ {
    /// 0 none, 1 monitor, 2 track.
    pub kind: u32,
    /// Target or human id.
    pub id: u32,
}

impl From<WireGoal> for GoalJ {
    fn from(g: WireGoal) -> Self {
        GoalJ {
            kind: g.kind,
            id: g.id,
        }
    }
}

impl From<GoalJ> for WireGoal {
    fn from(g: GoalJ) -> Self {
        WireGoal {
            kind: g.kind,
            id: g.id,
        }
    }
}

/// [`Frame`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct FrameJ {
    pub epoch: u32,
    pub tick: u64,
    /// `[robot, present, x, y]`.
    pub robots: Vec<(u16, u16, f32, f32)>,
}

impl Wire for Frame {
    type Json = FrameJ;
    fn to_json(&self) -> FrameJ {
        FrameJ {
            epoch: self.epoch,
            tick: self.tick,
            robots: self.robots[..(self.count as usize).min(MAX_ROBOTS)]
                .iter()
                .map(|r| (r.robot, r.present, r.x, r.y))
                .collect(),
        }
    }
    fn from_json(j: FrameJ) -> Result<Self> {
        let mut m = Frame {
            epoch: j.epoch,
            tick: j.tick,
            ..Frame::default()
        };
        let poses = j
            .robots
            .into_iter()
            .map(|(robot, present, x, y)| RobotPose {
                robot,
                present,
                x,
                y,
            })
            .collect();
        m.count = fill(&mut m.robots, poses, "frame robots")?;
        Ok(m)
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "epoch": INT(), "tick": INT(),
                "robots": array(json!({"type": "array", "description": "[robot, present, x, y]",
                    "prefixItems": [INT(), INT(), NUM(), NUM()], "items": false}), MAX_ROBOTS),
            }),
        )
    }
    fn clock(&self) -> Option<(u32, u64)> {
        Some((self.epoch, self.tick))
    }
}

/// [`Camera`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct CameraJ {
    pub epoch: u32,
    pub robot: u32,
    pub tick: u64,
    /// `[human, x, y]`.
    pub humans: Vec<(u32, f32, f32)>,
}

impl Wire for Camera {
    type Json = CameraJ;
    fn to_json(&self) -> CameraJ {
        CameraJ {
            epoch: self.epoch,
            robot: self.robot,
            tick: self.tick,
            humans: self.humans[..(self.count as usize).min(MAX_SEEN)]
                .iter()
                .map(|h| (h.human, h.x, h.y))
                .collect(),
        }
    }
    fn from_json(j: CameraJ) -> Result<Self> {
        let mut m = Camera {
            epoch: j.epoch,
            robot: j.robot,
            tick: j.tick,
            ..Camera::default()
        };
        let seen = j
            .humans
            .into_iter()
            .map(|(human, x, y)| HumanSeen { human, x, y })
            .collect();
        m.count = fill(&mut m.humans, seen, "camera humans")?;
        Ok(m)
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "epoch": INT(), "robot": INT(), "tick": INT(),
                "humans": array(json!({"type": "array", "description": "[human, x, y]",
                    "prefixItems": [INT(), NUM(), NUM()], "items": false}), MAX_SEEN),
            }),
        )
    }
}

/// [`AgentCall`] as JSON (every field but the padding).
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct AgentCallJ {
    pub epoch: u32,
    pub kind: u32,
    pub tick: u64,
    pub sync_with: u64,
    pub deciders: u64,
    pub reward: f32,
    pub rewarded: u32,
    pub goal_ended: u32,
    pub robot: u32,
    pub owner: u32,
    pub iterations: u32,
}

impl Wire for AgentCall {
    type Json = AgentCallJ;
    fn to_json(&self) -> AgentCallJ {
        AgentCallJ {
            epoch: self.epoch,
            kind: self.kind.bits(),
            tick: self.tick,
            sync_with: self.sync_with,
            deciders: self.deciders,
            reward: self.reward,
            rewarded: self.rewarded,
            goal_ended: self.goal_ended,
            robot: self.robot,
            owner: self.owner,
            iterations: self.iterations,
        }
    }
    fn from_json(j: AgentCallJ) -> Result<Self> {
        Ok(AgentCall {
            epoch: j.epoch,
            kind: imarl_schemas::CallKind::from_bits(j.kind),
            tick: j.tick,
            sync_with: j.sync_with,
            deciders: j.deciders,
            reward: j.reward,
            rewarded: j.rewarded,
            goal_ended: j.goal_ended,
            robot: j.robot,
            owner: j.owner,
            iterations: j.iterations,
        })
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "epoch": INT(), "kind": INT(), "tick": INT(), "sync_with": INT(),
                "deciders": INT(), "reward": NUM(), "rewarded": INT(), "goal_ended": INT(),
                "robot": INT(), "owner": INT(), "iterations": INT(),
            }),
        )
    }
}

/// [`AgentReport`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct AgentReportJ {
    pub schema: u32,
    pub kind: u32,
    pub robot: u32,
    pub pid: u32,
    pub tick: u64,
    pub goal: GoalJ,
    pub next_decision_tick: u64,
    pub updates: u32,
    pub epoch: u32,
}

impl Wire for AgentReport {
    type Json = AgentReportJ;
    fn to_json(&self) -> AgentReportJ {
        AgentReportJ {
            schema: self.schema,
            kind: self.kind,
            robot: self.robot,
            pid: self.pid,
            tick: self.tick,
            goal: self.goal.into(),
            next_decision_tick: self.next_decision_tick,
            updates: self.updates,
            epoch: self.epoch,
        }
    }
    fn from_json(j: AgentReportJ) -> Result<Self> {
        Ok(AgentReport {
            schema: j.schema,
            kind: j.kind,
            robot: j.robot,
            pid: j.pid,
            tick: j.tick,
            goal: j.goal.into(),
            next_decision_tick: j.next_decision_tick,
            updates: j.updates,
            epoch: j.epoch,
        })
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "schema": INT(), "kind": INT(), "robot": INT(), "pid": INT(), "tick": INT(),
                "goal": goal_schema(), "next_decision_tick": INT(), "updates": INT(),
                "epoch": INT(),
            }),
        )
    }
}

/// [`SightingBatch`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct SightingBatchJ {
    pub epoch: u32,
    pub robot: u32,
    pub tick: u64,
    /// `[human, tick, x, y]`.
    pub entries: Vec<(u32, u64, f32, f32)>,
}

impl Wire for SightingBatch {
    type Json = SightingBatchJ;
    fn to_json(&self) -> SightingBatchJ {
        SightingBatchJ {
            epoch: self.epoch,
            robot: self.robot,
            tick: self.tick,
            entries: self.entries[..(self.count as usize).min(MAX_SHARED)]
                .iter()
                .map(|s| (s.human, s.tick, s.x, s.y))
                .collect(),
        }
    }
    fn from_json(j: SightingBatchJ) -> Result<Self> {
        let mut m = SightingBatch {
            epoch: j.epoch,
            robot: j.robot,
            tick: j.tick,
            ..SightingBatch::default()
        };
        let entries = j
            .entries
            .into_iter()
            .map(|(human, tick, x, y)| SharedSighting { human, tick, x, y })
            .collect();
        m.count = fill(&mut m.entries, entries, "sighting entries")?;
        Ok(m)
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "epoch": INT(), "robot": INT(), "tick": INT(),
                "entries": array(json!({"type": "array", "description": "[human, tick, x, y]",
                    "prefixItems": [INT(), INT(), NUM(), NUM()], "items": false}), MAX_SHARED),
            }),
        )
    }
}

/// [`PolicyUpdateMsg`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct PolicyUpdateJ {
    pub tick: u64,
    pub robot: u32,
    pub epoch: u32,
    pub alpha_delta: f32,
    pub beta_delta: f32,
    pub own_type: u32,
    pub phi: Vec<f32>,
}

impl Wire for PolicyUpdateMsg {
    type Json = PolicyUpdateJ;
    fn to_json(&self) -> PolicyUpdateJ {
        PolicyUpdateJ {
            tick: self.tick,
            robot: self.robot,
            epoch: self.epoch,
            alpha_delta: self.alpha_delta,
            beta_delta: self.beta_delta,
            own_type: self.own_type,
            phi: self.phi.to_vec(),
        }
    }
    fn from_json(j: PolicyUpdateJ) -> Result<Self> {
        let mut m = PolicyUpdateMsg {
            tick: j.tick,
            robot: j.robot,
            epoch: j.epoch,
            alpha_delta: j.alpha_delta,
            beta_delta: j.beta_delta,
            own_type: j.own_type,
            ..PolicyUpdateMsg::default()
        };
        if j.phi.len() != PHI_BLOCK {
            bail!(
                "policy update: phi has {} entries, not {PHI_BLOCK}",
                j.phi.len()
            );
        }
        fill(&mut m.phi, j.phi, "phi")?;
        Ok(m)
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "tick": INT(), "robot": INT(), "epoch": INT(), "alpha_delta": NUM(),
                "beta_delta": NUM(), "own_type": INT(),
                "phi": {"type": "array", "items": NUM(), "minItems": PHI_BLOCK, "maxItems": PHI_BLOCK},
            }),
        )
    }
}

/// [`PolicySnapshot`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct PolicySnapshotJ {
    pub through_tick: u64,
    pub updates_applied: u64,
    pub average_reward: f32,
    pub theta: Vec<f32>,
}

impl Wire for PolicySnapshot {
    type Json = PolicySnapshotJ;
    fn to_json(&self) -> PolicySnapshotJ {
        PolicySnapshotJ {
            through_tick: self.through_tick,
            updates_applied: self.updates_applied,
            average_reward: self.average_reward,
            theta: self.theta.to_vec(),
        }
    }
    fn from_json(j: PolicySnapshotJ) -> Result<Self> {
        let mut m = PolicySnapshot {
            through_tick: j.through_tick,
            updates_applied: j.updates_applied,
            average_reward: j.average_reward,
            ..PolicySnapshot::default()
        };
        if j.theta.len() != THETA_LEN {
            bail!(
                "policy snapshot: theta has {} entries, not {THETA_LEN}",
                j.theta.len()
            );
        }
        fill(&mut m.theta, j.theta, "theta")?;
        Ok(m)
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "through_tick": INT(), "updates_applied": INT(), "average_reward": NUM(),
                "theta": {"type": "array", "items": NUM(), "minItems": THETA_LEN, "maxItems": THETA_LEN},
            }),
        )
    }
}

/// [`Control`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct ControlJ {
    pub kind: u32,
    pub robot: u32,
}

impl Wire for Control {
    type Json = ControlJ;
    fn to_json(&self) -> ControlJ {
        ControlJ {
            kind: self.kind,
            robot: self.robot,
        }
    }
    fn from_json(j: ControlJ) -> Result<Self> {
        Ok(Control {
            kind: j.kind,
            robot: j.robot,
        })
    }
    fn json_schema() -> Value {
        object(Self::schema(), json!({ "kind": INT(), "robot": INT() }))
    }
}

/// [`Status`] as JSON.
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct StatusJ {
    pub epoch: u32,
    pub finished: u32,
    pub tick: u64,
    pub entered: u64,
    pub captured: u64,
    pub iterations: u64,
    pub live: u64,
    /// Each robot's current goal (`robots` entries).
    pub goals: Vec<GoalJ>,
}

impl Wire for Status {
    type Json = StatusJ;
    fn to_json(&self) -> StatusJ {
        StatusJ {
            epoch: self.epoch,
            finished: self.finished,
            tick: self.tick,
            entered: self.entered,
            captured: self.captured,
            iterations: self.iterations,
            live: self.live,
            goals: self.goals[..(self.robots as usize).min(MAX_ROBOTS)]
                .iter()
                .map(|&g| g.into())
                .collect(),
        }
    }
    fn from_json(j: StatusJ) -> Result<Self> {
        let mut m = Status {
            epoch: j.epoch,
            finished: j.finished,
            tick: j.tick,
            entered: j.entered,
            captured: j.captured,
            iterations: j.iterations,
            live: j.live,
            ..Status::default()
        };
        let goals = j.goals.into_iter().map(WireGoal::from).collect();
        m.robots = fill(&mut m.goals, goals, "status goals")?;
        Ok(m)
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "epoch": INT(), "finished": INT(), "tick": INT(), "entered": INT(),
                "captured": INT(), "iterations": INT(), "live": INT(),
                "goals": array(goal_schema(), MAX_ROBOTS),
            }),
        )
    }
    fn finished(&self) -> bool {
        self.finished == 1
    }
}

/// [`Truth`] as JSON (EVALUATION SIDE: true goals).
#[derive(Debug, Serialize, Deserialize)]
#[allow(missing_docs)]
pub struct TruthJ {
    pub epoch: u32,
    pub tick: u64,
    /// `[human, goal_target, x, y]`.
    pub humans: Vec<(u32, u32, f32, f32)>,
}

impl Wire for Truth {
    type Json = TruthJ;
    fn to_json(&self) -> TruthJ {
        TruthJ {
            epoch: self.epoch,
            tick: self.tick,
            humans: self.humans[..(self.count as usize).min(MAX_HUMANS)]
                .iter()
                .map(|h| (h.human, h.goal_target, h.x, h.y))
                .collect(),
        }
    }
    fn from_json(j: TruthJ) -> Result<Self> {
        let mut m = Truth {
            epoch: j.epoch,
            tick: j.tick,
            ..Truth::default()
        };
        let humans = j
            .humans
            .into_iter()
            .map(|(human, goal_target, x, y)| HumanTruthWire {
                human,
                goal_target,
                x,
                y,
            })
            .collect();
        m.count = fill(&mut m.humans, humans, "truth humans")?;
        Ok(m)
    }
    fn json_schema() -> Value {
        object(
            Self::schema(),
            json!({
                "epoch": INT(), "tick": INT(),
                "humans": array(json!({"type": "array",
                    "description": "EVALUATION SIDE ground truth: [human, goal_target, x, y]",
                    "prefixItems": [INT(), INT(), NUM(), NUM()], "items": false}), MAX_HUMANS),
            }),
        )
    }
    fn clock(&self) -> Option<(u32, u64)> {
        Some((self.epoch, self.tick))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_kind_has_its_own_schema_name_and_is_found_by_it() {
        for kind in imarl_ipc::channels::Kind::ALL {
            let name = schema_name(kind);
            assert!(name.starts_with("imarl.") && name.contains(".v"), "{name}");
            assert_eq!(kind_of_schema(name), Some(kind), "{name}");
        }
        assert_eq!(Frame::schema(), "imarl.Frame.v1");
    }

    #[test]
    fn a_frame_survives_json() {
        let mut f = Frame {
            epoch: 2,
            tick: 77,
            count: 2,
            ..Frame::default()
        };
        f.robots[0] = RobotPose {
            robot: 0,
            present: 1,
            x: 0.1,
            y: 1e-7,
        };
        f.robots[1] = RobotPose {
            robot: 1,
            present: 1,
            x: 123.456,
            y: -3.0,
        };
        let mut bytes = b"stale".to_vec();
        encode_into(&f, &mut bytes);
        let back: Frame = decode(&bytes).unwrap();
        assert_eq!(back.robots, f.robots);
        assert_eq!((back.epoch, back.tick, back.count), (2, 77, 2));
    }

    #[test]
    fn a_policy_update_survives_json_bit_for_bit() {
        let mut u = PolicyUpdateMsg {
            tick: 5,
            alpha_delta: 0.1 + 0.2,
            ..Default::default()
        };
        for (i, p) in u.phi.iter_mut().enumerate() {
            *p = (i as f32).sqrt() / 3.0;
        }
        let mut bytes = Vec::new();
        encode_into(&u, &mut bytes);
        let back: PolicyUpdateMsg = decode(&bytes).unwrap();
        assert_eq!(back.phi.map(f32::to_bits), u.phi.map(f32::to_bits));
        assert_eq!(back.alpha_delta.to_bits(), u.alpha_delta.to_bits());
    }
}
