//! Policy blending `f = h·a_H + (1 − h)·a_R`: `h` is the human's share of the command
//! (`human_share`; β is the conventions' rationality and nothing else).
//! Either constant, or arbitrated by the robot's confidence b(θ*) as in Dragan &
//! Srinivasa's linear arbitration: below `low_confidence` the human drives alone, above
//! `high_confidence` the robot takes its largest share `1 − min_human_share`, linear between.

use crate::error::{MathError, non_negative};
use crate::vector::Vector;
use serde::{Deserialize, Serialize};

/// How the human's and the robot's actions are blended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Blend {
    /// The human's share is always `human_share` (the key was `beta` before 0.2; it
    /// is still read).
    Constant {
        /// The human's share, in [0, 1].
        #[serde(alias = "beta")]
        human_share: f64,
    },
    /// The human's share falls linearly with the robot's confidence.
    Arbitrated {
        /// Below this confidence b(θ*) the human drives alone.
        low_confidence: f64,
        /// From this confidence on the human's share is `min_human_share`.
        high_confidence: f64,
        /// The human's share at high confidence (read from `min_beta` too).
        #[serde(alias = "min_beta")]
        min_human_share: f64,
    },
}

impl Blend {
    /// Checks that every share and confidence is in [0, 1] and the band is not empty.
    pub fn validate(&self) -> Result<(), MathError> {
        let unit = |field: &str, v: f64| -> Result<(), MathError> {
            non_negative(field, v)?;
            if v > 1.0 {
                return Err(MathError::invalid(
                    field,
                    format!("must be in [0, 1], got {v}"),
                ));
            }
            Ok(())
        };
        match *self {
            Blend::Constant { human_share } => unit("blend.human_share", human_share),
            Blend::Arbitrated {
                low_confidence,
                high_confidence,
                min_human_share,
            } => {
                unit("blend.low_confidence", low_confidence)?;
                unit("blend.high_confidence", high_confidence)?;
                unit("blend.min_human_share", min_human_share)?;
                if high_confidence <= low_confidence {
                    return Err(MathError::invalid(
                        "blend.high_confidence",
                        "must be greater than low_confidence",
                    ));
                }
                Ok(())
            }
        }
    }

    /// The robot's largest share of the command (at full confidence), at least 1e-6:
    /// what a simulated operator counts as being carried all the way.
    pub fn max_robot_share(&self) -> f64 {
        (1.0 - self.human_share(1.0)).max(1e-6)
    }

    /// The human's share given the confidence b(θ*).
    pub fn human_share(&self, confidence: f64) -> f64 {
        match *self {
            Blend::Constant { human_share } => human_share,
            Blend::Arbitrated {
                low_confidence,
                high_confidence,
                min_human_share,
            } => {
                let t = ((confidence - low_confidence) / (high_confidence - low_confidence))
                    .clamp(0.0, 1.0);
                1.0 - t * (1.0 - min_human_share)
            }
        }
    }

    /// `f = β·a_H + (1 − β)·a_R` and the β used.
    pub fn apply(&self, human: &Vector, robot: &Vector, confidence: f64) -> (Vector, f64) {
        let share = self.human_share(confidence);
        (*human * share + *robot * (1.0 - share), share)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arbitration_moves_authority_with_confidence() {
        let b = Blend::Arbitrated {
            low_confidence: 0.5,
            high_confidence: 0.9,
            min_human_share: 0.2,
        };
        assert_eq!(b.human_share(0.3), 1.0);
        assert!((b.human_share(0.9) - 0.2).abs() < 1e-12);
        assert!((b.human_share(0.7) - 0.6).abs() < 1e-12);
        let (f, human_share) = Blend::Constant { human_share: 0.25 }.apply(
            &Vector::new2(1.0, 0.0),
            &Vector::new2(0.0, 1.0),
            0.0,
        );
        assert_eq!(human_share, 0.25);
        assert_eq!(f, Vector::new2(0.25, 0.75));
        assert!(Blend::Constant { human_share: 1.5 }.validate().is_err());
    }

    #[test]
    fn the_old_beta_keys_are_still_read() {
        let old: Blend = serde_json::from_str(r#"{"kind":"constant","beta":0.4}"#).unwrap();
        assert_eq!(old, Blend::Constant { human_share: 0.4 });
        let old: Blend = serde_json::from_str(
            r#"{"kind":"arbitrated","low_confidence":0.4,"high_confidence":0.9,"min_beta":0.3}"#,
        )
        .unwrap();
        assert!((old.human_share(1.0) - 0.3).abs() < 1e-12);
        let new = serde_json::to_string(&Blend::Constant { human_share: 0.4 }).unwrap();
        assert_eq!(new, r#"{"kind":"constant","human_share":0.4}"#);
    }
}
