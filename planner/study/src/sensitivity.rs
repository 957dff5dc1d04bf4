//! `convey-study --sensitivity`: what decides the result. The same seeds and the same
//! people — their parameters scaled after they are drawn — with each operator
//! parameter that no sentence of the paper fixes at ½× and 1.5× its drawn value, and
//! each of the set-up's own choices ([`SETUP_NAMES`]) at ½× and 1.5×; per variation and
//! claim of the paper, the pooled effect over the seeds and in how many seeds the claim
//! holds.

use crate::StudyConfig;
use crate::report::Check;
use crate::stats::mean_interval;
use convey_math::{Blend, ConventionSpec, TaskKind};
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

/// The set-up's own choices varied: the conventions' β (parts 1 and 3; the paper
/// gives none), ε at the start of a reach (parts 1 and 3; the paper's 0.04 m/s),
/// how far apart part 1's and part 2's objects stand (their left-right offsets), and
/// the operator's least share of the blended motion (ours).
pub const SETUP_NAMES: [&str; 4] = ["beta", "epsilon", "layout_spread", "min_human_share"];

/// `config` with the set-up choice `name` at `factor` times its value; `None` for an
/// unknown name.
pub fn scaled_setup(config: &StudyConfig, name: &str, factor: f64) -> Option<StudyConfig> {
    let mut c = config.clone();
    let beta = |spec: &mut ConventionSpec| match spec {
        ConventionSpec::Boltzmann { beta }
        | ConventionSpec::Amplitude { beta, .. }
        | ConventionSpec::Cosine { beta }
        | ConventionSpec::Directional { beta, .. } => *beta *= factor,
    };
    match name {
        "beta" => {
            beta(&mut c.part1.convention);
            beta(&mut c.part3.convention);
        }
        "epsilon" => {
            c.part1.epsilon.start *= factor;
            c.part3.epsilon.start *= factor;
            c.regret.epsilon.start *= factor;
        }
        "layout_spread" => {
            let layouts = c.part1.layouts.iter_mut().chain([&mut c.part2.layout]);
            for task in layouts.flat_map(|l| l.tasks.iter_mut()) {
                if let TaskKind::Reach { goal } = &mut task.kind {
                    let mut coords = goal.as_slice().to_vec();
                    if let Some(y) = coords.get_mut(1) {
                        *y *= factor;
                    }
                    *goal = convey_math::Vector::from_slice(&coords).ok()?;
                }
            }
        }
        "min_human_share" => {
            if let Blend::Arbitrated {
                min_human_share, ..
            } = &mut c.blend
            {
                *min_human_share = (*min_human_share * factor).min(1.0);
            }
        }
        _ => return None,
    }
    Some(c)
}

/// The baseline, then every operator parameter and every set-up choice at every
/// factor, as set-ups derived from `base`.
pub fn variations(base: &StudyConfig) -> Vec<(Option<&'static str>, f64, StudyConfig)> {
    let mut all = vec![(None, 1.0, base.clone())];
    for name in ParameterScales::NAMES {
        for factor in FACTORS {
            if let Some(scales) = base.operator_scales.with(name, factor) {
                all.push((
                    Some(name),
                    factor,
                    StudyConfig {
                        operator_scales: scales,
                        ..base.clone()
                    },
                ));
            }
        }
    }
    for name in SETUP_NAMES {
        for factor in FACTORS {
            if let Some(config) = scaled_setup(base, name, factor) {
                all.push((Some(name), factor, config));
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
    let params: Vec<&'static str> = ParameterScales::NAMES
        .iter()
        .chain(SETUP_NAMES.iter())
        .copied()
        .collect();
    let _ = writeln!(
        out,
        "Pooled effect over {seeds} seed{} (in parentheses: seeds in which the claim holds after Holm's correction); \
         each operator parameter at ×{} / ×{} of its drawn value, the same people otherwise, then the set-up's own \
         choices (β, ε at the start, the objects' left-right spread, the operator's least share) at the same factors; \
         probabilities (λ, spread, trust, the release share, wiggle sizes, the share) are clamped at 1, so a ×{2} cell \
         can understate its factor. Success in points.\n",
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
        let all = variations(&StudyConfig::default());
        assert_eq!(
            all.len(),
            1 + 2 * (ParameterScales::NAMES.len() + SETUP_NAMES.len())
        );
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

    #[test]
    fn each_set_up_choice_scales_only_itself_and_stays_valid() {
        let base = StudyConfig::default();
        let beta = |spec: &ConventionSpec| match spec {
            ConventionSpec::Boltzmann { beta }
            | ConventionSpec::Amplitude { beta, .. }
            | ConventionSpec::Cosine { beta }
            | ConventionSpec::Directional { beta, .. } => *beta,
        };
        for name in SETUP_NAMES {
            for factor in FACTORS {
                let c = scaled_setup(&base, name, factor).unwrap();
                c.validate()
                    .unwrap_or_else(|e| panic!("{name} ×{factor}: {e:#}"));
                assert_ne!(c, base, "{name} ×{factor} changed nothing");
            }
        }
        let c = scaled_setup(&base, "beta", 0.5).unwrap();
        assert_eq!(
            beta(&c.part1.convention),
            beta(&base.part1.convention) / 2.0
        );
        assert_eq!(
            beta(&c.part3.convention),
            beta(&base.part3.convention) / 2.0
        );
        assert_eq!(c.part1.epsilon, base.part1.epsilon);
        let c = scaled_setup(&base, "epsilon", 1.5).unwrap();
        assert!((c.part1.epsilon.start - 1.5 * base.part1.epsilon.start).abs() < 1e-12);
        assert_eq!(c.part1.convention, base.part1.convention);
        // The spread moves part 1's and part 2's objects sideways, nothing else.
        let c = scaled_setup(&base, "layout_spread", 0.5).unwrap();
        let goal = |l: &crate::config::StudyLayout| match &l.tasks[0].kind {
            TaskKind::Reach { goal } => *goal,
            _ => unreachable!("part 1's tasks are reaches"),
        };
        let (was, now) = (goal(&base.part1.layouts[0]), goal(&c.part1.layouts[0]));
        assert_eq!(now.get(0), was.get(0));
        assert!((now.get(1) - was.get(1) / 2.0).abs() < 1e-12);
        assert!(
            (goal(&c.part2.layout).get(1) - goal(&base.part2.layout).get(1) / 2.0).abs() < 1e-12
        );
        assert_eq!(c.part3, base.part3);
        let c = scaled_setup(&base, "min_human_share", 1.5).unwrap();
        assert_ne!(c.blend, base.blend);
        assert!(scaled_setup(&base, "gravity", 2.0).is_none());
    }
}
