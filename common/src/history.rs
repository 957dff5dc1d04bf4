//! A fixed-capacity ring buffer of the most recent human inputs, for conventions that
//! read a window of the input history (the amplitude convention). Allocates once.

use crate::vector::Vector;

#[derive(Clone, Debug)]
pub struct InputHistory {
    buffer: Vec<Vector>,
    capacity: usize,
    next: usize,
    len: usize,
}

impl InputHistory {
    pub fn with_capacity(capacity: usize) -> Self {
        let capacity = capacity.max(1);
        InputHistory {
            buffer: Vec::with_capacity(capacity),
            capacity,
            next: 0,
            len: 0,
        }
    }

    pub fn len(&self) -> usize {
        self.len
    }

    pub fn is_empty(&self) -> bool {
        self.len == 0
    }

    pub fn clear(&mut self) {
        self.buffer.clear();
        self.next = 0;
        self.len = 0;
    }

    pub fn push(&mut self, input: Vector) {
        if self.buffer.len() < self.capacity {
            self.buffer.push(input);
        } else {
            self.buffer[self.next] = input;
        }
        self.next = (self.next + 1) % self.capacity;
        self.len = (self.len + 1).min(self.capacity);
    }

    /// The newest `n` inputs (fewer if not yet recorded), newest first.
    pub fn recent(&self, n: usize) -> impl Iterator<Item = &Vector> {
        let count = n.min(self.len);
        (0..count).map(move |k| {
            let idx = (self.next + self.capacity - 1 - k) % self.capacity;
            &self.buffer[idx]
        })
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
}
