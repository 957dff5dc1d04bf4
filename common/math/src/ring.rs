//! A fixed-capacity ring of the most recent values: the human inputs a convention
//! reads a window of ([`InputHistory`]), and the observations the planner re-scores
//! on a convention swap. Allocates once.

use crate::vector::Vector;
use std::sync::atomic::{AtomicU64, Ordering};

/// A ring of at most `capacity` values.
#[derive(Debug)]
pub struct Ring<T> {
    buffer: Vec<T>,
    capacity: usize,
    next: usize,
    /// Which ring and which of its contents: see [`Ring::version`].
    version: (u64, u64),
}

/// Gives every ring, clones included, an id of its own.
static NEXT_RING: AtomicU64 = AtomicU64::new(0);

fn fresh_id() -> u64 {
    NEXT_RING.fetch_add(1, Ordering::Relaxed)
}

impl<T: Clone> Clone for Ring<T> {
    /// A copy with an id of its own: the two change apart from here on.
    fn clone(&self) -> Self {
        Ring {
            buffer: self.buffer.clone(),
            capacity: self.capacity,
            next: self.next,
            version: (fresh_id(), self.version.1),
        }
    }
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
            version: (fresh_id(), 0),
        }
    }

    /// The ring's id and how often it changed: equal versions are the same contents of
    /// the same ring (what a convention may cache a fit of the history under).
    pub fn version(&self) -> (u64, u64) {
        self.version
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
        self.version.1 += 1;
    }

    /// Adds `value`, replacing the oldest once full.
    pub fn push(&mut self, value: T) {
        if self.buffer.len() < self.capacity {
            self.buffer.push(value);
        } else {
            self.buffer[self.next] = value;
        }
        self.next = (self.next + 1) % self.capacity;
        self.version.1 += 1;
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

    #[test]
    fn the_version_tells_contents_and_rings_apart() {
        let mut a = Ring::with_capacity(2);
        let v0 = a.version();
        a.push(1);
        let v1 = a.version();
        assert_ne!(v0, v1);
        let b = a.clone();
        assert_ne!(a.version(), b.version());
        a.clear();
        assert_ne!(a.version(), v1);
        assert_ne!(a.version(), v0);
        assert_ne!(Ring::<u8>::with_capacity(2).version(), v0);
    }
}
