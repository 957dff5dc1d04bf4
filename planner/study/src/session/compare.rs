//! `convey-study compare STUDY_DIR REFERENCE_DIR`: whether two studies of the same
//! participants measure the same — typically one run on the live stack with model
//! operators at the station and its reference run in-process (`convey-study session
//! --in-process`) with the same models, seeds and IDs. Both are measured from their
//! bags as `analyze` measures them; per reach: completed alike, inputs within a
//! tolerance (the live stack's timing moves the count by a few commands); per
//! participant: the same successes, where a success that differs is explained only
//! when its reach's inputs lie within the tolerance of the success bar.

use super::analyze::{Analysis, analyse, from_bags};
use super::plan::Part;
use super::record::{self, ReachRecord, SessionRecord};
use anyhow::{Context, Result, bail, ensure};
use clap::Args;
use serde::Serialize;
use std::fmt::Write as _;
use std::path::{Path, PathBuf};

/// `convey-study compare`'s command line.
#[derive(Args, Debug)]
pub struct CompareArgs {
    /// The study to check (e.g. run on the live stack).
    #[arg(value_name = "STUDY_DIR")]
    pub study_dir: PathBuf,
    /// Its reference: the same participant IDs, conditions and study set-up (e.g. run
    /// in-process).
    #[arg(value_name = "REFERENCE_DIR")]
    pub reference_dir: PathBuf,
    /// Inputs of a reach agree within this many commands …
    #[arg(long, default_value_t = 10)]
    pub inputs_slack: u64,
    /// … or this share of the reference's inputs, whichever is larger.
    #[arg(long, default_value_t = 0.25)]
    pub inputs_share: f64,
    /// Where to write comparison.md and comparison.json (default: STUDY_DIR).
    #[arg(long)]
    pub out: Option<PathBuf>,
}

/// One reach of both studies.
#[derive(Clone, Debug, Serialize)]
pub struct ReachPair {
    /// The participant's ID.
    pub participant: String,
    /// Its place in the plan (from 0).
    pub index: usize,
    /// The planned reach: its part, layout and task.
    pub part: Part,
    #[allow(missing_docs)] // named above
    pub layout: String,
    #[allow(missing_docs)] // named above
    pub task: String,
    /// Completed in the study, in the reference.
    pub completed: (bool, bool),
    /// Inputs in the study, in the reference.
    pub inputs: (u64, u64),
    /// A success (completed with fewer inputs than its study's bar), in each.
    pub success: (bool, bool),
    /// The inputs agree within the tolerance.
    pub inputs_agree: bool,
    /// The success differs, and the inputs of one side lie within the tolerance of
    /// its bar: timing, not behaviour.
    pub success_near_bar: bool,
}

/// The whole comparison.
#[derive(Clone, Debug, Serialize)]
pub struct Comparison {
    /// Participants compared.
    pub participants: usize,
    /// Every reach of them.
    pub reaches: Vec<ReachPair>,
    /// Reaches completed alike, of all.
    pub same_completion: usize,
    /// Reaches with the same success, of all.
    pub same_success: usize,
    /// Reaches whose success differs only near the bar.
    pub success_near_bar: usize,
    /// Reaches with inputs within the tolerance.
    pub inputs_agree: usize,
    /// |Δ inputs| / reference inputs over the reaches: median, 90th percentile, largest.
    pub relative_difference: (f64, f64, f64),
    /// The study's inputs over the reference's, over all reaches.
    pub inputs_ratio: f64,
    /// The per-participant success rates (part 1 per layout, part 3) that agree, of all.
    pub same_participant_success: (usize, usize),
    /// The inputs' tolerance: commands, and share of the reference's.
    pub tolerance: (u64, f64),
    /// Every reach agrees: completion, inputs, and success except near the bar.
    pub agree: bool,
}

fn tolerance_of(reference: u64, slack: u64, share: f64) -> f64 {
    (slack as f64).max(share * reference as f64)
}

fn measured(dir: &Path) -> Result<(Vec<SessionRecord>, Analysis)> {
    ensure!(
        dir.is_dir(),
        "{} is not a study directory (convey-study session --study-dir DIR writes one)",
        dir.display()
    );
    let mut sessions = record::sessions(dir)?;
    ensure!(!sessions.is_empty(), "no sessions in {}", dir.display());
    from_bags(&mut sessions, dir)?;
    let analysis = analyse(&sessions)?;
    sessions.retain(|s| s.complete());
    ensure!(
        !sessions.is_empty(),
        "no complete session in {}",
        dir.display()
    );
    Ok((sessions, analysis))
}

/// The success bar of a reach in `analysis`.
fn bar(analysis: &Analysis, part: Part, layout: &str) -> Option<f64> {
    match part {
        Part::Part1 => analysis
            .layouts
            .iter()
            .position(|l| l == layout)
            .map(|k| analysis.part1_thresholds[k]),
        Part::Part3 => Some(analysis.part3_threshold),
        Part::Part2Before | Part::Part2After => None,
    }
}

fn succeeded(r: &ReachRecord, bar: Option<f64>) -> bool {
    bar.is_some_and(|b| r.completed && (r.inputs as f64) < b)
}

/// Compares `study` with `reference` (see the module).
pub fn compare(
    study: &Path,
    reference: &Path,
    inputs_slack: u64,
    inputs_share: f64,
) -> Result<Comparison> {
    let (sessions, analysis) = measured(study)?;
    let (references, reference_analysis) = measured(reference)?;
    ensure!(
        analysis.study_config_sha256 == reference_analysis.study_config_sha256,
        "{} and {} ran different study set-ups (SHA-256 {} and {})",
        study.display(),
        reference.display(),
        analysis.study_config_sha256,
        reference_analysis.study_config_sha256
    );
    let ids = |list: &[SessionRecord]| -> Vec<String> {
        let mut ids: Vec<String> = list.iter().map(|s| s.participant.clone()).collect();
        ids.sort();
        ids
    };
    ensure!(
        ids(&sessions) == ids(&references),
        "the two hold other participants (complete sessions): {} has {}; {} has {}",
        study.display(),
        ids(&sessions).join(", "),
        reference.display(),
        ids(&references).join(", ")
    );
    let mut reaches = Vec::new();
    for s in &sessions {
        let Some(r) = references.iter().find(|r| r.participant == s.participant) else {
            continue;
        };
        ensure!(
            r.condition == s.condition,
            "participant {} ran {} in {} and {} in {} (--condition)",
            s.participant,
            s.condition.key(),
            study.display(),
            r.condition.key(),
            reference.display()
        );
        ensure!(
            r.plan == s.plan,
            "participant {} walked another plan in {} ({} reaches) than in {} ({}): \
             the same --reaches and study --config on both",
            s.participant,
            reference.display(),
            r.plan.len(),
            study.display(),
            s.plan.len()
        );
        // Sessions of before the stations said what they drove with record none.
        ensure!(
            s.station_inputs.is_empty()
                || r.station_inputs.is_empty()
                || s.station_inputs == r.station_inputs,
            "participant {}'s station drove with {} in {} and with {} in {}: the reference \
             must run the station's model and seed (session --in-process KIND --seed N)",
            s.participant,
            s.station_inputs.join(", then "),
            study.display(),
            r.station_inputs.join(", then "),
            reference.display()
        );
        for (a, b) in s.reaches.iter().zip(&r.reaches) {
            let planned = &s.plan[a.index];
            let success = (
                succeeded(a, bar(&analysis, planned.part, &planned.layout)),
                succeeded(b, bar(&reference_analysis, planned.part, &planned.layout)),
            );
            let within = |x: u64, y: f64| {
                (x as f64 - y).abs() <= tolerance_of(b.inputs, inputs_slack, inputs_share)
            };
            let near_bar = success.0 != success.1
                && [
                    (a, bar(&analysis, planned.part, &planned.layout)),
                    (b, bar(&reference_analysis, planned.part, &planned.layout)),
                ]
                .iter()
                .all(|(r, bar)| bar.is_some_and(|bar| within(r.inputs, bar)));
            reaches.push(ReachPair {
                participant: s.participant.clone(),
                index: a.index,
                part: planned.part,
                layout: planned.layout.clone(),
                task: planned.task.clone(),
                completed: (a.completed, b.completed),
                inputs: (a.inputs, b.inputs),
                success,
                inputs_agree: within(a.inputs, b.inputs as f64),
                success_near_bar: near_bar,
            });
        }
    }
    let mut relative: Vec<f64> = reaches
        .iter()
        .map(|p| p.inputs.0.abs_diff(p.inputs.1) as f64 / (p.inputs.1.max(1)) as f64)
        .collect();
    relative.sort_by(f64::total_cmp);
    let quantile = |q: f64| {
        relative
            .get(((relative.len() as f64 - 1.0) * q).round() as usize)
            .copied()
            .unwrap_or(0.0)
    };
    let total = |f: fn(&ReachPair) -> u64| reaches.iter().map(f).sum::<u64>() as f64;
    let mut same_rates = (0, 0);
    for m in &analysis.participants {
        if let Some(r) = reference_analysis
            .participants
            .iter()
            .find(|r| r.participant == m.participant)
        {
            let ours = m.success_part1.iter().chain([&m.success_part3]);
            let theirs = r.success_part1.iter().chain([&r.success_part3]);
            for (x, y) in ours.zip(theirs) {
                same_rates.1 += 1;
                same_rates.0 += usize::from((x - y).abs() < 1e-9);
            }
        }
    }
    let count = |f: fn(&ReachPair) -> bool| reaches.iter().filter(|p| f(p)).count();
    let same_completion = count(|p| p.completed.0 == p.completed.1);
    let same_success = count(|p| p.success.0 == p.success.1);
    let success_near_bar = count(|p| p.success_near_bar);
    let inputs_agree = count(|p| p.inputs_agree);
    let n = reaches.len();
    Ok(Comparison {
        participants: sessions.len(),
        same_completion,
        same_success,
        success_near_bar,
        inputs_agree,
        relative_difference: (quantile(0.5), quantile(0.9), quantile(1.0)),
        inputs_ratio: total(|p| p.inputs.0) / total(|p| p.inputs.1).max(1.0),
        same_participant_success: same_rates,
        tolerance: (inputs_slack, inputs_share),
        agree: same_completion == n && inputs_agree == n && same_success + success_near_bar == n,
        reaches,
    })
}

impl Comparison {
    /// The report.
    pub fn markdown(&self, study: &Path, reference: &Path) -> String {
        let n = self.reaches.len();
        let mut md = format!(
            "# {} against {}\n\n{} participant{}, {n} reaches, each measured from its bag. \
             Inputs agree within max({} commands, {:.0} % of the reference's). The reference \
             must run what the study's station ran (model and seed; both session.json files \
             record it, and a pair that differs is refused): with another model or seed \
             nearly every reach differs.\n\n",
            study.display(),
            reference.display(),
            self.participants,
            if self.participants == 1 { "" } else { "s" },
            self.tolerance.0,
            self.tolerance.1 * 100.0
        );
        if self.participants < 3 {
            md.push_str(
                "With this few participants each study's success bar is the mean of these few \
                 reaches themselves, so success agreeing says little; completion and inputs \
                 are the measures to read.\n\n",
            );
        }
        let (median, p90, max) = self.relative_difference;
        let _ = writeln!(
            md,
            "| measure | agree |\n|---|---|\n\
             | completed | {} of {n} reaches |\n\
             | inputs within the tolerance | {} of {n} reaches |\n\
             | success (fewer inputs than the bar) | {} of {n} reaches; {} more differ only near the bar |\n\
             | participants' success rates | {} of {} |\n\
             | inputs, study / reference | {:.3} over all reaches; per reach |Δ|/reference median {:.1} %, 90th percentile {:.1} %, largest {:.1} % |\n",
            self.same_completion,
            self.inputs_agree,
            self.same_success,
            self.success_near_bar,
            self.same_participant_success.0,
            self.same_participant_success.1,
            self.inputs_ratio,
            median * 100.0,
            p90 * 100.0,
            max * 100.0
        );
        let _ = writeln!(
            md,
            "Verdict: {}.\n",
            if self.agree {
                "the two measure the same"
            } else {
                "they DISAGREE (reaches marked below)"
            }
        );
        md.push_str(
            "| participant | reach | part | layout | task | completed | inputs | success | |\n\
             |---|---|---|---|---|---|---|---|---|\n",
        );
        let yes = |b: bool| if b { "yes" } else { "no" };
        for p in &self.reaches {
            let mark = if p.completed.0 != p.completed.1 || !p.inputs_agree {
                "DIFFERS"
            } else if p.success.0 != p.success.1 {
                if p.success_near_bar {
                    "near the bar"
                } else {
                    "DIFFERS"
                }
            } else {
                ""
            };
            let _ = writeln!(
                md,
                "| {} | {} | {} | {} | {} | {} / {} | {} / {} | {} / {} | {mark} |",
                p.participant,
                p.index + 1,
                p.part.label(),
                p.layout,
                p.task,
                yes(p.completed.0),
                yes(p.completed.1),
                p.inputs.0,
                p.inputs.1,
                yes(p.success.0),
                yes(p.success.1),
            );
        }
        md
    }
}

/// Runs `convey-study compare`.
pub fn run(args: CompareArgs) -> Result<()> {
    ensure!(
        args.inputs_share.is_finite() && args.inputs_share >= 0.0,
        "--inputs-share: a share, 0 or more"
    );
    let comparison = compare(
        &args.study_dir,
        &args.reference_dir,
        args.inputs_slack,
        args.inputs_share,
    )?;
    let out = args.out.clone().unwrap_or_else(|| args.study_dir.clone());
    std::fs::create_dir_all(&out).with_context(|| format!("creating {}", out.display()))?;
    let md = comparison.markdown(&args.study_dir, &args.reference_dir);
    std::fs::write(out.join("comparison.md"), &md)
        .with_context(|| format!("writing {}", out.join("comparison.md").display()))?;
    std::fs::write(
        out.join("comparison.json"),
        serde_json::to_string_pretty(&comparison)?,
    )
    .with_context(|| format!("writing {}", out.join("comparison.json").display()))?;
    let n = comparison.reaches.len();
    let (median, _, max) = comparison.relative_difference;
    convey_node::outln!(
        "{} participant{}, {n} reaches: completed alike {}, inputs within the tolerance {}, \
         success alike {} (+{} near the bar); inputs |Δ| median {:.1} %, largest {:.1} %; \
         wrote {}/comparison.{{md,json}}",
        comparison.participants,
        if comparison.participants == 1 {
            ""
        } else {
            "s"
        },
        comparison.same_completion,
        comparison.inputs_agree,
        comparison.same_success,
        comparison.success_near_bar,
        median * 100.0,
        max * 100.0,
        out.display()
    )?;
    if !comparison.agree {
        bail!(
            "{} and {} do not measure the same (see {})",
            args.study_dir.display(),
            args.reference_dir.display(),
            out.join("comparison.md").display()
        );
    }
    Ok(())
}
