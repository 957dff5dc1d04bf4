//! What a study run says: the paper's measures per condition, the tests between
//! conditions, and the checks of the paper's claims — written as `results.json` (the
//! fixed schema), `details.json` (per-model breakdowns, fits, tests, run facts) and
//! `summary.md` (the tables).

use super::metrics::{self, LogFit, PerParticipant};
use super::stats::{Comparison, compare, equivalence, holm, mean_interval};
use super::{StudyCondition, StudyRun};
use convey_operator_models::{ModelKind, StyleSpace};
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
    /// Each participant's model, in participant order.
    pub kinds: Vec<ModelKind>,
    /// Per part-1 layout.
    pub success_part1: Vec<PerParticipant>,
    /// Part-3 success.
    pub success_part3: PerParticipant,
    /// Belief Change.
    pub belief_change: PerParticipant,
    /// Inputs per part-1 reach.
    pub inputs: PerParticipant,
    /// REG(k) for k = 1..K on the headline layout, per participant.
    pub regret_curves: Vec<Vec<f64>>,
    /// Mean REG(k) over participants on the headline layout.
    pub regret: Vec<f64>,
    /// Per part-1 layout: REG(k) per participant.
    pub regret_curves_by_layout: Vec<Vec<Vec<f64>>>,
    /// Per part-1 layout: mean REG(k).
    pub regret_by_layout: Vec<Vec<f64>>,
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
    /// The part-1 layout whose REG run is the headline (`regret.layout`).
    pub regret_layout: usize,
    /// The success bar per part-1 layout: mean inputs of the completed reaches of the
    /// paper's three conditions.
    pub part1_thresholds: Vec<f64>,
    /// The part-3 success bar, likewise.
    pub part3_threshold: f64,
    /// Per condition.
    pub conditions: Vec<ConditionSummary>,
}

impl Summary {
    /// Measures a run.
    pub fn of(run: &StudyRun) -> Summary {
        let config = &run.request.config;
        let layouts: Vec<String> = config
            .part1
            .layouts
            .iter()
            .map(|l| l.name.clone())
            .collect();
        let regret_layout = layouts
            .iter()
            .position(|l| *l == config.regret.layout)
            .unwrap_or(0);
        // The bar is the paper's: the average over the paper's conditions only.
        let pooled = || {
            run.records
                .iter()
                .filter(|(c, _)| c.in_paper())
                .flat_map(|(_, ps)| ps.iter())
        };
        let part1_thresholds: Vec<f64> = (0..layouts.len())
            .map(|l| metrics::completed_mean_inputs(pooled().flat_map(|p| p.part1[l].iter())))
            .collect();
        let part3_threshold = metrics::completed_mean_inputs(pooled().flat_map(|p| p.part3.iter()));
        let conditions = run
            .records
            .iter()
            .zip(&run.draws)
            .map(|((condition, participants), draws)| {
                let regret_curves_by_layout: Vec<Vec<Vec<f64>>> = (0..layouts.len())
                    .map(|l| {
                        participants
                            .iter()
                            .map(|p| metrics::regret_curve(p, l))
                            .collect()
                    })
                    .collect();
                let regret_by_layout: Vec<Vec<f64>> = regret_curves_by_layout
                    .iter()
                    .map(|c| metrics::mean_curve(c))
                    .collect();
                ConditionSummary {
                    condition: *condition,
                    kinds: draws.iter().map(|d| d.kind).collect(),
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
                    regret: regret_by_layout
                        .get(regret_layout)
                        .cloned()
                        .unwrap_or_default(),
                    regret_curves: regret_curves_by_layout
                        .get(regret_layout)
                        .cloned()
                        .unwrap_or_default(),
                    regret_by_layout,
                    regret_curves_by_layout,
                }
            })
            .collect();
        Summary {
            layouts,
            regret_layout,
            part1_thresholds,
            part3_threshold,
            conditions,
        }
    }

    /// One condition's measures.
    pub fn condition(&self, condition: StudyCondition) -> Option<&ConditionSummary> {
        self.conditions.iter().find(|c| c.condition == condition)
    }

    /// The paper's claims, checked on this run: a difference holds only where the test
    /// is significant in the claimed direction after Holm's correction across the
    /// claims; a claimed non-difference only where TOST shows the means within its
    /// margin.
    pub fn checks(&self) -> Vec<Check> {
        use StudyCondition::{
            NoAssist, Ours, OursAdaptive, OursAdaptiveAutoWritten, OursAutoWritten, OursWritten,
            Written,
        };
        let mut checks = Vec::new();
        let difference = |checks: &mut Vec<Check>,
                          claim: String,
                          paper: &str,
                          (a, b): (StudyCondition, StudyCondition),
                          measure: &dyn Fn(&ConditionSummary) -> Vec<f64>,
                          expect: Expect,
                          unit: Unit| {
            let (Some(ca), Some(cb)) = (self.condition(a), self.condition(b)) else {
                return;
            };
            let (va, vb) = (measure(ca), measure(cb));
            let (ma, mb) = (metrics::mean(&va), metrics::mean(&vb));
            let effect = ma - mb;
            let p_value = match expect {
                Expect::Equivalent { margin } => equivalence(&va, &vb, margin).map(|t| t.p_value),
                Expect::Greater | Expect::Smaller => compare(&va, &vb).map(|t| t.p_value),
            };
            let below = p_value.is_some_and(|p| p < SIGNIFICANCE);
            let significant = match expect {
                Expect::Greater => below && effect > 0.0,
                Expect::Smaller => below && effect < 0.0,
                Expect::Equivalent { .. } => below,
            };
            checks.push(Check {
                claim,
                paper: paper.into(),
                // Until the family's correction below.
                holds: significant,
                significant,
                effect,
                p_value,
                p_holm: None,
                evidence: format!(
                    "{} {} vs {} {}{}",
                    a.label(),
                    unit.show(ma),
                    b.label(),
                    unit.show(mb),
                    p_value.map_or(String::new(), |v| format!(", {}", p_is(v)))
                ),
            });
        };
        for (l, name) in self.layouts.iter().enumerate() {
            difference(
                &mut checks,
                format!("part 1 success at {name}: Ours > No Assist"),
                "p < .05 at every location",
                (Ours, NoAssist),
                &|c| c.success_part1[l].clone(),
                Expect::Greater,
                Unit::Percent,
            );
        }
        for (l, name) in self.layouts.iter().enumerate().skip(1) {
            difference(
                &mut checks,
                format!("part 1 success at {name}: Ours > Written"),
                "p < .05 at locations 2 and 3",
                (Ours, Written),
                &|c| c.success_part1[l].clone(),
                Expect::Greater,
                Unit::Percent,
            );
        }
        difference(
            &mut checks,
            format!(
                "part 2 Belief Change: Ours and No Assist equivalent within ±{BELIEF_CHANGE_MARGIN} (TOST)"
            ),
            "gains of 2–4 % in every condition; H2 not supported",
            (Ours, NoAssist),
            &|c| c.belief_change.clone(),
            Expect::Equivalent {
                margin: BELIEF_CHANGE_MARGIN,
            },
            Unit::Signed,
        );
        difference(
            &mut checks,
            "part 3 success: Ours > No Assist".into(),
            "p < .05",
            (Ours, NoAssist),
            &|c| c.success_part3.clone(),
            Expect::Greater,
            Unit::Percent,
        );
        difference(
            &mut checks,
            "part 3 success: Ours > Written".into(),
            "p < .05 (H3)",
            (Ours, Written),
            &|c| c.success_part3.clone(),
            Expect::Greater,
            Unit::Percent,
        );
        let headline = self
            .layouts
            .get(self.regret_layout)
            .cloned()
            .unwrap_or_default();
        difference(
            &mut checks,
            format!("REG(K) at {headline}: Ours < No Assist"),
            "Prop. 1: bounded under Ours, Ω(log k) without",
            (Ours, NoAssist),
            &|c| c.regret_at_k_slice(),
            Expect::Smaller,
            Unit::Count,
        );
        if let Some(ours) = self.condition(Ours)
            && let Some(g) = growth(&ours.regret)
        {
            checks.push(Check {
                claim: format!("REG(k) at {headline} for Ours levels off"),
                paper: "Prop. 1 (theory)".into(),
                holds: g.class == GrowthClass::LevelsOff,
                significant: g.class == GrowthClass::LevelsOff,
                effect: g.ratio,
                p_value: None,
                p_holm: None,
                evidence: format!(
                    "second-half / first-half growth {:.3} (log k would give {:.3}): {}",
                    g.ratio, g.log_ratio, g.class
                ),
            });
        }
        if let Some(near) = self.layouts.len().checked_sub(1) {
            let name = &self.layouts[near];
            difference(
                &mut checks,
                format!("part 1 success at {name}: Ours+Written > Ours"),
                "proposed for the non-adapting participant, not run",
                (OursWritten, Ours),
                &|c| c.success_part1[near].clone(),
                Expect::Greater,
                Unit::Percent,
            );
            // The paper's two proposed remedies, built here.
            for (a, what) in [
                (OursAdaptive, "adaptive ε"),
                (OursAutoWritten, "auto-Written"),
                (OursAdaptiveAutoWritten, "both remedies"),
            ] {
                difference(
                    &mut checks,
                    format!("part 1 success at {name}: {} > Ours", a.label()),
                    &format!("proposed ({what}), not built"),
                    (a, Ours),
                    &|c| c.success_part1[near].clone(),
                    Expect::Greater,
                    Unit::Percent,
                );
            }
            difference(
                &mut checks,
                "inputs per part-1 reach: Ours adaptive ε < Ours".into(),
                "proposed (adaptive ε), not built",
                (OursAdaptive, Ours),
                &|c| c.inputs.clone(),
                Expect::Smaller,
                Unit::Count,
            );
            difference(
                &mut checks,
                format!("REG(K) at {headline}: Ours adaptive ε < Ours"),
                "proposed (adaptive ε), not built",
                (OursAdaptive, Ours),
                &|c| c.regret_at_k_slice(),
                Expect::Smaller,
                Unit::Count,
            );
            if let (Some(auto), Some(ours)) =
                (self.condition(OursAutoWritten), self.condition(Ours))
            {
                let cancellers = |c: &ConditionSummary| -> Vec<f64> {
                    c.kinds
                        .iter()
                        .zip(&c.success_part1[near])
                        .filter(|(k, _)| **k == ModelKind::Canceller)
                        .map(|(_, s)| *s)
                        .collect()
                };
                let (a, b) = (cancellers(auto), cancellers(ours));
                if !a.is_empty() && !b.is_empty() {
                    let effect = metrics::mean(&a) - metrics::mean(&b);
                    checks.push(Check {
                        claim: format!("cancellers' part 1 success at {name}: Ours+auto-Written > Ours"),
                        paper: "proposed (Written + Ours for them), not run".into(),
                        holds: effect > 0.0,
                        significant: effect > 0.0,
                        effect,
                        p_value: None,
                        p_holm: None,
                        evidence: format!(
                            "{:.0}% vs {:.0}% over {} and {} cancellers (too few to test; holds = higher)",
                            100.0 * metrics::mean(&a),
                            100.0 * metrics::mean(&b),
                            a.len(),
                            b.len()
                        ),
                    });
                }
            }
        }
        // Holm's correction across every tested claim of the run: a claim holds only
        // if it is still significant after it.
        let adjusted = holm(&checks.iter().map(|c| c.p_value).collect::<Vec<_>>());
        for (check, p_holm) in checks.iter_mut().zip(adjusted) {
            if let Some(p) = p_holm {
                check.p_holm = Some(p);
                check.holds = check.significant && p < SIGNIFICANCE;
            }
        }
        checks
    }
}

/// The level below which a difference counts.
pub const SIGNIFICANCE: f64 = 0.05;

/// The margin within which Belief Change counts as the same under two conditions: the
/// smallest gain the paper reports for any condition (2 %), so that "no difference"
/// means smaller than every effect the paper saw.
pub const BELIEF_CHANGE_MARGIN: f64 = 0.02;

/// What a claim expects of the test.
#[derive(Clone, Copy)]
enum Expect {
    Greater,
    Smaller,
    /// No difference: the means within ±margin (two one-sided tests).
    Equivalent {
        margin: f64,
    },
}

/// How a claim's means are shown.
#[derive(Clone, Copy)]
enum Unit {
    Percent,
    Signed,
    Count,
}

impl Unit {
    fn show(self, v: f64) -> String {
        match self {
            Unit::Percent => format!("{:.0}%", 100.0 * v),
            Unit::Signed => format!("{v:+.3}"),
            Unit::Count => format!("{v:.1}"),
        }
    }
}

/// One of the paper's claims, checked.
#[derive(Clone, Debug, Serialize)]
pub struct Check {
    /// The claim.
    pub claim: String,
    /// What the paper reports for it.
    pub paper: String,
    /// Whether the run supports it: significant in the claimed direction after Holm's
    /// correction across the run's claims (for a claimed non-difference: equivalent
    /// within the margin, by TOST, after the correction).
    pub holds: bool,
    /// The same before the correction (p < 0.05).
    pub significant: bool,
    /// The effect: mean of the first condition minus the second's (for the growth
    /// claim, the growth ratio).
    pub effect: f64,
    /// The test's p-value, where there is a test (exact Mann–Whitney, two-sided; TOST
    /// for a non-difference).
    pub p_value: Option<f64>,
    /// The p-value after Holm's correction across the run's tested claims.
    pub p_holm: Option<f64>,
    /// The numbers behind the verdict.
    pub evidence: String,
}

/// `p = 0.123` or `p < 0.001`.
fn p_is(value: f64) -> String {
    if value < 0.001 {
        "p < 0.001".into()
    } else {
        format!("p = {value:.3}")
    }
}

fn p(value: f64) -> String {
    if value < 0.001 {
        "<0.001".into()
    } else {
        format!("{value:.3}")
    }
}

/// The comparisons reported in every table: (a, b).
const PAIRS: [(StudyCondition, StudyCondition); 8] = [
    (StudyCondition::Ours, StudyCondition::NoAssist),
    (StudyCondition::Ours, StudyCondition::Written),
    (StudyCondition::OursWritten, StudyCondition::Ours),
    (StudyCondition::Written, StudyCondition::NoAssist),
    (StudyCondition::OursAdaptive, StudyCondition::Ours),
    (StudyCondition::OursAutoWritten, StudyCondition::Ours),
    (StudyCondition::OursAutoWritten, StudyCondition::OursWritten),
    (
        StudyCondition::OursAdaptiveAutoWritten,
        StudyCondition::Ours,
    ),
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
                    "regret_by_layout": summary.layouts.iter().cloned().zip(c.regret_by_layout.iter().cloned()).collect::<BTreeMap<_, _>>(),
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
    json!({
        "seed": run.request.seed,
        "regret_layout": summary.layouts.get(summary.regret_layout),
        "discriminability": discriminability_json(run),
        "fighting_detection": detection_facts(run),
        "conditions": conditions,
    })
}

/// The discriminability rows as JSON: per layout, per task, inputs to confidence of the
/// direct push, the style Ours shows, the most informative input and the best style.
fn discriminability_json(run: &StudyRun) -> serde_json::Value {
    run.discriminability
        .iter()
        .map(|row| {
            json!({
                "layout": row.layout,
                "direct": row.mean(|t| t.direct_style),
                "shown_by_ours": row.mean(|t| t.shown_style),
                "most_informative": row.mean(|t| t.most_informative_style),
                "best": row.mean(|t| t.best_style),
                "discriminates": row.discriminates(),
                "tasks": row.tasks,
            })
        })
        .collect::<Vec<_>>()
        .into()
}

/// Per model kind and condition: (participants, REG(K), part-1 success, part-3 success).
fn by_model(run: &StudyRun, summary: &Summary) -> BTreeMap<ModelKind, Vec<(usize, f64, f64, f64)>> {
    let mut out = BTreeMap::new();
    for &kind in ModelKind::ALL {
        if !run.draws.iter().flatten().any(|d| d.kind == kind) {
            continue;
        }
        let row = summary
            .conditions
            .iter()
            .zip(&run.draws)
            .map(|(c, draws)| {
                let members: Vec<usize> = draws
                    .iter()
                    .enumerate()
                    .filter(|(_, d)| d.kind == kind)
                    .map(|(i, _)| i)
                    .collect();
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
    let index = StudyCondition::ALL
        .iter()
        .position(|c| *c == StudyCondition::NoAssist)?;
    let none = summary.condition(StudyCondition::NoAssist)?;
    let curves: Vec<Vec<f64>> = run
        .draws
        .get(index)?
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
        "config": run.request.config,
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
        "late_style_offsets": late_style_offsets(run, summary.regret_layout),
        "checks": summary.checks(),
        "planner_ticks": run.ticks,
        "seconds": run.elapsed.as_secs_f64(),
        "threads": run.request.threads,
        "draws": run.draws,
    })
}

/// Per condition and model: how far (in styles) from the style Ours shows the pulls of
/// the second half of the headline REG run were — where the pulls go.
fn late_style_offsets(run: &StudyRun, layout: usize) -> serde_json::Value {
    let mut out = serde_json::Map::new();
    for ((condition, participants), draws) in run.records.iter().zip(&run.draws) {
        let mut per_model: BTreeMap<String, BTreeMap<i64, usize>> = BTreeMap::new();
        for (draw, p) in draws.iter().zip(participants) {
            let Some(regret_run) = p.regret_runs.get(layout) else {
                continue;
            };
            let half = regret_run.len() / 2;
            let counts = per_model.entry(draw.kind.to_string()).or_default();
            for r in &regret_run[half..] {
                *counts
                    .entry(r.style as i64 - r.shown_style as i64)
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
    // The pairs whose conditions both ran (a live study runs some of them).
    let pairs: Vec<(StudyCondition, StudyCondition)> = PAIRS
        .into_iter()
        .filter(|(a, b)| summary.condition(*a).is_some() && summary.condition(*b).is_some())
        .collect();
    for (a, b) in &pairs {
        let _ = write!(header, " p {} vs {} |", a.label(), b.label());
        rule.push_str("---:|");
    }
    let _ = writeln!(out, "{header}\n{rule}");
    for (name, measure) in rows {
        let mut line = format!("| {name} |");
        for c in &summary.conditions {
            let values = measure(c);
            // A measure no participant gave (a live session without beliefs) is no 0.
            let cell = if values.is_empty() {
                "–".to_string()
            } else {
                format_value(&values)
            };
            let _ = write!(line, " {cell} |");
        }
        for (a, b) in &pairs {
            let cell = match (summary.condition(*a), summary.condition(*b)) {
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

/// The discriminability table: inputs to belief 0.9 (teleoperation, full speed, no
/// noise), mean over a layout's tasks.
pub fn discriminability_markdown(out: &mut String, run: &StudyRun) {
    let _ = writeln!(
        out,
        "## Can the layouts tell the methods apart?\n\n\
         Inputs until the robot's belief in the operator's task reaches {}, under teleoperation, at full speed, with no noise, \
         holding one input style (mean over the layout's tasks). A layout discriminates when the direct push needs at least {}× \
         the best style's inputs and at least {} more.\n",
        crate::discriminability::CONFIDENT,
        crate::discriminability::DISCRIMINATING_RATIO,
        crate::discriminability::DISCRIMINATING_GAP
    );
    let _ = writeln!(
        out,
        "| layout | direct | shown by Ours | most informative (ε = ∞) | best style | best offset | discriminates |\n|---|---:|---:|---:|---:|---|---|"
    );
    let config = &run.request.config;
    for row in &run.discriminability {
        let styles = if row.layout == config.part3.layout.name {
            &config.part3.styles
        } else {
            &config.part1.styles
        };
        let best: Vec<String> = row
            .tasks
            .iter()
            .map(|t| {
                let v = styles.value(t.best_style);
                match styles {
                    StyleSpace::Rotation { .. } => format!("{} {v:+.0}°", t.task),
                    StyleSpace::Wiggle { .. } => format!("{} {v:.2}", t.task),
                }
            })
            .collect();
        let _ = writeln!(
            out,
            "| {} | {:.1} | {:.1} | {:.1} | {:.1} | {} | {} |",
            row.layout,
            row.mean(|t| t.direct_style),
            row.mean(|t| t.shown_style),
            row.mean(|t| t.most_informative_style),
            row.mean(|t| t.best_style),
            best.join(", "),
            if row.discriminates() { "yes" } else { "**no**" }
        );
    }
    let _ = writeln!(
        out,
        "\n(Best offset: degrees from the straight line in parts 1 and 2, wiggle amplitude as a fraction of full tilt in part 3. \
         A style that never gets there counts {} inputs, the reach's tick limit.)\n",
        run.discriminability.first().map_or(0, |r| r.never)
    );
}

/// The claims table over one or more seeds. Per claim: in how many seeds it holds
/// after Holm's correction and before it — over seeds, that is the power of a study of
/// this size under the simulated population, not the probability that the claim is
/// true — and the pooled effect (the mean over seeds of the difference in means) with
/// its 95 % interval across seeds.
pub fn claims_markdown(out: &mut String, seeds: &[Vec<Check>]) {
    let n = seeds.len();
    let _ = writeln!(
        out,
        "| claim | paper | holds (Holm) in | significant (uncorrected) in | pooled effect [95 % interval over seeds] | median p |\n|---|---|---:|---:|---|---:|"
    );
    let Some(first) = seeds.first() else {
        return;
    };
    let plural = if n == 1 { "" } else { "s" };
    for (i, check) in first.iter().enumerate() {
        let rows: Vec<&Check> = seeds.iter().filter_map(|s| s.get(i)).collect();
        let holds = rows.iter().filter(|c| c.holds).count();
        let significant = rows.iter().filter(|c| c.significant).count();
        let effects: Vec<f64> = rows.iter().map(|c| c.effect).collect();
        let ps: Vec<f64> = rows.iter().filter_map(|c| c.p_value).collect();
        let pooled = mean_interval(&effects);
        let points = check.claim.contains("success");
        let show = |v: f64| {
            if points {
                format!("{:+.0} pts", 100.0 * v)
            } else {
                format!("{v:+.3}")
            }
        };
        let effect = match (pooled.low, pooled.high) {
            (Some(low), Some(high)) => {
                format!("{} [{}, {}]", show(pooled.mean), show(low), show(high))
            }
            _ => show(pooled.mean),
        };
        let _ = writeln!(
            out,
            "| {} | {} | {holds} of {n} seed{plural} | {significant} of {n} | {effect} | {} |",
            check.claim,
            check.paper,
            if ps.is_empty() {
                "–".to_string()
            } else {
                p(metrics::median(&ps))
            }
        );
    }
    out.push('\n');
}

/// One participant of a condition that runs the fighting detector.
#[derive(Clone, Debug, Serialize)]
pub struct DetectionFact {
    /// The condition.
    pub condition: StudyCondition,
    /// The participant's model.
    pub model: ModelKind,
    /// When the detector fired, if it did.
    pub detected: Option<crate::protocol::Detection>,
    /// The reaches it judged, in order.
    pub judged: Vec<crate::protocol::Judgement>,
}

/// The detector's outcome for every participant of the conditions that run it.
pub fn detection_facts(run: &StudyRun) -> Vec<DetectionFact> {
    run.records
        .iter()
        .zip(&run.draws)
        .filter(|((c, _), _)| c.detects())
        .flat_map(|((c, participants), draws)| {
            participants.iter().zip(draws).map(|(p, d)| DetectionFact {
                condition: *c,
                model: d.kind,
                detected: p.fighting_detected,
                judged: p
                    .part1
                    .iter()
                    .flatten()
                    .chain(&p.part3)
                    .filter_map(|r| r.mirror)
                    .collect(),
            })
        })
        .collect()
}

/// The detection table: per model, how often the detector fired (for the cancellers a
/// detection, for everyone else a false alarm) and after how long.
pub fn detection_markdown(
    out: &mut String,
    facts: &[DetectionFact],
    seeds: usize,
    detector: &convey_assist::adaptation::FightingDetector,
) {
    let _ = writeln!(
        out,
        "## The fighting detector ({} seed{}, conditions {} and {})\n\n\
         Its settings: an input mirrors when its mirror score lies in [{:.3}, {:.3}], a reach of at least {} scored inputs \
         mirrors when at least {:.0} % of them do, {} mirroring reaches in a row fire it.\n\n\
         Delay from the first assisted input of part 1 to the input on which it fired (reaches: those finished before the one \
         it fired in). For cancellers a firing is a detection; \
         for every other model it is a false alarm. \"Within 2 shown\": fired by the second reach on a task the participant had \
         already seen demonstrated (the detector scores nothing before that; target ≥ 90 % of cancellers, ≤ 2 % of the others).\n\n\
         \"Judged reaches\": the reaches it judged (scored against a goal demonstrated for in an earlier reach), with the \
         quartiles of the share of their pushes that mirrored what was shown (within the band) and the share of reaches \
         judged to mirror.\n\n\
         | model | participants | fired | within 2 shown | median delay: reaches / inputs / s | fastest / slowest (inputs) | judged reaches | pushes mirroring, p25 / median / p75 | reaches mirroring |\n|---|---:|---:|---:|---|---|---:|---|---:|",
        seeds,
        if seeds == 1 { "" } else { "s" },
        StudyCondition::OursAutoWritten.label(),
        StudyCondition::OursAdaptiveAutoWritten.label(),
        detector.threshold,
        detector.at_most,
        detector.min_inputs,
        100.0 * detector.mirroring_share,
        detector.reaches,
    );
    for &kind in ModelKind::ALL {
        let of_kind: Vec<&DetectionFact> = facts.iter().filter(|f| f.model == kind).collect();
        if of_kind.is_empty() {
            continue;
        }
        let fired: Vec<crate::protocol::Detection> =
            of_kind.iter().filter_map(|f| f.detected).collect();
        let median_of = |f: &dyn Fn(&crate::protocol::Detection) -> f64| {
            metrics::median(&fired.iter().map(f).collect::<Vec<_>>())
        };
        let delay = if fired.is_empty() {
            "–".to_string()
        } else {
            format!(
                "{:.0} / {:.0} / {:.1}",
                median_of(&|d| f64::from(d.reaches)),
                median_of(&|d| f64::from(d.inputs)),
                median_of(&|d| d.seconds)
            )
        };
        let range = match (
            fired.iter().map(|d| d.inputs).min(),
            fired.iter().map(|d| d.inputs).max(),
        ) {
            (Some(a), Some(b)) => format!("{a} / {b}"),
            _ => "–".into(),
        };
        let soon = fired.iter().filter(|d| d.after_shown <= 2).count();
        // One decimal below 10 %: 1 of 480 is 0.2 %, not 0 %.
        let share = |n: usize| {
            let p = 100.0 * n as f64 / of_kind.len() as f64;
            if p > 0.0 && p < 10.0 {
                format!("{p:.1}%")
            } else {
                format!("{p:.0}%")
            }
        };
        let judged: Vec<crate::protocol::Judgement> = of_kind
            .iter()
            .flat_map(|f| f.judged.iter().copied())
            .collect();
        let mirrors: Vec<f64> = judged.iter().map(|j| j.score).collect();
        let in_band = judged.iter().filter(|j| j.mirrored).count();
        let quartiles = if mirrors.is_empty() {
            "–".to_string()
        } else {
            format!(
                "{:.2} / {:.2} / {:.2}",
                metrics::quantile(&mirrors, 0.25),
                metrics::quantile(&mirrors, 0.5),
                metrics::quantile(&mirrors, 0.75)
            )
        };
        let band_share = if mirrors.is_empty() {
            "–".to_string()
        } else {
            format!("{:.0}%", 100.0 * in_band as f64 / mirrors.len() as f64)
        };
        let _ = writeln!(
            out,
            "| {kind} | {} | {} ({}) | {soon} ({}) | {delay} | {range} | {} | {quartiles} | {band_share} |",
            of_kind.len(),
            fired.len(),
            share(fired.len()),
            share(soon),
            mirrors.len()
        );
    }
    out.push('\n');
}

/// claims.json: per claim, what the paper reports and, per seed, the check.
pub fn claims_json(first_seed: u64, across: &[Vec<Check>]) -> serde_json::Value {
    let claims: Vec<serde_json::Value> = across
        .first()
        .map(|first| {
            first
                .iter()
                .enumerate()
                .map(|(i, check)| {
                    let rows: Vec<&Check> = across.iter().filter_map(|s| s.get(i)).collect();
                    let effects: Vec<f64> = rows.iter().map(|c| c.effect).collect();
                    json!({
                        "claim": check.claim,
                        "paper": check.paper,
                        "holds_in": rows.iter().filter(|c| c.holds).count(),
                        "significant_uncorrected_in": rows.iter().filter(|c| c.significant).count(),
                        "seeds": rows.len(),
                        "median_effect": metrics::median(&effects),
                        "pooled_effect": mean_interval(&effects),
                        "per_seed": rows,
                    })
                })
                .collect()
        })
        .unwrap_or_default();
    json!({"first_seed": first_seed, "seeds": across.len(), "claims": claims})
}

/// Which seeds summary.md covers: one, or several of which the per-seed tables show the
/// first.
fn seeds_heading(first: u64, seeds: usize) -> String {
    if seeds > 1 {
        format!(
            "seeds {first}…{} (the claims over all of them and the fighting detector pool every seed; the other tables are seed {first}'s)",
            first.wrapping_add(seeds as u64 - 1)
        )
    } else {
        format!("seed {first}")
    }
}

/// The tables of the paper's measures per condition, with the pairwise tests: part 1's
/// success per layout, Belief Change, part 3's success, inputs per part-1 reach (the
/// simulated study's summary and a live study's analysis alike).
pub fn measures_markdown(out: &mut String, summary: &Summary) {
    let _ = writeln!(
        out,
        "## Part 1: Success Rate (completed with fewer inputs than the average completed interaction at the layout, No Assist + Written + Ours)\n"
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
    table_with_tests(out, summary, &rows_ref, &pct);

    let _ = writeln!(
        out,
        "## Part 2: Belief Change (after part 1 minus before, no assistance)\n"
    );
    table_with_tests(
        out,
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
        out,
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
        out,
        summary,
        &[("inputs".into(), &|c: &ConditionSummary| c.inputs.clone())],
        &|v| format!("{:.1}", metrics::mean(v)),
    );
}

/// summary.md: the tables with p-values; `across` holds the checks of every seed run.
pub fn summary_markdown(
    run: &StudyRun,
    summary: &Summary,
    across: &[Vec<Check>],
    detections: &[DetectionFact],
) -> String {
    let r = &run.request;
    let mut out = String::new();
    let _ = writeln!(
        out,
        "# Study simulation\n\n{}, {} participants per condition (different people in every condition, as the paper's between-subjects design), \
         REG runs of {} interactions, population `{}`.\n\
         p: two-sided Mann–Whitney U on per-participant values. The success bars pool No Assist, Written and Ours (the paper's conditions).\n",
        seeds_heading(r.seed, across.len()),
        r.participants,
        r.interactions,
        r.config.population
    );
    for (condition, draws) in StudyCondition::ALL.iter().zip(&run.draws) {
        let composition: Vec<String> = ModelKind::ALL
            .iter()
            .filter_map(|k| {
                let n = draws.iter().filter(|d| d.kind == *k).count();
                (n > 0).then(|| format!("{n} {k}"))
            })
            .collect();
        let _ = writeln!(out, "- {}: {}", condition.label(), composition.join(", "));
    }
    out.push('\n');
    discriminability_markdown(&mut out, run);

    if across.len() > 1 {
        let _ = writeln!(
            out,
            "## The paper's claims over {} seeds ({}…{})\n\nThe tables below this one are seed {}'s.\n",
            across.len(),
            r.seed,
            r.seed.wrapping_add(across.len() as u64 - 1),
            r.seed
        );
        claims_markdown(&mut out, across);
    }
    let _ = writeln!(out, "## The paper's claims, seed {}\n", r.seed);
    claims_markdown(&mut out, &[summary.checks()]);
    detection_markdown(
        &mut out,
        detections,
        across.len().max(1),
        &r.config.fighting,
    );
    if let Some((fit, g)) = explorer_fit(run, summary) {
        let _ = writeln!(
            out,
            "The explorers alone under No Assist: {:.2} + {:.2}·ln k, R² {:.3}; growth ratio {:.3}: {}.\n",
            fit.a, fit.b, fit.r_squared, g.ratio, g.class
        );
    }

    measures_markdown(&mut out, summary);

    let k = r.interactions;
    let _ = writeln!(
        out,
        "## REG(k): reaches with an uninformative input among the first k\n\n\
         An input is informative when it gets at least half of the saving in inputs the best input has over the direct push \
         (the discriminability table). The headline layout is `{}`; the others are reported too.\n",
        summary
            .layouts
            .get(summary.regret_layout)
            .map_or("", String::as_str)
    );
    let marks: Vec<usize> = [1, 10, k / 2, k]
        .into_iter()
        .filter(|m| *m >= 1 && *m <= k)
        .collect::<std::collections::BTreeSet<_>>()
        .into_iter()
        .collect();
    let mut header = String::from("| layout | condition |");
    let mut rule = String::from("|---|---|");
    for m in &marks {
        let _ = write!(header, " REG({m}) |");
        rule.push_str("---:|");
    }
    let _ = writeln!(out, "{header} growth |\n{rule}---|");
    for (l, layout) in summary.layouts.iter().enumerate() {
        for c in &summary.conditions {
            let Some(curve) = c.regret_by_layout.get(l) else {
                continue;
            };
            let mut line = format!("| {layout} | {} |", c.condition.label());
            for m in &marks {
                let _ = write!(line, " {:.2} |", curve.get(m - 1).copied().unwrap_or(0.0));
            }
            let g = growth(curve).map_or("–".to_string(), |g| {
                format!("{} ({:.3})", g.class, g.ratio)
            });
            let _ = writeln!(out, "{line} {g} |");
        }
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
