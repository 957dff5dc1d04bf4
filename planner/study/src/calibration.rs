//! `convey-study --calibrate`: fits the operator models to what the paper reports of
//! its *people*, never to the claims under test, on seeds the claims never use.
//!
//! The paper's human facts, and what is done with each:
//! - "The majority of participants (8 out of the 9 users) adapted to the robot's
//!   convention immediately — these participants only needed one or two interactions
//!   with our approach": **fitted**. The share of Ours' participants who adapted
//!   within two interactions ([`adapted_within_two`]) against 8 of 9, over λ's scale
//!   (how far one demonstration moves an adapter), on a grid.
//! - "one participant who never adapted … applied the opposite input": the population
//!   (8 adapters and 1 canceller per condition), fixed before, not fitted.
//! - "the gains in Belief Change were minimal (between 2 % and 4 %)" in every
//!   condition: **checked, not fitted** — reported per condition at every grid point,
//!   as the level the models give; the comparison between conditions is H2, a claim.
//!
//! The claims under test (success per layout and part, REG, Belief Change between
//! conditions) are not looked at. The seeds are [`FIRST_SEED`] on, far from the
//! summary run's 1–30.

use crate::metrics::{belief_change, mean};
use crate::protocol::{ParticipantRecord, StudyCondition};
use crate::{StudyRequest, StudyRun};
use anyhow::{Context, Result};
use serde::Serialize;
use serde_json::json;
use std::fmt::Write as _;

/// The calibration's first seed: the summary run's seeds (1–30 by default) never
/// reach it.
pub const FIRST_SEED: u64 = 9001;
// The summary's seeds: 1 to 30 by default, at most 1000 with --seeds.
const _: () = assert!(FIRST_SEED > 1000, "calibration seeds overlap the summary's");
/// Calibration seeds.
pub const SEEDS: u32 = 5;
/// λ's scales tried (1: as drawn, U(0.5, 0.9)).
pub const ADOPTION_GRID: [f64; 7] = [0.25, 0.4, 0.55, 0.7, 0.85, 1.0, 1.25];
/// The paper: 8 of the 9 users of Ours adapted within one or two interactions.
pub const ADAPTED_TARGET: f64 = 8.0 / 9.0;

/// Whether a participant adapted within one or two interactions: of their part-1
/// reaches after the first two, at least half held an informative style (the REG
/// run's "correct input", [`crate::discriminability`]). "Adapted" is read as mostly
/// pushing what the robot reads well from then on; an adapter still explores now and
/// then, so not every later reach need be informative.
pub fn adapted_within_two(p: &ParticipantRecord) -> bool {
    let later: Vec<bool> = p
        .part1
        .iter()
        .flatten()
        .skip(2)
        .map(|r| r.informative)
        .collect();
    !later.is_empty() && 2 * later.iter().filter(|i| **i).count() >= later.len()
}

fn records(run: &StudyRun, condition: StudyCondition) -> &[ParticipantRecord] {
    run.records
        .iter()
        .find(|(c, _)| *c == condition)
        .map_or(&[], |(_, r)| r.as_slice())
}

/// The share of Ours' participants who adapted within two interactions.
pub fn adapted_share(run: &StudyRun) -> f64 {
    let ours = records(run, StudyCondition::Ours);
    if ours.is_empty() {
        return 0.0;
    }
    ours.iter().filter(|p| adapted_within_two(p)).count() as f64 / ours.len() as f64
}

/// Mean Belief Change per condition the paper ran.
pub fn belief_levels(run: &StudyRun) -> Vec<(&'static str, f64)> {
    StudyCondition::ALL
        .iter()
        .filter(|c| c.in_paper())
        .map(|c| {
            let changes: Vec<f64> = records(run, *c).iter().map(belief_change).collect();
            (c.label(), mean(&changes))
        })
        .collect()
}

/// One grid point over the calibration seeds.
#[derive(Clone, Debug, Serialize)]
pub struct Point {
    /// λ's scale.
    pub adoption_scale: f64,
    /// Per seed, the share of Ours' participants adapted within two.
    pub adapted: Vec<f64>,
    /// Per condition the paper ran, the mean Belief Change over the seeds.
    pub belief_change: Vec<(&'static str, f64)>,
}

impl Point {
    /// Mean over the seeds.
    pub fn adapted_mean(&self) -> f64 {
        mean(&self.adapted)
    }
}

/// The whole calibration and its choice.
#[derive(Clone, Debug, Serialize)]
pub struct Calibration {
    /// Every grid point, in grid order.
    pub points: Vec<Point>,
    /// The chosen λ scale.
    pub chosen: f64,
}

/// The grid point nearest the target; of equals, the smallest scale. With one
/// canceller in nine the share cannot pass 8 of 9, so every λ from the first that
/// reaches it fits: the fact bounds λ from below, and the choice is that bound.
pub fn choose(points: &[Point]) -> Option<f64> {
    let error = |p: &Point| (p.adapted_mean() - ADAPTED_TARGET).abs();
    points
        .iter()
        .min_by(|a, b| {
            let (ea, eb) = (error(a), error(b));
            if (ea - eb).abs() < 1e-9 {
                a.adoption_scale.total_cmp(&b.adoption_scale)
            } else {
                ea.total_cmp(&eb)
            }
        })
        .map(|p| p.adoption_scale)
}

/// Why a calibration's target may not mean what it says for this set-up: the paper's
/// 8 of 9 is 8 adapters and 1 canceller in every 9 participants.
pub fn caveat(population: &str, participants: usize) -> Option<String> {
    let paper = convey_operator_models::Population::default().to_string();
    (population != paper || !participants.is_multiple_of(9)).then(|| {
        format!(
            "the target (8 of 9 adapted) assumes the paper's 8 adapters and 1 canceller in \
             every 9 participants; this run has population {population:?} and {participants} \
             per condition, so its choice need not fit the paper's people"
        )
    })
}

/// Runs `base` (seeds replaced by the calibration's) at every scale of `grid`;
/// `on_run` is called after each study with (scale, seed).
pub fn calibrate(
    base: &StudyRequest,
    grid: &[f64],
    seeds: u32,
    progress: &(dyn Fn() + Sync),
    on_run: &dyn Fn(f64, u64),
) -> Result<Calibration> {
    let mut points = Vec::with_capacity(grid.len());
    for &scale in grid {
        let mut adapted = Vec::with_capacity(seeds as usize);
        let mut levels: Vec<Vec<(&'static str, f64)>> = Vec::new();
        for k in 0..u64::from(seeds) {
            let seed = FIRST_SEED + k;
            on_run(scale, seed);
            let mut config = base.config.clone();
            config.operator_scales = config
                .operator_scales
                .with("adoption_rate", scale)
                .context("operator_scales has no adoption_rate")?;
            let run = crate::run(
                StudyRequest {
                    config,
                    seed,
                    ..base.clone()
                },
                progress,
            )?;
            adapted.push(adapted_share(&run));
            levels.push(belief_levels(&run));
        }
        let belief_change = levels
            .first()
            .map(|first| {
                first
                    .iter()
                    .enumerate()
                    .map(|(i, (label, _))| {
                        let values: Vec<f64> = levels.iter().map(|l| l[i].1).collect();
                        (*label, mean(&values))
                    })
                    .collect()
            })
            .unwrap_or_default();
        points.push(Point {
            adoption_scale: scale,
            adapted,
            belief_change,
        });
    }
    let chosen = choose(&points).unwrap_or(1.0);
    Ok(Calibration { points, chosen })
}

/// calibration.md: the table, the choice and how to use it. `base` is the config's
/// own `operator_scales.adoption_rate`, which the grid multiplies; `caveat` a warning
/// to print first.
pub fn markdown(calibration: &Calibration, seeds: u32, base: f64, caveat: Option<&str>) -> String {
    let mut out = String::new();
    if let Some(caveat) = caveat {
        let _ = writeln!(out, "**Note:** {caveat}.\n");
    }
    let _ = writeln!(
        out,
        "Fitted on seeds {FIRST_SEED}–{}: the share of Ours' participants who adapted within \
         one or two interactions (target 8 of 9, {:.0} %), over λ's scale (×1: the config's \
         operator_scales.adoption_rate = {base}, on λ drawn from U(0.5, 0.9)). Belief Change \
         per condition is shown, not fitted (the paper: +2 % to +4 % in every condition). \
         The REG runs (--interactions) do not enter the fit.\n",
        FIRST_SEED + u64::from(seeds) - 1,
        100.0 * ADAPTED_TARGET
    );
    let conditions: Vec<&str> = calibration
        .points
        .first()
        .map(|p| p.belief_change.iter().map(|(l, _)| *l).collect())
        .unwrap_or_default();
    let _ = write!(out, "| λ scale | adapted within two |");
    for c in &conditions {
        let _ = write!(out, " Belief Change, {c} |");
    }
    let _ = write!(out, "\n|---:|---:|");
    for _ in &conditions {
        let _ = write!(out, "---:|");
    }
    out.push('\n');
    for p in &calibration.points {
        let mark = if p.adoption_scale == calibration.chosen {
            " (chosen)"
        } else {
            ""
        };
        let _ = write!(
            out,
            "| ×{}{mark} | {:.0} % |",
            p.adoption_scale,
            100.0 * p.adapted_mean()
        );
        for (_, level) in &p.belief_change {
            let _ = write!(out, " {:+.3} |", level);
        }
        out.push('\n');
    }
    let _ = writeln!(
        out,
        "\nChosen: ×{} (the smallest scale nearest the target; a larger λ may fit as well), \
         that is `[operator_scales] adoption_rate = {}` in a --config file made from \
         --show-default-config.",
        calibration.chosen,
        base * calibration.chosen
    );
    out
}

/// calibration.json; `base` as for [`markdown`].
pub fn json(
    calibration: &Calibration,
    seeds: u32,
    base: f64,
    caveat: Option<&str>,
) -> serde_json::Value {
    json!({
        "seeds": (FIRST_SEED..FIRST_SEED + u64::from(seeds)).collect::<Vec<_>>(),
        "target": { "adapted_within_two": ADAPTED_TARGET },
        "config_adoption_rate": base,
        "points": calibration.points,
        "chosen": {
            "scale": calibration.chosen,
            "operator_scales.adoption_rate": base * calibration.chosen,
        },
        "caveat": caveat,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::protocol::InteractionRecord;

    fn reach(informative: bool) -> InteractionRecord {
        InteractionRecord {
            task: 0,
            style: 0,
            shown_style: 0,
            informative,
            completed: true,
            inputs: 10,
            ticks: 10,
            mean_belief: 0.5,
            mirror: None,
        }
    }

    fn participant(part1: &[bool]) -> ParticipantRecord {
        ParticipantRecord {
            part1: vec![part1.iter().map(|i| reach(*i)).collect()],
            part2_before: vec![],
            part2_after: vec![],
            part3: vec![],
            regret_runs: vec![],
            ticks: 0,
            fighting_detected: None,
            descriptions: (0, 0),
        }
    }

    #[test]
    fn adapting_is_mostly_informative_after_two_reaches() {
        // The first two reaches do not count.
        assert!(adapted_within_two(&participant(&[
            false, false, true, true, false, true
        ])));
        assert!(!adapted_within_two(&participant(&[
            true, true, false, false, true, false, false
        ])));
        assert!(!adapted_within_two(&participant(&[true, true])));
    }

    #[test]
    fn the_choice_is_the_point_nearest_the_target_then_nearest_as_drawn() {
        let point = |scale: f64, adapted: f64| Point {
            adoption_scale: scale,
            adapted: vec![adapted],
            belief_change: vec![],
        };
        let points = [point(0.25, 0.4), point(0.7, 0.9), point(1.0, 1.0)];
        assert_eq!(choose(&points), Some(0.7));
        // 1.0 and 1.25 both at the target: the smaller, the bound.
        let tied = [point(1.25, ADAPTED_TARGET), point(1.0, ADAPTED_TARGET)];
        assert_eq!(choose(&tied), Some(1.0));
        let default = convey_operator_models::Population::default().to_string();
        assert!(caveat(&default, 9).is_none() && caveat(&default, 27).is_none());
        assert!(caveat(&default, 3).is_some());
        assert!(caveat("adapter=1", 9).is_some());
        assert_eq!(choose(&[]), None);
    }
}
