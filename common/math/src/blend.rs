//! Policy blending `f = h·a_H + (1 − h)·a_R`: `h` is the human's share of the command
//! (`human_share`; β is the conventions' rationality and nothing else).
//!
//! What the share reads is the robot's *certainty* in θ*, its confidence b(θ*)
//! measured from the uniform belief: `(b(θ*) − 1/n) / (1 − 1/n)` for n tasks, 0 at a
//! tie and 1 when sure, whatever the number of tasks ([`certainty`]). Below a
//! threshold the human drives alone, so a robot that does not know the task adds no
//! motion of its own — never toward a task that only won a tie. Arbitrated is Dragan &
//! Srinivasa's linear arbitration on it: the human alone below `low_certainty`, the
//! robot's largest share `1 − min_human_share` from `high_certainty`, linear between.

use crate::error::{MathError, non_negative};
use crate::vector::Vector;
use serde::{Deserialize, Serialize};

/// b(θ*) measured from the uniform belief over `n` tasks: 0 at a tie, 1 when sure (a
/// single task is always sure).
pub fn certainty(confidence: f64, n: usize) -> f64 {
    if n <= 1 {
        return 1.0;
    }
    let uniform = 1.0 / n as f64;
    ((confidence - uniform) / (1.0 - uniform)).clamp(0.0, 1.0)
}

/// How the human's and the robot's actions are blended.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
pub enum Blend {
    /// The human's share is `human_share` once the robot's certainty reaches
    /// `from_certainty`; below it the human drives alone.
    Constant {
        /// The human's share, in [0, 1].
        human_share: f64,
        /// The certainty from which the robot takes its share (default 0.2).
        #[serde(default = "default_low_certainty")]
        from_certainty: f64,
    },
    /// The human's share falls linearly with the robot's certainty (each key left out
    /// takes its default: 0.2, 0.8, 0.3).
    Arbitrated {
        /// Below this certainty the human drives alone.
        #[serde(default = "default_low_certainty")]
        low_certainty: f64,
        /// From this certainty on the human's share is `min_human_share`.
        #[serde(default = "default_high_certainty")]
        high_certainty: f64,
        /// The human's share at high certainty.
        #[serde(default = "default_min_human_share")]
        min_human_share: f64,
    },
}

/// The certainty below which the default blends leave the human alone: θ* at 0.6 of
/// two tasks, 0.47 of three.
pub const DEFAULT_LOW_CERTAINTY: f64 = 0.2;

fn default_low_certainty() -> f64 {
    DEFAULT_LOW_CERTAINTY
}

fn default_high_certainty() -> f64 {
    0.8
}

fn default_min_human_share() -> f64 {
    0.3
}

impl Blend {
    /// The default arbitration: the human alone below certainty 0.2, a share of 0.3
    /// from 0.8 on.
    pub fn arbitrated() -> Blend {
        Blend::Arbitrated {
            low_certainty: default_low_certainty(),
            high_certainty: default_high_certainty(),
            min_human_share: default_min_human_share(),
        }
    }

    /// A constant human share, from the default certainty.
    pub fn constant(human_share: f64) -> Blend {
        Blend::Constant {
            human_share,
            from_certainty: DEFAULT_LOW_CERTAINTY,
        }
    }

    /// Checks that every share and certainty is in [0, 1] and the band is not empty.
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
            Blend::Constant {
                human_share,
                from_certainty,
            } => {
                unit("blend.human_share", human_share)?;
                unit("blend.from_certainty", from_certainty)
            }
            Blend::Arbitrated {
                low_certainty,
                high_certainty,
                min_human_share,
            } => {
                unit("blend.low_certainty", low_certainty)?;
                unit("blend.high_certainty", high_certainty)?;
                unit("blend.min_human_share", min_human_share)?;
                if high_certainty <= low_certainty {
                    return Err(MathError::invalid(
                        "blend.high_certainty",
                        "must be greater than low_certainty",
                    ));
                }
                Ok(())
            }
        }
    }

    /// The robot's largest share of the command (at full certainty), at least 1e-6:
    /// what a simulated operator counts as being carried all the way.
    pub fn max_robot_share(&self) -> f64 {
        (1.0 - self.human_share(1.0)).max(1e-6)
    }

    /// The certainty below which the robot adds nothing of its own.
    pub fn autonomy_from(&self) -> f64 {
        match *self {
            Blend::Constant { from_certainty, .. } => from_certainty,
            Blend::Arbitrated { low_certainty, .. } => low_certainty,
        }
    }

    /// The human's share given the robot's [`certainty`] in θ*.
    pub fn human_share(&self, certainty: f64) -> f64 {
        match *self {
            Blend::Constant {
                human_share,
                from_certainty,
            } => {
                if certainty < from_certainty {
                    1.0
                } else {
                    human_share
                }
            }
            Blend::Arbitrated {
                low_certainty,
                high_certainty,
                min_human_share,
            } => {
                let t = ((certainty - low_certainty) / (high_certainty - low_certainty))
                    .clamp(0.0, 1.0);
                1.0 - t * (1.0 - min_human_share)
            }
        }
    }

    /// `f = h·a_H + (1 − h)·a_R` and the share `h` used, at `certainty`.
    pub fn apply(&self, human: &Vector, robot: &Vector, certainty: f64) -> (Vector, f64) {
        let share = self.human_share(certainty);
        (*human * share + *robot * (1.0 - share), share)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn arbitration_moves_authority_with_certainty() {
        let b = Blend::Arbitrated {
            low_certainty: 0.2,
            high_certainty: 0.8,
            min_human_share: 0.3,
        };
        assert_eq!(b.human_share(0.1), 1.0);
        assert!((b.human_share(0.8) - 0.3).abs() < 1e-12);
        assert!((b.human_share(0.5) - 0.65).abs() < 1e-12);
        let (f, human_share) = Blend::Constant {
            human_share: 0.25,
            from_certainty: 0.2,
        }
        .apply(&Vector::new2(1.0, 0.0), &Vector::new2(0.0, 1.0), 0.5);
        assert_eq!(human_share, 0.25);
        assert_eq!(f, Vector::new2(0.25, 0.75));
        assert!(Blend::constant(1.5).validate().is_err());
    }

    /// At a tie the robot's certainty is 0 whatever the number of tasks, so no blend
    /// gives it a share: b(θ*) = 1/n is "no idea", for two tasks as for five.
    #[test]
    fn at_a_tie_the_human_drives_alone_whatever_the_number_of_tasks() {
        for n in 2..=6 {
            let tie = 1.0 / n as f64;
            assert_eq!(certainty(tie, n), 0.0);
            assert!(certainty(tie + 0.01, n) > 0.0);
            for blend in [
                Blend::constant(0.5),
                Blend::Arbitrated {
                    low_certainty: DEFAULT_LOW_CERTAINTY,
                    high_certainty: 0.8,
                    min_human_share: 0.3,
                },
            ] {
                let (f, share) = blend.apply(
                    &Vector::new2(0.0, 0.0),
                    &Vector::new2(0.2, 0.0),
                    certainty(tie, n),
                );
                assert_eq!(share, 1.0, "{blend:?} with {n} tasks");
                assert_eq!(f, Vector::new2(0.0, 0.0));
            }
        }
        assert_eq!(certainty(1.0, 2), 1.0);
        assert_eq!(certainty(0.3, 1), 1.0);
    }

    #[test]
    fn the_old_beta_keys_and_the_old_confidence_keys_are_refused_naming_the_new_ones() {
        // `beta` is the conventions' sharpness; the blend's keys say what they hold.
        let err = serde_json::from_str::<Blend>(r#"{"kind":"constant","beta":0.4}"#)
            .unwrap_err()
            .to_string();
        assert!(err.contains("human_share"), "{err}");
        let err = serde_json::from_str::<Blend>(
            r#"{"kind":"arbitrated","low_certainty":0.2,"high_certainty":0.8,"min_beta":0.3}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(err.contains("min_human_share"), "{err}");
        // Thresholds on b(θ*) meant something else: they are not read as certainties.
        let err = serde_json::from_str::<Blend>(
            r#"{"kind":"arbitrated","low_confidence":0.4,"high_confidence":0.9,"min_human_share":0.3}"#,
        )
        .unwrap_err()
        .to_string();
        assert!(
            err.contains("low_confidence") && err.contains("low_certainty"),
            "{err}"
        );
        let new = serde_json::to_string(&Blend::constant(0.4)).unwrap();
        assert_eq!(
            new,
            r#"{"kind":"constant","human_share":0.4,"from_certainty":0.2}"#
        );
    }
}
