//! `--show-default-config`: the default set-up as TOML with each key's meaning and unit
//! in a comment above it. The values are serialised from [`StudyConfig::default`], so
//! they cannot drift from it; the comments are kept here, one per key (a test checks
//! that every key but a name has one).

use crate::config::StudyConfig;

/// The comment above each key or table, by its dotted path (arrays of tables by the
/// array's path: the first entry carries it).
const NOTES: &[(&str, &str)] = &[
    ("dt", "Control period of the simulated teleoperation (s)."),
    ("v_max", "Speed limit and full stick tilt (m/s)."),
    (
        "start",
        "Where every interaction starts (m, in the layouts' plane: x forward along\nthe descent toward the objects, y left).",
    ),
    (
        "goal_tolerance",
        "An interaction is complete within this distance of the end of its task (m).",
    ),
    (
        "max_seconds",
        "An interaction not complete after this long has failed (s).",
    ),
    (
        "population",
        "The simulated participants: models and weights (adapter, mimic, direct,\ncanceller, explorer-ucb, explorer-thompson, explorer-epsilon-greedy); each\nparticipant's model is drawn by weight. `--population` overrides it.",
    ),
    (
        "actions",
        "The robot's actions for eq. (opt): `directions` (count joystick directions at full\nspeed, enumerated exactly) or `ball` (every velocity up to v_max).",
    ),
    ("actions.kind", "directions or ball."),
    ("actions.count", "Directions (with kind = directions)."),
    (
        "blend",
        "How the robot's action and the operator's are blended, by the robot's certainty\nin θ* ((b − 1/n)/(1 − 1/n): 0 at a tie, 1 when sure). arbitrated: the operator\ndrives alone below low_certainty, their share falls linearly to min_human_share at\nhigh_certainty; constant: a fixed human_share.",
    ),
    ("blend.kind", "arbitrated or constant."),
    (
        "blend.low_certainty",
        "Certainty below which the robot adds nothing.",
    ),
    (
        "blend.high_certainty",
        "Certainty from which the operator has min_human_share.",
    ),
    (
        "blend.min_human_share",
        "The operator's least share of the motion.",
    ),
    (
        "part1",
        "Part 1: reaching for the soup can or the notepad, the layouts moving closer.",
    ),
    (
        "part1.interactions_per_layout",
        "Interactions per layout, each for a task drawn at random.",
    ),
    (
        "part1.descriptions",
        "The lay descriptions a reading participant (Written, Ours + Written) gets one\nof, drawn per participant (planner/study/descriptions/part1.txt).",
    ),
    (
        "part1.convention",
        "How the robot reads inputs: boltzmann (beta in 1/m), cosine (beta), directional\n(beta, one direction per task) or amplitude (see part3.convention).",
    ),
    (
        "part1.convention.kind",
        "boltzmann, cosine, directional or amplitude.",
    ),
    (
        "part1.convention.beta",
        "Rationality β (1/m for boltzmann).",
    ),
    (
        "part1.epsilon",
        "ε: the progress (m/s) the robot may give up to reveal its convention, decaying\nlinearly to 0 over the last decay_distance (m) before θ*'s goal.",
    ),
    ("part1.epsilon.start", "ε before the decay (m/s)."),
    (
        "part1.epsilon.decay_distance",
        "Distance over which ε decays to 0 (m; 0: constant).",
    ),
    (
        "part1.styles",
        "The operators' input styles (their bandit's arms). rotation: push at a fixed\nangle from the straight line to the goal, offsets_deg counter-clockwise.",
    ),
    (
        "part1.styles.kind",
        "rotation or wiggle (see part3.styles).",
    ),
    (
        "part1.styles.offsets_deg",
        "One style per angle (degrees; negative: clockwise).",
    ),
    (
        "part1.layouts",
        "The layouts, in the order they are run. A task: name and goal (m, in the plane).",
    ),
    (
        "part1.layouts.tasks",
        "The layout's objects; reach tasks end within goal_tolerance of goal.",
    ),
    ("part1.layouts.tasks.goal", "Where the object is (m)."),
    (
        "part2",
        "Part 2: a new layout without assistance, before part 1 and again after it\n(Belief Change).",
    ),
    (
        "part2.interactions",
        "Interactions before part 1, and again after it.",
    ),
    ("part2.layout", "The new layout."),
    ("part2.layout.tasks", "Its objects."),
    ("part2.layout.tasks.goal", "Where the object is (m)."),
    (
        "part3",
        "Part 3: the amplitude (\"sinusoidal\") convention, opening the drawer or reaching\nthe soup can.",
    ),
    (
        "part3.interactions",
        "Interactions, each for a task drawn at random.",
    ),
    (
        "part3.descriptions",
        "The lay descriptions of the amplitude convention\n(planner/study/descriptions/part3.txt).",
    ),
    (
        "part3.convention",
        "amplitude: a sinusoidal wiggle along axis whose peak amplitude tells the task,\nthe phase fitted to the last window inputs (at least half a period).",
    ),
    ("part3.convention.kind", "amplitude."),
    ("part3.convention.beta", "Rationality β (1/(m/s)²)."),
    (
        "part3.convention.axis",
        "The lateral direction whose input is measured.",
    ),
    (
        "part3.convention.amplitudes",
        "Peak amplitude per task, in task order (m/s).",
    ),
    ("part3.convention.window", "Inputs the phase is fitted to."),
    (
        "part3.convention.period_s",
        "Period of the robot's own wiggle (s).",
    ),
    ("part3.epsilon", "ε of part 3 (as part1.epsilon)."),
    ("part3.epsilon.start", "ε before the decay (m/s)."),
    (
        "part3.epsilon.decay_distance",
        "Distance over which ε decays to 0 (m).",
    ),
    (
        "part3.styles",
        "wiggle: push toward the goal while wiggling the stick sideways, style k's lateral\ninput amplitudes[k]·sin(2π·i/period) of full tilt at the i-th input.",
    ),
    ("part3.styles.kind", "wiggle or rotation."),
    (
        "part3.styles.amplitudes",
        "Peak lateral amplitude per style (fraction of full tilt).",
    ),
    ("part3.styles.period", "Inputs per full wiggle."),
    ("part3.layout", "The objects of part 3."),
    (
        "part3.layout.tasks",
        "An axis task (the drawer) is reached at handle, then pulled stroke (m) along\naxis, the handle caught within capture_radius (m); a reach task has a goal.",
    ),
    ("part3.layout.tasks.kind", "axis (omitted: a reach)."),
    ("part3.layout.tasks.handle", "Where the handle is (m)."),
    ("part3.layout.tasks.axis", "Direction of the pull."),
    ("part3.layout.tasks.stroke", "Length of the pull (m)."),
    (
        "part3.layout.tasks.capture_radius",
        "Distance within which the handle is caught (m).",
    ),
    ("part3.layout.tasks.goal", "Where the object is (m)."),
    (
        "regret",
        "The long runs behind REG(k): K interactions (`--interactions`) on every part-1\nlayout, each from a fresh start.",
    ),
    (
        "regret.layout",
        "The part-1 layout whose REG run is the headline.",
    ),
    (
        "regret.epsilon",
        "ε for the whole reach, constant (decay_distance 0) so that the most informative\ninput is one style: the stationary bandit of the paper's regret argument.",
    ),
    ("regret.epsilon.start", "ε (m/s)."),
    ("regret.epsilon.decay_distance", "0: constant."),
    (
        "operator_scales",
        "Factors on the participants' drawn parameters (1: as drawn); `--sensitivity`\nruns each at ½× and 1.5×.",
    ),
    (
        "operator_scales.adoption_rate",
        "λ, how far one demonstration moves an adapter (and a mimic's rate).",
    ),
    (
        "operator_scales.spread",
        "The largest exploration rate (the chance off the own style at first).",
    ),
    (
        "operator_scales.exploration",
        "c of the adapter's decaying exploration, and the explorers' ε or UCB weight.",
    ),
    ("operator_scales.trust", "How far a description moves them."),
    ("operator_scales.reading_noise", "σ of the reading noise."),
    (
        "operator_scales.word_sense",
        "Every meaning of a description's words (angles and wiggle sizes).",
    ),
    ("operator_scales.motor_noise", "σ of the motor noise."),
    (
        "operator_scales.release_share",
        "The robot share from which they let go of the stick.",
    ),
    (
        "fighting",
        "The fighting detector of the conditions that run it (Ours + auto-Written, Ours\nadaptive + auto): the service's [assistance.fighting] (docs/src/math.md).",
    ),
    (
        "fighting.threshold",
        "An input's mirror score m = −∠(push)/∠(shown), both from the straight line to\nthe goal: 1 the exact mirror of what was shown, 0 the direct push, −1 following\nit. The input mirrors when m is at least this (above 0) …",
    ),
    (
        "fighting.at_most",
        "… and at most this (above threshold, at most 10).",
    ),
    (
        "fighting.min_inputs",
        "Least inputs scored against the goal reached for a reach to be judged (1 to\n100000); a scored reach shorter than that starts the row again.",
    ),
    (
        "fighting.mirroring_share",
        "A judged reach mirrors when at least this share of its inputs mirror (0 to 1).",
    ),
    (
        "fighting.reaches",
        "Mirroring reaches in a row that fire it (1 to 100).",
    ),
    (
        "fighting.switch_to_written",
        "Whether firing hands the operator the written description.",
    ),
];

/// The header above everything.
const HEADER: &str = "\
# convey-study: the default study set-up (`convey-study --show-default-config`).
# Save it, edit it and pass it with --config FILE. Unknown keys are refused, and so
# are missing ones, except in [operator_scales] and [fighting]: those tables, and any
# of their keys, may be left out (a key left out there takes its default).

";

/// The default set-up as commented TOML.
pub fn annotated_default() -> Result<String, toml::ser::Error> {
    let plain = toml::to_string(&StudyConfig::default())?;
    Ok(annotate(&plain).0)
}

/// `plain` with each key's and table's note above its first occurrence, and the paths
/// that had none.
fn annotate(plain: &str) -> (String, Vec<String>) {
    let mut out = String::from(HEADER);
    let mut table = String::new();
    let mut seen: Vec<String> = Vec::new();
    let mut missing = Vec::new();
    for line in plain.lines() {
        let trimmed = line.trim();
        let path = if let Some(header) = trimmed.strip_prefix('[') {
            table = header.trim_matches(|c| c == '[' || c == ']').to_string();
            Some(table.clone())
        } else if let Some((key, _)) = trimmed.split_once(" = ") {
            Some(if table.is_empty() {
                key.to_string()
            } else {
                format!("{table}.{key}")
            })
        } else {
            None
        };
        if let Some(path) = path
            && !seen.contains(&path)
        {
            match NOTES.iter().find(|(p, _)| *p == path) {
                Some((_, note)) => {
                    if trimmed.starts_with('[') && !out.ends_with("\n\n") {
                        out.push('\n');
                    }
                    for l in note.lines() {
                        out.push_str("# ");
                        out.push_str(l);
                        out.push('\n');
                    }
                }
                None if !path.ends_with(".name") => missing.push(path.clone()),
                None => {}
            }
            seen.push(path);
        }
        // The serialiser's blank line before a table is already there for a noted one.
        if !(trimmed.is_empty() && out.ends_with("\n\n")) {
            out.push_str(line);
            out.push('\n');
        }
    }
    (out, missing)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn every_key_has_a_note_and_the_notes_change_no_value() {
        let plain = toml::to_string(&StudyConfig::default()).unwrap();
        let (annotated, missing) = annotate(&plain);
        assert!(missing.is_empty(), "keys without a note: {missing:?}");
        let parsed: StudyConfig = toml::from_str(&annotated).unwrap();
        assert_eq!(parsed, StudyConfig::default());
        // Each note is used: a note for a key that is gone is stale.
        for (path, _) in NOTES {
            let first = NOTES.iter().position(|(p, _)| p == path);
            assert_eq!(
                first,
                NOTES.iter().rposition(|(p, _)| p == path),
                "{path} twice"
            );
            let leaf = path.rsplit('.').next().unwrap();
            assert!(
                plain.contains(&format!("{leaf} = ")) || plain.contains(&format!("{path}]")),
                "{path}: no such key"
            );
        }
        assert!(annotated.contains("# Rationality β (1/(m/s)²).\nbeta = 125.0"));
    }
}
