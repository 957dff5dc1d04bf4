//! `convey-study --sensitivity`: what decides the result. The same seeds and the same
//! people — their parameters scaled after they are drawn — with each operator
//! parameter that no sentence of the paper fixes at ½× and 1.5× its drawn value; per
//! variation and claim of the paper, the pooled effect over the seeds and in how many
//! seeds the claim holds.

use crate::report::Check;
use crate::stats::mean_interval;
use convey_operator_models::ParameterScales;
use serde_json::json;
use std::fmt::Write as _;

/// The factors each parameter is run at.
pub const FACTORS: [f64; 2] = [0.5, 1.5];

/// One set-up of the sensitivity run: a parameter at a factor, or the baseline.
#[derive(Clone, Debug)]
pub struct Variation {
    /// The parameter scaled (`None`: the baseline, every factor 1).
    pub parameter: Option<&'static str>,
    /// Its factor.
    pub factor: f64,
    /// Per seed, the claims' checks.
    pub checks: Vec<Vec<Check>>,
}

/// The baseline, then every parameter at every factor, as scales on `base`.
pub fn variations(base: &ParameterScales) -> Vec<(Option<&'static str>, f64, ParameterScales)> {
    let mut all = vec![(None, 1.0, *base)];
    for name in ParameterScales::NAMES {
        for factor in FACTORS {
            if let Some(scales) = base.with(name, factor) {
                all.push((Some(name), factor, scales));
            }
        }
    }
    all
}

/// Whether a check is one of the paper's claims (not a remedy's, which it proposed
/// but did not run).
fn of_the_paper(check: &Check) -> bool {
    !check.paper.starts_with("proposed")
}

fn pooled(variation: &Variation, claim: usize) -> (f64, usize, usize) {
    let rows: Vec<&Check> = variation
        .checks
        .iter()
        .filter_map(|s| s.get(claim))
        .collect();
    let effects: Vec<f64> = rows.iter().map(|c| c.effect).collect();
    (
        mean_interval(&effects).mean,
        rows.iter().filter(|c| c.holds).count(),
        rows.len(),
    )
}

fn shown(check: &Check, effect: f64) -> String {
    if check.claim.contains("success") {
        format!("{:+.0}", 100.0 * effect)
    } else {
        format!("{effect:+.2}")
    }
}

/// The table: a row per claim of the paper, the baseline's pooled effect and holds,
/// then per parameter the same at ½× / 1.5×. Success effects are in points.
pub fn markdown(variations: &[Variation]) -> String {
    let mut out = String::new();
    let Some(base) = variations.first() else {
        return out;
    };
    let Some(first) = base.checks.first() else {
        return out;
    };
    let seeds = base.checks.len();
    let params: Vec<&'static str> = ParameterScales::NAMES.to_vec();
    let _ = writeln!(
        out,
        "Pooled effect over {seeds} seed{} (in parentheses: seeds in which the claim holds after Holm's correction); \
         each parameter at ×{} / ×{} of its drawn value, the same people otherwise; probabilities (λ, spread, trust, \
         the release share, wiggle sizes) are clamped at 1, so a ×{2} cell can understate its factor. Success in points.\n",
        if seeds == 1 { "" } else { "s" },
        FACTORS[0],
        FACTORS[1]
    );
    let _ = write!(out, "| claim | baseline |");
    for p in &params {
        let _ = write!(out, " {p} |");
    }
    let _ = write!(out, "\n|---|---:|");
    for _ in &params {
        let _ = write!(out, "---:|");
    }
    out.push('\n');
    for (i, check) in first.iter().enumerate().filter(|(_, c)| of_the_paper(c)) {
        let (effect, holds, _) = pooled(base, i);
        let _ = write!(
            out,
            "| {} | {} ({holds}) |",
            check.claim,
            shown(check, effect)
        );
        for p in &params {
            let cells: Vec<String> = FACTORS
                .iter()
                .map(|f| {
                    variations
                        .iter()
                        .find(|v| v.parameter == Some(p) && v.factor == *f)
                        .map_or("–".to_string(), |v| {
                            let (effect, holds, _) = pooled(v, i);
                            format!("{} ({holds})", shown(check, effect))
                        })
                })
                .collect();
            let _ = write!(out, " {} |", cells.join(" / "));
        }
        out.push('\n');
    }
    out
}

/// Every variation's claims (as claims.json gives them), for `sensitivity.json`;
/// `first_seed` is the runs' first seed.
pub fn json(variations: &[Variation], first_seed: u64) -> serde_json::Value {
    let rows: Vec<serde_json::Value> = variations
        .iter()
        .map(|v| {
            json!({
                "parameter": v.parameter,
                "factor": v.factor,
                "claims": crate::report::claims_json(first_seed, &v.checks),
            })
        })
        .collect();
    json!({ "factors": FACTORS, "variations": rows })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn check(claim: &str, paper: &str, effect: f64, holds: bool) -> Check {
        Check {
            claim: claim.into(),
            paper: paper.into(),
            holds,
            significant: holds,
            effect,
            p_value: None,
            p_holm: None,
            evidence: String::new(),
        }
    }

    #[test]
    fn the_table_gives_each_claim_under_each_variation() {
        let all = variations(&ParameterScales::default());
        assert_eq!(all.len(), 1 + 2 * ParameterScales::NAMES.len());
        let mut runs: Vec<Variation> = all
            .iter()
            .map(|(parameter, factor, _)| Variation {
                parameter: *parameter,
                factor: *factor,
                checks: vec![vec![
                    check("part 1 success at near: A > B", "p < .05", 0.2, true),
                    check("remedy", "proposed, not run", 0.1, false),
                ]],
            })
            .collect();
        runs[3].checks[0][0].effect = -0.1; // spread × 0.5
        let table = markdown(&runs);
        assert!(
            table.contains("| part 1 success at near: A > B | +20 (1) |"),
            "{table}"
        );
        assert!(
            table.contains("| +20 (1) / +20 (1) | -10 (1) / +20 (1) |"),
            "{table}"
        );
        assert!(!table.contains("remedy"), "{table}");
        let value = json(&runs, 1);
        assert_eq!(value["variations"].as_array().unwrap().len(), all.len());
    }
}
