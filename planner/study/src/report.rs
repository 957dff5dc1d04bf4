//! What a study run says: the paper's measures per condition, the tests between
//! conditions, and the checks of the paper's claims — written as `results.json` (the
//! fixed schema), `details.json` (per-model breakdowns, fits, tests, run facts) and
//! `summary.md` (the tables).

use super::metrics::{self, LogFit, PerParticipant};
use super::stats::{Comparison, compare};
use super::{StudyCondition, StudyRun};
use convey_operator_models::ModelKind;
use serde::Serialize;
use serde_json::json;
use std::collections::BTreeMap;
use std::fmt::Write as _;

/// One per-participant measure of a condition, for the tables.
type Measure<'a> = &'a dyn Fn(&ConditionSummary) -> Vec<f64>;
type OwnedMeasure = Box<dyn Fn(&ConditionSummary) -> Vec<f64>>;

/// The measures of one condition, per participant.
pub struct ConditionSummary {
    /// The condition.
    pub condition: StudyCondition,
    /// Per part-1 layout.
    pub success_part1: Vec<PerParticipant>,
    /// Part-3 success.
    pub success_part3: PerParticipant,
    /// Belief Change.
    pub belief_change: PerParticipant,
    /// Inputs per part-1 reach.
    pub inputs: PerParticipant,
    /// REG(k) for k = 1..K, per participant.
    pub regret_curves: Vec<Vec<f64>>,
    /// Mean REG(k) over participants.
    pub regret: Vec<f64>,
}

/// How REG(k) grows over the run, from `r = (REG(K) − REG(K/2)) / (REG(K/2) − REG(1))`:
/// about 0 when it levels off, `L = ln 2 / ln(K/2)` for a logarithm, about 1 for a line.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Growth {
    /// r (see above).
    pub ratio: f64,
    /// L: r of a logarithm.
    pub log_ratio: f64,
    /// What the curve looks like.
    pub class: GrowthClass,
}

/// What a REG(k) curve looks like.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, strum::Display)]
pub enum GrowthClass {
    /// r well below L.
    #[serde(rename = "levels off")]
    #[strum(to_string = "levels off")]
    LevelsOff,
    /// r near L.
    #[serde(rename = "grows like log k")]
    #[strum(to_string = "grows like log k")]
    Logarithmic,
    /// r near 1.
    #[serde(rename = "grows like k")]
    #[strum(to_string = "grows like k")]
    Linear,
}

/// How `curve` grows (`None` for fewer than four points).
pub fn growth(curve: &[f64]) -> Option<Growth> {
    let k = curve.len();
    if k < 4 {
        return None;
    }
    let half = curve[k / 2 - 1];
    let first = half - curve[0];
    let second = curve[k - 1] - half;
    let log_ratio = 2f64.ln() / (k as f64 / 2.0).ln();
    let ratio = if first > 0.0 {
        second / first
    } else if second > 0.0 {
        f64::INFINITY
    } else {
        0.0
    };
    let class = if ratio < log_ratio / 2.0 {
        GrowthClass::LevelsOff
    } else if ratio < log_ratio.sqrt() {
        GrowthClass::Logarithmic
    } else {
        GrowthClass::Linear
    };
    Some(Growth {
        ratio,
        log_ratio,
        class,
    })
}

/// Every condition's measures, and the success bars.
pub struct Summary {
    /// The part-1 layouts.
    pub layouts: Vec<String>,
    /// The success bar per part-1 layout (mean inputs of completed reaches).
    pub part1_thresholds: Vec<f64>,
    /// The part-3 success bar.
    pub part3_threshold: f64,
    /// Per condition.
    pub conditions: Vec<ConditionSummary>,
}

impl Summary {
    /// Measures a run.
    pub fn of(run: &StudyRun) -> Summary {
        let layouts: Vec<String> = run
            .request
            .config
            .part1
            .layouts
            .iter()
            .map(|l| l.name.clone())
            .collect();
        let everyone = || run.records.iter().flat_map(|(_, ps)| ps.iter());
        let part1_thresholds: Vec<f64> = (0..layouts.len())
            .map(|l| metrics::completed_mean_inputs(everyone().flat_map(|p| p.part1[l].iter())))
            .collect();
        let part3_threshold =
            metrics::completed_mean_inputs(everyone().flat_map(|p| p.part3.iter()));
        let conditions = run
            .records
            .iter()
            .map(|(condition, participants)| {
                let regret_curves: Vec<Vec<f64>> =
                    participants.iter().map(metrics::regret_curve).collect();
                ConditionSummary {
                    condition: *condition,
                    success_part1: (0..layouts.len())
                        .map(|l| {
                            participants
                                .iter()
                                .map(|p| metrics::success_rate(&p.part1[l], part1_thresholds[l]))
                                .collect()
                        })
                        .collect(),
                    success_part3: participants
                        .iter()
                        .map(|p| metrics::success_rate(&p.part3, part3_threshold))
                        .collect(),
                    belief_change: participants.iter().map(metrics::belief_change).collect(),
                    inputs: participants.iter().map(metrics::part1_inputs).collect(),
                    regret: metrics::mean_curve(&regret_curves),
                    regret_curves,
                }
            })
            .collect();
        Summary {
            layouts,
            part1_thresholds,
            part3_threshold,
            conditions,
        }
    }

    /// One condition's measures.
    pub fn condition(&self, condition: StudyCondition) -> Option<&ConditionSummary> {
        self.conditions.iter().find(|c| c.condition == condition)
    }

    /// The paper's claims, checked on this run.
    pub fn checks(&self) -> Vec<Check> {
        let mut checks = Vec::new();
        let (Some(ours), Some(none)) = (
            self.condition(StudyCondition::Ours),
            self.condition(StudyCondition::NoAssist),
        ) else {
            return checks;
        };
        if let Some(g) = growth(&ours.regret) {
            checks.push(Check {
                claim: "REG(k) for Ours levels off".into(),
                holds: g.class == GrowthClass::LevelsOff,
                evidence: format!(
                    "second-half / first-half growth {:.3} (log k would give {:.3}): {}",
                    g.ratio, g.log_ratio, g.class
                ),
            });
        }
        if let (Some(g), Some(fit)) = (growth(&none.regret), metrics::log_fit(&none.regret)) {
            checks.push(Check {
                claim: "REG(k) for No Assist keeps growing like log k".into(),
                holds: g.class == GrowthClass::Logarithmic,
                evidence: format!(
                    "growth ratio {:.3} (log k: {:.3}): {}; fit {:.2} + {:.2}·ln k, R² {:.3}",
                    g.ratio, g.log_ratio, g.class, fit.a, fit.b, fit.r_squared
                ),
            });
        }
        for (l, name) in self.layouts.iter().enumerate() {
            let a = &ours.success_part1[l];
            let b = &none.success_part1[l];
            let test = compare(a, b);
            checks.push(Check {
                claim: format!("Ours beats No Assist at layout {name}"),
                holds: metrics::mean(a) > metrics::mean(b),
                evidence: format!(
                    "success {:.0}% vs {:.0}%{}",
                    100.0 * metrics::mean(a),
                    100.0 * metrics::mean(b),
                    test.map_or(String::new(), |t| format!(", p = {}", p(t.p_value)))
                ),
            });
        }
        checks
    }
}

/// One of the paper's claims, checked.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    /// The claim.
    pub claim: String,
    /// Whether the run supports it.
    pub holds: bool,
    /// The numbers behind the verdict.
    pub evidence: String,
}

fn p(value: f64) -> String {
    if value < 0.001 {
        "<0.001".into()
    } else {
        format!("{value:.3}")
    }
}

/// The comparisons reported in every table: (a, b).
const PAIRS: [(StudyCondition, StudyCondition); 4] = [
    (StudyCondition::Ours, StudyCondition::NoAssist),
    (StudyCondition::Ours, StudyCondition::Written),
    (StudyCondition::OursWritten, StudyCondition::Ours),
    (StudyCondition::Written, StudyCondition::NoAssist),
];

fn tests_of(
    summary: &Summary,
    measure: impl Fn(&ConditionSummary) -> Vec<f64>,
) -> Vec<(String, Option<Comparison>)> {
    PAIRS
        .iter()
        .filter_map(|(a, b)| {
            let (ca, cb) = (summary.condition(*a)?, summary.condition(*b)?);
            Some((
                format!("{} vs {}", a.label(), b.label()),
                compare(&measure(ca), &measure(cb)),
            ))
        })
        .collect()
}

/// `results.json`, exactly the documented schema.
pub fn results_json(run: &StudyRun, summary: &Summary) -> serde_json::Value {
    let conditions: serde_json::Map<String, serde_json::Value> = summary
        .conditions
        .iter()
        .map(|c| {
            (
                c.condition.key().to_string(),
                json!({
                    "regret": c.regret,
                    "success_rate": {
                        "part1": c.success_part1.iter().map(|s| metrics::mean(s)).collect::<Vec<_>>(),
                        "part3": metrics::mean(&c.success_part3),
                    },
                    "belief_change": metrics::mean(&c.belief_change),
                    "inputs_mean": metrics::mean(&c.inputs),
                }),
            )
        })
        .collect();
    json!({ "seed": run.request.seed, "conditions": conditions })
}

/// Per model kind and condition: (participants, REG(K), part-1 success, part-3 success).
fn by_model(run: &StudyRun, summary: &Summary) -> BTreeMap<ModelKind, Vec<(usize, f64, f64, f64)>> {
    let mut out = BTreeMap::new();
    for &kind in ModelKind::ALL {
        let members: Vec<usize> = run
            .draws
            .iter()
            .enumerate()
            .filter(|(_, d)| d.kind == kind)
            .map(|(i, _)| i)
            .collect();
        if members.is_empty() {
            continue;
        }
        let row = summary
            .conditions
            .iter()
            .map(|c| {
                let reg: Vec<f64> = members
                    .iter()
                    .map(|&i| c.regret_curves[i].last().copied().unwrap_or(0.0))
                    .collect();
                let success: Vec<f64> = members
                    .iter()
                    .map(|&i| {
                        metrics::mean(&c.success_part1.iter().map(|l| l[i]).collect::<Vec<_>>())
                    })
                    .collect();
                let part3: Vec<f64> = members.iter().map(|&i| c.success_part3[i]).collect();
                (
                    members.len(),
                    metrics::mean(&reg),
                    metrics::mean(&success),
                    metrics::mean(&part3),
                )
            })
            .collect();
        out.insert(kind, row);
    }
    out
}

fn explorer_fit(run: &StudyRun, summary: &Summary) -> Option<(LogFit, Growth)> {
    let none = summary.condition(StudyCondition::NoAssist)?;
    let curves: Vec<Vec<f64>> = run
        .draws
        .iter()
        .zip(&none.regret_curves)
        .filter(|(d, _)| {
            matches!(
                d.kind,
                ModelKind::ExplorerUcb
                    | ModelKind::ExplorerThompson
                    | ModelKind::ExplorerEpsilonGreedy
            )
        })
        .map(|(_, c)| c.clone())
        .collect();
    if curves.is_empty() {
        return None;
    }
    let mean = metrics::mean_curve(&curves);
    Some((metrics::log_fit(&mean)?, growth(&mean)?))
}

/// details.json: tests, fits, per-model breakdowns, every draw.
pub fn details_json(run: &StudyRun, summary: &Summary) -> serde_json::Value {
    let tests = |measure: &dyn Fn(&ConditionSummary) -> Vec<f64>| -> serde_json::Value {
        tests_of(summary, measure)
            .into_iter()
            .map(|(name, c)| (name, serde_json::to_value(c).unwrap_or_default()))
            .collect::<serde_json::Map<_, _>>()
            .into()
    };
    let mut success_tests = serde_json::Map::new();
    for (l, name) in summary.layouts.iter().enumerate() {
        success_tests.insert(name.clone(), tests(&|c| c.success_part1[l].clone()));
    }
    let models: serde_json::Map<String, serde_json::Value> = by_model(run, summary)
        .into_iter()
        .map(|(kind, row)| {
            let per_condition: serde_json::Map<String, serde_json::Value> = summary
                .conditions
                .iter()
                .zip(row)
                .map(|(c, (n, reg, success, part3))| {
                    (
                        c.condition.key().to_string(),
                        json!({"participants": n, "regret_at_k": reg, "success_part1": success, "success_part3": part3}),
                    )
                })
                .collect();
            (kind.to_string(), per_condition.into())
        })
        .collect();
    json!({
        "seed": run.request.seed,
        "participants_per_condition": run.request.participants,
        "interactions": run.request.interactions,
        "population": run.request.config.population,
        "layouts": summary.layouts,
        "success_thresholds_inputs": {"part1": summary.part1_thresholds, "part3": summary.part3_threshold},
        "tests": {
            "success_part1": success_tests,
            "success_part3": tests(&|c| c.success_part3.clone()),
            "belief_change": tests(&|c| c.belief_change.clone()),
            "inputs": tests(&|c| c.inputs.clone()),
            "regret_at_k": tests(&|c| c.regret_at_k_slice()),
        },
        "growth": summary.conditions.iter().map(|c| (c.condition.key().to_string(), serde_json::to_value(growth(&c.regret)).unwrap_or_default())).collect::<serde_json::Map<_, _>>(),
        "no_assist_log_fit": metrics::log_fit(&summary.condition(StudyCondition::NoAssist).map(|c| c.regret.clone()).unwrap_or_default()),
        "no_assist_explorers_log_fit": explorer_fit(run, summary).map(|(f, g)| json!({"fit": f, "growth": g})),
        "by_model": models,
        "late_style_offsets": late_style_offsets(run),
        "checks": summary.checks(),
        "planner_ticks": run.ticks,
        "seconds": run.elapsed.as_secs_f64(),
        "threads": run.request.threads,
        "draws": run.draws,
    })
}

/// Per condition and model: how far (in styles) from the informative style the pulls of
/// the second half of the REG run were — where the wrong pulls go.
fn late_style_offsets(run: &StudyRun) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for (condition, participants) in &run.records {
        let mut per_model: BTreeMap<String, BTreeMap<i64, usize>> = BTreeMap::new();
        for (draw, p) in run.draws.iter().zip(participants) {
            let half = p.regret_run.len() / 2;
            let counts = per_model.entry(draw.kind.to_string()).or_default();
            for r in &p.regret_run[half..] {
                *counts
                    .entry(r.style as i64 - r.correct_style as i64)
                    .or_default() += 1;
            }
        }
        out.insert(
            condition.key().to_string(),
            serde_json::to_value(per_model).unwrap_or_default(),
        );
    }
    out.into()
}

impl ConditionSummary {
    /// REG(K) per participant.
    fn regret_at_k_slice(&self) -> Vec<f64> {
        self.regret_curves
            .iter()
            .map(|c| c.last().copied().unwrap_or(0.0))
            .collect()
    }
}

fn pct(values: &[f64]) -> String {
    format!("{:.0}%", 100.0 * metrics::mean(values))
}

fn table_with_tests(
    out: &mut String,
    summary: &Summary,
    rows: &[(String, Measure)],
    format_value: &dyn Fn(&[f64]) -> String,
) {
    let mut header = String::from("| |");
    let mut rule = String::from("|---|");
    for c in &summary.conditions {
        let _ = write!(header, " {} |", c.condition.label());
        rule.push_str("---:|");
    }
    for (a, b) in PAIRS {
        let _ = write!(header, " p {} vs {} |", a.label(), b.label());
        rule.push_str("---:|");
    }
    let _ = writeln!(out, "{header}\n{rule}");
    for (name, measure) in rows {
        let mut line = format!("| {name} |");
        for c in &summary.conditions {
            let _ = write!(line, " {} |", format_value(&measure(c)));
        }
        for (a, b) in PAIRS {
            let cell = match (summary.condition(a), summary.condition(b)) {
                (Some(ca), Some(cb)) => {
                    compare(&measure(ca), &measure(cb)).map_or("–".into(), |t| p(t.p_value))
                }
                _ => "–".into(),
            };
            let _ = write!(line, " {cell} |");
        }
        let _ = writeln!(out, "{line}");
    }
    out.push('\n');
}

/// summary.md: the tables with p-values.
pub fn summary_markdown(run: &StudyRun, summary: &Summary) -> String {
    let r = &run.request;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Study simulation\n\nseed {}, {} participants per condition, REG run of {} interactions, population `{}`.\n\
         Every condition sees the same participants. p: two-sided Mann–Whitney U on per-participant values.\n",
        r.seed, r.participants, r.interactions, r.config.population
    );
    let composition: Vec<String> = ModelKind::ALL
        .iter()
        .filter_map(|k| {
            let n = run.draws.iter().filter(|d| d.kind == *k).count();
            (n > 0).then(|| format!("{n} {k}"))
        })
        .collect();
    let _ = writeln!(out, "Participants: {}.\n", composition.join(", "));

    let _ = writeln!(out, "## Checks of the paper's claims\n");
    for check in summary.checks() {
        let _ = writeln!(
            out,
            "- **{}** — {}: {}",
            check.claim,
            if check.holds {
                "holds"
            } else {
                "does not hold"
            },
            check.evidence
        );
    }
    if let Some((fit, g)) = explorer_fit(run, summary) {
        let _ = writeln!(
            out,
            "- The explorers alone under No Assist: {:.2} + {:.2}·ln k, R² {:.3}; growth ratio {:.3}: {}.",
            fit.a, fit.b, fit.r_squared, g.ratio, g.class
        );
    }
    out.push('\n');

    let _ = writeln!(
        out,
        "## Part 1: Success Rate (completed with fewer inputs than everyone's average completed interaction at the layout)\n"
    );
    let rows: Vec<(String, OwnedMeasure)> = summary
        .layouts
        .iter()
        .enumerate()
        .map(|(l, name)| {
            (
                format!("{name} (average {:.1} inputs)", summary.part1_thresholds[l]),
                Box::new(move |c: &ConditionSummary| c.success_part1[l].clone()) as OwnedMeasure,
            )
        })
        .collect();
    let rows_ref: Vec<(String, Measure)> =
        rows.iter().map(|(n, f)| (n.clone(), f.as_ref())).collect();
    table_with_tests(&mut out, summary, &rows_ref, &pct);

    let _ = writeln!(
        out,
        "## Part 2: Belief Change (after part 1 minus before, no assistance)\n"
    );
    table_with_tests(
        &mut out,
        summary,
        &[("belief change".into(), &|c: &ConditionSummary| {
            c.belief_change.clone()
        })],
        &|v| format!("{:+.3}", metrics::mean(v)),
    );
    let _ = writeln!(
        out,
        "## Part 3: Success Rate under the amplitude convention\n"
    );
    table_with_tests(
        &mut out,
        summary,
        &[(
            format!(
                "drawer vs soup can (average {:.1} inputs)",
                summary.part3_threshold
            ),
            &|c: &ConditionSummary| c.success_part3.clone(),
        )],
        &pct,
    );
    let _ = writeln!(out, "## Inputs per part-1 interaction\n");
    table_with_tests(
        &mut out,
        summary,
        &[("inputs".into(), &|c: &ConditionSummary| c.inputs.clone())],
        &|v| format!("{:.1}", metrics::mean(v)),
    );

    let k = r.interactions;
    let _ = writeln!(
        out,
        "## REG(k): interactions with an uninformative style, first k\n"
    );
    let marks: Vec<usize> = [1, 10, k / 2, k]
        .into_iter()
        .filter(|m| *m >= 1 && *m <= k)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut header = String::from("| condition |");
    let mut rule = String::from("|---|");
    for m in &marks {
        let _ = write!(header, " REG({m}) |");
        rule.push_str("---:|");
    }
    let _ = writeln!(out, "{header} growth |\n{rule}---|");
    for c in &summary.conditions {
        let mut line = format!("| {} |", c.condition.label());
        for m in &marks {
            let _ = write!(
                line,
                " {:.2} |",
                c.regret.get(m - 1).copied().unwrap_or(0.0)
            );
        }
        let g = growth(&c.regret).map_or("–".to_string(), |g| {
            format!("{} ({:.3})", g.class, g.ratio)
        });
        let _ = writeln!(out, "{line} {g} |");
    }
    out.push('\n');
    table_with_tests(
        &mut out,
        summary,
        &[(
            format!("REG({k}) per participant"),
            &|c: &ConditionSummary| c.regret_at_k_slice(),
        )],
        &|v| format!("{:.2}", metrics::mean(v)),
    );

    let _ = writeln!(
        out,
        "## By operator model: REG({k}) / part-1 success / part-3 success\n"
    );
    let mut header = String::from("| model | n |");
    let mut rule = String::from("|---|---:|");
    for c in &summary.conditions {
        let _ = write!(header, " {} |", c.condition.label());
        rule.push_str("---:|");
    }
    let _ = writeln!(out, "{header}\n{rule}");
    for (kind, row) in by_model(run, summary) {
        let n = row.first().map_or(0, |r| r.0);
        let mut line = format!("| {kind} | {n} |");
        for (_, reg, success, part3) in row {
            let _ = write!(
                line,
                " {reg:.1} / {:.0}% / {:.0}% |",
                100.0 * success,
                100.0 * part3
            );
        }
        let _ = writeln!(out, "{line}");
    }
    let rate = run.ticks as f64 / run.elapsed.as_secs_f64().max(1e-9);
    let _ = writeln!(
        out,
        "\n{} planner ticks in {:.1} s on {} threads ({:.0} ticks/s).",
        run.ticks,
        run.elapsed.as_secs_f64(),
        r.threads,
        rate
    );
    out
}
