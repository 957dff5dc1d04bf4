//! Between the network and the control loop. The network side ([`CommandGate`],
//! called from zenoh's subscriber) decodes executor commands, drops bad, stale
//! (sender stamp older than the timeout, or from the future by more than that),
//! replayed / out-of-order ones and those of a second planner (the arm follows one
//! planner at a time: the first it hears, until that one has been silent for
//! [`PLANNER_RELEASE`]), counts what it did, and hands the latest good
//! command over a wait-free triple buffer. The real-time side ([`Watchdog`], owned by
//! the control thread) reads it without a lock and follows it only while it is fresh:
//! a gap in the stream longer than the timeout means rest.

use convey_math::Vector;
use convey_protocol::sender_gate::{Admission, SenderGate};
use convey_protocol::status::CommandCounters;
use convey_protocol::wire::{self, ExecutorCommand, GripperRequest};
use std::sync::Mutex;
use std::sync::atomic::{AtomicU64, Ordering};
use std::time::{Duration, Instant};

/// How long the followed planner must have been silent before another planner's
/// commands are taken up (a restarted planner has a new stream). Longer than the
/// watchdog's timeout, so the arm is at rest by the time the stream changes hands.
pub const PLANNER_RELEASE: Duration = Duration::from_secs(1);

/// Why an executor command was not taken up.
#[derive(Debug)]
pub enum Rejection {
    /// It does not decode.
    Malformed(wire::DecodeError),
    /// Another wire version (an older planner): it is not read at all.
    WrongVersion(u8),
    #[allow(missing_docs)] // age_s: the command's age (s)
    /// It is older than the watchdog timeout (or from the future).
    Stale { age_s: f64 },
    /// A replay, or older than one already taken.
    OutOfOrder,
    /// From a second planner while the followed one is still commanding.
    #[allow(missing_docs)] // sender, following: the two planners' streams
    Foreign { sender: u32, following: u32 },
}

impl std::fmt::Display for Rejection {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        match self {
            Rejection::Malformed(e) => write!(f, "malformed executor command: {e}"),
            Rejection::WrongVersion(v) => write!(
                f,
                "executor command of wire version {v} refused: this executor speaks version {} \
                 (run a planner of the same release)",
                wire::VERSION
            ),
            Rejection::Stale { age_s } => {
                write!(f, "stale executor command ({:.0} ms old)", age_s * 1e3)
            }
            Rejection::OutOfOrder => write!(f, "replayed or out-of-order executor command"),
            Rejection::Foreign { sender, following } => write!(
                f,
                "executor command from a second planner (stream {sender:08x}) refused: \
                 the arm follows planner {following:08x}"
            ),
        }
    }
}

/// The latest accepted command, as the control thread sees it.
#[derive(Clone, Copy, Debug)]
struct LatestCommand {
    linear: Vector,
    angular: [f64; 3],
    speed_scale: f64,
    engaged: bool,
    seq: u64,
    /// The sending planner's stream and its gripper request.
    gripper: (u32, GripperRequest),
    received: Instant,
}

#[derive(Default)]
struct Counters {
    accepted: AtomicU64,
    bad_payloads: AtomicU64,
    wrong_version: AtomicU64,
    dropped_stale: AtomicU64,
    dropped_out_of_order: AtomicU64,
    refused_foreign: AtomicU64,
}

/// The network side: what zenoh's callback offers payloads to.
pub struct CommandGate {
    timeout: Duration,
    /// The sender and sequence check and the writing end of the mailbox; only network threads
    /// take this lock, never the control thread.
    inbox: Mutex<Inbox>,
    counters: Counters,
}

struct Inbox {
    sender: SenderGate,
    mailbox: triple_buffer::Input<Option<LatestCommand>>,
}

/// The real-time side: the reading end of the mailbox and the watchdog's timeout.
pub struct Watchdog {
    timeout: Duration,
    mailbox: triple_buffer::Output<Option<LatestCommand>>,
}

/// What the control loop should do now.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Target {
    /// Follow this twist (base frame: m/s and rad/s) with the speed limits scaled by
    /// `speed_scale` (command `seq`); `gripper`: the sending planner's stream and its
    /// gripper request.
    #[allow(missing_docs)] // named above
    Follow {
        linear: Vector,
        angular: [f64; 3],
        speed_scale: f64,
        seq: u64,
        gripper: (u32, GripperRequest),
    },
    /// Come to rest: no fresh command (watchdog; no gripper request either) or the
    /// operator is not engaged (the fresh command's gripper request).
    #[allow(missing_docs)] // named above
    Rest {
        watchdog: bool,
        last_seq: u64,
        gripper: Option<(u32, GripperRequest)>,
    },
}

impl CommandGate {
    /// The two ends: the gate for the network, the watchdog for the control thread.
    pub fn new(timeout: Duration) -> (CommandGate, Watchdog) {
        let (input, output) = triple_buffer::triple_buffer(&None);
        (
            CommandGate {
                timeout,
                inbox: Mutex::new(Inbox {
                    sender: SenderGate::new(PLANNER_RELEASE.max(timeout)),
                    mailbox: input,
                }),
                counters: Counters::default(),
            },
            Watchdog {
                timeout,
                mailbox: output,
            },
        )
    }

    /// Offers a payload from the network.
    pub fn offer(&self, payload: &[u8], now_ns: u64, now: Instant) -> Result<(), Rejection> {
        let bump = |c: &AtomicU64| c.fetch_add(1, Ordering::Relaxed);
        let command = match ExecutorCommand::decode(payload) {
            Ok(c) => c,
            Err(wire::DecodeError::Version(v)) => {
                bump(&self.counters.wrong_version);
                return Err(Rejection::WrongVersion(v));
            }
            Err(e) => {
                bump(&self.counters.bad_payloads);
                return Err(Rejection::Malformed(e));
            }
        };
        let age = convey_protocol::clock::age_s(command.header.stamp_ns, now_ns);
        if age.abs() > self.timeout.as_secs_f64() {
            bump(&self.counters.dropped_stale);
            return Err(Rejection::Stale { age_s: age });
        }
        // A poisoned inbox (a panic while offering) still holds a consistent gate.
        let mut inbox = self.inbox.lock().unwrap_or_else(|p| p.into_inner());
        match inbox.sender.admit(&command.header, now) {
            Admission::Accepted => {}
            Admission::OutOfOrder => {
                bump(&self.counters.dropped_out_of_order);
                return Err(Rejection::OutOfOrder);
            }
            Admission::Foreign { following } => {
                bump(&self.counters.refused_foreign);
                return Err(Rejection::Foreign {
                    sender: command.header.stream_id,
                    following,
                });
            }
        }
        inbox.mailbox.write(Some(LatestCommand {
            linear: Vector::from(command.linear),
            angular: command.angular,
            speed_scale: command.speed_scale,
            engaged: command.engaged,
            seq: command.header.seq,
            gripper: (command.header.stream_id, command.gripper),
            received: now,
        }));
        bump(&self.counters.accepted);
        Ok(())
    }

    /// What the gate did so far.
    pub fn counters(&self) -> CommandCounters {
        let get = |c: &AtomicU64| c.load(Ordering::Relaxed);
        CommandCounters {
            accepted: get(&self.counters.accepted),
            bad_payloads: get(&self.counters.bad_payloads),
            wrong_version: get(&self.counters.wrong_version),
            dropped_stale: get(&self.counters.dropped_stale),
            dropped_out_of_order: get(&self.counters.dropped_out_of_order),
            refused_foreign: get(&self.counters.refused_foreign),
        }
    }

    /// Every planner of this robot is gone (their liveliness tokens): the next
    /// planner's commands are taken at once instead of after [`PLANNER_RELEASE`] of
    /// silence, so a standby takes over without waiting (`convey-planner --failover`).
    /// The gone planner's old commands stay refused as replays.
    pub fn release_planner(&self) {
        let mut inbox = self.inbox.lock().unwrap_or_else(|p| p.into_inner());
        inbox.sender.release();
    }

    /// The stream of the planner the arm follows now, if one is commanding.
    pub fn following(&self, now: Instant) -> Option<u32> {
        let inbox = self.inbox.lock().unwrap_or_else(|p| p.into_inner());
        inbox.sender.following(now)
    }
}

impl Watchdog {
    /// What to do at `now`: wait-free, no allocation.
    pub fn target(&mut self, now: Instant) -> Target {
        match *self.mailbox.read() {
            None => Target::Rest {
                watchdog: true,
                last_seq: 0,
                gripper: None,
            },
            Some(l) if now.saturating_duration_since(l.received) > self.timeout => Target::Rest {
                watchdog: true,
                last_seq: l.seq,
                gripper: None,
            },
            Some(l) if !l.engaged => Target::Rest {
                watchdog: false,
                last_seq: l.seq,
                gripper: Some(l.gripper),
            },
            Some(l) => Target::Follow {
                linear: l.linear,
                angular: l.angular,
                speed_scale: l.speed_scale,
                seq: l.seq,
                gripper: l.gripper,
            },
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use convey_protocol::wire::Header;

    fn command(seq: u64, stamp_ns: u64) -> Vec<u8> {
        command_from(1, seq, stamp_ns)
    }

    fn command_from(stream: u32, seq: u64, stamp_ns: u64) -> Vec<u8> {
        ExecutorCommand {
            header: Header {
                stream_id: stream,
                seq,
                stamp_ns,
            },
            linear: [0.1, 0.0, 0.0],
            angular: [0.0, 0.0, 0.2],
            speed_scale: 1.0,
            operator_seq: seq,
            operator_stamp_ns: stamp_ns,
            engaged: true,
            gripper: GripperRequest { id: 4, close: true },
        }
        .encode()
        .to_vec()
    }

    #[test]
    fn watchdog_stale_and_replay() {
        let (gate, mut watchdog) = CommandGate::new(Duration::from_millis(100));
        let t0 = Instant::now();
        let now_ns = 10_000_000_000;
        assert!(matches!(
            watchdog.target(t0),
            Target::Rest { watchdog: true, .. }
        ));
        gate.offer(&command(1, now_ns), now_ns, t0).unwrap();
        assert!(matches!(watchdog.target(t0), Target::Follow { seq: 1, .. }));
        // The gripper request travels with its sender's stream.
        assert!(matches!(
            watchdog.target(t0),
            Target::Follow {
                gripper: (1, GripperRequest { id: 4, close: true }),
                ..
            }
        ));
        // Replay and reordering are dropped.
        assert!(gate.offer(&command(1, now_ns), now_ns, t0).is_err());
        // A command stamped 200 ms ago is stale.
        assert!(
            gate.offer(&command(2, now_ns - 200_000_000), now_ns, t0)
                .is_err()
        );
        // No fresh command for longer than the timeout: rest.
        assert!(matches!(
            watchdog.target(t0 + Duration::from_millis(101)),
            Target::Rest {
                watchdog: true,
                last_seq: 1,
                gripper: None,
            }
        ));
        assert!(gate.offer(b"garbage", now_ns, t0).is_err());
        // A version-1 command (an older planner) is counted as such, not as garbage.
        let mut old = command(3, now_ns);
        old[2] = 1;
        assert!(matches!(
            gate.offer(&old, now_ns, t0),
            Err(Rejection::WrongVersion(1))
        ));
        let c = gate.counters();
        assert_eq!(
            (
                c.accepted,
                c.bad_payloads,
                c.wrong_version,
                c.dropped_stale,
                c.dropped_out_of_order
            ),
            (1, 1, 1, 1, 1)
        );
    }

    #[test]
    fn a_second_planner_is_refused_until_the_first_falls_silent() {
        let (gate, mut watchdog) = CommandGate::new(Duration::from_millis(100));
        let t0 = Instant::now();
        let ms = |m| Duration::from_millis(m);
        let now_ns = 10_000_000_000;
        gate.offer(&command_from(1, 1, now_ns), now_ns, t0).unwrap();
        // The second planner's commands, fresh and in order, never reach the loop.
        for seq in 1..=20 {
            let refused = gate.offer(&command_from(2, seq, now_ns), now_ns, t0 + ms(seq * 10));
            assert!(
                matches!(
                    refused,
                    Err(Rejection::Foreign {
                        sender: 2,
                        following: 1
                    })
                ),
                "{refused:?}"
            );
            assert!(matches!(
                watchdog.target(t0 + ms(seq * 2)),
                Target::Follow { seq: 1, .. }
            ));
        }
        gate.offer(&command_from(1, 2, now_ns), now_ns, t0 + ms(300))
            .unwrap();
        assert_eq!(gate.following(t0 + ms(300)), Some(1));
        assert_eq!(gate.counters().refused_foreign, 20);
        // The first goes quiet: the arm rests (watchdog), and after the release time
        // the other planner's stream is followed.
        assert_eq!(gate.following(t0 + ms(300) + PLANNER_RELEASE + ms(1)), None);
        let later = t0 + ms(300) + PLANNER_RELEASE + ms(1);
        gate.offer(&command_from(2, 21, now_ns), now_ns, later)
            .unwrap();
        assert!(matches!(
            watchdog.target(later),
            Target::Follow { seq: 21, .. }
        ));
        assert_eq!(gate.following(later), Some(2));
    }

    #[test]
    fn once_the_planners_are_gone_the_next_one_is_followed_at_once() {
        let (gate, _watchdog) = CommandGate::new(Duration::from_millis(100));
        let t0 = Instant::now();
        let ms = |m| Duration::from_millis(m);
        let now_ns = 10_000_000_000;
        gate.offer(&command_from(1, 5, now_ns), now_ns, t0).unwrap();
        assert!(
            gate.offer(&command_from(2, 1, now_ns), now_ns, t0 + ms(10))
                .is_err()
        );
        gate.release_planner();
        // The dead planner's replay stays refused; the standby is taken at once.
        assert!(matches!(
            gate.offer(&command_from(1, 5, now_ns), now_ns, t0 + ms(20)),
            Err(Rejection::OutOfOrder)
        ));
        gate.offer(&command_from(2, 1, now_ns), now_ns, t0 + ms(30))
            .unwrap();
        assert_eq!(gate.following(t0 + ms(30)), Some(2));
    }
}
