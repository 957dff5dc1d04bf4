//! One stream, one sender: which messages of a stream are taken, by their header.

use crate::wire::Header;
use std::time::{Duration, Instant};

/// What a [`SenderGate`] did with a message.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Admission {
    /// From the followed sender and newer than everything before it.
    Accepted,
    /// A replay, or older than one already accepted from the same sender.
    OutOfOrder,
    /// From another sender while the followed one is still heard (e.g. a second
    /// planner on the same arm).
    #[allow(missing_docs)] // following: the followed sender's stream
    Foreign { following: u32 },
}

/// One stream, one sender: follows the first sender stream it hears and refuses every
/// other one until the followed sender has been silent for `release_after`; within the
/// followed stream, rejects replays and reordering. A restarted sender (a new stream)
/// is taken up once the old one has fallen silent. No allocation.
#[derive(Clone, Copy, Debug)]
pub struct SenderGate {
    release_after: Duration,
    /// The followed stream, its last accepted sequence number and when it was heard.
    followed: Option<(u32, u64, Instant)>,
    /// Set by [`SenderGate::release`]: another stream may be taken up at once.
    released: bool,
}

impl SenderGate {
    /// A gate that hands the stream to another sender after `release_after` of silence.
    pub fn new(release_after: Duration) -> Self {
        SenderGate {
            release_after,
            followed: None,
            released: false,
        }
    }

    /// Lets the next sender in at once, without waiting out `release_after` (its node
    /// is known to be gone). The followed stream's replays stay refused.
    pub fn release(&mut self) {
        self.released = true;
    }

    /// Decides on `header`, received at `now`, and records it if accepted.
    pub fn admit(&mut self, header: &Header, now: Instant) -> Admission {
        match self.followed {
            Some((stream, seq, _)) if stream == header.stream_id && header.seq <= seq => {
                Admission::OutOfOrder
            }
            Some((stream, _, heard))
                if stream != header.stream_id
                    && !self.released
                    && now.saturating_duration_since(heard) <= self.release_after =>
            {
                Admission::Foreign { following: stream }
            }
            _ => {
                self.followed = Some((header.stream_id, header.seq, now));
                self.released = false;
                Admission::Accepted
            }
        }
    }

    /// The stream followed now, if one was heard within `release_after` of `now`.
    pub fn following(&self, now: Instant) -> Option<u32> {
        self.followed
            .filter(|_| !self.released)
            .filter(|(_, _, heard)| now.saturating_duration_since(*heard) <= self.release_after)
            .map(|(stream, _, _)| stream)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sender_gate_follows_one_sender_and_takes_up_another_after_silence() {
        let mut gate = SenderGate::new(Duration::from_millis(500));
        let h = |stream, seq| Header {
            stream_id: stream,
            seq,
            stamp_ns: 0,
        };
        let t0 = Instant::now();
        let at = |ms| t0 + Duration::from_millis(ms);
        assert_eq!(gate.admit(&h(1, 5), at(0)), Admission::Accepted);
        assert_eq!(gate.admit(&h(1, 5), at(1)), Admission::OutOfOrder);
        assert_eq!(gate.admit(&h(1, 3), at(2)), Admission::OutOfOrder);
        assert_eq!(gate.admit(&h(1, 6), at(10)), Admission::Accepted);
        // A second sender is refused while the first is heard, however often it sends.
        for t in 11..500 {
            assert_eq!(
                gate.admit(&h(2, t), at(t)),
                Admission::Foreign { following: 1 }
            );
        }
        assert_eq!(gate.following(at(500)), Some(1));
        // Once the first has been silent for longer than the release time, the other
        // (or the first, restarted) is taken up.
        assert_eq!(gate.following(at(511)), None);
        assert_eq!(gate.admit(&h(2, 0), at(511)), Admission::Accepted);
        assert_eq!(
            gate.admit(&h(1, 7), at(512)),
            Admission::Foreign { following: 2 }
        );
    }

    #[test]
    fn a_released_gate_takes_up_another_sender_at_once_but_still_refuses_replays() {
        let mut gate = SenderGate::new(Duration::from_secs(1));
        let h = |stream, seq| Header {
            stream_id: stream,
            seq,
            stamp_ns: 0,
        };
        let t0 = Instant::now();
        let at = |ms| t0 + Duration::from_millis(ms);
        assert_eq!(gate.admit(&h(1, 5), at(0)), Admission::Accepted);
        gate.release();
        assert_eq!(gate.following(at(1)), None);
        // The released stream's old messages stay old.
        assert_eq!(gate.admit(&h(1, 5), at(2)), Admission::OutOfOrder);
        assert_eq!(gate.admit(&h(2, 1), at(3)), Admission::Accepted);
        assert_eq!(gate.following(at(4)), Some(2));
        // Following the new sender, the gate is locked again.
        assert_eq!(
            gate.admit(&h(1, 6), at(5)),
            Admission::Foreign { following: 2 }
        );
    }
}
