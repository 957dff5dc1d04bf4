//! The convex sub-problem of the revealing optimiser, solved with clarabel:
//!
//! ```text
//! minimise  cᵀa   subject to  ‖a‖ ≤ v_max                (speed ball)
//!                             task region of θ*           (V − Q ≤ ε, convex)
//!                             ‖a − centre‖ ≤ Δ            (trust region, optional)
//! ```
//!
//! in action space. When every constraint is a ball (no rail) `ball_program` solves it
//! in closed form instead. The solver is built once per problem *structure* (dimension, kind
//! of task region, rail axis, trust region or not); when only numbers change from one
//! call to the next the existing solver's `q` and `b` are updated in place.

use clarabel::algebra::CscMatrix;
use clarabel::solver::{
    DefaultSettings, DefaultSettingsBuilder, DefaultSolver, IPSolver, SolverStatus,
    SupportedConeT::{self, NonnegativeConeT, SecondOrderConeT},
};
use convey_math::{MAX_DIM, Vector};

/// The task region `{a : c_θ*(s + dt·a) ≤ level}` expressed in action space.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum TaskRegion {
    /// The constraint cannot bind anywhere in the speed ball.
    Inactive,
    /// `‖a − centre‖ ≤ radius`.
    Ball { centre: Vector, radius: f64 },
    /// `‖P(a − centre)‖ + |u·(a − centre)| ≤ radius` with `P = I − uuᵀ`.
    Rail {
        centre: Vector,
        axis: Vector,
        radius: f64,
    },
}

impl TaskRegion {
    /// Whether `a` lies in the region (with a relative tolerance for solver output).
    #[cfg(test)]
    pub fn contains(&self, a: &Vector, tolerance: f64) -> bool {
        match *self {
            TaskRegion::Inactive => true,
            TaskRegion::Ball { centre, radius } => a.distance(&centre) <= radius + tolerance,
            TaskRegion::Rail {
                centre,
                axis,
                radius,
            } => {
                let d = *a - centre;
                let along = d.dot(&axis);
                (d - axis * along).norm() + along.abs() <= radius + tolerance
            }
        }
    }
}

/// One convex sub-problem.
#[derive(Clone, Copy, Debug)]
pub struct SubProblem {
    pub cost: Vector,
    pub v_max: f64,
    pub region: TaskRegion,
    /// `(centre, Δ)` of the trust region, if any.
    pub trust_region: Option<(Vector, f64)>,
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum RegionKind {
    Inactive,
    Ball,
    Rail([u64; MAX_DIM]),
}

#[derive(Clone, Copy, Debug, PartialEq)]
struct Structure {
    dim: usize,
    region: RegionKind,
    trust_region: bool,
}

impl Structure {
    fn of(p: &SubProblem) -> Self {
        let region = match p.region {
            TaskRegion::Inactive => RegionKind::Inactive,
            TaskRegion::Ball { .. } => RegionKind::Ball,
            TaskRegion::Rail { axis, .. } => {
                let mut bits = [0u64; MAX_DIM];
                for (b, x) in bits.iter_mut().zip(axis.as_slice()) {
                    *b = x.to_bits();
                }
                RegionKind::Rail(bits)
            }
        };
        Structure {
            dim: p.cost.dim(),
            region,
            trust_region: p.trust_region.is_some(),
        }
    }

    /// Variables: the action, plus the auxiliary `w ≥ |u·(a − centre)|` for a rail.
    fn variables(&self) -> usize {
        self.dim + matches!(self.region, RegionKind::Rail(_)) as usize
    }
}

/// Outcome of one sub-problem.
#[derive(Clone, Copy, Debug)]
pub enum SubSolution {
    /// The optimum of the sub-problem.
    Solved(Vector),
    /// The solver reached no usable solution; the caller skips the sub-problem.
    Failed,
}

pub struct ConeProgram {
    solver: Option<(Structure, DefaultSolver<f64>)>,
    q: Vec<f64>,
    b: Vec<f64>,
    /// Number of sub-problems solved, and how many needed a new clarabel solver.
    pub solves: u64,
    pub rebuilds: u64,
    /// Every sub-problem through clarabel (the benchmark's baseline, cross-checks).
    pub clarabel_only: bool,
}

impl Default for ConeProgram {
    fn default() -> Self {
        Self::new()
    }
}

fn settings() -> DefaultSettings<f64> {
    DefaultSettingsBuilder::default()
        .verbose(false)
        .presolve_enable(false)
        // Iterative refinement costs a third of the solve time on these tiny
        // problems; the result is made exactly feasible by the caller anyway.
        .iterative_refinement_enable(false)
        .max_iter(60)
        .build()
        .unwrap_or_default()
}

impl ConeProgram {
    pub fn new() -> Self {
        ConeProgram {
            solver: None,
            q: Vec::with_capacity(MAX_DIM + 1),
            b: Vec::with_capacity(4 * (MAX_DIM + 1)),
            solves: 0,
            rebuilds: 0,
            clarabel_only: false,
        }
    }

    /// The sub-problem's optimum: in closed form when every constraint is a ball
    /// (unless [`ConeProgram::clarabel_only`]), else by clarabel.
    pub fn solve(&mut self, problem: &SubProblem) -> SubSolution {
        if !self.clarabel_only
            && let Some(a) = super::ball_program::solve(problem)
        {
            self.solves += 1;
            return SubSolution::Solved(a);
        }
        self.solve_with_clarabel(problem)
    }

    /// The sub-problem's optimum by clarabel, whatever its constraints.
    pub fn solve_with_clarabel(&mut self, problem: &SubProblem) -> SubSolution {
        let structure = Structure::of(problem);
        self.fill_vectors(problem, &structure);
        self.solves += 1;
        let reuse = matches!(&self.solver, Some((s, _)) if *s == structure);
        if reuse {
            let Some((_, solver)) = self.solver.as_mut() else {
                unreachable!()
            };
            if solver.update_q(&self.q).is_err() || solver.update_b(&self.b).is_err() {
                self.solver = None;
            }
        }
        if self.solver.is_none() || !reuse {
            self.rebuilds += 1;
            let (a, cones) = constraint_matrix(problem, &structure);
            let n = structure.variables();
            let p = CscMatrix::zeros((n, n));
            match DefaultSolver::new(&p, &self.q, &a, &self.b, &cones, settings()) {
                Ok(solver) => self.solver = Some((structure, solver)),
                Err(_) => return SubSolution::Failed,
            }
        }
        let Some((_, solver)) = self.solver.as_mut() else {
            return SubSolution::Failed;
        };
        solver.solve();
        match solver.solution.status {
            SolverStatus::Solved | SolverStatus::AlmostSolved => {
                let x = &solver.solution.x[..structure.dim];
                match Vector::from_slice(x) {
                    Ok(a) if a.is_finite() => SubSolution::Solved(a),
                    _ => SubSolution::Failed,
                }
            }
            _ => SubSolution::Failed,
        }
    }

    /// Writes `q` and `b` for the layout of [`constraint_matrix`].
    fn fill_vectors(&mut self, p: &SubProblem, structure: &Structure) {
        let d = structure.dim;
        self.q.clear();
        self.q.extend_from_slice(p.cost.as_slice());
        self.b.clear();
        // Speed ball: s = [v_max; a].
        self.b.push(p.v_max);
        self.b.extend(std::iter::repeat_n(0.0, d));
        match p.region {
            TaskRegion::Inactive => {}
            TaskRegion::Ball { centre, radius } => {
                // s = [radius; a − centre].
                self.b.push(radius);
                self.b.extend(centre.as_slice().iter().map(|c| -c));
            }
            TaskRegion::Rail {
                centre,
                axis,
                radius,
            } => {
                self.q.push(0.0);
                // s₁ = w − u·(a − c) ≥ 0, s₂ = w + u·(a − c) ≥ 0.
                let uc = axis.dot(&centre);
                self.b.push(uc);
                self.b.push(-uc);
                // s = [radius − w; P(a − c)].
                self.b.push(radius);
                let pc = centre - axis * uc;
                self.b.extend(pc.as_slice().iter().map(|c| -c));
            }
        }
        if let Some((centre, delta)) = p.trust_region {
            self.b.push(delta);
            self.b.extend(centre.as_slice().iter().map(|c| -c));
        }
    }
}

/// Builds `A` (rows as in [`ConeProgram::fill_vectors`]) and the cone list; clarabel's
/// convention is `s = b − A·z ∈ K`.
fn constraint_matrix(
    p: &SubProblem,
    structure: &Structure,
) -> (CscMatrix<f64>, Vec<SupportedConeT<f64>>) {
    let d = structure.dim;
    let n = structure.variables();
    let mut rows: Vec<Vec<f64>> = Vec::new();
    let mut cones = Vec::new();
    let push_negated_identity_soc = |rows: &mut Vec<Vec<f64>>| {
        rows.push(vec![0.0; n]);
        for i in 0..d {
            let mut r = vec![0.0; n];
            r[i] = -1.0;
            rows.push(r);
        }
    };
    push_negated_identity_soc(&mut rows);
    cones.push(SecondOrderConeT(d + 1));
    match p.region {
        TaskRegion::Inactive => {}
        TaskRegion::Ball { .. } => {
            push_negated_identity_soc(&mut rows);
            cones.push(SecondOrderConeT(d + 1));
        }
        TaskRegion::Rail { axis, .. } => {
            let u = axis.as_slice();
            let mut r1 = vec![0.0; n];
            let mut r2 = vec![0.0; n];
            for i in 0..d {
                r1[i] = u[i];
                r2[i] = -u[i];
            }
            r1[d] = -1.0;
            r2[d] = -1.0;
            rows.push(r1);
            rows.push(r2);
            cones.push(NonnegativeConeT(2));
            let mut head = vec![0.0; n];
            head[d] = 1.0;
            rows.push(head);
            for i in 0..d {
                let mut r = vec![0.0; n];
                for j in 0..d {
                    let projection = if i == j { 1.0 } else { 0.0 } - u[i] * u[j];
                    r[j] = -projection;
                }
                rows.push(r);
            }
            cones.push(SecondOrderConeT(d + 1));
        }
    }
    if p.trust_region.is_some() {
        push_negated_identity_soc(&mut rows);
        cones.push(SecondOrderConeT(d + 1));
    }
    // Keep structural zeros: the sparsity pattern must not depend on the numbers.
    let m = rows.len();
    let mut colptr = Vec::with_capacity(n + 1);
    let mut rowval = Vec::with_capacity(m * n);
    let mut nzval = Vec::with_capacity(m * n);
    colptr.push(0);
    for j in 0..n {
        for (i, row) in rows.iter().enumerate() {
            rowval.push(i);
            nzval.push(row[j]);
        }
        colptr.push(rowval.len());
    }
    (CscMatrix::new(m, n, colptr, rowval, nzval), cones)
}

#[cfg(test)]
pub(super) mod tests {
    use super::*;

    /// Up (−y cost) over the lens between the unit circles at 0 and (1, 0).
    pub fn lens() -> SubProblem {
        SubProblem {
            cost: Vector::new2(0.0, -1.0),
            v_max: 1.0,
            region: TaskRegion::Ball {
                centre: Vector::new2(1.0, 0.0),
                radius: 1.0,
            },
            trust_region: None,
        }
    }

    #[test]
    fn linear_objective_over_intersection_of_balls() {
        let mut program = ConeProgram::new();
        let problem = lens();
        let SubSolution::Solved(a) = program.solve_with_clarabel(&problem) else {
            panic!("not solved")
        };
        // Highest point of the lens between the unit circles at 0 and (1, 0).
        assert!(
            (a - Vector::new2(0.5, 0.75f64.sqrt())).norm() < 1e-6,
            "{a:?}"
        );
        // Same structure, new numbers: updated in place, not rebuilt.
        let moved = SubProblem {
            cost: Vector::new2(0.0, 1.0),
            ..problem
        };
        let SubSolution::Solved(b) = program.solve_with_clarabel(&moved) else {
            panic!("not solved")
        };
        assert!(
            (b - Vector::new2(0.5, -0.75f64.sqrt())).norm() < 1e-6,
            "{b:?}"
        );
        assert_eq!(program.rebuilds, 1);
    }

    #[test]
    fn rail_region_and_trust_region() {
        let mut program = ConeProgram::new();
        let axis = Vector::new2(1.0, 0.0);
        let problem = SubProblem {
            cost: Vector::new2(-1.0, 0.0),
            v_max: 10.0,
            region: TaskRegion::Rail {
                centre: Vector::new2(0.0, 0.0),
                axis,
                radius: 1.0,
            },
            trust_region: Some((Vector::new2(0.0, 0.0), 0.5)),
        };
        let SubSolution::Solved(a) = program.solve(&problem) else {
            panic!("not solved")
        };
        assert!((a - Vector::new2(0.5, 0.0)).norm() < 1e-6, "{a:?}");
        let wide = SubProblem {
            trust_region: Some((Vector::new2(0.0, 0.0), 5.0)),
            ..problem
        };
        let SubSolution::Solved(a) = program.solve(&wide) else {
            panic!("not solved")
        };
        // The L1-like rail region's extreme point along +x.
        assert!((a - Vector::new2(1.0, 0.0)).norm() < 1e-6, "{a:?}");
        assert!(problem.region.contains(&a, 1e-6));
    }
}
