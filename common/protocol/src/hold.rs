//! A hold on the arm (`convey/<robot_id>/robot/hold`): a study session's abort, or an
//! experimenter's `convey-robot hold`, brings the arm to rest and keeps it there —
//! whatever the planner and the stations send — until the hold is released. The
//! executor answers with what is in force. One encode/decode entry; readers tolerate
//! fields they do not know.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A hold payload that is not a hold request.
#[derive(Debug, Error)]
#[error("hold request refused: {0}")]
pub struct HoldDecodeError(String);

/// Longest reason a hold keeps (characters).
pub const REASON_MAX: usize = 200;

/// Hold the arm (with why, for the status) or release it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct HoldRequest {
    /// Hold (`true`) or release (`false`).
    pub hold: bool,
    /// Why, in words (shown in `robot/status` while the hold lasts).
    #[serde(default)]
    pub reason: String,
}

impl HoldRequest {
    /// The request as JSON.
    pub fn encode(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Reads a request, tolerating unknown fields; refuses one without `hold` or with a
    /// reason longer than [`REASON_MAX`] or with control characters.
    pub fn decode(bytes: &[u8]) -> Result<Self, HoldDecodeError> {
        let request: HoldRequest =
            serde_json::from_slice(bytes).map_err(|e| HoldDecodeError(e.to_string()))?;
        if request.reason.chars().count() > REASON_MAX {
            return Err(HoldDecodeError(format!(
                "the reason is longer than {REASON_MAX} characters"
            )));
        }
        if request.reason.chars().any(char::is_control) {
            return Err(HoldDecodeError("the reason has control characters".into()));
        }
        Ok(request)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_tolerates_unknown_fields_and_refuses_the_rest() {
        let hold = HoldRequest {
            hold: true,
            reason: "study session P07 stopped".into(),
        };
        assert_eq!(HoldRequest::decode(hold.encode().as_bytes()).unwrap(), hold);
        let release = HoldRequest::decode(br#"{"hold": false, "by": "me"}"#).unwrap();
        assert_eq!(
            release,
            HoldRequest {
                hold: false,
                reason: String::new()
            }
        );
        for bad in [
            "".to_string(),
            "hold".to_string(),
            r#"{"reason": "x"}"#.to_string(),
            r#"{"hold": "yes"}"#.to_string(),
            format!(
                r#"{{"hold": true, "reason": "{}"}}"#,
                "a".repeat(REASON_MAX + 1)
            ),
            r#"{"hold": true, "reason": "a\u001b[2J"}"#.to_string(),
        ] {
            assert!(
                HoldRequest::decode(bad.as_bytes()).is_err(),
                "accepted {bad}"
            );
        }
    }
}
