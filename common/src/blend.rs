//! Policy blending `f = β·a_H + (1 − β)·a_R`: β is the human's share of the command.
//! Either constant, or arbitrated by the robot's confidence b(θ*) as in Dragan &
//! Srinivasa's linear arbitration: below `low_confidence` the human drives alone, above
//! `high_confidence` the robot takes its largest share `1 − min_beta`, linear between.

use crate::error::{MathError, non_negative};
use crate::vector::Vector;
use serde::{Deserialize, Serialize};

#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Blend {
    Constant {
        beta: f64,
    },
    Arbitrated {
        low_confidence: f64,
        high_confidence: f64,
        min_beta: f64,
    },
}

impl Blend {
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
            Blend::Constant { beta } => unit("blend.beta", beta),
            Blend::Arbitrated {
                low_confidence,
                high_confidence,
                min_beta,
            } => {
                unit("blend.low_confidence", low_confidence)?;
                unit("blend.high_confidence", high_confidence)?;
                unit("blend.min_beta", min_beta)?;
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

    /// The human's share β given the confidence b(θ*).
    pub fn human_share(&self, confidence: f64) -> f64 {
        match *self {
            Blend::Constant { beta } => beta,
            Blend::Arbitrated {
                low_confidence,
                high_confidence,
                min_beta,
            } => {
                let t = ((confidence - low_confidence) / (high_confidence - low_confidence))
                    .clamp(0.0, 1.0);
                1.0 - t * (1.0 - min_beta)
            }
        }
    }

    /// `f = β·a_H + (1 − β)·a_R` and the β used.
    pub fn apply(&self, human: &Vector, robot: &Vector, confidence: f64) -> (Vector, f64) {
        let beta = self.human_share(confidence);
        (*human * beta + *robot * (1.0 - beta), beta)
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
            min_beta: 0.2,
        };
        assert_eq!(b.human_share(0.3), 1.0);
        assert!((b.human_share(0.9) - 0.2).abs() < 1e-12);
        assert!((b.human_share(0.7) - 0.6).abs() < 1e-12);
        let (f, beta) = Blend::Constant { beta: 0.25 }.apply(
            &Vector::new2(1.0, 0.0),
            &Vector::new2(0.0, 1.0),
            0.0,
        );
        assert_eq!(beta, 0.25);
        assert_eq!(f, Vector::new2(0.25, 0.75));
        assert!(Blend::Constant { beta: 1.5 }.validate().is_err());
    }
}
