//! Between-condition tests: two-sided Mann–Whitney U on per-participant values
//! (statrs; asymptotic with tie correction and continuity correction, as
//! scipy.stats.mannwhitneyu's default for samples with ties).

use serde::Serialize;
use statrs::stats_tests::Alternative;
use statrs::stats_tests::mannwhitneyu::{MannWhitneyUMethod, mannwhitneyu};

#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Comparison {
    pub u: f64,
    pub p_value: f64,
    pub mean_a: f64,
    pub mean_b: f64,
}

/// Compares two samples; `None` when either is empty or every value is the same
/// (there is nothing to rank).
pub fn compare(a: &[f64], b: &[f64]) -> Option<Comparison> {
    if a.is_empty() || b.is_empty() || a.iter().chain(b).any(|v| !v.is_finite()) {
        return None;
    }
    let first = a[0];
    if a.iter().chain(b).all(|v| *v == first) {
        return Some(Comparison {
            u: (a.len() * b.len()) as f64 / 2.0,
            p_value: 1.0,
            mean_a: first,
            mean_b: first,
        });
    }
    let (u, p_value) = mannwhitneyu(
        a,
        b,
        MannWhitneyUMethod::AsymptoticInclContinuityCorrection,
        Alternative::TwoSided,
    )
    .ok()?;
    let mean = |v: &[f64]| v.iter().sum::<f64>() / v.len() as f64;
    Some(Comparison {
        u,
        p_value,
        mean_a: mean(a),
        mean_b: mean(b),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn separates_clearly_different_samples_and_not_equal_ones() {
        let a: Vec<f64> = (0..27).map(|k| 0.6 + 0.01 * k as f64).collect();
        let b: Vec<f64> = (0..27).map(|k| 0.1 + 0.01 * k as f64).collect();
        let c = compare(&a, &b).unwrap();
        assert!(c.p_value < 1e-6, "{c:?}");
        assert_eq!(c.u, 27.0 * 27.0);
        let same = compare(&a, &a).unwrap();
        assert!(same.p_value > 0.9, "{same:?}");
        assert_eq!(compare(&[1.0; 5], &[1.0; 5]).unwrap().p_value, 1.0);
        assert!(compare(&[], &a).is_none());
        assert!(compare(&[f64::NAN], &a).is_none());
    }
}
