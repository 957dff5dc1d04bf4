//! The sub-problem in closed form when every constraint is a ball — the speed ball, a
//! reach's task region and the trust region:
//!
//! ```text
//! minimise cᵀa  subject to  ‖a − pᵢ‖ ≤ rᵢ,  i = 1..k ≤ 3
//! ```
//!
//! The optimum is a KKT point whose active constraints are some set of spheres. On
//! the intersection of `m < d` of them (a sphere of dimension `d − m`) a linear
//! function has one minimiser, in closed form; where `m = d` spheres meet in at most
//! two points, both are candidates. Every active set is enumerated and the best
//! candidate inside all the balls is the optimum: no iteration, no allocation. A
//! rail's region is not a ball; clarabel solves those, and checks this in the tests.

use super::cone_program::{SubProblem, TaskRegion};
use convey_math::Vector;

/// One ball `‖a − centre‖ ≤ radius`.
#[derive(Clone, Copy)]
struct Ball {
    centre: Vector,
    radius: f64,
}

/// The optimum when every constraint is a ball, `None` when one is not (a rail) or
/// when no candidate is feasible within the tolerance (nearly tangent balls): the
/// caller then asks clarabel.
pub fn solve(problem: &SubProblem) -> Option<Vector> {
    let dim = problem.cost.dim();
    if !(2..=3).contains(&dim) {
        return None;
    }
    let zero = Vector::zeros(dim);
    let mut balls = [Ball {
        centre: zero,
        radius: problem.v_max,
    }; 3];
    let mut count = 1;
    match problem.region {
        TaskRegion::Inactive => {}
        TaskRegion::Ball { centre, radius } => {
            balls[count] = Ball { centre, radius };
            count += 1;
        }
        TaskRegion::Rail { .. } => return None,
    }
    if let Some((centre, radius)) = problem.trust_region {
        balls[count] = Ball { centre, radius };
        count += 1;
    }
    let balls = &balls[..count];
    if balls
        .iter()
        .any(|b| b.radius.is_nan() || b.radius < 0.0 || !b.centre.is_finite())
    {
        return None;
    }
    let scale = balls
        .iter()
        .map(|b| b.radius)
        .fold(0.0, f64::max)
        .max(1e-300);
    let tolerance = 1e-9 * scale;
    // Where c vanishes every feasible point is optimal; any direction finds one.
    let cost = problem.cost;
    let descent = (-cost).normalized().unwrap_or_else(|| Vector::unit(dim, 0));
    let mut best: Option<(f64, Vector)> = None;
    let mut consider = |a: Vector| {
        if a.is_finite()
            && balls
                .iter()
                .all(|b| a.distance(&b.centre) <= b.radius + tolerance)
        {
            let value = cost.dot(&a);
            if best.is_none_or(|(v, _)| value < v) {
                best = Some((value, a));
            }
        }
    };
    for (i, bi) in balls.iter().enumerate() {
        consider(bi.centre + descent * bi.radius);
        for (j, bj) in balls.iter().enumerate().skip(i + 1) {
            let Some(circle) = Circle::of(bi, bj) else {
                continue;
            };
            if dim == 2 {
                // Two circles meet in two points.
                let across = circle.perpendicular(0);
                consider(circle.centre + across * circle.radius);
                consider(circle.centre - across * circle.radius);
            } else {
                consider(circle.lowest(&cost));
                for bk in &balls[j + 1..] {
                    for a in circle.meets(bk).into_iter().flatten() {
                        consider(a);
                    }
                }
            }
        }
    }
    best.map(|(_, a)| a)
}

/// Where two spheres meet: the points at `radius` from `centre` perpendicular to
/// `normal` (a circle in 3-D, two points in 2-D).
struct Circle {
    centre: Vector,
    normal: Vector,
    radius: f64,
}

impl Circle {
    fn of(a: &Ball, b: &Ball) -> Option<Circle> {
        let between = b.centre - a.centre;
        let distance = between.norm();
        if distance == 0.0 || distance > a.radius + b.radius {
            return None;
        }
        let normal = between * (1.0 / distance);
        // Distance from a's centre to the plane of the intersection.
        let along =
            (distance * distance + a.radius * a.radius - b.radius * b.radius) / (2.0 * distance);
        let squared = a.radius * a.radius - along * along;
        if squared.is_nan() || squared < 0.0 {
            return None;
        }
        Some(Circle {
            centre: a.centre + normal * along,
            normal,
            radius: squared.sqrt(),
        })
    }

    /// A unit vector perpendicular to the normal (`which` picks one of two in 3-D).
    fn perpendicular(&self, which: usize) -> Vector {
        let n = self.normal;
        let dim = n.dim();
        // Gram–Schmidt on the axes least aligned with the normal.
        let mut axes: [usize; 3] = [0, 1, 2];
        axes[..dim].sort_by(|&i, &j| n.get(i).abs().total_cmp(&n.get(j).abs()));
        let first = orthogonal(Vector::unit(dim, axes[0]), &[n]);
        if which == 0 {
            return first;
        }
        orthogonal(Vector::unit(dim, axes[1]), &[n, first])
    }

    /// The circle's point where `cost` is least (3-D).
    fn lowest(&self, cost: &Vector) -> Vector {
        let tangential = *cost - self.normal * cost.dot(&self.normal);
        let direction = (-tangential)
            .normalized()
            .unwrap_or_else(|| self.perpendicular(0));
        self.centre + direction * self.radius
    }

    /// The (at most two) points where the circle meets the sphere of `ball` (3-D).
    fn meets(&self, ball: &Ball) -> [Option<Vector>; 2] {
        // Points centre + r(cos φ e₁ + sin φ e₂); ‖x − p‖² = ρ² is
        // A cos φ + B sin φ = C.
        let (e1, e2) = (self.perpendicular(0), self.perpendicular(1));
        let offset = self.centre - ball.centre;
        let a = 2.0 * self.radius * offset.dot(&e1);
        let b = 2.0 * self.radius * offset.dot(&e2);
        let c = ball.radius * ball.radius - offset.norm_squared() - self.radius * self.radius;
        let reach = (a * a + b * b).sqrt();
        if reach == 0.0 || c.abs() > reach {
            return [None, None];
        }
        let (phase, spread) = (b.atan2(a), (c / reach).acos());
        let point = |phi: f64| self.centre + (e1 * phi.cos() + e2 * phi.sin()) * self.radius;
        [Some(point(phase + spread)), Some(point(phase - spread))]
    }
}

/// `v` with its components along the (orthonormal) `basis` removed, normalised.
fn orthogonal(v: Vector, basis: &[Vector]) -> Vector {
    let mut w = v;
    for b in basis {
        w = w - *b * w.dot(b);
    }
    w.normalized().unwrap_or(v)
}

#[cfg(test)]
mod tests {
    use super::super::cone_program::tests::lens;
    use super::super::cone_program::{ConeProgram, SubSolution};
    use super::*;
    use proptest::prelude::*;

    fn vector(dim: usize, values: &[f64]) -> Vector {
        Vector::from_slice(&values[..dim]).unwrap()
    }

    #[test]
    fn the_lens_between_two_unit_circles() {
        let Some(a) = solve(&lens()) else {
            panic!("not solved")
        };
        assert!(
            (a - Vector::new2(0.5, 0.75f64.sqrt())).norm() < 1e-12,
            "{a:?}"
        );
    }

    #[test]
    fn the_lowest_point_where_three_spheres_meet() {
        // No pair's lowest point lies in the third ball: the optimum is where all
        // three spheres meet, x = 0.5, y = 0.24375, z = −√(0.75 − y²).
        let problem = SubProblem {
            cost: Vector::from([0.0, 0.0, 1.0]),
            v_max: 1.0,
            region: TaskRegion::Ball {
                centre: Vector::from([1.0, 0.0, 0.0]),
                radius: 1.0,
            },
            trust_region: Some((Vector::from([0.5, 0.8, 0.0]), 1.0)),
        };
        let Some(a) = solve(&problem) else {
            panic!("not solved")
        };
        let y = 0.24375;
        let expected = Vector::from([0.5, y, -(0.75f64 - y * y).sqrt()]);
        assert!((a - expected).norm() < 1e-12, "{a:?}");
    }

    #[test]
    fn rails_are_left_to_clarabel() {
        let problem = SubProblem {
            cost: Vector::new2(-1.0, 0.0),
            v_max: 1.0,
            region: TaskRegion::Rail {
                centre: Vector::new2(0.0, 0.0),
                axis: Vector::new2(1.0, 0.0),
                radius: 1.0,
            },
            trust_region: None,
        };
        assert!(solve(&problem).is_none());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// The closed form and clarabel agree on the optimum's cost, and the closed
        /// form's point is feasible, over random balls in 2-D and 3-D.
        #[test]
        fn agrees_with_clarabel(
            dim in 2usize..=3,
            cost in prop::array::uniform3(-1.0f64..1.0),
            v_max in 0.1f64..2.0,
            region in prop::option::of((prop::array::uniform3(-2.0f64..2.0), 0.05f64..3.0)),
            trust in prop::option::of((prop::array::uniform3(-1.0f64..1.0), 0.01f64..1.5)),
        ) {
            let problem = SubProblem {
                cost: vector(dim, &cost),
                v_max,
                region: region.map_or(TaskRegion::Inactive, |(c, radius)| TaskRegion::Ball {
                    centre: vector(dim, &c),
                    radius,
                }),
                trust_region: trust.map(|(c, r)| (vector(dim, &c), r)),
            };
            let clarabel = ConeProgram::new().solve_with_clarabel(&problem);
            let closed = solve(&problem);
            match (closed, clarabel) {
                (Some(a), SubSolution::Solved(b)) => {
                    let (ca, cb) = (problem.cost.dot(&a), problem.cost.dot(&b));
                    prop_assert!(
                        (ca - cb).abs() <= 1e-6 * (1.0 + problem.cost.norm()),
                        "closed {a:?} ({ca}) vs clarabel {b:?} ({cb})"
                    );
                    prop_assert!(a.norm() <= v_max * (1.0 + 1e-8));
                    prop_assert!(problem.region.contains(&a, 1e-8));
                    if let Some((c, r)) = problem.trust_region {
                        prop_assert!(a.distance(&c) <= r * (1.0 + 1e-8));
                    }
                }
                // Empty intersection: clarabel finds nothing either.
                (None, SubSolution::Failed) => {}
                (Some(a), SubSolution::Failed) => {
                    // Clarabel gave up where a feasible optimum exists; accept only a
                    // truly feasible point.
                    prop_assert!(a.norm() <= v_max * (1.0 + 1e-8));
                    prop_assert!(problem.region.contains(&a, 1e-8));
                }
                (None, SubSolution::Solved(b)) => {
                    // Clarabel found a point: the balls must nearly touch there.
                    let slack = [
                        b.norm() - v_max,
                        match problem.region {
                            TaskRegion::Ball { centre, radius } => b.distance(&centre) - radius,
                            _ => -1.0,
                        },
                        problem.trust_region.map_or(-1.0, |(c, r)| b.distance(&c) - r),
                    ];
                    prop_assert!(
                        slack.iter().filter(|s| **s > -1e-6).count() >= 2,
                        "closed form found nothing, clarabel {b:?} well inside: {slack:?}"
                    );
                }
            }
        }
    }
}
