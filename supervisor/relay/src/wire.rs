//! One relayed batch as bytes: the stream's sequence number, then every
//! record one drain of the relay collected, in order: samples first, the
//! events they imply after them. A record is the index of its service in
//! the stream's [`Routes`](crate::route::Routes) (samples, then events; both
//! sides derive the same list from the run's channel table) and the message
//! as iceoryx2 holds it, less its trailing zero bytes ([`trimmed`]: a frame
//! sized for 128 robots carries 3; both hosts run the same schema version,
//! checked at the greeting, so the layout is the same; readers validate the
//! content as they do a local sample). One zenoh message per drain instead
//! of one per sample: a decision tick's call, camera, frame and wake cross
//! as one put, one wake of the receiving thread.

/// Bytes of the sequence number in front of every batch.
pub const SEQ_BYTES: usize = 8;

/// Bytes in front of every record: its route index (u16) and length (u32).
pub const RECORD_HEAD: usize = 6;

/// A batch is sent once it holds this many bytes and the drain goes on in
/// the next: zenoh's low-latency transport carries one put per frame of at
/// most 64 KiB and does not fragment. Every message is far smaller (a
/// sightings batch, the largest, is about 6 KiB).
pub const MAX_BATCH_BYTES: usize = 32 * 1024;

/// A batch being filled.
#[derive(Debug, Clone)]
pub struct Batch {
    seq: u64,
    bytes: Vec<u8>,
    records: usize,
}

impl Batch {
    /// An empty batch of sequence number `seq`.
    pub fn new(seq: u64) -> Batch {
        let mut bytes = Vec::with_capacity(1024);
        bytes.extend_from_slice(&seq.to_le_bytes());
        Batch {
            seq,
            bytes,
            records: 0,
        }
    }

    /// Appends the message `body` of route `index`.
    pub fn push(&mut self, index: u16, body: &[u8]) {
        self.bytes.extend_from_slice(&index.to_le_bytes());
        self.bytes
            .extend_from_slice(&(body.len() as u32).to_le_bytes());
        self.bytes.extend_from_slice(body);
        self.records += 1;
    }

    /// Its sequence number.
    pub fn seq(&self) -> u64 {
        self.seq
    }

    /// Bytes so far, the sequence number included.
    pub fn byte_len(&self) -> usize {
        self.bytes.len()
    }

    /// Whether it is full ([`MAX_BATCH_BYTES`]): send it, go on in a new one.
    pub fn full(&self) -> bool {
        self.bytes.len() >= MAX_BATCH_BYTES
    }

    /// Records pushed so far.
    pub fn records(&self) -> usize {
        self.records
    }

    /// The batch's bytes.
    pub fn into_bytes(self) -> Vec<u8> {
        self.bytes
    }
}

/// One record of a batch: its route index and message.
pub type Record<'a> = (u16, &'a [u8]);

/// The sequence number and records of a batch; `None` when it is cut
/// short or overlong.
pub fn unbatch(bytes: &[u8]) -> Option<(u64, Vec<Record<'_>>)> {
    let (seq, mut rest) = bytes.split_at_checked(SEQ_BYTES)?;
    let seq = u64::from_le_bytes(seq.try_into().ok()?);
    let mut records = Vec::new();
    while !rest.is_empty() {
        let (head, tail) = rest.split_at_checked(RECORD_HEAD)?;
        let index = u16::from_le_bytes([head[0], head[1]]);
        let len = u32::from_le_bytes([head[2], head[3], head[4], head[5]]) as usize;
        let (body, tail) = tail.split_at_checked(len)?;
        records.push((index, body));
        rest = tail;
    }
    Some((seq, records))
}

/// The bytes of a message.
pub fn bytes_of<T: Copy>(value: &T) -> &[u8] {
    // SAFETY: every relayed message is a #[repr(C)] schema type of integers
    // and floats with explicit `reserved` fields where alignment would pad
    // (`imarl_schemas`), so all its bytes are initialised.
    unsafe { std::slice::from_raw_parts(value as *const T as *const u8, std::mem::size_of::<T>()) }
}

/// A message's bytes without their trailing zeros: the unused entries of
/// its fixed arrays (a schema type's default is all zero bytes).
pub fn trimmed(bytes: &[u8]) -> &[u8] {
    let end = bytes.iter().rposition(|&b| b != 0).map_or(0, |i| i + 1);
    &bytes[..end]
}

/// A message from its [`trimmed`] bytes (the rest zero); `None` when they
/// are longer than the type.
pub fn value_of<T: Copy>(bytes: &[u8]) -> Option<T> {
    if bytes.len() > std::mem::size_of::<T>() {
        return None;
    }
    let mut value = std::mem::MaybeUninit::<T>::zeroed();
    // SAFETY: at most the type's length is written over its zeros, and every
    // bit pattern is a valid value of a schema type (integers and floats:
    // the codec's fuzz tests rely on the same); the reader validates the
    // content.
    unsafe {
        std::ptr::copy_nonoverlapping(bytes.as_ptr(), value.as_mut_ptr() as *mut u8, bytes.len());
        Some(value.assume_init())
    }
}

/// Counts what is missing from a stream by its sequence numbers.
#[derive(Debug, Default, Clone, Copy, PartialEq, Eq)]
pub struct GapCounter {
    next: u64,
    /// Messages skipped so far.
    pub gaps: u64,
}

impl GapCounter {
    /// Takes the sequence number of the next message received.
    pub fn see(&mut self, seq: u64) {
        if seq > self.next {
            self.gaps += seq - self.next;
        }
        self.next = self.next.max(seq + 1);
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use imarl_schemas::AgentCall;

    #[test]
    fn a_full_batch_of_the_largest_message_fits_a_low_latency_put() {
        // A batch is sent once it is full, so at most one record past the
        // mark: that must still fit zenoh's 64 KiB frame with its headers.
        let largest = imarl_ipc::channels::Kind::ALL
            .iter()
            .map(|&kind| imarl_ipc::with_wire_type!(kind, T => std::mem::size_of::<T>()))
            .max()
            .unwrap();
        let worst = MAX_BATCH_BYTES - 1 + RECORD_HEAD + largest;
        assert!(worst < 60_000, "{worst} bytes");
        let mut batch = Batch::new(0);
        while !batch.full() {
            batch.push(0, &[7; 1000]);
        }
        assert!(batch.byte_len() >= MAX_BATCH_BYTES && batch.byte_len() <= worst);
    }

    #[test]
    fn a_batch_comes_back_as_it_went_and_a_cut_one_is_refused() {
        let call = AgentCall {
            tick: 77,
            reward: 1.5,
            ..AgentCall::default()
        };
        let mut batch = Batch::new(9);
        batch.push(3, trimmed(bytes_of(&call)));
        batch.push(5, &[]);
        assert_eq!(batch.records(), 2);
        let bytes = batch.into_bytes();
        let (seq, records) = unbatch(&bytes).unwrap();
        assert_eq!(seq, 9);
        assert_eq!(records.len(), 2);
        assert_eq!(records[0].0, 3);
        let back: AgentCall = value_of(records[0].1).unwrap();
        assert_eq!(bytes_of(&back), bytes_of(&call));
        assert_eq!(records[1], (5, &[][..]));
        let mut long = bytes_of(&call).to_vec();
        long.push(1);
        assert!(value_of::<AgentCall>(&long).is_none());
        assert!(unbatch(&[1, 2, 3]).is_none());
        assert!(unbatch(&bytes[..bytes.len() - RECORD_HEAD - 1]).is_none());
        assert_eq!(unbatch(&Batch::new(4).into_bytes()), Some((4, vec![])));
    }

    #[test]
    fn a_frame_crosses_as_its_robots_and_comes_back_whole() {
        let mut frame = imarl_schemas::Frame {
            epoch: 1,
            tick: 5,
            count: 3,
            ..imarl_schemas::Frame::default()
        };
        for (i, r) in frame.robots[..3].iter_mut().enumerate() {
            r.robot = i as u16;
            r.present = 1;
            r.x = 10.0 + i as f32;
        }
        let body = trimmed(bytes_of(&frame));
        assert!(body.len() < 64, "{} bytes", body.len());
        let back: imarl_schemas::Frame = value_of(body).unwrap();
        assert_eq!(bytes_of(&back), bytes_of(&frame));
        assert_eq!(trimmed(&[0, 0]), &[] as &[u8]);
        let zero: AgentCall = value_of(&[]).unwrap();
        assert_eq!(zero, AgentCall::default());
    }

    #[test]
    fn gaps_are_what_the_sequence_skipped() {
        let mut g = GapCounter::default();
        for s in [0, 1, 2, 5, 6, 9] {
            g.see(s);
        }
        assert_eq!(g.gaps, 4);
        // A duplicate or a late one is no gap.
        g.see(3);
        assert_eq!(g.gaps, 4);
    }
}
