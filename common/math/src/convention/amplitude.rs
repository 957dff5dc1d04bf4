//! Amplitude convention (the paper's part 3, its "sinusoidal" convention): the task
//! is told by how widely the operator wiggles the stick left and right — small for the
//! drawer, large for the soup can.
//!
//! The operator's lateral input `ℓ = a·u` is modelled as a sinusoid of the task's peak
//! amplitude `A_θ` and the convention's period. Each input is scored once, against
//! what the sinusoid predicts for it from the inputs *before* it:
//! `π(a | history, θ) ∝ exp(−β·(ℓ − A_θ·sin φ̂)²)`, with β in 1/(m/s)². The phase φ̂ is
//! fitted to the previous `window` lateral inputs (a least-squares sinusoid of the
//! convention's period, advanced by one step). The phase does not depend on θ, so
//! overlapping windows count no input twice: at the wiggle's peaks the predictions of
//! the tasks differ most and so does the evidence, near its zero crossings they agree
//! and there is none.
//!
//! **Not wiggling is no evidence.** The fit has a constant term, which takes up a
//! steady sideways push, and it needs half a period of inputs — the least over which
//! a wiggle and a steady push look different. Until then, and while the window carries
//! no oscillation — its fitted amplitude below a quarter of the smallest task's, or
//! the sinusoid explaining too little beyond the residual noise to tell it from a
//! hand's noise (an F test) — every task predicts the same input, so the input tells
//! the tasks apart no more than an idle stick does: neither a straight push nor a
//! diagonal one is a wiggle, nor a push with a hand's noise in it. (An
//! earlier version let the phase run with the clock there, which made a straight
//! push strong evidence for the drawer; and without the constant, a diagonal push's
//! steady sideways part read as a wiggle of that size.)
//!
//! **The robot shows each task's own wiggle** ([`Convention::demonstration`]): `A_θ*`
//! sinusoidally across `axis`, on its own clock (the time since the interaction
//! started), added to its assistive action — not eq. (opt)'s most legible input,
//! which for this convention is as wide a wiggle as ε allows for every task. ε still
//! bounds it: the wiggle is narrowed until the progress it gives up is within ε.
//!
//! The penalty is squared, not absolute, so that the evidence for one task over
//! another grows steadily with ℓ on the right side: with an absolute penalty it is
//! flat beyond both predictions.

use super::{Convention, ConventionSpec, Situation};
use crate::quadrature::{LogSumExp, add_interval};
use crate::vector::Vector;
use std::f64::consts::{PI, TAU};
use std::sync::Mutex;

/// Below this fitted amplitude, as a fraction of the smallest task's, the history
/// carries no oscillation: the input is no evidence.
const NO_OSCILLATION: f64 = 0.25;

/// The sinusoid must explain this many times the residual's variance per input
/// (twice the F statistic of its two terms) to count as an oscillation: with a
/// hand's white noise alone that happens in about one window in 8 000 at 100 Hz
/// (F(2, 22) > 14) and less at higher rates.
const OSCILLATION_EVIDENCE: f64 = 28.0;

/// The residual's noise is taken as at least this (m/s): a noiseless input (a script,
/// a test) is judged by the amplitude alone.
const NOISE_FLOOR: f64 = 1e-4;

/// The amplitude convention (see the module).
#[derive(Clone, Debug)]
pub struct Amplitude {
    /// Rationality β (1/(m/s)²).
    pub beta: f64,
    /// Unit lateral axis (the operator's left-right).
    pub axis: Vector,
    /// Peak lateral input per task, in task order (m/s).
    pub amplitudes: Vec<f64>,
    /// Period of the wiggle (s).
    pub period_s: f64,
    /// Previous inputs the phase is fitted to.
    pub window: usize,
    /// The last fit, under the history's version and the step: a tick asks for it
    /// once per task and weight, and it depends on neither.
    pub(crate) last_fit: FitCache,
}

/// One fit: the history's version, the step's bits, the predicted sine.
type Fit = ((u64, u64), u64, f64);

/// The last [`Amplitude::predicted_sine`].
#[derive(Debug, Default)]
pub(crate) struct FitCache(Mutex<Option<Fit>>);

impl Clone for FitCache {
    fn clone(&self) -> Self {
        FitCache::default()
    }
}

impl Amplitude {
    /// The convention with these parameters.
    pub fn new(
        beta: f64,
        axis: Vector,
        amplitudes: Vec<f64>,
        period_s: f64,
        window: usize,
    ) -> Self {
        Amplitude {
            beta,
            axis,
            amplitudes,
            period_s,
            window,
            last_fit: FitCache::default(),
        }
    }

    /// The predicted `sin φ̂` of the current input; 0 (every task predicts no lateral
    /// input) while the history carries no oscillation. Fitted once per history
    /// version and step; a cache another thread holds is not waited for.
    fn predicted_sine(&self, situation: &Situation) -> f64 {
        let key = (situation.history.version(), situation.dt.to_bits());
        let mut cache = self.last_fit.0.try_lock().ok();
        if let Some(Some((version, dt, sine))) = cache.as_deref()
            && (*version, *dt) == key
        {
            return *sine;
        }
        let step = TAU * situation.dt / self.period_s;
        let sine = self
            .fitted_phase(situation, step)
            .map_or(0.0, |phase| (phase + step).sin());
        if let Some(cache) = cache.as_deref_mut() {
            *cache = Some((key.0, key.1, sine));
        }
        sine
    }

    /// The phase of the newest previous input, from a least-squares fit of
    /// `ℓ_k ≈ c + p·cos(kδ) − q·sin(kδ)` (k inputs back, δ one step of phase) to the
    /// previous `window` inputs or half a period of them, whichever is more:
    /// `φ = atan2(p, q)`. The constant `c` takes up a steady sideways push, which is no
    /// wiggle, and half a period is the least over which a wiggle and a steady push
    /// look different. `None` while the history holds less than half a period, or no
    /// oscillation.
    fn fitted_phase(&self, situation: &Situation, step: f64) -> Option<f64> {
        let half_period = (0.5 * self.period_s / situation.dt).ceil() as usize;
        let mut m = [[0.0f64; 3]; 3];
        let mut r = [0.0f64; 3];
        let mut squares = 0.0;
        let mut n = 0;
        for (k, h) in situation
            .history
            .recent(self.window.max(half_period))
            .enumerate()
        {
            let lateral = h.dot(&self.axis);
            let (s, c) = (k as f64 * step).sin_cos();
            let basis = [1.0, c, -s];
            for i in 0..3 {
                r[i] += basis[i] * lateral;
                for j in 0..3 {
                    m[i][j] += basis[i] * basis[j];
                }
            }
            squares += lateral * lateral;
            n += 1;
        }
        if n < half_period.max(4) {
            return None;
        }
        let [c, p, q] = solve3(m, r)?;
        let smallest = self
            .amplitudes
            .iter()
            .copied()
            .fold(f64::INFINITY, f64::min);
        if p.hypot(q) < NO_OSCILLATION * smallest {
            return None;
        }
        // What the sinusoid explains beyond the constant, against the residual's
        // noise (an F test of p = q = 0): a hand's noise has a share at the period too.
        let residual = (squares - (c * r[0] + p * r[1] + q * r[2])).max(0.0);
        let constant_only = (squares - r[0] * r[0] / m[0][0]).max(0.0);
        let noise = (residual / (n - 3) as f64).max(NOISE_FLOOR * NOISE_FLOOR);
        if (constant_only - residual) / noise < OSCILLATION_EVIDENCE {
            return None;
        }
        Some(p.atan2(q))
    }
}

/// `x` with `m·x = r` (Cramer's rule), `None` when `m` is singular to working precision.
fn solve3(m: [[f64; 3]; 3], r: [f64; 3]) -> Option<[f64; 3]> {
    let det = |a: [[f64; 3]; 3]| {
        a[0][0] * (a[1][1] * a[2][2] - a[1][2] * a[2][1])
            - a[0][1] * (a[1][0] * a[2][2] - a[1][2] * a[2][0])
            + a[0][2] * (a[1][0] * a[2][1] - a[1][1] * a[2][0])
    };
    let d = det(m);
    let scale = m[0][0] * m[1][1] * m[2][2];
    // NaN (a degenerate window) is singular too.
    if d.is_nan() || d.abs() <= 1e-12 * scale.abs().max(1e-300) {
        return None;
    }
    let mut x = [0.0; 3];
    for (col, x) in x.iter_mut().enumerate() {
        let mut a = m;
        for (row, value) in r.iter().enumerate() {
            a[row][col] = *value;
        }
        *x = det(a) / d;
    }
    Some(x)
}

impl Convention for Amplitude {
    fn spec(&self) -> ConventionSpec {
        ConventionSpec::Amplitude {
            beta: self.beta,
            axis: self.axis,
            amplitudes: self.amplitudes.clone(),
            window: self.window,
            period_s: self.period_s,
        }
    }

    fn log_weight(&self, situation: &Situation, task: usize, action: &Vector) -> f64 {
        let predicted = self.amplitudes[task] * self.predicted_sine(situation);
        -self.beta * (action.dot(&self.axis) - predicted).powi(2)
    }

    fn log_weight_gradient(&self, situation: &Situation, task: usize, action: &Vector) -> Vector {
        let predicted = self.amplitudes[task] * self.predicted_sine(situation);
        let diff = action.dot(&self.axis) - predicted;
        self.axis * (-2.0 * self.beta * diff)
    }

    fn log_normalizer_ball(&self, situation: &Situation, task: usize, v_max: f64) -> f64 {
        // The weight depends on a only through ℓ = a·u: integrate over ℓ, weighting by
        // the volume of the ball's cross-section at ℓ.
        let dim = situation.state.dim();
        let predicted = self.amplitudes[task] * self.predicted_sine(situation);
        let weight = |lateral: f64| -> f64 {
            let rest = (v_max * v_max - lateral * lateral).max(0.0);
            let log_cross = match dim {
                1 => 0.0,
                2 => (2.0 * rest.sqrt()).ln(),
                _ => (PI * rest).ln(),
            };
            -self.beta * (lateral - predicted).powi(2) + log_cross
        };
        // Split at the peak ℓ̂ so the quadrature sees both flanks.
        let kink = predicted.clamp(-v_max, v_max);
        let mut acc = LogSumExp::default();
        add_interval(&mut acc, -v_max, kink, weight);
        add_interval(&mut acc, kink, v_max, weight);
        acc.value()
    }

    fn uses_history(&self) -> bool {
        true
    }

    fn demonstration(&self, situation: &Situation, task: usize) -> Option<Vector> {
        let sine = (TAU * situation.elapsed / self.period_s).sin();
        Some(self.axis * (self.amplitudes[task] * sine))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::ring::InputHistory;
    use crate::task::Task;

    fn convention() -> Amplitude {
        Amplitude::new(125.0, Vector::new2(0.0, 1.0), vec![0.04, 0.12], 0.5, 8)
    }

    #[test]
    fn the_fitted_phase_predicts_the_next_input_of_a_steady_wiggle() {
        let c = convention();
        let tasks = [
            Task::reach("a", Vector::new2(1.0, 0.0)),
            Task::reach("b", Vector::new2(1.0, 0.1)),
        ];
        for dt in [0.01, 0.002] {
            let mut history = InputHistory::with_capacity(c.spec().history_needed());
            let step = TAU * dt / c.period_s;
            let half_period = (0.5 * c.period_s / dt).ceil() as usize;
            for k in 0..half_period + 40 {
                let situation = Situation {
                    state: Vector::new2(0.0, 0.0),
                    dt,
                    elapsed: k as f64 * dt,
                    tasks: &tasks,
                    history: &history,
                };
                let truth = (0.3 + k as f64 * step).sin();
                if k >= half_period {
                    let predicted = c.predicted_sine(&situation);
                    assert!(
                        (predicted - truth).abs() < 1e-6,
                        "dt {dt}, k {k}: {predicted} vs {truth}"
                    );
                }
                history.push(Vector::new2(0.2, 0.09 * truth));
            }
        }
    }

    /// The fit is cached per history version: two histories of the same length read
    /// one after the other, and one history read again after a push, each get their own.
    #[test]
    fn the_cached_fit_follows_the_history_it_was_made_from() {
        let c = convention();
        let tasks = [
            Task::reach("a", Vector::new2(1.0, 0.0)),
            Task::reach("b", Vector::new2(1.0, 0.1)),
        ];
        let dt = 0.01;
        let step = TAU * dt / c.period_s;
        let wiggle = |phase: f64| {
            let mut h = InputHistory::with_capacity(c.spec().history_needed());
            for k in 0..40 {
                h.push(Vector::new2(0.2, 0.09 * (phase + k as f64 * step).sin()));
            }
            h
        };
        let (mut a, b) = (wiggle(0.3), wiggle(1.9));
        let sine = |h: &InputHistory| {
            c.predicted_sine(&Situation {
                state: Vector::new2(0.0, 0.0),
                dt,
                elapsed: 0.0,
                tasks: &tasks,
                history: h,
            })
        };
        for _ in 0..2 {
            assert!((sine(&a) - (0.3 + 40.0 * step).sin()).abs() < 1e-6);
            assert!((sine(&b) - (1.9 + 40.0 * step).sin()).abs() < 1e-6);
        }
        a.push(Vector::new2(0.2, 0.09 * (0.3 + 40.0 * step).sin()));
        assert!((sine(&a) - (0.3 + 41.0 * step).sin()).abs() < 1e-6);
    }

    #[test]
    fn a_steady_sideways_push_favours_no_task_and_the_robot_still_shows_its_wiggle() {
        let c = convention();
        let tasks = [
            Task::reach("a", Vector::new2(1.0, 0.0)),
            Task::reach("b", Vector::new2(1.0, 0.1)),
        ];
        // A steady push with a sideways part as large as the big wiggle's peak: no
        // wiggle either.
        let mut history = InputHistory::with_capacity(c.spec().history_needed());
        for _ in 0..200 {
            history.push(Vector::new2(0.2, 0.1));
        }
        let situation = |elapsed: f64| Situation {
            state: Vector::new2(0.0, 0.0),
            dt: 0.01,
            elapsed,
            tasks: &tasks,
            history: &history,
        };
        // A straight push (and any other input) weighs the same under both tasks,
        // and so do the normalisers: no evidence, whatever the clock says.
        for elapsed in [0.0, 0.125, 0.3] {
            let s = situation(elapsed);
            for input in [
                Vector::new2(0.2, 0.1),
                Vector::new2(0.2, 0.0),
                Vector::new2(0.2, 0.05),
            ] {
                let (a, b) = (c.log_weight(&s, 0, &input), c.log_weight(&s, 1, &input));
                assert!((a - b).abs() < 1e-12, "{a} vs {b}");
            }
            let (za, zb) = (
                c.log_normalizer_ball(&s, 0, 0.25),
                c.log_normalizer_ball(&s, 1, 0.25),
            );
            assert!((za - zb).abs() < 1e-9, "{za} vs {zb}");
        }
        // The robot's own wiggle runs with its clock: a quarter period in, each
        // task's peak; three quarters in, the other side.
        for task in 0..2 {
            let peak = c.demonstration(&situation(0.125), task).unwrap();
            assert!((peak.get(1) - c.amplitudes[task]).abs() < 1e-12, "{peak:?}");
            assert_eq!(peak.get(0), 0.0);
            let trough = c.demonstration(&situation(0.375), task).unwrap();
            assert!((trough.get(1) + c.amplitudes[task]).abs() < 1e-12);
        }
    }
}
