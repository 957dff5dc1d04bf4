//! Synthetic scenes shared by the benchmarks and tests.

use convey_math::{Task, Vector};

/// `n` reach goals spread over a shelf in front of a UR10 (robot base frame, metres).
pub fn shelf(n: usize) -> Vec<Task> {
    (0..n)
        .map(|i| {
            let t = i as f64 / n.max(2) as f64;
            let goal = Vector::new3(
                0.55 + 0.25 * (t * 7.0).sin().abs(),
                -0.5 + t,
                0.05 + 0.15 * (t * 3.0).cos().abs(),
            );
            Task::reach(format!("object{i}"), goal)
        })
        .collect()
}
