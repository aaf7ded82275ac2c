//! Tests of the recorded form: round trips per type, a generic reader that
//! walks the CDR bytes by the ros2msg TEXT alone (as Foxglove does, so it
//! checks the layout independently of the encoder), and hostile bytes.

use crate::cdr::{decode, encode_into, kind_of_schema, schema_name, Wire, HEADER};
use anyhow::{anyhow, bail, Context, Result};
use imarl_schemas::*;
use proptest::collection::vec;
use proptest::prelude::*;
use std::collections::BTreeMap;

/// A value as the schema describes it.
#[derive(Debug, Clone, PartialEq)]
pub enum V {
    /// Any unsigned integer.
    U(u64),
    /// A float32, by its bits.
    F(u32),
    /// A nested type's fields in order.
    Struct(Vec<(String, V)>),
    /// A sequence or a fixed array.
    Seq(Vec<V>),
}

/// A parsed ros2msg field: its base type, array form and name.
#[derive(Debug)]
struct FieldDef {
    base: String,
    /// `None` a single value, `Some(None)` a sequence, `Some(Some(n))` `T[n]`.
    array: Option<Option<usize>>,
    name: String,
}

/// The definitions of a ros2msg text: `""` the root, else `pkg/Type`.
fn parse(text: &str) -> Result<BTreeMap<String, Vec<FieldDef>>> {
    let mut defs = BTreeMap::new();
    let sep = "=".repeat(80);
    for (i, section) in text.split(&format!("{sep}\n")).enumerate() {
        let mut lines = section.lines();
        let name = if i == 0 {
            String::new()
        } else {
            let head = lines.next().ok_or_else(|| anyhow!("empty section"))?;
            head.strip_prefix("MSG: ")
                .ok_or_else(|| anyhow!("section head {head:?}"))?
                .to_string()
        };
        let mut fields = Vec::new();
        for line in lines {
            let line = line.split('#').next().unwrap().trim();
            if line.is_empty() {
                continue;
            }
            let (ty, name) = line
                .split_once(' ')
                .ok_or_else(|| anyhow!("field line {line:?}"))?;
            let (base, array) = match ty.split_once('[') {
                None => (ty, None),
                Some((b, "]")) => (b, Some(None)),
                Some((b, n)) => (b, Some(Some(n.trim_end_matches(']').parse()?))),
            };
            fields.push(FieldDef {
                base: base.into(),
                array,
                name: name.trim().into(),
            });
        }
        defs.insert(name, fields);
    }
    Ok(defs)
}

/// Walks CDR bytes by parsed definitions.
struct Walk<'a> {
    defs: &'a BTreeMap<String, Vec<FieldDef>>,
    bytes: &'a [u8],
    at: usize,
}

impl Walk<'_> {
    fn primitive(&mut self, size: usize) -> Result<u64> {
        self.at = self.at.div_ceil(size) * size;
        let b = self
            .bytes
            .get(self.at..self.at + size)
            .ok_or_else(|| anyhow!("short"))?;
        self.at += size;
        let mut v = [0u8; 8];
        v[..size].copy_from_slice(b);
        Ok(u64::from_le_bytes(v))
    }

    fn one(&mut self, base: &str) -> Result<V> {
        Ok(match base {
            "uint8" => V::U(self.primitive(1)?),
            "uint16" => V::U(self.primitive(2)?),
            "uint32" => V::U(self.primitive(4)?),
            "uint64" => V::U(self.primitive(8)?),
            "float32" => V::F(self.primitive(4)? as u32),
            // A field names `pkg/Type`, its section `MSG: pkg/Type`.
            complex => self.message(complex)?,
        })
    }

    fn message(&mut self, name: &str) -> Result<V> {
        let defs = self.defs;
        let fields = defs.get(name).ok_or_else(|| anyhow!("no MSG: {name}"))?;
        let mut out = Vec::new();
        for f in fields {
            let v = match f.array {
                None => self.one(&f.base)?,
                Some(n) => {
                    let n = match n {
                        Some(n) => n,
                        None => self.primitive(4)? as usize,
                    };
                    V::Seq((0..n).map(|_| self.one(&f.base)).collect::<Result<_>>()?)
                }
            };
            out.push((f.name.clone(), v));
        }
        Ok(V::Struct(out))
    }
}

/// A message's bytes read by its schema text alone.
fn walk(text: &str, bytes: &[u8]) -> Result<V> {
    let defs = parse(text)?;
    let body = bytes.strip_prefix(&HEADER).context("header")?;
    let mut w = Walk {
        defs: &defs,
        bytes: body,
        at: 0,
    };
    let v = w.message("")?;
    if w.at != body.len() {
        bail!("{} bytes left", body.len() - w.at);
    }
    Ok(v)
}

fn f32s() -> impl Strategy<Value = f32> {
    any::<u32>().prop_map(f32::from_bits)
}

fn filled<T: Copy, const N: usize>(dst: &mut [T; N], src: &[T]) -> u32 {
    dst[..src.len()].copy_from_slice(src);
    src.len() as u32
}

fn goal() -> impl Strategy<Value = WireGoal> {
    (any::<u32>(), any::<u32>()).prop_map(|(kind, id)| WireGoal { kind, id })
}

fn frame() -> impl Strategy<Value = Frame> {
    let pose =
        (any::<u16>(), any::<u16>(), f32s(), f32s()).prop_map(|(robot, present, x, y)| RobotPose {
            robot,
            present,
            x,
            y,
        });
    (any::<u32>(), any::<u64>(), vec(pose, 0..=MAX_ROBOTS)).prop_map(|(epoch, tick, poses)| {
        let mut m = Frame {
            epoch,
            tick,
            ..Frame::default()
        };
        m.count = filled(&mut m.robots, &poses);
        m
    })
}

fn camera() -> impl Strategy<Value = Camera> {
    let seen = (any::<u32>(), f32s(), f32s()).prop_map(|(human, x, y)| HumanSeen { human, x, y });
    (any::<[u32; 2]>(), any::<u64>(), vec(seen, 0..=MAX_SEEN)).prop_map(
        |([epoch, robot], tick, seen)| {
            let mut m = Camera {
                epoch,
                robot,
                tick,
                ..Camera::default()
            };
            m.count = filled(&mut m.humans, &seen);
            m
        },
    )
}

fn call() -> impl Strategy<Value = AgentCall> {
    (any::<[u32; 7]>(), any::<[u64; 5]>(), f32s()).prop_map(|(a, b, reward)| AgentCall {
        epoch: a[0],
        kind: CallKind::from_bits(a[1]),
        tick: b[0],
        sync_with: [b[1], b[2]],
        deciders: [b[3], b[4]],
        reward,
        rewarded: a[2],
        goal_ended: a[3],
        robot: a[4],
        owner: a[5],
        iterations: a[6],
    })
}

fn report() -> impl Strategy<Value = AgentReport> {
    (any::<[u32; 6]>(), any::<[u64; 2]>(), goal()).prop_map(|(a, b, goal)| AgentReport {
        schema: a[0],
        kind: a[1],
        robot: a[2],
        pid: a[3],
        tick: b[0],
        goal,
        next_decision_tick: b[1],
        updates: a[4],
        epoch: a[5],
    })
}

fn sightings() -> impl Strategy<Value = SightingBatch> {
    let s = (any::<u32>(), any::<u64>(), f32s(), f32s())
        .prop_map(|(human, tick, x, y)| SharedSighting { human, tick, x, y });
    (any::<[u32; 2]>(), any::<u64>(), vec(s, 0..=MAX_SHARED)).prop_map(
        |([epoch, robot], tick, s)| {
            let mut m = SightingBatch {
                epoch,
                robot,
                tick,
                ..SightingBatch::default()
            };
            m.count = filled(&mut m.entries, &s);
            m
        },
    )
}

fn update() -> impl Strategy<Value = PolicyUpdateMsg> {
    let phi = vec(f32s(), PHI_BLOCK);
    (any::<u64>(), any::<[u32; 3]>(), f32s(), f32s(), phi).prop_map(|(tick, a, al, be, phi)| {
        PolicyUpdateMsg {
            tick,
            robot: a[0],
            epoch: a[1],
            alpha_delta: al,
            beta_delta: be,
            own_type: a[2],
            reserved: 0,
            phi: phi.try_into().unwrap(),
        }
    })
}

fn snapshot() -> impl Strategy<Value = PolicySnapshot> {
    (any::<[u64; 2]>(), f32s(), vec(f32s(), THETA_LEN)).prop_map(|(a, r, theta)| PolicySnapshot {
        through_tick: a[0],
        updates_applied: a[1],
        average_reward: r,
        reserved: 0,
        theta: theta.try_into().unwrap(),
    })
}

fn control() -> impl Strategy<Value = Control> {
    any::<[u32; 2]>().prop_map(|[kind, robot]| Control { kind, robot })
}

fn status() -> impl Strategy<Value = Status> {
    (
        any::<[u32; 2]>(),
        any::<[u64; 6]>(),
        vec(goal(), 0..=MAX_ROBOTS),
    )
        .prop_map(|(a, b, g)| {
            let mut m = Status {
                epoch: a[0],
                finished: a[1],
                tick: b[0],
                entered: b[1],
                captured: b[2],
                iterations: b[3],
                live: [b[4], b[5]],
                ..Status::default()
            };
            m.robots = filled(&mut m.goals, &g);
            m
        })
}

fn truth() -> impl Strategy<Value = Truth> {
    let h = (any::<[u32; 2]>(), f32s(), f32s()).prop_map(|([human, goal_target], x, y)| {
        HumanTruthWire {
            human,
            goal_target,
            x,
            y,
        }
    });
    (any::<u32>(), any::<u64>(), vec(h, 0..=MAX_HUMANS)).prop_map(|(epoch, tick, h)| {
        let mut m = Truth {
            epoch,
            tick,
            ..Truth::default()
        };
        m.count = filled(&mut m.humans, &h);
        m
    })
}

/// Round trip, layout by the schema text, and every cut of the bytes refused.
fn check<T: Wire>(m: T) -> std::result::Result<(), TestCaseError> {
    let mut bytes = b"stale".to_vec();
    encode_into(&m, &mut bytes);
    let back: T = decode(&bytes).map_err(|e| TestCaseError::fail(format!("{e:#}")))?;
    // Debug shows every field (padding is zero on both sides), the value tree
    // every recorded float's bits.
    prop_assert_eq!(format!("{back:?}"), format!("{m:?}"));
    prop_assert_eq!(back.value(), m.value());
    let walked = walk(&T::ros2msg(), &bytes).map_err(|e| TestCaseError::fail(format!("{e:#}")))?;
    prop_assert_eq!(walked, m.value());
    for cut in [0, 3, 4, bytes.len() / 2, bytes.len() - 1] {
        prop_assert!(decode::<T>(&bytes[..cut]).is_err(), "cut at {}", cut);
    }
    let mut longer = bytes.clone();
    longer.push(0);
    prop_assert!(decode::<T>(&longer).is_err());
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 64, ..ProptestConfig::default() })]
    #[test]
    fn frames_round_trip(m in frame()) { check(m)?; }
    #[test]
    fn cameras_round_trip(m in camera()) { check(m)?; }
    #[test]
    fn calls_round_trip(m in call()) { check(m)?; }
    #[test]
    fn reports_round_trip(m in report()) { check(m)?; }
    #[test]
    fn sightings_round_trip(m in sightings()) { check(m)?; }
    #[test]
    fn policy_updates_round_trip(m in update()) { check(m)?; }
    #[test]
    fn policy_snapshots_round_trip(m in snapshot()) { check(m)?; }
    #[test]
    fn controls_round_trip(m in control()) { check(m)?; }
    #[test]
    fn statuses_round_trip(m in status()) { check(m)?; }
    #[test]
    fn truth_round_trips(m in truth()) { check(m)?; }

    #[test]
    fn random_bytes_are_refused_or_decoded_never_a_panic(mut bytes in vec(any::<u8>(), 0..600)) {
        if bytes.len() >= 4 && bytes[0] % 2 == 0 {
            bytes[..4].copy_from_slice(&HEADER);
        }
        for kind in imarl_ipc::channels::Kind::ALL {
            let _ = imarl_ipc::with_wire_type!(kind, T => decode::<T>(&bytes).map(drop));
        }
    }
}

#[test]
fn every_kind_has_its_own_ros_name_and_is_found_by_it() {
    for kind in imarl_ipc::channels::Kind::ALL {
        let name = schema_name(kind);
        assert_eq!(kind_of_schema(name), Some(kind), "{name}");
        // The iceoryx2 name `imarl.Type.vN` gives the ROS name `imarl/msg/Type`.
        let type_name = imarl_ipc::with_wire_type!(kind, T => T::type_name());
        let ty = type_name.split('.').nth(1).unwrap();
        assert_eq!(name, format!("imarl/msg/{ty}"));
    }
}

#[test]
fn a_status_schema_is_the_ros2msg_text_ros_2_writes() {
    let sep = "=".repeat(80);
    assert_eq!(
        Status::ros2msg(),
        format!(
            "# imarl.Status.v2\nuint32 epoch\nuint32 finished\nuint64 tick\nuint64 entered\n\
             uint64 captured\nuint64 iterations\nuint64[2] live\nimarl/WireGoal[] goals\n\
             {sep}\nMSG: imarl/WireGoal\n# imarl.WireGoal.v1\nuint32 kind\nuint32 id\n"
        )
    );
    assert!(PolicyUpdateMsg::ros2msg().contains("\nfloat32[24] phi\n"));
}

#[test]
fn a_frame_is_laid_out_as_cdr_says() {
    let mut f = Frame {
        epoch: 2,
        tick: 0x0102_0304_0506_0708,
        count: 1,
        ..Frame::default()
    };
    f.robots[0] = RobotPose {
        robot: 7,
        present: 1,
        x: 1.0,
        y: -2.0,
    };
    let mut bytes = Vec::new();
    encode_into(&f, &mut bytes);
    let expect: Vec<u8> = [
        &HEADER[..],
        &2u32.to_le_bytes(),
        &[0; 4], // tick aligned to 8 after the header
        &0x0102_0304_0506_0708u64.to_le_bytes(),
        &1u32.to_le_bytes(), // the sequence's length
        &7u16.to_le_bytes(),
        &1u16.to_le_bytes(),
        &1.0f32.to_le_bytes(),
        &(-2.0f32).to_le_bytes(),
    ]
    .concat();
    assert_eq!(bytes, expect);
}

#[test]
fn hostile_bytes_are_errors_naming_type_and_field() {
    let mut f = Frame {
        count: 2,
        ..Frame::default()
    };
    f.robots[1].x = 3.0;
    let mut bytes = Vec::new();
    encode_into(&f, &mut bytes);
    // The sequence's length said to be 129 of at most 128, and 4 billion.
    for n in [129u32, u32::MAX] {
        let mut huge = bytes.clone();
        huge[20..24].copy_from_slice(&n.to_le_bytes());
        let e = format!("{:#}", decode::<Frame>(&huge).unwrap_err());
        assert!(
            e.contains("imarl/msg/Frame")
                && e.contains("field robots")
                && e.contains("at most 128"),
            "{e}"
        );
    }
    let e = format!("{:#}", decode::<Frame>(&bytes[..30]).unwrap_err());
    assert!(
        e.contains("field robots") && e.contains("in RobotPose") && e.contains("cut short"),
        "{e}"
    );
    let e = format!("{:#}", decode::<Frame>(b"{\"epoch\":1}").unwrap_err());
    assert!(e.contains("not a little-endian plain CDR message"), "{e}");
}
