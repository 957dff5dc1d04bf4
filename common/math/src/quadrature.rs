//! Numerical integration used to normalise conventions over the continuous speed ball:
//! Gauss–Legendre rules, a streaming log-sum-exp, and log-space integrals over balls.
//! All integrals are evaluated as `log ∫ exp(h)` so that large rationality
//! coefficients neither overflow nor underflow.

use crate::vector::Vector;
use std::f64::consts::{FRAC_PI_2, PI, TAU};
use std::sync::OnceLock;

/// Nodes and weights of an `N`-point Gauss–Legendre rule on [−1, 1].
pub struct GaussLegendre<const N: usize> {
    /// The nodes on [−1, 1].
    pub nodes: [f64; N],
    /// The weights of the nodes.
    pub weights: [f64; N],
}

impl<const N: usize> GaussLegendre<N> {
    fn compute() -> Self {
        let mut nodes = [0.0; N];
        let mut weights = [0.0; N];
        for i in 0..N {
            // Newton iteration on P_N from the Chebyshev-like initial guess.
            let mut x = (PI * (i as f64 + 0.75) / (N as f64 + 0.5)).cos();
            let mut derivative = 0.0;
            for _ in 0..100 {
                let (mut p0, mut p1) = (1.0, x);
                for k in 2..=N {
                    let k = k as f64;
                    let p2 = ((2.0 * k - 1.0) * x * p1 - (k - 1.0) * p0) / k;
                    p0 = p1;
                    p1 = p2;
                }
                derivative = N as f64 * (x * p1 - p0) / (x * x - 1.0);
                let dx = p1 / derivative;
                x -= dx;
                if dx.abs() < 1e-16 {
                    break;
                }
            }
            nodes[i] = x;
            weights[i] = 2.0 / ((1.0 - x * x) * derivative * derivative);
        }
        GaussLegendre { nodes, weights }
    }
}

/// The 48-point rule, computed once.
pub fn gauss_legendre_48() -> &'static GaussLegendre<48> {
    static RULE: OnceLock<GaussLegendre<48>> = OnceLock::new();
    RULE.get_or_init(GaussLegendre::compute)
}

/// The 16-point rule, computed once (inner dimensions of ball cubature).
pub fn gauss_legendre_16() -> &'static GaussLegendre<16> {
    static RULE: OnceLock<GaussLegendre<16>> = OnceLock::new();
    RULE.get_or_init(GaussLegendre::compute)
}

/// Accumulates `log Σ wᵢ·exp(hᵢ)` in one pass without overflow.
#[derive(Clone, Copy, Debug)]
pub struct LogSumExp {
    max: f64,
    sum: f64,
}

impl Default for LogSumExp {
    fn default() -> Self {
        LogSumExp {
            max: f64::NEG_INFINITY,
            sum: 0.0,
        }
    }
}

impl LogSumExp {
    /// Adds `weight·exp(log_value)`; weights must be ≥ 0.
    pub fn add(&mut self, log_value: f64, weight: f64) {
        if weight <= 0.0 || log_value == f64::NEG_INFINITY {
            return;
        }
        if log_value > self.max {
            self.sum = self.sum * (self.max - log_value).exp() + weight;
            self.max = log_value;
        } else {
            self.sum += weight * (log_value - self.max).exp();
        }
    }

    /// `log Σ exp(x)` of everything added (−∞ for nothing).
    pub fn value(&self) -> f64 {
        if self.sum > 0.0 {
            self.max + self.sum.ln()
        } else {
            f64::NEG_INFINITY
        }
    }
}

/// `log Σ exp(xᵢ)` of a slice.
pub fn log_sum_exp(values: &[f64]) -> f64 {
    let mut acc = LogSumExp::default();
    for &v in values {
        acc.add(v, 1.0);
    }
    acc.value()
}

/// Adds `∫_lo^hi exp(h(x)) dx` to `acc`, using the substitution
/// `x = mid + half·sin(πt/2)` so that square-root behaviour at either end (where a
/// sphere starts or stops cutting a ball) is integrated accurately.
pub fn add_interval(acc: &mut LogSumExp, lo: f64, hi: f64, mut h: impl FnMut(f64) -> f64) {
    if hi <= lo {
        return;
    }
    let mid = 0.5 * (lo + hi);
    let half = 0.5 * (hi - lo);
    let rule = gauss_legendre_48();
    for (t, w) in rule.nodes.iter().zip(&rule.weights) {
        let x = mid + half * (FRAC_PI_2 * t).sin();
        let jacobian = half * FRAC_PI_2 * (FRAC_PI_2 * t).cos();
        acc.add(h(x), w * jacobian);
    }
}

/// Surface area of the unit sphere S^{d−1} in `d` dimensions (d = 1, 2, 3).
pub fn unit_sphere_area(dim: usize) -> f64 {
    match dim {
        1 => 2.0,
        2 => TAU,
        _ => 2.0 * TAU,
    }
}

/// Volume of the `d`-ball of radius `r` (d = 0 .. 3; d = 0 is a point).
pub fn ball_volume(dim: usize, r: f64) -> f64 {
    match dim {
        0 => 1.0,
        1 => 2.0 * r,
        2 => PI * r * r,
        _ => 4.0 / 3.0 * PI * r * r * r,
    }
}

/// Fraction of the sphere of radius `rho` around `g` that lies inside the ball of
/// radius `r` around `s`, where `‖s − g‖ = dist`.
fn sphere_fraction_inside(dim: usize, rho: f64, dist: f64, r: f64) -> f64 {
    if rho + dist <= r {
        return 1.0;
    }
    if rho >= dist + r || rho <= dist - r || dist == 0.0 {
        return 0.0;
    }
    if dim == 1 {
        // The two points g ± ρ: the one toward s is |dist − ρ| from s, the other dist + ρ.
        let near = ((dist - rho).abs() <= r) as u8 as f64;
        let far = ((dist + rho) <= r) as u8 as f64;
        return 0.5 * (near + far);
    }
    let cos_alpha = ((rho * rho + dist * dist - r * r) / (2.0 * rho * dist)).clamp(-1.0, 1.0);
    match dim {
        2 => cos_alpha.acos() / PI,
        _ => 0.5 * (1.0 - cos_alpha),
    }
}

/// `log ∫_{‖x − s‖ ≤ r} exp(−β‖x − g‖) dx`, by integrating over spheres around `g`.
pub fn log_ball_integral_exp_neg_distance(s: &Vector, r: f64, g: &Vector, beta: f64) -> f64 {
    let dim = s.dim();
    let dist = s.distance(g);
    if dim == 3 {
        return log_ball_integral_exp_neg_distance_3d(dist, r, beta);
    }
    let area = unit_sphere_area(dim);
    let radial = |rho: f64| -> f64 {
        let frac = sphere_fraction_inside(dim, rho, dist, r);
        if frac <= 0.0 || rho <= 0.0 && dim > 1 {
            return f64::NEG_INFINITY;
        }
        -beta * rho + (area * frac * rho.powi(dim as i32 - 1)).ln()
    };
    let mut acc = LogSumExp::default();
    if dist < r {
        add_interval(&mut acc, 0.0, r - dist, radial);
        add_interval(&mut acc, r - dist, r + dist, radial);
    } else {
        add_interval(&mut acc, dist - r, dist + r, radial);
    }
    acc.value()
}

/// The 3-D case in closed-form shape: the area of the sphere of radius ρ around `g`
/// inside the ball is `4πρ²` while the sphere is wholly inside, and
/// `(π/D)·ρ·(r² − (ρ − D)²)` while it cuts the boundary. Both integrands are a
/// polynomial times `e^{−βρ}`, so a plain Gauss rule is accurate and needs one `exp`
/// per node.
fn log_ball_integral_exp_neg_distance_3d(dist: f64, r: f64, beta: f64) -> f64 {
    fn piece(lo: f64, hi: f64, beta: f64, mut poly: impl FnMut(f64) -> f64) -> f64 {
        if hi <= lo {
            return f64::NEG_INFINITY;
        }
        let (mid, half) = (0.5 * (lo + hi), 0.5 * (hi - lo));
        let mut sum = 0.0;
        let mut add = |t: f64, w: f64| {
            let rho = mid + half * t;
            sum += w * poly(rho) * (-beta * (rho - lo)).exp();
        };
        if beta * (hi - lo) <= 8.0 {
            let rule = gauss_legendre_16();
            rule.nodes
                .iter()
                .zip(&rule.weights)
                .for_each(|(t, w)| add(*t, *w));
        } else {
            let rule = gauss_legendre_48();
            rule.nodes
                .iter()
                .zip(&rule.weights)
                .for_each(|(t, w)| add(*t, *w));
        }
        if sum > 0.0 {
            -beta * lo + (half * sum).ln()
        } else {
            f64::NEG_INFINITY
        }
    }
    let mut acc = LogSumExp::default();
    if dist < r {
        acc.add(piece(0.0, r - dist, beta, |rho| 4.0 * PI * rho * rho), 1.0);
    }
    if dist > 0.0 {
        let cut = |rho: f64| (PI / dist) * rho * (r * r - (rho - dist).powi(2)).max(0.0);
        acc.add(piece((dist - r).abs(), dist + r, beta, cut), 1.0);
    }
    acc.value()
}

/// Exponentially scaled modified Bessel function `e^{−x}·I₀(x)` for x ≥ 0
/// (Abramowitz & Stegun 9.8.1–9.8.2, relative error below 2e-7).
fn bessel_i0_scaled(x: f64) -> f64 {
    if x <= 3.75 {
        let t = (x / 3.75).powi(2);
        let i0 = 1.0
            + t * (3.515_622_9
                + t * (3.089_942_4
                    + t * (1.206_749_2 + t * (0.265_973_2 + t * (0.036_076_8 + t * 0.004_581_3)))));
        i0 * (-x).exp()
    } else {
        let t = 3.75 / x;
        let poly = 0.398_942_28
            + t * (0.013_285_92
                + t * (0.002_253_19
                    + t * (-0.001_575_65
                        + t * (0.009_162_81
                            + t * (-0.020_577_06
                                + t * (0.026_355_37 + t * (-0.016_476_33 + t * 0.003_923_77)))))));
        poly / x.sqrt()
    }
}

/// `log ∫_{S^{d−1}} exp(β·cos∠(u, w)) du` for a fixed unit `w` (β ≥ 0).
pub fn log_sphere_integral_exp_cos(dim: usize, beta: f64) -> f64 {
    let beta = beta.max(0.0);
    match dim {
        // Two directions, cos = ±1.
        1 => beta + (1.0 + (-2.0 * beta).exp()).ln(),
        2 => TAU.ln() + beta + bessel_i0_scaled(beta).ln(),
        _ => {
            if beta < 1e-12 {
                (2.0 * TAU).ln()
            } else {
                TAU.ln() + beta + (-(-2.0 * beta).exp_m1() / beta).ln()
            }
        }
    }
}

/// `log ∫_{‖a‖ ≤ r} exp(h(a)) da` by product Gauss rules in polar/spherical
/// coordinates. Accurate for smooth `h`; used where no special structure helps.
pub fn log_ball_integral(dim: usize, r: f64, mut h: impl FnMut(&Vector) -> f64) -> f64 {
    let radial = gauss_legendre_48();
    let inner = gauss_legendre_16();
    let mut acc = LogSumExp::default();
    match dim {
        1 => {
            for (t, w) in radial.nodes.iter().zip(&radial.weights) {
                let a = Vector::from_slice(&[r * t]).unwrap_or(Vector::zeros(1));
                acc.add(h(&a), w * r);
            }
        }
        2 => {
            const ANGLES: usize = 64;
            for (t, w) in radial.nodes.iter().zip(&radial.weights) {
                let rho = 0.5 * r * (t + 1.0);
                let wr = w * 0.5 * r * rho * TAU / ANGLES as f64;
                for k in 0..ANGLES {
                    let phi = TAU * k as f64 / ANGLES as f64;
                    acc.add(h(&Vector::new2(rho * phi.cos(), rho * phi.sin())), wr);
                }
            }
        }
        _ => {
            const AZIMUTHS: usize = 32;
            for (t, w) in inner.nodes.iter().zip(&inner.weights) {
                let rho = 0.5 * r * (t + 1.0);
                for (c, wc) in inner.nodes.iter().zip(&inner.weights) {
                    let sin = (1.0 - c * c).sqrt();
                    let weight = w * 0.5 * r * rho * rho * wc * TAU / AZIMUTHS as f64;
                    for k in 0..AZIMUTHS {
                        let phi = TAU * k as f64 / AZIMUTHS as f64;
                        let a = Vector::new3(rho * sin * phi.cos(), rho * sin * phi.sin(), rho * c);
                        acc.add(h(&a), weight);
                    }
                }
            }
        }
    }
    acc.value()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn gauss_legendre_integrates_polynomials_exactly() {
        let rule = gauss_legendre_48();
        let sum: f64 = rule.weights.iter().sum();
        assert!((sum - 2.0).abs() < 1e-13);
        let x4: f64 = rule
            .nodes
            .iter()
            .zip(&rule.weights)
            .map(|(x, w)| w * x.powi(4))
            .sum();
        assert!((x4 - 0.4).abs() < 1e-13);
    }

    #[test]
    fn ball_integral_of_one_is_volume() {
        for dim in 1..=3 {
            let got = log_ball_integral(dim, 0.7, |_| 0.0).exp();
            assert!(
                (got - ball_volume(dim, 0.7)).abs() < 1e-10,
                "dim {dim}: {got}"
            );
            let s = Vector::from_slice(&[0.1, -0.2, 0.3][..dim]).unwrap();
            let g = Vector::from_slice(&[1.0, 0.0, 0.0][..dim]).unwrap();
            let got = log_ball_integral_exp_neg_distance(&s, 0.7, &g, 0.0).exp();
            assert!(
                (got / ball_volume(dim, 0.7) - 1.0).abs() < 1e-6,
                "dim {dim}: {got}"
            );
        }
    }

    /// Midpoint-rule reference over a fine grid of the ball.
    fn brute_force_log_integral(dim: usize, r: f64, h: impl Fn(&Vector) -> f64) -> f64 {
        let n: usize = match dim {
            1 => 200_000,
            2 => 1200,
            _ => 160,
        };
        let step = 2.0 * r / n as f64;
        let mut acc = LogSumExp::default();
        let cell = step.powi(dim as i32);
        let mut idx = vec![0usize; dim];
        loop {
            let coords: Vec<f64> = idx.iter().map(|&i| -r + (i as f64 + 0.5) * step).collect();
            let a = Vector::from_slice(&coords).unwrap();
            if a.norm() <= r {
                acc.add(h(&a), cell);
            }
            let mut k = 0;
            loop {
                idx[k] += 1;
                if idx[k] < n {
                    break;
                }
                idx[k] = 0;
                k += 1;
                if k == dim {
                    return acc.value();
                }
            }
        }
    }

    #[test]
    fn radial_formula_matches_brute_force() {
        for dim in 1..=3 {
            for &(dist, beta) in &[(0.0, 5.0), (0.3, 20.0), (2.0, 20.0), (0.05, 60.0)] {
                let s = Vector::zeros(dim);
                let g = Vector::unit(dim, 0) * dist;
                let r = 0.5;
                let radial = log_ball_integral_exp_neg_distance(&s, r, &g, beta);
                let reference = brute_force_log_integral(dim, r, |a| -beta * (s + *a).distance(&g));
                assert!(
                    (radial - reference).abs() < 2e-3,
                    "dim {dim} dist {dist} beta {beta}: {radial} vs {reference}"
                );
            }
        }
        // Sharply peaked (β = 200) at the centre: closed form in 3-D,
        // ∫_0^r 4πρ²e^{−βρ}dρ = (8π/β³)(1 − e^{−βr}(1 + βr + (βr)²/2)).
        let (beta, r) = (200.0f64, 0.5f64);
        let exact = (8.0 * PI / beta.powi(3)
            * (1.0 - (-beta * r).exp() * (1.0 + beta * r + (beta * r).powi(2) / 2.0)))
            .ln();
        let s = Vector::zeros(3);
        let radial = log_ball_integral_exp_neg_distance(&s, r, &s, beta);
        assert!((radial - exact).abs() < 1e-6, "{radial} vs {exact}");
    }

    #[test]
    fn sphere_integral_of_exp_cos_matches_cubature() {
        for dim in 1..=3 {
            for &beta in &[0.0, 1.0, 8.0, 20.0] {
                let w = Vector::unit(dim, 0);
                let closed = log_sphere_integral_exp_cos(dim, beta) - (dim as f64).ln();
                // ∫_ball exp(β cos) = (1/d)·∫_sphere exp(β cos) for the unit ball.
                let cubature = log_ball_integral(dim, 1.0, |a| {
                    a.normalized().map(|u| beta * u.dot(&w)).unwrap_or(0.0)
                });
                assert!(
                    (closed - cubature).abs() < 1e-3,
                    "dim {dim} beta {beta}: {closed} vs {cubature}"
                );
            }
        }
    }

    #[test]
    fn log_sum_exp_is_stable() {
        assert!((log_sum_exp(&[1000.0, 1000.0]) - (1000.0 + 2f64.ln())).abs() < 1e-12);
        assert_eq!(log_sum_exp(&[]), f64::NEG_INFINITY);
    }
}
