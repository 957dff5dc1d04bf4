//! The operator's gripper requests as the planner passes them on: renumbered under the
//! planner's own stream, one new id per new request of a station.

use convey_protocol::wire::GripperRequest;

/// Passes the operator's gripper requests on to the executor under this planner's own
/// numbering: one new id per new request of a station, so that a restarted station
/// (whose ids start again at 1) is not taken for a repeat.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct GripperRelay {
    /// The station stream and request id last passed on.
    heard: Option<(u32, u16)>,
    /// What every executor command carries.
    pub sent: GripperRequest,
}

impl GripperRelay {
    /// Takes the gripper request of an accepted operator command from `station`.
    pub fn hear(&mut self, station: u32, request: GripperRequest) {
        if request.made() && self.heard != Some((station, request.id)) {
            self.heard = Some((station, request.id));
            self.sent = self.sent.next(request.close);
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Each new request of a station is one new id toward the executor; repeats are
    /// not; a restarted station's ids (from 1 again) are new requests, not repeats.
    #[test]
    fn the_gripper_relay_renumbers_requests_once_each() {
        let mut relay = GripperRelay::default();
        let request = |id, close| GripperRequest { id, close };
        relay.hear(7, GripperRequest::default());
        assert!(!relay.sent.made());
        relay.hear(7, request(1, true));
        relay.hear(7, request(1, true));
        assert_eq!(relay.sent, request(1, true));
        relay.hear(7, request(2, false));
        assert_eq!(relay.sent, request(2, false));
        // The station restarts (a new stream): its id 1 is a new request.
        relay.hear(8, request(1, true));
        assert_eq!(relay.sent, request(3, true));
    }
}
