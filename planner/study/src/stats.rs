//! Between-condition tests on per-participant values, and what a claim's tests say
//! across seeds:
//! - the exact two-sided Mann–Whitney U test with ties: the permutation distribution
//!   of U over every split of the pooled values into the two groups, counted exactly
//!   (a subset-sum over the mid-ranks), so the four-valued success rates of 9 against
//!   9 participants get their true p-value, not a normal approximation's;
//! - Welch's two one-sided tests (TOST) for a claimed *absence* of a difference: the
//!   difference of the means lies within ±margin, rather than "no significant
//!   difference", which low power would reward;
//! - Holm's step-down correction across a family of tests;
//! - a mean with its 95 % interval (Student's t) across seeds.

use serde::Serialize;
use statrs::distribution::{ContinuousCDF, StudentsT};

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Comparison {
    pub u: f64,
    pub p_value: f64,
    pub mean_a: f64,
    pub mean_b: f64,
}

/// Compares two samples; `None` when either is empty or holds a non-finite value.
pub fn compare(a: &[f64], b: &[f64]) -> Option<Comparison> {
    if a.is_empty() || b.is_empty() || a.iter().chain(b).any(|v| !v.is_finite()) {
        return None;
    }
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    let ranks = mid_ranks(a.iter().chain(b).copied());
    let rank_sum_a: f64 = ranks[..a.len()].iter().sum();
    let n_a = a.len() as f64;
    let u = rank_sum_a - n_a * (n_a + 1.0) / 2.0;
    Some(Comparison {
        u,
        p_value: exact_two_sided(&ranks, a.len(), u),
        mean_a: mean(a),
        mean_b: mean(b),
    })
}

/// Mid-ranks (1-based; tied values share the mean of their ranks), in input order.
fn mid_ranks(values: impl Iterator<Item = f64>) -> Vec<f64> {
    let values: Vec<f64> = values.collect();
    let mut order: Vec<usize> = (0..values.len()).collect();
    order.sort_by(|&i, &j| values[i].total_cmp(&values[j]));
    let mut ranks = vec![0.0; values.len()];
    let mut start = 0;
    while start < order.len() {
        let mut end = start + 1;
        while end < order.len() && values[order[end]] == values[order[start]] {
            end += 1;
        }
        // Ranks start+1 ..= end share their mean.
        let shared = (start + 1 + end) as f64 / 2.0;
        for &i in &order[start..end] {
            ranks[i] = shared;
        }
        start = end;
    }
    ranks
}

/// `P(|U − E U| ≥ |u − E U|)` when the first `n_a` of the pooled mid-ranks are a
/// uniformly random subset: the number of `n_a`-subsets by rank sum, counted exactly
/// (mid-ranks are multiples of ½, so twice them are integers).
fn exact_two_sided(ranks: &[f64], n_a: usize, u: f64) -> f64 {
    let doubled: Vec<usize> = ranks.iter().map(|r| (2.0 * r).round() as usize).collect();
    let total: usize = doubled.iter().sum();
    // ways[k][s]: subsets of size k with doubled rank sum s.
    let mut ways = vec![vec![0.0f64; total + 1]; n_a + 1];
    ways[0][0] = 1.0;
    for (seen, &r) in doubled.iter().enumerate() {
        for k in (1..=n_a.min(seen + 1)).rev() {
            let (lower, upper) = ways.split_at_mut(k);
            let (from, to) = (&lower[k - 1], &mut upper[0]);
            for s in (r..=total).rev() {
                to[s] += from[s - r];
            }
        }
    }
    let n = n_a as f64;
    let n_b = (ranks.len() - n_a) as f64;
    let centre = n * n_b / 2.0;
    let observed = (u - centre).abs();
    let offset = n * (n + 1.0) / 2.0;
    let (mut extreme, mut all) = (0.0, 0.0);
    for (s, &count) in ways[n_a].iter().enumerate() {
        if count == 0.0 {
            continue;
        }
        all += count;
        let u_s = s as f64 / 2.0 - offset;
        if (u_s - centre).abs() >= observed - 1e-9 {
            extreme += count;
        }
    }
    (extreme / all).min(1.0)
}

/// Welch's two one-sided tests that the difference of the means, `mean(a) −
/// mean(b)`, lies within `±margin`.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Equivalence {
    /// `mean(a) − mean(b)`.
    pub difference: f64,
    /// The larger of the two one-sided p-values: below 0.05, equivalent.
    pub p_value: f64,
    /// The margin tested.
    pub margin: f64,
}

/// TOST on two samples; `None` when either has fewer than two values or a non-finite
/// one.
pub fn equivalence(a: &[f64], b: &[f64], margin: f64) -> Option<Equivalence> {
    if a.len() < 2 || b.len() < 2 || a.iter().chain(b).any(|v| !v.is_finite()) {
        return None;
    }
    let (mean_a, var_a) = mean_and_variance(a);
    let (mean_b, var_b) = mean_and_variance(b);
    let (n_a, n_b) = (a.len() as f64, b.len() as f64);
    let difference = mean_a - mean_b;
    let (qa, qb) = (var_a / n_a, var_b / n_b);
    let se = (qa + qb).sqrt();
    let p_value = if se == 0.0 {
        if difference.abs() < margin { 0.0 } else { 1.0 }
    } else {
        let df = (qa + qb).powi(2) / (qa * qa / (n_a - 1.0) + qb * qb / (n_b - 1.0));
        let t = StudentsT::new(0.0, 1.0, df).ok()?;
        // H0: difference ≤ −margin, and H0: difference ≥ +margin.
        let above_lower = 1.0 - t.cdf((difference + margin) / se);
        let below_upper = t.cdf((difference - margin) / se);
        above_lower.max(below_upper)
    };
    Some(Equivalence {
        difference,
        p_value,
        margin,
    })
}

/// Holm's step-down adjustment of a family of p-values (those that are `None` are not
/// in the family and stay `None`).
pub fn holm(p_values: &[Option<f64>]) -> Vec<Option<f64>> {
    let mut tested: Vec<(usize, f64)> = p_values
        .iter()
        .enumerate()
        .filter_map(|(i, p)| p.map(|p| (i, p)))
        .collect();
    tested.sort_by(|x, y| x.1.total_cmp(&y.1));
    let m = tested.len();
    let mut adjusted = vec![None; p_values.len()];
    let mut running: f64 = 0.0;
    for (rank, (i, p)) in tested.into_iter().enumerate() {
        running = running.max(((m - rank) as f64 * p).min(1.0));
        adjusted[i] = Some(running);
    }
    adjusted
}

/// A mean with its 95 % interval (Student's t, `n − 1` degrees of freedom); the
/// interval is `None` for fewer than two values.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Interval {
    pub mean: f64,
    pub low: Option<f64>,
    pub high: Option<f64>,
}

/// The mean of `values` and its 95 % interval.
pub fn mean_interval(values: &[f64]) -> Interval {
    let (mean, variance) = mean_and_variance(values);
    let n = values.len() as f64;
    let half = (values.len() >= 2)
        .then(|| StudentsT::new(0.0, 1.0, n - 1.0).ok())
        .flatten()
        .map(|t| t.inverse_cdf(0.975) * (variance / n).sqrt());
    Interval {
        mean,
        low: half.map(|h| mean - h),
        high: half.map(|h| mean + h),
    }
}

/// The mean and the sample variance (`n − 1`; 0 for one value, NaN for none).
fn mean_and_variance(values: &[f64]) -> (f64, f64) {
    let n = values.len() as f64;
    let mean = values.iter().sum::<f64>() / n;
    let variance = if values.len() < 2 {
        0.0
    } else {
        values.iter().map(|v| (v - mean).powi(2)).sum::<f64>() / (n - 1.0)
    };
    (mean, variance)
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The exact p-value by brute force: every split of the pooled values.
    fn brute_force(a: &[f64], b: &[f64]) -> f64 {
        let pooled: Vec<f64> = a.iter().chain(b).copied().collect();
        let ranks = mid_ranks(pooled.iter().copied());
        let n = pooled.len();
        let n_a = a.len();
        let centre = (n_a * (n - n_a)) as f64 / 2.0;
        let offset = (n_a * (n_a + 1)) as f64 / 2.0;
        let observed = (ranks[..n_a].iter().sum::<f64>() - offset - centre).abs();
        let (mut extreme, mut all) = (0u64, 0u64);
        for mask in 0u32..(1 << n) {
            if mask.count_ones() as usize != n_a {
                continue;
            }
            let sum: f64 = (0..n)
                .filter(|i| mask & (1 << i) != 0)
                .map(|i| ranks[i])
                .sum();
            all += 1;
            if (sum - offset - centre).abs() >= observed - 1e-9 {
                extreme += 1;
            }
        }
        extreme as f64 / all as f64
    }

    #[test]
    fn the_exact_test_matches_every_split_counted_by_brute_force_with_and_without_ties() {
        let cases: [(&[f64], &[f64]); 5] = [
            (&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]),
            (
                &[0.0, 0.0, 1.0 / 3.0, 1.0],
                &[1.0, 1.0, 2.0 / 3.0, 1.0, 1.0],
            ),
            (
                &[0.0, 1.0 / 3.0, 1.0 / 3.0, 2.0 / 3.0, 1.0, 1.0],
                &[0.0, 0.0, 1.0 / 3.0, 0.0, 2.0 / 3.0, 0.0],
            ),
            (&[0.5, 0.5, 0.5], &[0.5, 0.5, 0.5, 0.5]),
            (&[3.1, 2.2, 9.0, 4.4, 5.5], &[1.0, 0.2, 2.2, 7.0, 0.1, 0.3]),
        ];
        for (a, b) in cases {
            let exact = compare(a, b).unwrap().p_value;
            let counted = brute_force(a, b);
            assert!(
                (exact - counted).abs() < 1e-12,
                "{a:?} {b:?}: {exact} vs {counted}"
            );
        }
        // Known values: 3 against 3 fully separated is 2 of the 20 splits; 5 against 5,
        // 2 of 252.
        assert!((compare(&[1.0, 2.0, 3.0], &[4.0, 5.0, 6.0]).unwrap().p_value - 0.1).abs() < 1e-12);
        let five: Vec<f64> = (0..5).map(f64::from).collect();
        let later: Vec<f64> = (5..10).map(f64::from).collect();
        assert!((compare(&five, &later).unwrap().p_value - 2.0 / 252.0).abs() < 1e-12);
        // All values equal: nothing tells the groups apart.
        assert_eq!(compare(&[1.0; 5], &[1.0; 5]).unwrap().p_value, 1.0);
        assert!(compare(&[], &five).is_none());
        assert!(compare(&[f64::NAN], &five).is_none());
    }

    #[test]
    fn nine_against_nine_success_rates_with_four_values_get_their_exact_p() {
        // The study's success rates take the values 0, ⅓, ⅔ and 1.
        let a = [
            1.0,
            1.0,
            2.0 / 3.0,
            1.0,
            1.0,
            2.0 / 3.0,
            1.0,
            1.0 / 3.0,
            1.0,
        ];
        let b = [
            0.0,
            1.0 / 3.0,
            0.0,
            2.0 / 3.0,
            0.0,
            1.0 / 3.0,
            0.0,
            1.0,
            0.0,
        ];
        let c = compare(&a, &b).unwrap();
        assert!(c.p_value < 0.01, "{c:?}");
        let same = compare(&a, &a).unwrap();
        assert!((same.p_value - 1.0).abs() < 1e-12, "{same:?}");
    }

    #[test]
    fn equivalence_needs_the_difference_inside_the_margin_not_merely_no_significance() {
        // Close means, small spread: equivalent within 0.02.
        let a: Vec<f64> = (0..30).map(|k| 0.03 + 0.001 * f64::from(k % 5)).collect();
        let b: Vec<f64> = (0..30).map(|k| 0.031 + 0.001 * f64::from(k % 5)).collect();
        assert!(equivalence(&a, &b, 0.02).unwrap().p_value < 0.05);
        // Noisy samples with no significant difference are not thereby equivalent.
        let noisy_a = [0.0, 0.1, -0.1, 0.05, -0.05, 0.12, -0.12, 0.08, -0.08];
        let noisy_b = [0.01, 0.11, -0.09, 0.06, -0.04, 0.13, -0.11, 0.09, -0.07];
        let t = equivalence(&noisy_a, &noisy_b, 0.02).unwrap();
        assert!(t.p_value > 0.05, "{t:?}");
        assert!(compare(&noisy_a, &noisy_b).unwrap().p_value > 0.05);
        // A real difference beyond the margin is not equivalent.
        let far: Vec<f64> = a.iter().map(|v| v + 0.1).collect();
        assert!(equivalence(&a, &far, 0.02).unwrap().p_value > 0.5);
    }

    #[test]
    fn holm_adjusts_in_step_down_order_and_keeps_the_untested_out() {
        let adjusted = holm(&[Some(0.01), None, Some(0.04), Some(0.03)]);
        // Sorted 0.01, 0.03, 0.04 with m = 3: 0.03, 0.06, then max(0.06, 0.04) = 0.06.
        let expect = [Some(0.03), None, Some(0.06), Some(0.06)];
        for (got, want) in adjusted.iter().zip(expect) {
            match (got, want) {
                (Some(g), Some(w)) => assert!((g - w).abs() < 1e-12, "{adjusted:?}"),
                (None, None) => {}
                _ => panic!("{adjusted:?}"),
            }
        }
    }

    #[test]
    fn the_interval_of_a_mean_is_students() {
        let i = mean_interval(&[1.0, 2.0, 3.0, 4.0]);
        assert!((i.mean - 2.5).abs() < 1e-12);
        // t(0.975, 3) = 3.182446…, sd = 1.290994…, half = 3.182446·1.290994/2.
        let half = 3.182_446_305_284_263 * 1.290_994_448_735_805_6 / 2.0;
        assert!((i.high.unwrap() - (2.5 + half)).abs() < 1e-9, "{i:?}");
        assert!(mean_interval(&[1.0]).low.is_none());
    }
}
