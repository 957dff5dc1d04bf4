//! Typed errors of the shared math: every message names the offending field.

use thiserror::Error;

/// A value the math refuses, naming its field.
#[derive(Debug, Error, Clone, PartialEq)]
#[allow(missing_docs)] // the fields are named in each variant's message
pub enum MathError {
    /// A vector with the wrong number of coordinates.
    #[error("{field}: expected {expected} coordinates, got {got}")]
    Dimension {
        field: String,
        expected: usize,
        got: usize,
    },
    /// Any other invalid value.
    #[error("{field}: {reason}")]
    Invalid { field: String, reason: String },
}

impl MathError {
    /// An invalid value of `field`, and why.
    pub fn invalid(field: impl Into<String>, reason: impl Into<String>) -> Self {
        MathError::Invalid {
            field: field.into(),
            reason: reason.into(),
        }
    }

    /// Prefixes the field path, e.g. `goal` becomes `tasks[1].goal`.
    pub fn within(self, parent: &str) -> Self {
        let join = |f: String| {
            if f.is_empty() {
                parent.to_string()
            } else if f.starts_with('[') {
                format!("{parent}{f}")
            } else {
                format!("{parent}.{f}")
            }
        };
        match self {
            MathError::Dimension {
                field,
                expected,
                got,
            } => MathError::Dimension {
                field: join(field),
                expected,
                got,
            },
            MathError::Invalid { field, reason } => MathError::Invalid {
                field: join(field),
                reason,
            },
        }
    }
}

/// Checks that a scalar is finite, naming the field otherwise.
pub fn finite(field: &str, value: f64) -> Result<f64, MathError> {
    if value.is_finite() {
        Ok(value)
    } else {
        Err(MathError::invalid(
            field,
            format!("must be a finite number, got {value}"),
        ))
    }
}

/// Checks that a scalar is finite and strictly positive.
pub fn positive(field: &str, value: f64) -> Result<f64, MathError> {
    if value.is_finite() && value > 0.0 {
        Ok(value)
    } else {
        Err(MathError::invalid(
            field,
            format!("must be a finite number > 0, got {value}"),
        ))
    }
}

/// Checks that a scalar is finite and not negative.
pub fn non_negative(field: &str, value: f64) -> Result<f64, MathError> {
    if value.is_finite() && value >= 0.0 {
        Ok(value)
    } else {
        Err(MathError::invalid(
            field,
            format!("must be a finite number >= 0, got {value}"),
        ))
    }
}
