//! Conventions selectable by name with parameters, e.g. `{"kind": "cosine", "beta": 8}`.

use super::{Amplitude, Boltzmann, Convention, Cosine, Directional};
use crate::error::{MathError, non_negative, positive};
use crate::task::Task;
use crate::vector::Vector;
use serde::{Deserialize, Serialize};

/// A convention by name with its parameters, as configs and status carry it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize, strum::IntoStaticStr)]
#[serde(tag = "kind", rename_all = "snake_case", deny_unknown_fields)]
#[strum(serialize_all = "snake_case")]
pub enum ConventionSpec {
    /// `π ∝ exp(−β·c_θ(s + dt·a))`; β in 1/m.
    Boltzmann {
        /// Rationality β (1/m).
        beta: f64,
    },
    /// `π ∝ exp(β·cos∠(a, optimal direction of θ))`; β dimensionless.
    Cosine {
        /// Rationality β.
        beta: f64,
    },
    /// `π ∝ exp(β·cos∠(a, d_θ))` with one direction per task, in task order.
    Directional {
        /// Rationality β.
        beta: f64,
        /// The direction d_θ of each task, in task order.
        directions: Vec<Vector>,
    },
    /// A sinusoidal wiggle along `axis` whose peak amplitude tells the task:
    /// `π ∝ exp(−β·(ℓ − A_θ·sin φ̂)²)`, the phase φ̂ fitted to the previous `window`
    /// inputs (see [`super::Amplitude`]); β in 1/(m/s)², amplitudes per task in m/s.
    Amplitude {
        /// Rationality β (1/(m/s)²).
        beta: f64,
        /// The lateral direction whose input is measured.
        axis: Vector,
        /// The peak amplitude A_θ per task, in task order (m/s).
        amplitudes: Vec<f64>,
        /// Previous inputs the wiggle's phase is fitted to, at least (the fit takes half
        /// a period of inputs if that is more).
        window: usize,
        /// Period of the wiggle (s); 0.5 s when not given.
        #[serde(default = "default_wiggle_period")]
        period_s: f64,
    },
}

/// The wiggle period of an amplitude convention that names none: twice a second.
fn default_wiggle_period() -> f64 {
    0.5
}

/// One line a person reads, e.g. `cosine (β 8)` or `directional (β 4; directions
/// (1.00, 0.00, 0.00), (0.00, 1.00, 0.00))`.
impl std::fmt::Display for ConventionSpec {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        let vector = |v: &Vector| {
            let parts: Vec<String> = v.as_slice().iter().map(|x| format!("{x:.2}")).collect();
            format!("({})", parts.join(", "))
        };
        match self {
            ConventionSpec::Boltzmann { beta } => write!(f, "boltzmann (β {beta} /m)"),
            ConventionSpec::Cosine { beta } => write!(f, "cosine (β {beta})"),
            ConventionSpec::Directional { beta, directions } => {
                let d: Vec<String> = directions.iter().map(vector).collect();
                write!(f, "directional (β {beta}; directions {})", d.join(", "))
            }
            ConventionSpec::Amplitude {
                beta,
                axis,
                amplitudes,
                window,
                period_s,
            } => {
                let a: Vec<String> = amplitudes.iter().map(|x| format!("{x}")).collect();
                write!(
                    f,
                    "amplitude (β {beta} /(m/s)²; axis {}; peak amplitudes {} m/s; period {period_s} s; phase from {window} inputs)",
                    vector(axis),
                    a.join(", ")
                )
            }
        }
    }
}

/// Longest input window the amplitude convention may ask for.
pub const MAX_WINDOW: usize = 1024;

/// The fastest rate inputs come at (the station's `rate_hz` is at most this).
pub const MAX_INPUT_RATE_HZ: f64 = 500.0;

impl ConventionSpec {
    /// The `kind` in configs (serde's).
    pub fn name(&self) -> &'static str {
        self.into()
    }

    /// The period of the rhythm the convention reads (s), for the amplitude convention.
    pub fn period_s(&self) -> Option<f64> {
        match self {
            ConventionSpec::Amplitude { period_s, .. } => Some(*period_s),
            _ => None,
        }
    }

    /// Inputs of history the convention reads at most, at any control rate up to
    /// [`MAX_INPUT_RATE_HZ`] (0 for memoryless ones): the amplitude convention fits its
    /// wiggle to `window` inputs or half a period, whichever is more.
    pub fn history_needed(&self) -> usize {
        match self {
            ConventionSpec::Amplitude {
                window, period_s, ..
            } => (*window).max((0.5 * period_s * MAX_INPUT_RATE_HZ).ceil() as usize + 1),
            _ => 0,
        }
    }

    /// Validates the parameters against the task set and builds the convention.
    pub fn build(&self, tasks: &[Task]) -> Result<Box<dyn Convention>, MathError> {
        let dim = tasks.first().map(Task::dim).unwrap_or(1);
        let per_task = |field: &str, len: usize| -> Result<(), MathError> {
            if len == tasks.len() {
                Ok(())
            } else {
                Err(MathError::invalid(
                    format!("convention.{field}"),
                    format!("expected one entry per task ({}), got {len}", tasks.len()),
                ))
            }
        };
        let beta = |b: f64| non_negative("convention.beta", b);
        Ok(match self {
            ConventionSpec::Boltzmann { beta: b } => Box::new(Boltzmann { beta: beta(*b)? }),
            ConventionSpec::Cosine { beta: b } => Box::new(Cosine { beta: beta(*b)? }),
            ConventionSpec::Directional {
                beta: b,
                directions,
            } => {
                per_task("directions", directions.len())?;
                let mut units = Vec::with_capacity(directions.len());
                for (i, d) in directions.iter().enumerate() {
                    let field = format!("convention.directions[{i}]");
                    d.expect_dim(&field, dim)?;
                    d.expect_finite(&field)?;
                    units.push(
                        d.normalized()
                            .ok_or_else(|| MathError::invalid(&field, "must not be zero"))?,
                    );
                }
                Box::new(Directional {
                    beta: beta(*b)?,
                    directions: units,
                })
            }
            ConventionSpec::Amplitude {
                beta: b,
                axis,
                amplitudes,
                window,
                period_s,
            } => {
                positive("convention.period_s", *period_s)?;
                per_task("amplitudes", amplitudes.len())?;
                axis.expect_dim("convention.axis", dim)?;
                axis.expect_finite("convention.axis")?;
                for (i, a) in amplitudes.iter().enumerate() {
                    positive(&format!("convention.amplitudes[{i}]"), *a)?;
                }
                if *window == 0 || *window > MAX_WINDOW {
                    return Err(MathError::invalid(
                        "convention.window",
                        format!("must be between 1 and {MAX_WINDOW} inputs, got {window}"),
                    ));
                }
                Box::new(Amplitude::new(
                    beta(*b)?,
                    axis.normalized()
                        .ok_or_else(|| MathError::invalid("convention.axis", "must not be zero"))?,
                    amplitudes.clone(),
                    *period_s,
                    *window,
                ))
            }
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parses_by_name_and_rejects_unknown_fields() {
        let spec: ConventionSpec = serde_json::from_str(r#"{"kind":"cosine","beta":8}"#).unwrap();
        assert_eq!(spec, ConventionSpec::Cosine { beta: 8.0 });
        assert!(
            serde_json::from_str::<ConventionSpec>(r#"{"kind":"cosine","beta":8,"x":1}"#).is_err()
        );
        assert!(serde_json::from_str::<ConventionSpec>(r#"{"kind":"nope","beta":8}"#).is_err());
    }

    #[test]
    fn displays_as_one_line_a_person_reads() {
        let spec = ConventionSpec::Directional {
            beta: 4.0,
            directions: vec![Vector::new2(1.0, 0.0), Vector::new2(0.0, 1.0)],
        };
        let text = spec.to_string();
        assert_eq!(
            text,
            "directional (β 4; directions (1.00, 0.00), (0.00, 1.00))"
        );
        assert_eq!(
            ConventionSpec::Cosine { beta: 8.0 }.to_string(),
            "cosine (β 8)"
        );
    }

    #[test]
    fn build_checks_parameters_against_tasks() {
        let tasks = vec![
            Task::reach("a", Vector::new2(1.0, 0.0)),
            Task::reach("b", Vector::new2(0.0, 1.0)),
        ];
        let bad = ConventionSpec::Directional {
            beta: 1.0,
            directions: vec![Vector::new2(1.0, 0.0)],
        };
        let err = bad.build(&tasks).unwrap_err().to_string();
        assert!(err.contains("convention.directions"), "{err}");
        let zero = ConventionSpec::Directional {
            beta: 1.0,
            directions: vec![Vector::new2(1.0, 0.0), Vector::new2(0.0, 0.0)],
        };
        assert!(
            zero.build(&tasks)
                .unwrap_err()
                .to_string()
                .contains("directions[1]")
        );
        assert!(
            ConventionSpec::Boltzmann { beta: f64::NAN }
                .build(&tasks)
                .is_err()
        );
    }
}
