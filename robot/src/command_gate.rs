//! Between the network and the control loop: decodes executor commands, drops bad,
//! stale (sender stamp older than the timeout, or from the future by more than that)
//! and replayed / out-of-order ones, and hands the control loop the latest command
//! only while it is fresh — the watchdog. A gap in the stream longer than the timeout
//! means rest.

use convey_common::Vector;
use convey_common::wire::{self, ExecutorCommand, SequenceGate};
use serde::Serialize;
use std::sync::Mutex;
use std::time::{Duration, Instant};

#[derive(Clone, Copy, Debug, Default, PartialEq, Serialize)]
pub struct GateCounters {
    pub accepted: u64,
    pub bad_payloads: u64,
    pub dropped_stale: u64,
    pub dropped_out_of_order: u64,
}

#[derive(Debug)]
pub enum Rejection {
    Malformed(wire::DecodeError),
    Stale { age_s: f64 },
    OutOfOrder,
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::Malformed(e) => write!(f, "malformed executor command: {e}"),
            Rejection::Stale { age_s } => {
                write!(f, "stale executor command ({:.0} ms old)", age_s * 1e3)
            }
            Rejection::OutOfOrder => write!(f, "replayed or out-of-order executor command"),
        }
    }
}

#[derive(Clone, Copy, Debug)]
struct Latest {
    velocity: Vector,
    engaged: bool,
    seq: u64,
    received: Instant,
}

#[derive(Default)]
struct Inner {
    sequence: SequenceGate,
    latest: Option<Latest>,
    counters: GateCounters,
}

pub struct CommandGate {
    timeout: Duration,
    inner: Mutex<Inner>,
}

/// What the control loop should do now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Follow this velocity (command `seq`).
    Follow { velocity: Vector, seq: u64 },
    /// Come to rest: no fresh command (watchdog) or the operator is not engaged.
    Rest { watchdog: bool, last_seq: u64 },
}

impl CommandGate {
    pub fn new(timeout: Duration) -> Self {
        CommandGate {
            timeout,
            inner: Mutex::new(Inner::default()),
        }
    }

    /// Offers a payload from the network.
    pub fn offer(&self, payload: &[u8], now_ns: u64, now: Instant) -> Result<(), Rejection> {
        let Ok(mut inner) = self.inner.lock() else {
            return Err(Rejection::OutOfOrder);
        };
        let command = match ExecutorCommand::decode(payload) {
            Ok(c) => c,
            Err(e) => {
                inner.counters.bad_payloads += 1;
                return Err(Rejection::Malformed(e));
            }
        };
        let age = wire::age_s(command.header.stamp_ns, now_ns);
        if age.abs() > self.timeout.as_secs_f64() {
            inner.counters.dropped_stale += 1;
            return Err(Rejection::Stale { age_s: age });
        }
        if !inner.sequence.accept(&command.header) {
            inner.counters.dropped_out_of_order += 1;
            return Err(Rejection::OutOfOrder);
        }
        let v = command.velocity;
        inner.latest = Some(Latest {
            velocity: Vector::new3(v[0], v[1], v[2]),
            engaged: command.engaged,
            seq: command.header.seq,
            received: now,
        });
        inner.counters.accepted += 1;
        Ok(())
    }

    pub fn target(&self, now: Instant) -> Target {
        let Ok(inner) = self.inner.lock() else {
            return Target::Rest {
                watchdog: true,
                last_seq: 0,
            };
        };
        match inner.latest {
            None => Target::Rest {
                watchdog: true,
                last_seq: 0,
            },
            Some(l) if now.saturating_duration_since(l.received) > self.timeout => Target::Rest {
                watchdog: true,
                last_seq: l.seq,
            },
            Some(l) if !l.engaged => Target::Rest {
                watchdog: false,
                last_seq: l.seq,
            },
            Some(l) => Target::Follow {
                velocity: l.velocity,
                seq: l.seq,
            },
        }
    }

    pub fn counters(&self) -> GateCounters {
        self.inner.lock().map(|i| i.counters).unwrap_or_default()
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use convey_common::wire::Header;

    fn command(seq: u64, stamp_ns: u64) -> Vec<u8> {
        ExecutorCommand {
            header: Header {
                session: 1,
                seq,
                stamp_ns,
            },
            velocity: [0.1, 0.0, 0.0],
            operator_seq: seq,
            operator_stamp_ns: stamp_ns,
            engaged: true,
        }
        .encode()
        .to_vec()
    }

    #[test]
    fn watchdog_stale_and_replay() {
        let gate = CommandGate::new(Duration::from_millis(100));
        let t0 = Instant::now();
        let now_ns = 10_000_000_000;
        assert!(matches!(
            gate.target(t0),
            Target::Rest { watchdog: true, .. }
        ));
        gate.offer(&command(1, now_ns), now_ns, t0).unwrap();
        assert!(matches!(gate.target(t0), Target::Follow { seq: 1, .. }));
        // Replay and reordering are dropped.
        assert!(gate.offer(&command(1, now_ns), now_ns, t0).is_err());
        // A command stamped 200 ms ago is stale.
        assert!(
            gate.offer(&command(2, now_ns - 200_000_000), now_ns, t0)
                .is_err()
        );
        // No fresh command for longer than the timeout: rest.
        assert!(matches!(
            gate.target(t0 + Duration::from_millis(101)),
            Target::Rest {
                watchdog: true,
                last_seq: 1
            }
        ));
        assert!(gate.offer(b"garbage", now_ns, t0).is_err());
        let c = gate.counters();
        assert_eq!(
            (
                c.accepted,
                c.bad_payloads,
                c.dropped_stale,
                c.dropped_out_of_order
            ),
            (1, 1, 1, 1)
        );
    }
}
