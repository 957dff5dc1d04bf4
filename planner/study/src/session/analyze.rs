//! `convey-study analyze STUDY_DIR`: the paper's measures from the sessions a study
//! directory holds, in the simulated study's own tables, tests and plot, so that a
//! human study and a simulated one are read the same way: per part-1 layout the
//! success rate (completed with fewer inputs than the average completed reach there
//! over the paper's three conditions), Belief Change (mean belief in the task over part
//! 2 after minus before), part 3's success, inputs per part-1 reach, with the pairwise
//! Mann–Whitney tests. Inputs and beliefs come from each reach's bag ([`from_bags`]),
//! which must be there and be that reach's. REG(k) needs the style of each reach, which a person's inputs
//! do not name: it is not computed. Only complete sessions are analysed; a study
//! directory holds one study (one set-up), and sessions of another are refused.

use super::bag;
use super::plan::Part;
use super::record::{self, ReachRecord, SessionRecord};
use crate::StudyCondition;
use crate::metrics;
use crate::report::{ConditionSummary, Summary, measures_markdown};
use anyhow::{Context, Result, ensure};
use clap::Args;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::PathBuf;

/// `convey-study analyze`'s command line.
#[derive(Args, Debug)]
pub struct AnalyzeArgs {
    /// The study directory the sessions were recorded into.
    #[arg(value_name = "STUDY_DIR")]
    pub study_dir: PathBuf,
    /// Where to write analysis.md, analysis.json and success.svg (default: STUDY_DIR).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One participant's measures.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParticipantMeasures {
    /// Their ID.
    pub participant: String,
    /// Their condition.
    pub condition: StudyCondition,
    /// Part 1's success rate per layout (0–1).
    pub success_part1: Vec<f64>,
    /// Part 3's success rate.
    pub success_part3: f64,
    /// Belief Change, if part 2's statuses gave beliefs on both sides.
    pub belief_change: Option<f64>,
    /// Mean inputs per part-1 reach.
    pub inputs: f64,
    /// Reaches completed, of all.
    pub completed: (usize, usize),
}

/// How the bags' measures agree with what session.json kept live.
#[derive(Clone, Debug, Default, PartialEq, Serialize)]
pub struct BagAgreement {
    /// Reaches measured from their bags.
    pub reaches: usize,
    /// Of those, with the same inputs counted.
    pub same_inputs: usize,
    /// The largest difference in inputs (commands).
    pub largest_difference: u64,
    /// Bags cut short (a crash while writing), and why.
    pub cut_short: Vec<String>,
}

/// Takes each reach's inputs and belief in the complete sessions from its bag (the
/// analysis measures what was recorded), refusing a missing bag or one of another
/// reach, session or study; says how they agree with session.json.
pub fn from_bags(sessions: &mut [SessionRecord], study: &std::path::Path) -> Result<BagAgreement> {
    let mut agreement = BagAgreement::default();
    for s in sessions.iter_mut().filter(|s| s.complete()) {
        let dir = record::session_dir(study, &s.participant);
        for r in &mut s.reaches {
            let path = bag::path_of(&dir, r.index);
            ensure!(
                path.exists(),
                "reach {} of participant {} has no bag ({}): the analysis measures from the bags",
                r.index + 1,
                s.participant,
                path.display()
            );
            let m = bag::measure(&path)?;
            let h = &m.header;
            ensure!(
                h.participant == s.participant
                    && h.study_config_sha256 == s.study_config_sha256
                    && h.index == r.index
                    && s.plan.get(r.index) == Some(&h.reach),
                "{} holds reach {} of participant {} (study set-up {}), not reach {} of {}:                  a bag from another session or study",
                path.display(),
                h.index + 1,
                h.participant,
                h.study_config_sha256,
                r.index + 1,
                s.participant
            );
            let difference = m.inputs.abs_diff(r.inputs);
            agreement.reaches += 1;
            agreement.same_inputs += usize::from(difference == 0);
            agreement.largest_difference = agreement.largest_difference.max(difference);
            if let Some(why) = m.cut_short {
                agreement
                    .cut_short
                    .push(format!("{}: {why}", path.display()));
            }
            r.inputs = m.inputs;
            r.mean_belief = m.mean_belief;
        }
    }
    Ok(agreement)
}

/// The whole analysis.
#[derive(Clone, Debug, Serialize)]
pub struct Analysis {
    /// Part 1's layouts, in order.
    pub layouts: Vec<String>,
    /// The success bar per part-1 layout (mean inputs of the completed reaches of the
    /// paper's three conditions).
    pub part1_thresholds: Vec<f64>,
    /// Part 3's bar.
    pub part3_threshold: f64,
    /// Per complete session.
    pub participants: Vec<ParticipantMeasures>,
    /// Sessions not complete (not analysed): ID, reaches done, reaches planned.
    pub incomplete: Vec<(String, usize, usize)>,
    /// The study set-up's SHA-256, shared by every session.
    pub study_config_sha256: String,
    /// How the bags agree with session.json (set by [`run`]).
    pub bags: BagAgreement,
    /// What ran the complete sessions ([`SessionRecord::stack`]), and how many each.
    pub stacks: Vec<(String, usize)>,
}

/// The reaches of a session in `part` (at `layout` if given).
fn reaches_in<'s>(
    s: &'s SessionRecord,
    part: Part,
    layout: Option<&'s str>,
) -> impl Iterator<Item = &'s ReachRecord> + 's {
    s.reaches.iter().filter(move |r| {
        s.plan
            .get(r.index)
            .is_some_and(|p| p.part == part && layout.is_none_or(|l| p.layout == l))
    })
}

/// Mean inputs of the completed reaches among `reaches` (0 if none).
fn completed_mean<'a>(reaches: impl Iterator<Item = &'a ReachRecord>) -> f64 {
    let inputs: Vec<f64> = reaches
        .filter(|r| r.completed)
        .map(|r| r.inputs as f64)
        .collect();
    metrics::mean(&inputs)
}

/// The share of `reaches` completed with fewer inputs than `threshold` (0 if none).
fn success<'a>(reaches: impl Iterator<Item = &'a ReachRecord>, threshold: f64) -> f64 {
    let (mut n, mut ok) = (0usize, 0usize);
    for r in reaches {
        n += 1;
        ok += usize::from(r.completed && (r.inputs as f64) < threshold);
    }
    if n == 0 { 0.0 } else { ok as f64 / n as f64 }
}

fn mean_belief<'a>(reaches: impl Iterator<Item = &'a ReachRecord>) -> Option<f64> {
    let beliefs: Vec<f64> = reaches.filter_map(|r| r.mean_belief).collect();
    (!beliefs.is_empty()).then(|| metrics::mean(&beliefs))
}

/// The first of `sessions`, once every one is of its study set-up (a study directory
/// holds one study).
fn one_study(sessions: &[SessionRecord]) -> Result<&SessionRecord> {
    let first = sessions.first().context("no sessions")?;
    for s in sessions {
        ensure!(
            s.study_config_sha256 == first.study_config_sha256,
            "participant {}'s session ran another study set-up (SHA-256 {}) than {}'s ({}): \
             a study directory holds one study",
            s.participant,
            s.study_config_sha256,
            first.participant,
            first.study_config_sha256
        );
    }
    Ok(first)
}

/// "1 complete session", "3 complete sessions".
fn complete_sessions(n: usize) -> String {
    format!("{n} complete session{}", if n == 1 { "" } else { "s" })
}

/// How many of `sessions` each stack ran, in the order first met.
fn stacks(sessions: &[&SessionRecord]) -> Vec<(String, usize)> {
    let mut stacks: Vec<(String, usize)> = Vec::new();
    for s in sessions {
        match stacks.iter_mut().find(|(name, _)| *name == s.stack) {
            Some((_, n)) => *n += 1,
            None => stacks.push((s.stack.clone(), 1)),
        }
    }
    stacks
}

/// Measures the complete sessions among `sessions` (all of one study set-up).
pub fn analyse(sessions: &[SessionRecord]) -> Result<Analysis> {
    let first = one_study(sessions)?;
    let (complete, incomplete): (Vec<&SessionRecord>, Vec<&SessionRecord>) =
        sessions.iter().partition(|s| s.complete());
    let mut layouts: Vec<String> = Vec::new();
    for p in first.plan.iter().filter(|p| p.part == Part::Part1) {
        if !layouts.contains(&p.layout) {
            layouts.push(p.layout.clone());
        }
    }
    let in_paper = || complete.iter().filter(|s| s.condition.in_paper());
    let part1_thresholds: Vec<f64> = layouts
        .iter()
        .map(|l| completed_mean(in_paper().flat_map(|s| reaches_in(s, Part::Part1, Some(l)))))
        .collect();
    let part3_threshold = completed_mean(in_paper().flat_map(|s| reaches_in(s, Part::Part3, None)));
    let participants = complete
        .iter()
        .map(|s| {
            let part1: Vec<&ReachRecord> = reaches_in(s, Part::Part1, None).collect();
            let inputs: Vec<f64> = part1.iter().map(|r| r.inputs as f64).collect();
            let before = mean_belief(reaches_in(s, Part::Part2Before, None));
            let after = mean_belief(reaches_in(s, Part::Part2After, None));
            ParticipantMeasures {
                participant: s.participant.clone(),
                condition: s.condition,
                success_part1: layouts
                    .iter()
                    .zip(&part1_thresholds)
                    .map(|(l, bar)| success(reaches_in(s, Part::Part1, Some(l)), *bar))
                    .collect(),
                success_part3: success(reaches_in(s, Part::Part3, None), part3_threshold),
                belief_change: before.zip(after).map(|(b, a)| a - b),
                inputs: metrics::mean(&inputs),
                completed: (
                    s.reaches.iter().filter(|r| r.completed).count(),
                    s.reaches.len(),
                ),
            }
        })
        .collect();
    Ok(Analysis {
        layouts,
        part1_thresholds,
        part3_threshold,
        participants,
        incomplete: incomplete
            .iter()
            .map(|s| (s.participant.clone(), s.reaches.len(), s.plan.len()))
            .collect(),
        study_config_sha256: first.study_config_sha256.clone(),
        bags: BagAgreement::default(),
        stacks: stacks(&complete),
    })
}

impl Analysis {
    /// The simulated study's summary of these measures: one column per condition that
    /// has participants.
    pub fn summary(&self) -> Summary {
        let conditions = StudyCondition::ALL
            .iter()
            .filter_map(|c| {
                let of: Vec<&ParticipantMeasures> = self
                    .participants
                    .iter()
                    .filter(|p| p.condition == *c)
                    .collect();
                (!of.is_empty()).then(|| ConditionSummary {
                    condition: *c,
                    kinds: Vec::new(),
                    success_part1: (0..self.layouts.len())
                        .map(|l| of.iter().map(|p| p.success_part1[l]).collect())
                        .collect(),
                    success_part3: of.iter().map(|p| p.success_part3).collect(),
                    belief_change: of.iter().filter_map(|p| p.belief_change).collect(),
                    inputs: of.iter().map(|p| p.inputs).collect(),
                    regret_curves: Vec::new(),
                    regret: Vec::new(),
                    regret_curves_by_layout: Vec::new(),
                    regret_by_layout: Vec::new(),
                })
            })
            .collect();
        Summary {
            layouts: self.layouts.clone(),
            regret_layout: 0,
            part1_thresholds: self.part1_thresholds.clone(),
            part3_threshold: self.part3_threshold,
            conditions,
        }
    }

    /// analysis.md.
    pub fn markdown(&self, study: &std::path::Path) -> String {
        let mut out = String::new();
        let _ = writeln!(
            out,
            "# Study analysis: {}\n\n{} ({}); study set-up SHA-256 `{}`. \
             Inputs and beliefs are measured from the reaches' bags: {} of {} reaches count \
             the same inputs as the session did while it ran (largest difference {}).\n\
             p: two-sided Mann–Whitney U on per-participant values, as the simulated study's \
             summary, for each pair of conditions that both ran; with 3 participants or fewer \
             per condition no difference can reach p < .05 (the smallest exact p of 3 against 3 \
             is 0.1). The success bars pool No Assist, Written and Ours (the paper's conditions); \
             Written runs the planner's no-assist condition, with the description on the panel. \
             REG(k) is not computed: it needs the style of each reach, which a person's inputs \
             do not name.\n",
            study.display(),
            complete_sessions(self.participants.len()),
            self.stacks
                .iter()
                .map(|(stack, n)| format!("{n} on {stack}"))
                .collect::<Vec<_>>()
                .join(", "),
            self.study_config_sha256,
            self.bags.same_inputs,
            self.bags.reaches,
            self.bags.largest_difference
        );
        for cut in &self.bags.cut_short {
            let _ = writeln!(
                out,
                "- a bag cut short (read up to its last whole record): {cut}"
            );
        }
        for c in StudyCondition::ALL {
            let ids: Vec<&str> = self
                .participants
                .iter()
                .filter(|p| p.condition == *c)
                .map(|p| p.participant.as_str())
                .collect();
            if !ids.is_empty() {
                let _ = writeln!(out, "- {}: {} ({})", c.label(), ids.len(), ids.join(", "));
            }
        }
        if !self.incomplete.is_empty() {
            let list: Vec<String> = self
                .incomplete
                .iter()
                .map(|(id, done, of)| format!("{id} ({done} of {of} reaches)"))
                .collect();
            let _ = writeln!(
                out,
                "- not analysed, not complete (`convey-study session --resume`): {}",
                list.join(", ")
            );
        }
        out.push('\n');
        measures_markdown(&mut out, &self.summary());
        let _ = writeln!(out, "## Per participant\n");
        let layouts: Vec<String> = self.layouts.iter().map(|l| format!("part 1 {l}")).collect();
        let _ = writeln!(
            out,
            "| participant | condition | completed | {} | part 3 | belief change | inputs per part-1 reach |",
            layouts.join(" | ")
        );
        let _ = writeln!(
            out,
            "|---|---|---:|{}---:|---:|---:|",
            "---:|".repeat(layouts.len())
        );
        for p in &self.participants {
            let success: Vec<String> = p
                .success_part1
                .iter()
                .map(|v| format!("{:.0}%", 100.0 * v))
                .collect();
            let _ = writeln!(
                out,
                "| {} | {} | {} of {} | {} | {:.0}% | {} | {:.1} |",
                p.participant,
                p.condition.label(),
                p.completed.0,
                p.completed.1,
                success.join(" | "),
                100.0 * p.success_part3,
                p.belief_change.map_or("–".into(), |b| format!("{b:+.3}")),
                p.inputs
            );
        }
        out
    }
}

/// Analyses a study directory and writes analysis.md, analysis.json and success.svg.
pub fn run(args: AnalyzeArgs) -> Result<()> {
    let study = &args.study_dir;
    ensure!(
        study.is_dir(),
        "{} is not a study directory (convey-study session --study-dir DIR writes one)",
        study.display()
    );
    let mut sessions = record::sessions(study)?;
    ensure!(
        !sessions.is_empty(),
        "no sessions in {} (each participant's is <ID>/session.json)",
        study.display()
    );
    one_study(&sessions)?;
    let bags = from_bags(&mut sessions, study)?;
    let mut analysis = analyse(&sessions)?;
    analysis.bags = bags;
    ensure!(
        !analysis.participants.is_empty(),
        "no complete session in {} ({} begun: go on with convey-study session --resume, \
         or run an in-process one again under a new ID)",
        study.display(),
        analysis.incomplete.len()
    );
    let out = args.out.clone().unwrap_or_else(|| study.clone());
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let markdown = analysis.markdown(study);
    std::fs::write(out.join("analysis.md"), &markdown)
        .with_context(|| format!("writing {}", out.join("analysis.md").display()))?;
    std::fs::write(
        out.join("analysis.json"),
        serde_json::to_string_pretty(&analysis)?,
    )
    .with_context(|| format!("writing {}", out.join("analysis.json").display()))?;
    crate::plots::success_svg(&out.join("success.svg"), &analysis.summary())?;
    convey_node::outln!(
        "{} analysed ({} not complete); wrote {}/{{analysis.md,analysis.json,success.svg}}",
        complete_sessions(analysis.participants.len()),
        analysis.incomplete.len(),
        out.display()
    )?;
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::session::plan::PlannedReach;

    fn session(
        id: &str,
        condition: StudyCondition,
        far: [u64; 2],
        beliefs: [f64; 2],
    ) -> SessionRecord {
        let planned = |part, layout: &str| PlannedReach {
            part,
            layout: layout.into(),
            task: "soup_can".into(),
        };
        let plan = vec![
            planned(Part::Part2Before, "transfer"),
            planned(Part::Part1, "far"),
            planned(Part::Part1, "far"),
            planned(Part::Part2After, "transfer"),
            planned(Part::Part3, "drawer"),
        ];
        let reach = |index: usize, inputs: u64, belief: Option<f64>| ReachRecord {
            index,
            completed: true,
            inputs,
            seconds: 1.0,
            final_distance: 0.01,
            mean_belief: belief,
            theta_star: "soup_can".into(),
            started_unix_s: 0.0,
        };
        SessionRecord {
            kind: record::SESSION_KIND.into(),
            participant: id.into(),
            condition,
            assigned: "balanced".into(),
            seed: 1,
            descriptions: None,
            description_handed_at: None,
            station_inputs: Vec::new(),
            software: "test".into(),
            stack: record::LIVE.into(),
            study_config_sha256: "abc".into(),
            planner_config: serde_json::Value::Null,
            home: [0.5, 0.0, 0.4],
            started_unix_s: vec![0.0],
            finished_unix_s: Some(1.0),
            aborted: false,
            interrupted: 0,
            in_progress: None,
            reaches: vec![
                reach(0, 100, Some(beliefs[0])),
                reach(1, far[0], None),
                reach(2, far[1], None),
                reach(3, 100, Some(beliefs[1])),
                reach(4, 40, None),
            ],
            plan,
        }
    }

    #[test]
    fn measures_are_the_papers_against_the_pooled_bar() {
        let slow = session("P01", StudyCondition::NoAssist, [30, 50], [0.5, 0.5]);
        let quick = session("P02", StudyCondition::Ours, [10, 20], [0.5, 0.7]);
        let mut begun = session("P03", StudyCondition::Written, [1, 1], [0.5, 0.9]);
        begun.reaches.truncate(2);
        let a = analyse(&[slow, quick, begun]).unwrap();
        assert_eq!(a.layouts, ["far"]);
        // The bar pools the complete sessions: (30 + 50 + 10 + 20) / 4.
        assert_eq!(a.part1_thresholds, [27.5]);
        let by_id = |id: &str| a.participants.iter().find(|p| p.participant == id).unwrap();
        assert_eq!(by_id("P01").success_part1, [0.0]);
        assert_eq!(by_id("P02").success_part1, [1.0]);
        assert!((by_id("P02").belief_change.unwrap() - 0.2).abs() < 1e-12);
        assert_eq!(by_id("P01").inputs, 40.0);
        // Part 3's bar is 40 inputs, and 40 is not fewer.
        assert_eq!(by_id("P02").success_part3, 0.0);
        assert_eq!(a.incomplete, [("P03".to_string(), 2, 5)]);
        let summary = a.summary();
        let conditions: Vec<StudyCondition> =
            summary.conditions.iter().map(|c| c.condition).collect();
        assert_eq!(conditions, [StudyCondition::NoAssist, StudyCondition::Ours]);
    }

    #[test]
    fn sessions_of_another_study_are_refused() {
        let mut other = session("P09", StudyCondition::Ours, [10, 20], [0.5, 0.7]);
        other.study_config_sha256 = "def".into();
        let e = analyse(&[
            session("P01", StudyCondition::NoAssist, [30, 50], [0.5, 0.5]),
            other,
        ])
        .unwrap_err();
        assert!(
            format!("{e}").contains("P09's session ran another study set-up"),
            "{e}"
        );
    }
}
