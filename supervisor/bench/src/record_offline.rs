//! `record_overhead.encode_us_per_msg` and `.mcap_write_us_per_msg`: the
//! recorder's two per-message steps offline, on the messages of a recording
//! the record group just made (best of 5 passes, so the figure is the work,
//! not the host's noise): encoding each message as CDR into one reused
//! buffer, and the `mcap` crate writing the bytes into an in-memory file.

use crate::results::Results;
use anyhow::{Context, Result};
use imarl_watch::cdr::{self, Wire};
use std::collections::BTreeMap;
use std::io::Cursor;
use std::path::Path;
use std::time::Instant;

trait Encode {
    fn encode(&self, out: &mut Vec<u8>);
}

impl<T: Wire> Encode for T {
    fn encode(&self, out: &mut Vec<u8>) {
        cdr::encode_into(self, out)
    }
}

/// Measures both steps on the messages of `mcap`.
pub fn measure(mcap: &Path, results: &mut Results) -> Result<()> {
    let bytes = std::fs::read(mcap).with_context(|| format!("cannot read {}", mcap.display()))?;
    let mut kinds = BTreeMap::new();
    let mut messages: Vec<(u16, Box<dyn Encode>)> = Vec::new();
    for m in mcap::MessageStream::new(&bytes)? {
        let m = m?;
        if let std::collections::btree_map::Entry::Vacant(slot) = kinds.entry(m.channel.id) {
            slot.insert((cdr::kind_of_channel(&m.channel)?, m.channel.topic.clone()));
        }
        let kind = kinds[&m.channel.id].0;
        let decoded: Box<dyn Encode> =
            imarl_ipc::with_wire_type!(kind, T => Box::new(cdr::decode::<T>(&m.data)?));
        messages.push((m.channel.id, decoded));
    }
    let n = messages.len() as f64;
    let mut buffer = Vec::with_capacity(4096);
    let mut encode_s = f64::INFINITY;
    for _ in 0..5 {
        let t = Instant::now();
        for (_, m) in &messages {
            m.encode(&mut buffer);
            std::hint::black_box(&buffer);
        }
        encode_s = encode_s.min(t.elapsed().as_secs_f64());
    }
    let encoded: Vec<(u16, Vec<u8>)> = messages
        .iter()
        .map(|(c, m)| {
            m.encode(&mut buffer);
            (*c, buffer.clone())
        })
        .collect();
    let mut write_s = f64::INFINITY;
    for _ in 0..5 {
        let mut w = mcap::WriteOptions::new().create(Cursor::new(Vec::with_capacity(64 << 20)))?;
        let mut ids = BTreeMap::new();
        for (id, (kind, topic)) in &kinds {
            let schema = w.add_schema(
                cdr::schema_name(*kind),
                cdr::SCHEMA_ENCODING,
                cdr::schema_of(*kind).as_bytes(),
            )?;
            let channel = w.add_channel(schema, topic, cdr::MESSAGE_ENCODING, &BTreeMap::new())?;
            ids.insert(*id, channel);
        }
        let t = Instant::now();
        for (sequence, (c, data)) in encoded.iter().enumerate() {
            let header = mcap::records::MessageHeader {
                channel_id: ids[c],
                sequence: sequence as u32,
                log_time: sequence as u64,
                publish_time: sequence as u64,
            };
            w.write_to_known_channel(&header, data)?;
        }
        w.finish()?;
        write_s = write_s.min(t.elapsed().as_secs_f64());
    }
    results.figure(
        "record_overhead.encode_us_per_msg",
        encode_s * 1e6 / n,
        3,
        "report: CDR encoding of one recorded message, offline (best of 5)",
        None,
    );
    results.figure(
        "record_overhead.mcap_write_us_per_msg",
        write_s * 1e6 / n,
        3,
        "report: the mcap crate's write of one message, in memory (best of 5)",
        None,
    );
    Ok(())
}
