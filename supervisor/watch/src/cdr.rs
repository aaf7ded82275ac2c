//! The recorded form of every wire message: CDR (plain XCDR1, little-endian,
//! the encoding ROS 2 and Foxglove read) with a ros2msg schema per type, both
//! derived from one declaration per type ([`crate::messages`]). Only the
//! valid entries of an array travel (`[..count]`, as a ros2msg sequence
//! `T[]`), padding fields not at all, so decoding gives back the message.
//!
//! A message is the encapsulation header `00 01 00 00` (CDR, little-endian)
//! and then its fields in declaration order, each primitive aligned to its
//! size counted from after the header; a sequence is a `uint32` length and
//! its elements; a fixed array `T[N]` its `N` elements.

use anyhow::{anyhow, bail, Context, Result};
use iceoryx2::prelude::ZeroCopySend;
use std::fmt::Debug;

/// The MCAP message encoding of every channel.
pub const MESSAGE_ENCODING: &str = "cdr";
/// The MCAP schema encoding of every channel.
pub const SCHEMA_ENCODING: &str = "ros2msg";
/// The CDR encapsulation header: plain CDR, little-endian, no options.
pub const HEADER: [u8; 4] = [0, 1, 0, 0];
/// The ROS package of every type: schema names are `imarl/msg/Type`.
pub const PACKAGE: &str = "imarl";

/// The line ros2msg puts before each nested type's `MSG:` section.
const SEPARATOR: &str =
    "================================================================================";

/// Where [`Field::put`] writes: a message's bytes after the header.
pub struct Writer<'a> {
    buf: &'a mut Vec<u8>,
}

impl Writer<'_> {
    #[inline]
    fn align(&mut self, n: usize) {
        let pad = (self.buf.len() - HEADER.len()).wrapping_neg() & (n - 1);
        self.buf.extend_from_slice(&[0; 8][..pad]);
    }
    #[inline]
    fn bytes<const N: usize>(&mut self, b: [u8; N]) {
        self.align(N);
        self.buf.extend_from_slice(&b);
    }
}

/// A bounds-checked read position in a message's bytes after the header.
pub struct Reader<'a> {
    bytes: &'a [u8],
    at: usize,
}

impl Reader<'_> {
    #[inline]
    fn bytes<const N: usize>(&mut self) -> Result<[u8; N]> {
        let start = self.at + (self.at.wrapping_neg() & (N - 1));
        let b = self
            .bytes
            .get(start..start + N)
            .ok_or_else(|| anyhow!("cut short at byte {}", start + HEADER.len()))?;
        self.at = start + N;
        Ok(b.try_into().expect("N bytes"))
    }
}

/// A field of a recorded type: a primitive, a fixed array, or a nested type.
pub trait Field: Sized {
    /// Its ros2msg type (`uint32`, `float32[24]`, `imarl/RobotPose`).
    fn ros_type() -> String;
    /// Appends the `(name, definition)` of every nested type it uses, once each.
    fn nested(_out: &mut Vec<(&'static str, String)>) {}
    /// Writes it.
    fn put(&self, w: &mut Writer);
    /// Reads it.
    fn get(r: &mut Reader) -> Result<Self>;
    /// Its value as a generic tree (for tests that walk the bytes by the schema).
    #[cfg(test)]
    fn value(&self) -> crate::cdr_tests::V;
}

macro_rules! primitive {
    ($($t:ty => $ros:literal, $v:ident => $value:expr;)*) => {$(
        impl Field for $t {
            fn ros_type() -> String {
                $ros.into()
            }
            #[inline]
            fn put(&self, w: &mut Writer) {
                w.bytes(self.to_le_bytes());
            }
            #[inline]
            fn get(r: &mut Reader) -> Result<Self> {
                Ok(<$t>::from_le_bytes(r.bytes()?))
            }
            #[cfg(test)]
            fn value(&self) -> crate::cdr_tests::V {
                let $v = *self;
                $value
            }
        }
    )*};
}

primitive! {
    u16 => "uint16", v => crate::cdr_tests::V::U(v.into());
    u32 => "uint32", v => crate::cdr_tests::V::U(v.into());
    u64 => "uint64", v => crate::cdr_tests::V::U(v);
    f32 => "float32", v => crate::cdr_tests::V::F(v.to_bits());
}

/// A call's kind travels as its bits.
impl Field for imarl_schemas::CallKind {
    fn ros_type() -> String {
        u32::ros_type()
    }
    fn put(&self, w: &mut Writer) {
        self.bits().put(w)
    }
    fn get(r: &mut Reader) -> Result<Self> {
        u32::get(r).map(Self::from_bits)
    }
    #[cfg(test)]
    fn value(&self) -> crate::cdr_tests::V {
        self.bits().value()
    }
}

impl<T: Field + Copy + Default, const N: usize> Field for [T; N] {
    fn ros_type() -> String {
        format!("{}[{N}]", T::ros_type())
    }
    fn nested(out: &mut Vec<(&'static str, String)>) {
        T::nested(out)
    }
    fn put(&self, w: &mut Writer) {
        for v in self {
            v.put(w);
        }
    }
    fn get(r: &mut Reader) -> Result<Self> {
        let mut a = [T::default(); N];
        for v in &mut a {
            *v = T::get(r)?;
        }
        Ok(a)
    }
    #[cfg(test)]
    fn value(&self) -> crate::cdr_tests::V {
        crate::cdr_tests::V::Seq(self.iter().map(Field::value).collect())
    }
}

/// The ros2msg type of the field `f` picks out of an `M`.
pub fn type_of<M, F: Field>(_f: fn(&M) -> &F) -> String {
    F::ros_type()
}

/// [`Field::nested`] of the field `f` picks out of an `M`.
pub fn nested_of<M, F: Field>(_f: fn(&M) -> &F, out: &mut Vec<(&'static str, String)>) {
    F::nested(out)
}

/// The ros2msg type of a sequence of the elements of the array `f` picks out.
pub fn seq_type_of<M, F: Field, const N: usize>(_f: fn(&M) -> &[F; N]) -> String {
    format!("{}[]", F::ros_type())
}

/// Writes the valid entries `[..count]` of an array as a sequence.
#[inline]
pub fn put_seq<F: Field>(entries: &[F], count: u32, w: &mut Writer) {
    let n = (count as usize).min(entries.len());
    (n as u32).put(w);
    for e in &entries[..n] {
        e.put(w);
    }
}

/// Reads a sequence into an array's first entries; returns their count
/// (refused when longer than the array).
pub fn get_seq<F: Field>(entries: &mut [F], r: &mut Reader) -> Result<u32> {
    let n = u32::get(r)?;
    if n as usize > entries.len() {
        bail!("a sequence of {n} entries, at most {}", entries.len());
    }
    for e in &mut entries[..n as usize] {
        *e = F::get(r)?;
    }
    Ok(n)
}

/// The ros2msg text of a type: its definition, then each nested type's
/// section (a line of 80 `=`, `MSG: imarl/Type`, its definition). The
/// section names the type as its fields do: Foxglove's parser
/// (`@foxglove/rosmsg`) matches the two exactly, so `MSG: imarl/msg/Type`,
/// which rosbag2's documentation shows, would leave `imarl/Type` unresolved.
pub fn schema_text(definition: &str, nested: &[(&'static str, String)]) -> String {
    let mut text = definition.to_string();
    for (name, def) in nested {
        text.push_str(&format!("{SEPARATOR}\nMSG: {PACKAGE}/{name}\n{def}"));
    }
    text
}

/// Adds a nested type (and the types it nests first) unless already there.
pub fn add_nested(
    name: &'static str,
    definition: impl FnOnce() -> String,
    inner: impl FnOnce(&mut Vec<(&'static str, String)>),
    out: &mut Vec<(&'static str, String)>,
) {
    if out.iter().all(|(n, _)| *n != name) {
        out.push((name, definition()));
        inner(out);
    }
}

/// A wire message that is recorded and replayed.
pub trait Wire: Copy + Debug + Default + ZeroCopySend + 'static {
    /// Its MCAP schema name, a ROS package resource name (`imarl/msg/Frame`):
    /// MCAP's ros2msg encoding asks for one, and Foxglove names the type by it.
    const SCHEMA: &'static str;
    /// [`Wire::SCHEMA`].
    fn schema() -> &'static str {
        Self::SCHEMA
    }
    /// The iceoryx2 type name (`#[type_name]` in schemas, with its version),
    /// the first line of its ros2msg text as a comment.
    fn type_name() -> &'static str {
        // SAFETY: only reads the name the derive gave the type; the layout
        // guarantee the call's contract is about is the derive's.
        unsafe { <Self as ZeroCopySend>::type_name() }
    }
    /// Its ros2msg schema text (nested types included).
    fn ros2msg() -> String;
    /// Writes its fields.
    fn encode(&self, w: &mut Writer);
    /// Reads its fields.
    fn decode(r: &mut Reader) -> Result<Self>;
    /// `(epoch, tick)` of messages published once per tick (or every k ticks),
    /// used to count samples lost to a full buffer.
    fn clock(&self) -> Option<(u32, u64)> {
        None
    }
    /// Whether this message says the run is over (the simulator's last status).
    fn finished(&self) -> bool {
        false
    }
    /// Its value as a generic tree.
    #[cfg(test)]
    fn value(&self) -> crate::cdr_tests::V;
}

/// The MCAP schema name of a channel's kind: its type's [`Wire::SCHEMA`].
pub fn schema_name(kind: imarl_ipc::channels::Kind) -> &'static str {
    imarl_ipc::with_wire_type!(kind, T => <T as Wire>::SCHEMA)
}

/// The ros2msg text of a channel's kind.
pub fn schema_of(kind: imarl_ipc::channels::Kind) -> String {
    imarl_ipc::with_wire_type!(kind, T => <T as Wire>::ros2msg())
}

/// The kind of an MCAP schema name.
pub fn kind_of_schema(name: &str) -> Option<imarl_ipc::channels::Kind> {
    imarl_ipc::channels::Kind::ALL
        .into_iter()
        .find(|&k| schema_name(k) == name)
}

/// The kind of a recorded channel, refused unless it is CDR with this
/// build's ros2msg text of its type (a recording made before imarl wrote
/// CDR, or with another layout of a type, would be misread).
pub fn kind_of_channel(channel: &mcap::Channel) -> Result<imarl_ipc::channels::Kind> {
    let topic = &channel.topic;
    let schema = channel
        .schema
        .as_ref()
        .ok_or_else(|| anyhow!("channel {topic} has no schema"))?;
    if channel.message_encoding != MESSAGE_ENCODING || schema.encoding != SCHEMA_ENCODING {
        bail!(
            "channel {topic} is encoded as {:?} with {:?} schemas; this imarl reads \
             {MESSAGE_ENCODING} with {SCHEMA_ENCODING} schemas only (recordings made \
             before it wrote CDR cannot be read: record the run again)",
            channel.message_encoding,
            schema.encoding
        );
    }
    let kind = kind_of_schema(&schema.name)
        .ok_or_else(|| anyhow!("channel {topic}: unknown schema {:?}", schema.name))?;
    if schema.data.as_ref() != schema_of(kind).as_bytes() {
        bail!(
            "channel {topic}: the recording's {} has another layout than this imarl's \
             (recorded by another version)",
            schema.name
        );
    }
    Ok(kind)
}

/// Encodes a message into `out` (cleared first; reusing one buffer spares
/// the recorder an allocation per sample).
#[inline]
pub fn encode_into<T: Wire>(m: &T, out: &mut Vec<u8>) {
    out.clear();
    out.extend_from_slice(&HEADER);
    m.encode(&mut Writer { buf: out });
}

/// Decodes a message: an error names the type and field, never a panic.
pub fn decode<T: Wire>(data: &[u8]) -> Result<T> {
    let what = || format!("malformed {} message", T::SCHEMA);
    let Some(body) = data.strip_prefix(&HEADER) else {
        let head = &data[..data.len().min(4)];
        return Err(anyhow!(
            "not a little-endian plain CDR message (header {head:02x?}, expected {HEADER:02x?})"
        ))
        .with_context(what);
    };
    let mut r = Reader { bytes: body, at: 0 };
    let m = T::decode(&mut r).with_context(what)?;
    if r.at != body.len() {
        return Err(anyhow!("{} bytes after its end", body.len() - r.at)).with_context(what);
    }
    Ok(m)
}

/// Declares how a `#[repr(C)]` type is recorded: its fields in order, a
/// sequence as `entries[..count]` (its count field not recorded apart).
/// `nested` types are fields of messages; `message` types get [`Wire`],
/// with the items given after the fields (`clock`, `finished`).
#[macro_export]
macro_rules! recorded {
    (@put $m:ident, $w:ident, $f:ident) => { $crate::cdr::Field::put(&$m.$f, $w) };
    (@put $m:ident, $w:ident, $f:ident $count:ident) => {
        $crate::cdr::put_seq(&$m.$f, $m.$count, $w)
    };
    (@get $m:ident, $r:ident, $f:ident) => {
        $m.$f = $crate::cdr::Field::get($r)?
    };
    (@get $m:ident, $r:ident, $f:ident $count:ident) => {
        $m.$count = $crate::cdr::get_seq(&mut $m.$f, $r)?
    };
    (@type $t:ty, $f:ident) => { $crate::cdr::type_of::<$t, _>(|m| &m.$f) };
    (@type $t:ty, $f:ident $count:ident) => { $crate::cdr::seq_type_of::<$t, _, _>(|m| &m.$f) };
    (@value $m:ident, $f:ident) => { $crate::cdr::Field::value(&$m.$f) };
    (@value $m:ident, $f:ident $count:ident) => {
        $crate::cdr_tests::V::Seq(
            $m.$f[..($m.$count as usize).min($m.$f.len())]
                .iter()
                .map($crate::cdr::Field::value)
                .collect(),
        )
    };
    (@definition $t:ty { $($f:ident $([..$count:ident])?),* }) => {{
        // SAFETY: reads the name the derive gave the type.
        let name = unsafe { <$t as iceoryx2::prelude::ZeroCopySend>::type_name() };
        let mut text = format!("# {name}\n");
        $(
            text.push_str(&$crate::recorded!(@type $t, $f $($count)?));
            text.push(' ');
            text.push_str(stringify!($f));
            text.push('\n');
        )*
        text
    }};
    (@nested $t:ty, $out:ident { $($f:ident $([..$count:ident])?),* }) => {
        $( $crate::cdr::nested_of::<$t, _>(|m| &m.$f, $out); )*
    };
    (@put_all $m:ident, $w:ident { $($f:ident $([..$count:ident])?),* }) => {
        $( $crate::recorded!(@put $m, $w, $f $($count)?); )*
    };
    (@get_all $t:ty, $r:ident { $($f:ident $([..$count:ident])?),* }) => {{
        use anyhow::Context as _;
        let mut m = <$t>::default();
        $(
            (|| -> anyhow::Result<()> {
                $crate::recorded!(@get m, $r, $f $($count)?);
                Ok(())
            })()
            .context(concat!("field ", stringify!($f)))?;
        )*
        Ok(m)
    }};
    (@value_all $m:ident { $($f:ident $([..$count:ident])?),* }) => {
        $crate::cdr_tests::V::Struct(vec![
            $( (stringify!($f).to_string(), $crate::recorded!(@value $m, $f $($count)?)) ),*
        ])
    };
    (nested $t:ty = $name:literal { $($f:ident $([..$count:ident])?),* $(,)? }) => {
        impl $crate::cdr::Field for $t {
            fn ros_type() -> String {
                format!("{}/{}", $crate::cdr::PACKAGE, $name)
            }
            fn nested(out: &mut Vec<(&'static str, String)>) {
                $crate::cdr::add_nested(
                    $name,
                    || $crate::recorded!(@definition $t { $($f $([..$count])?),* }),
                    |out| { $crate::recorded!(@nested $t, out { $($f $([..$count])?),* }); },
                    out,
                );
            }
            #[inline]
            fn put(&self, w: &mut $crate::cdr::Writer) {
                $crate::recorded!(@put_all self, w { $($f $([..$count])?),* });
            }
            fn get(r: &mut $crate::cdr::Reader) -> anyhow::Result<Self> {
                use anyhow::Context as _;
                (|| -> anyhow::Result<Self> {
                    $crate::recorded!(@get_all $t, r { $($f $([..$count])?),* })
                })()
                .context(concat!("in ", $name))
            }
            #[cfg(test)]
            fn value(&self) -> $crate::cdr_tests::V {
                $crate::recorded!(@value_all self { $($f $([..$count])?),* })
            }
        }
    };
    (message $t:ty = $name:literal { $($f:ident $([..$count:ident])?),* $(,)? } $($extra:tt)*) => {
        impl $crate::cdr::Wire for $t {
            const SCHEMA: &'static str = concat!("imarl/msg/", $name);
            fn ros2msg() -> String {
                let mut nested = Vec::new();
                {
                    let out = &mut nested;
                    $crate::recorded!(@nested $t, out { $($f $([..$count])?),* });
                }
                $crate::cdr::schema_text(
                    &$crate::recorded!(@definition $t { $($f $([..$count])?),* }),
                    &nested,
                )
            }
            #[inline]
            fn encode(&self, w: &mut $crate::cdr::Writer) {
                $crate::recorded!(@put_all self, w { $($f $([..$count])?),* });
            }
            fn decode(r: &mut $crate::cdr::Reader) -> anyhow::Result<Self> {
                $crate::recorded!(@get_all $t, r { $($f $([..$count])?),* })
            }
            #[cfg(test)]
            fn value(&self) -> $crate::cdr_tests::V {
                $crate::recorded!(@value_all self { $($f $([..$count])?),* })
            }
            $($extra)*
        }
    };
}
