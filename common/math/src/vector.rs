//! A small, `Copy`, allocation-free vector of 1 to 3 coordinates: positions and
//! velocities of the end effector (3-D) or of a point in a toy world (1-D, 2-D).

use crate::error::MathError;
use serde::{Deserialize, Serialize};
use std::ops::{Add, AddAssign, Mul, Neg, Sub};

/// Largest supported dimension (end-effector translation).
pub const MAX_DIM: usize = 3;

/// A position or velocity of 1 to 3 coordinates.
#[derive(Clone, Copy, PartialEq, Debug, Serialize, Deserialize)]
#[serde(into = "Vec<f64>", try_from = "Vec<f64>")]
pub struct Vector {
    coords: [f64; MAX_DIM],
    dim: u8,
}

impl Vector {
    /// The zero vector of `dim` (1 to 3) coordinates.
    pub fn zeros(dim: usize) -> Self {
        debug_assert!((1..=MAX_DIM).contains(&dim));
        Vector {
            coords: [0.0; MAX_DIM],
            dim: dim.clamp(1, MAX_DIM) as u8,
        }
    }

    /// Builds a vector from 1 to 3 coordinates.
    pub fn from_slice(values: &[f64]) -> Result<Self, MathError> {
        if values.is_empty() || values.len() > MAX_DIM {
            return Err(MathError::invalid(
                "",
                format!("expected 1 to {MAX_DIM} coordinates, got {}", values.len()),
            ));
        }
        let mut coords = [0.0; MAX_DIM];
        coords[..values.len()].copy_from_slice(values);
        Ok(Vector {
            coords,
            dim: values.len() as u8,
        })
    }

    /// A 2-D vector.
    pub const fn new2(x: f64, y: f64) -> Self {
        Vector {
            coords: [x, y, 0.0],
            dim: 2,
        }
    }

    /// A 3-D vector.
    pub const fn new3(x: f64, y: f64, z: f64) -> Self {
        Vector {
            coords: [x, y, z],
            dim: 3,
        }
    }

    /// The coordinates as a 3-D array (missing ones are 0): the wire's and the
    /// dashboards' form of positions and velocities.
    pub const fn to_array3(&self) -> [f64; 3] {
        self.coords
    }

    /// The unit vector along axis `axis` in `dim` dimensions.
    pub fn unit(dim: usize, axis: usize) -> Self {
        let mut v = Vector::zeros(dim);
        v.coords[axis.min(dim - 1)] = 1.0;
        v
    }

    /// The number of coordinates.
    pub fn dim(&self) -> usize {
        self.dim as usize
    }

    /// The coordinates.
    pub fn as_slice(&self) -> &[f64] {
        &self.coords[..self.dim()]
    }

    /// Coordinate `i` (0 past the dimension).
    pub fn get(&self, i: usize) -> f64 {
        self.coords[i]
    }

    /// The dot product.
    pub fn dot(&self, other: &Vector) -> f64 {
        self.as_slice()
            .iter()
            .zip(other.as_slice())
            .map(|(a, b)| a * b)
            .sum()
    }

    /// The squared Euclidean norm.
    pub fn norm_squared(&self) -> f64 {
        self.dot(self)
    }

    /// The Euclidean norm.
    pub fn norm(&self) -> f64 {
        self.norm_squared().sqrt()
    }

    /// The unit vector in this direction, or `None` for a (near-)zero vector.
    pub fn normalized(&self) -> Option<Vector> {
        let n = self.norm();
        (n > 1e-300 && n.is_finite()).then(|| *self * (1.0 / n))
    }

    /// Whether every coordinate is finite.
    pub fn is_finite(&self) -> bool {
        self.as_slice().iter().all(|c| c.is_finite())
    }

    /// Scales the vector down (never up) so its norm is at most `limit`.
    pub fn clamp_norm(&self, limit: f64) -> Vector {
        let n = self.norm();
        if n > limit && n > 0.0 {
            *self * (limit / n)
        } else {
            *self
        }
    }

    /// The Euclidean distance to `other`.
    pub fn distance(&self, other: &Vector) -> f64 {
        (*self - *other).norm()
    }

    /// Checks the dimension, naming the field otherwise.
    pub fn expect_dim(&self, field: &str, dim: usize) -> Result<(), MathError> {
        if self.dim() == dim {
            Ok(())
        } else {
            Err(MathError::Dimension {
                field: field.to_string(),
                expected: dim,
                got: self.dim(),
            })
        }
    }

    /// Checks that every coordinate is finite, naming the field otherwise.
    pub fn expect_finite(&self, field: &str) -> Result<(), MathError> {
        if self.is_finite() {
            Ok(())
        } else {
            Err(MathError::invalid(
                field,
                "coordinates must be finite numbers",
            ))
        }
    }
}

impl From<Vector> for Vec<f64> {
    fn from(v: Vector) -> Self {
        v.as_slice().to_vec()
    }
}

impl From<[f64; 3]> for Vector {
    fn from([x, y, z]: [f64; 3]) -> Self {
        Vector::new3(x, y, z)
    }
}

impl TryFrom<Vec<f64>> for Vector {
    type Error = String;
    fn try_from(values: Vec<f64>) -> Result<Self, Self::Error> {
        Vector::from_slice(&values).map_err(|e| match e {
            MathError::Invalid { reason, .. } => reason,
            other => other.to_string(),
        })
    }
}

impl Add for Vector {
    type Output = Vector;
    fn add(mut self, rhs: Vector) -> Vector {
        for i in 0..MAX_DIM {
            self.coords[i] += rhs.coords[i];
        }
        self
    }
}

impl AddAssign for Vector {
    fn add_assign(&mut self, rhs: Vector) {
        *self = *self + rhs;
    }
}

impl Sub for Vector {
    type Output = Vector;
    fn sub(mut self, rhs: Vector) -> Vector {
        for i in 0..MAX_DIM {
            self.coords[i] -= rhs.coords[i];
        }
        self
    }
}

impl Mul<f64> for Vector {
    type Output = Vector;
    fn mul(mut self, k: f64) -> Vector {
        for c in &mut self.coords {
            *c *= k;
        }
        self
    }
}

impl Neg for Vector {
    type Output = Vector;
    fn neg(self) -> Vector {
        self * -1.0
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn serde_round_trip_and_dimension_check() {
        let v: Vector = serde_json::from_str("[1.0, 2.0]").unwrap();
        assert_eq!(v, Vector::new2(1.0, 2.0));
        assert_eq!(serde_json::to_string(&v).unwrap(), "[1.0,2.0]");
        assert!(serde_json::from_str::<Vector>("[]").is_err());
        assert!(serde_json::from_str::<Vector>("[1,2,3,4]").is_err());
    }

    #[test]
    fn arithmetic() {
        let a = Vector::new3(1.0, 2.0, 2.0);
        assert_eq!(a.norm(), 3.0);
        assert_eq!((a - a).norm(), 0.0);
        assert_eq!(a.clamp_norm(1.5).norm(), 1.5);
        assert!(Vector::zeros(2).normalized().is_none());
    }
}
