//! The paper's measures, from the recorded interactions:
//! - Success Rate: an interaction succeeds when the task was completed with fewer
//!   inputs than the average over all participants of the paper's three conditions (No
//!   Assist, Written, Ours) at that layout — Ours+Written is measured against the
//!   same bar;
//!   a participant's rate is the fraction of their interactions there that succeeded.
//!   The average is over completed interactions: a simulated operator who never gets
//!   there is stopped at the time limit, and their capped count would otherwise set
//!   the bar for everyone (in the paper every participant eventually finished).
//! - Belief Change: mean belief in the true task over the interactions after part 1
//!   minus over those before it (part 2, no assistance).
//! - Inputs: stick inputs per part-1 interaction.
//! - REG(k): interactions among the first k whose style was not informative for the
//!   task — it did not get half of the saving in inputs the best style has over the
//!   direct push ([`crate::discriminability`]); one held style per interaction, the
//!   bandit's pull.

use super::protocol::{InteractionRecord, ParticipantRecord};

/// Per-participant values of one measure, in participant order.
pub type PerParticipant = Vec<f64>;

/// Mean inputs over the completed interactions among those given (0 if none).
pub fn completed_mean_inputs<'a>(interactions: impl Iterator<Item = &'a InteractionRecord>) -> f64 {
    mean_inputs(interactions.filter(|r| r.completed))
}

/// Mean inputs over every given interaction.
pub fn mean_inputs<'a>(interactions: impl Iterator<Item = &'a InteractionRecord>) -> f64 {
    let (sum, n) = interactions.fold((0.0, 0usize), |(s, n), r| (s + f64::from(r.inputs), n + 1));
    if n == 0 { 0.0 } else { sum / n as f64 }
}

/// A participant's success rate over `interactions` against the `threshold` inputs.
pub fn success_rate(interactions: &[InteractionRecord], threshold: f64) -> f64 {
    if interactions.is_empty() {
        return 0.0;
    }
    let successes = interactions
        .iter()
        .filter(|r| r.completed && f64::from(r.inputs) < threshold)
        .count();
    successes as f64 / interactions.len() as f64
}

fn mean_belief(interactions: &[InteractionRecord]) -> f64 {
    if interactions.is_empty() {
        return 0.0;
    }
    interactions.iter().map(|r| r.mean_belief).sum::<f64>() / interactions.len() as f64
}

pub fn belief_change(p: &ParticipantRecord) -> f64 {
    mean_belief(&p.part2_after) - mean_belief(&p.part2_before)
}

pub fn part1_inputs(p: &ParticipantRecord) -> f64 {
    mean_inputs(p.part1.iter().flatten())
}

/// REG(1..=K) of one participant's REG run on part-1 layout `layout`.
pub fn regret_curve(p: &ParticipantRecord, layout: usize) -> Vec<f64> {
    let mut wrong = 0.0;
    p.regret_runs
        .get(layout)
        .map(|run| {
            run.iter()
                .map(|r| {
                    if !r.informative {
                        wrong += 1.0;
                    }
                    wrong
                })
                .collect()
        })
        .unwrap_or_default()
}

/// The median of `values` (NaN for none).
pub fn median(values: &[f64]) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let m = v.len() / 2;
    if v.len() % 2 == 1 {
        v[m]
    } else {
        (v[m - 1] + v[m]) / 2.0
    }
}

/// The `q`-quantile of `values` (0 ≤ q ≤ 1, linear between order statistics; NaN for
/// none).
pub fn quantile(values: &[f64], q: f64) -> f64 {
    let mut v: Vec<f64> = values.iter().copied().filter(|x| !x.is_nan()).collect();
    if v.is_empty() {
        return f64::NAN;
    }
    v.sort_by(f64::total_cmp);
    let at = q.clamp(0.0, 1.0) * (v.len() - 1) as f64;
    let (low, high) = (at.floor() as usize, at.ceil() as usize);
    v[low] + (v[high] - v[low]) * (at - low as f64)
}

pub fn mean(values: &[f64]) -> f64 {
    if values.is_empty() {
        0.0
    } else {
        values.iter().sum::<f64>() / values.len() as f64
    }
}

/// Element-wise mean of equally long curves.
pub fn mean_curve(curves: &[Vec<f64>]) -> Vec<f64> {
    let len = curves.iter().map(Vec::len).min().unwrap_or(0);
    (0..len)
        .map(|k| curves.iter().map(|c| c[k]).sum::<f64>() / curves.len() as f64)
        .collect()
}

/// Least-squares fit `y ≈ a + b·ln k` over k = 1..=len, with R².
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct LogFit {
    pub a: f64,
    pub b: f64,
    pub r_squared: f64,
}

pub fn log_fit(curve: &[f64]) -> Option<LogFit> {
    if curve.len() < 3 {
        return None;
    }
    let xs: Vec<f64> = (1..=curve.len()).map(|k| (k as f64).ln()).collect();
    let mx = mean(&xs);
    let my = mean(curve);
    let sxx: f64 = xs.iter().map(|x| (x - mx).powi(2)).sum();
    let sxy: f64 = xs.iter().zip(curve).map(|(x, y)| (x - mx) * (y - my)).sum();
    let b = sxy / sxx;
    let a = my - b * mx;
    let ss_tot: f64 = curve.iter().map(|y| (y - my).powi(2)).sum();
    let ss_res: f64 = xs
        .iter()
        .zip(curve)
        .map(|(x, y)| (y - a - b * x).powi(2))
        .sum();
    let r_squared = if ss_tot > 0.0 {
        1.0 - ss_res / ss_tot
    } else {
        1.0
    };
    Some(LogFit { a, b, r_squared })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn log_fit_recovers_a_logarithm() {
        let curve: Vec<f64> = (1..=100).map(|k| 2.0 + 3.0 * (k as f64).ln()).collect();
        let fit = log_fit(&curve).unwrap();
        assert!((fit.a - 2.0).abs() < 1e-9 && (fit.b - 3.0).abs() < 1e-9);
        assert!((fit.r_squared - 1.0).abs() < 1e-12);
    }

    #[test]
    fn success_needs_completion_and_fewer_inputs_than_average() {
        let r = |completed, inputs| InteractionRecord {
            task: 0,
            style: 0,
            shown_style: 0,
            informative: true,
            completed,
            inputs,
            ticks: inputs,
            mean_belief: 0.5,
            mirror: None,
        };
        let rs = [r(true, 10), r(true, 30), r(false, 5), r(true, 19)];
        assert_eq!(success_rate(&rs, 20.0), 0.5);
        assert_eq!(mean_inputs(rs.iter()), 16.0);
        assert!((completed_mean_inputs(rs.iter()) - 59.0 / 3.0).abs() < 1e-12);
    }
}
