//! The moment an input arrived or a tick runs, as the nodes' cores read it: passed in,
//! never read inside them, so a core runs on a made-up clock in its tests.

use std::time::Instant;

/// The monotonic clock (freshness, rates, watchdogs) and the wall clock (wire stamps,
/// ns since the Unix epoch) at one moment.
#[derive(Clone, Copy, Debug)]
pub struct Now {
    /// The monotonic clock.
    pub instant: Instant,
    /// The wall clock: ns since the Unix epoch.
    pub wall_ns: u64,
}

impl Now {
    /// The machine's clocks now (the adapters' call; cores never make it).
    pub fn read() -> Now {
        Now {
            instant: Instant::now(),
            wall_ns: convey_protocol::clock::now_ns(),
        }
    }
}
