//! A fixed-capacity ring of the most recent values: the human inputs a convention
//! reads a window of ([`InputHistory`]), and the observations the planner re-scores
//! on a convention swap. Allocates once.

use crate::vector::Vector;

/// A ring of at most `capacity` values.
#[derive(Clone, Debug)]
pub struct Ring<T> {
    buffer: Vec<T>,
    capacity: usize,
    next: usize,
}

/// The most recent human inputs.
pub type InputHistory = Ring<Vector>;

impl<T: Copy> Ring<T> {
    /// A ring of `capacity` values (at least one).
    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        Ring {
            buffer: Vec::with_capacity(capacity),
            capacity,
            next: 0,
        }
    }

    /// The most values it keeps.
    pub fn capacity(&self) -> usize {
        self.capacity
    }

    /// The values it holds now.
    pub fn len(&self) -> usize {
        self.buffer.len()
    }

    /// Whether it holds nothing.
    pub fn is_empty(&self) -> bool {
        self.buffer.is_empty()
    }

    /// Forgets every value.
    pub fn clear(&mut self) {
        self.buffer.clear();
        self.next = 0;
    }

    /// Adds `value`, replacing the oldest once full.
    pub fn push(&mut self, value: T) {
        if self.buffer.len() < self.capacity {
            self.buffer.push(value);
        } else {
            self.buffer[self.next] = value;
        }
        self.next = (self.next + 1) % self.capacity;
    }

    /// The newest `n` values (fewer if not yet recorded), newest first.
    pub fn recent(&self, n: usize) -> impl Iterator<Item = &T> {
        let len = self.buffer.len();
        (0..n.min(len)).map(move |k| &self.buffer[(self.next + len - 1 - k) % len])
    }

    /// Every value, oldest first.
    pub fn oldest_first(&self) -> impl Iterator<Item = &T> {
        let (newer, older) = if self.buffer.len() < self.capacity {
            (&self.buffer[..], &self.buffer[..0])
        } else {
            let (newer, older) = self.buffer.split_at(self.next);
            (newer, older)
        };
        older.iter().chain(newer)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn keeps_the_newest_inputs() {
        let mut h = InputHistory::with_capacity(3);
        for i in 0..5 {
            h.push(Vector::new2(i as f64, 0.0));
        }
        let xs: Vec<f64> = h.recent(10).map(|v| v.get(0)).collect();
        assert_eq!(xs, vec![4.0, 3.0, 2.0]);
        assert_eq!(h.recent(2).count(), 2);
    }

    #[test]
    fn oldest_first_before_and_after_wrapping() {
        let mut r = Ring::with_capacity(3);
        r.push(1);
        r.push(2);
        assert_eq!(r.oldest_first().copied().collect::<Vec<_>>(), [1, 2]);
        for v in 3..=7 {
            r.push(v);
        }
        assert_eq!(r.oldest_first().copied().collect::<Vec<_>>(), [5, 6, 7]);
        assert_eq!(r.recent(2).copied().collect::<Vec<_>>(), [7, 6]);
        r.clear();
        assert!(r.is_empty());
    }
}
