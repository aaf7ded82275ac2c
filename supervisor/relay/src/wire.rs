//! One relayed message as bytes: the stream's sequence number, then the
//! message exactly as iceoryx2 holds it (both hosts run the same schema
//! version, checked at the greeting, so the layout is the same; readers
//! validate the content as they do a local sample).

/// Bytes of the sequence number in front of every message.
pub const SEQ_BYTES: usize = 8;

/// `seq` then `body`.
pub fn frame(seq: u64, body: &[u8]) -> Vec<u8> {
    let mut v = Vec::with_capacity(SEQ_BYTES + body.len());
    v.extend_from_slice(&seq.to_le_bytes());
    v.extend_from_slice(body);
    v
}

/// The sequence number and body of a framed message.
pub fn unframe(bytes: &[u8]) -> Option<(u64, &[u8])> {
    let (seq, body) = bytes.split_at_checked(SEQ_BYTES)?;
    Some((u64::from_le_bytes(seq.try_into().ok()?), body))
}

/// The bytes of a message.
pub fn bytes_of<T: Copy>(value: &T) -> &[u8] {
    // SAFETY: every relayed message is a #[repr(C)] schema type of integers
    // and floats with explicit `reserved` fields where alignment would pad
    // (`imarl_schemas`), so all its bytes are initialised.
    unsafe { std::slice::from_raw_parts(value as *const T as *const u8, std::mem::size_of::<T>()) }
}

/// A message from its bytes; `None` when the length is not the type's.
pub fn value_of<T: Copy>(bytes: &[u8]) -> Option<T> {
    if bytes.len() != std::mem::size_of::<T>() {
        return None;
    }
    let mut value = std::mem::MaybeUninit::<T>::uninit();
    // SAFETY: the length is the type's and every bit pattern is a valid
    // value of a schema type (integers and floats: the codec's fuzz tests
    // rely on the same); the reader validates the content.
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
    fn a_message_comes_back_as_it_went_and_a_short_one_is_refused() {
        let call = AgentCall {
            tick: 77,
            reward: 1.5,
            ..AgentCall::default()
        };
        let framed = frame(9, bytes_of(&call));
        let (seq, body) = unframe(&framed).unwrap();
        assert_eq!(seq, 9);
        let back: AgentCall = value_of(body).unwrap();
        assert_eq!(bytes_of(&back), bytes_of(&call));
        assert!(value_of::<AgentCall>(&body[1..]).is_none());
        assert!(unframe(&[1, 2, 3]).is_none());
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
