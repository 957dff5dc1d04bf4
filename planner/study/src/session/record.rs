//! What a session keeps: `STUDY_DIR/<participant>/session.json` — who got which
//! condition and description, the software and the set-up it ran with, the planned
//! reaches and each one done — written again (to a temporary file, then renamed) after
//! every reach, so that a crash loses at most the reach under way. Nothing in it names
//! a person beyond the ID they were given. The condition of a new participant is the
//! one with the fewest sessions in the study directory (ties in the order given):
//! between subjects, balanced.

use super::plan::PlannedReach;
use crate::StudyCondition;
use anyhow::{Context, Result, bail, ensure};
use serde::{Deserialize, Serialize};
use std::path::{Path, PathBuf};

/// The file of one participant's session.
pub const SESSION_FILE: &str = "session.json";

/// What a session.json says it is (a file of another kind is refused).
pub const SESSION_KIND: &str = "convey-study session";

/// [`SessionRecord::stack`] of a session on the live stack.
pub const LIVE: &str = "live";

fn live() -> String {
    LIVE.into()
}

/// One participant's session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct SessionRecord {
    /// [`SESSION_KIND`].
    pub kind: String,
    /// The ID they were given.
    pub participant: String,
    /// The condition they were given.
    pub condition: StudyCondition,
    /// "balanced" (the least used condition) or "forced" (`--condition`).
    pub assigned: String,
    /// Seed of the reaches' order.
    pub seed: u64,
    /// The written descriptions they were shown, if their condition shows one (or,
    /// with Auto-Written, hands one over once the planner detects fighting).
    pub descriptions: Option<Descriptions>,
    /// Auto-Written: the reach (index in the plan) from which the description was
    /// shown, once the planner's fighting detector had fired; `None` before.
    #[serde(default)]
    pub description_handed_at: Option<usize>,
    /// `convey-study` version.
    pub software: String,
    /// What ran it: [`LIVE`], or the in-process stack and its model.
    #[serde(default = "live")]
    pub stack: String,
    /// What the participant's station drove with, as it said when they pressed ready
    /// ("gamepad", "model:adapter seed 7"); each different one once, in order.
    #[serde(default)]
    pub station_inputs: Vec<String>,
    /// SHA-256 of the study set-up as run (its TOML).
    pub study_config_sha256: String,
    /// The planner's configuration at the start, as it replied.
    pub planner_config: serde_json::Value,
    /// The arm's home, where every reach starts (m).
    pub home: [f64; 3],
    /// Unix time the session started, and each time it was resumed (s).
    pub started_unix_s: Vec<f64>,
    /// Unix time it ended (all reaches done, or aborted).
    pub finished_unix_s: Option<f64>,
    /// Whether it was stopped before its last reach (it can be resumed).
    pub aborted: bool,
    /// Reaches begun and not finished (a crash or an abort mid-reach): each is run
    /// again from the start on resume.
    pub interrupted: u32,
    /// The reach under way, if one is (a session that stops keeps it here).
    pub in_progress: Option<usize>,
    /// The protocol.
    pub plan: Vec<PlannedReach>,
    /// The reaches done, in order (the first `reaches.len()` of the plan).
    pub reaches: Vec<ReachRecord>,
}

/// The written descriptions shown to one participant: indices into the config's pools
/// and their text.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct Descriptions {
    /// Part 1's: its index in the pool …
    pub part1: usize,
    /// … and its text.
    pub part1_text: String,
    /// Part 3's: its index …
    pub part3: usize,
    /// … and its text.
    pub part3_text: String,
}

/// One reach as measured at the session.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ReachRecord {
    /// Its place in the plan (from 0).
    pub index: usize,
    /// Reached the goal within the time allowed.
    pub completed: bool,
    /// Operator commands with the deadman held and the stick pushed.
    pub inputs: u64,
    /// From the prompt to the goal (or the time running out), s.
    pub seconds: f64,
    /// Distance to the task's end at the end (m).
    pub final_distance: f64,
    /// The planner's mean belief in the task over its statuses during the reach (the
    /// simulated study's per-tick mean; `None` if no status came).
    pub mean_belief: Option<f64>,
    /// What the planner believed it was at the end.
    pub theta_star: String,
    /// Unix time the reach was prompted (s).
    pub started_unix_s: f64,
}

/// Where the session of `participant` lives.
pub fn session_dir(study: &Path, participant: &str) -> PathBuf {
    study.join(participant)
}

/// Refuses an ID that could name a path, or a person: 1–32 letters, digits, `-`, `_`.
pub fn check_participant(id: &str) -> Result<()> {
    let ok = (1..=32).contains(&id.len())
        && id
            .chars()
            .all(|c| c.is_ascii_alphanumeric() || c == '-' || c == '_');
    ensure!(
        ok,
        "--participant {id:?}: 1 to 32 letters, digits, '-' or '_' (an ID such as P07, not a name)"
    );
    Ok(())
}

impl SessionRecord {
    /// Reads a session.json, refusing a file that is not one.
    pub fn load(path: &Path) -> Result<SessionRecord> {
        let text =
            std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?;
        let value: serde_json::Value = serde_json::from_str(&text)
            .with_context(|| format!("{} is not JSON", path.display()))?;
        if value.get("kind").and_then(|k| k.as_str()) != Some(SESSION_KIND) {
            bail!(
                "{} is not a convey-study session (no \"kind\": {SESSION_KIND:?})",
                path.display()
            );
        }
        serde_json::from_value(value)
            .with_context(|| format!("{}: not a session this version reads", path.display()))
    }

    /// Writes it to `dir/session.json` (a temporary file renamed over it).
    pub fn save(&self, dir: &Path) -> Result<()> {
        let path = dir.join(SESSION_FILE);
        let temporary = dir.join(format!("{SESSION_FILE}.tmp"));
        let text = serde_json::to_string_pretty(self)?;
        std::fs::write(&temporary, text)
            .with_context(|| format!("writing {}", temporary.display()))?;
        std::fs::rename(&temporary, &path)
            .with_context(|| format!("writing {}", path.display()))?;
        Ok(())
    }

    /// Whether every planned reach is done.
    pub fn complete(&self) -> bool {
        self.reaches.len() >= self.plan.len()
    }
}

/// The sessions already in a study directory (each `*/session.json`), sorted by
/// participant; a directory that is not a session is refused, naming it.
pub fn sessions(study: &Path) -> Result<Vec<SessionRecord>> {
    let mut out = Vec::new();
    let Ok(entries) = std::fs::read_dir(study) else {
        return Ok(out);
    };
    for entry in entries {
        let path = entry?.path().join(SESSION_FILE);
        if path.is_file() {
            out.push(SessionRecord::load(&path)?);
        }
    }
    out.sort_by(|a, b| a.participant.cmp(&b.participant));
    Ok(out)
}

/// The condition with the fewest sessions so far (ties: the first in `conditions`).
pub fn balanced(conditions: &[StudyCondition], sessions: &[SessionRecord]) -> StudyCondition {
    let used = |c: &StudyCondition| sessions.iter().filter(|s| s.condition == *c).count();
    conditions
        .iter()
        .copied()
        .min_by_key(|c| used(c))
        .unwrap_or(StudyCondition::Ours)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn record(participant: &str, condition: StudyCondition) -> SessionRecord {
        SessionRecord {
            kind: SESSION_KIND.into(),
            participant: participant.into(),
            condition,
            assigned: "balanced".into(),
            seed: 1,
            descriptions: None,
            description_handed_at: None,
            station_inputs: Vec::new(),
            software: "test".into(),
            stack: LIVE.into(),
            study_config_sha256: String::new(),
            planner_config: serde_json::Value::Null,
            home: [0.5, 0.0, 0.4],
            started_unix_s: vec![0.0],
            finished_unix_s: None,
            aborted: false,
            interrupted: 0,
            in_progress: None,
            plan: Vec::new(),
            reaches: Vec::new(),
        }
    }

    #[test]
    fn conditions_are_balanced_in_the_order_given() {
        use StudyCondition::*;
        let three = [NoAssist, Written, Ours];
        let mut done = Vec::new();
        let mut got = Vec::new();
        for i in 0..7 {
            let c = balanced(&three, &done);
            got.push(c);
            done.push(record(&format!("P{i}"), c));
        }
        assert_eq!(
            got,
            [NoAssist, Written, Ours, NoAssist, Written, Ours, NoAssist]
        );
        // A forced one counts too.
        done.push(record("X", Written));
        assert_eq!(balanced(&three, &done), Ours);
    }

    #[test]
    fn a_session_round_trips_and_other_files_are_refused() {
        let dir = std::env::temp_dir().join(format!("convey-session-{}", std::process::id()));
        std::fs::create_dir_all(dir.join("P01")).unwrap();
        let r = record("P01", StudyCondition::Ours);
        r.save(&dir.join("P01")).unwrap();
        assert_eq!(sessions(&dir).unwrap(), vec![r]);
        std::fs::create_dir_all(dir.join("other")).unwrap();
        std::fs::write(dir.join("other").join(SESSION_FILE), r#"{"kind": "bag"}"#).unwrap();
        let e = format!("{:#}", sessions(&dir).unwrap_err());
        assert!(e.contains("not a convey-study session"), "{e}");
        std::fs::remove_dir_all(&dir).unwrap();
    }

    #[test]
    fn an_id_is_an_id() {
        for ok in ["P07", "s-12_b"] {
            check_participant(ok).unwrap();
        }
        for bad in ["", "../x", "Jane Doe", "a/b", &"x".repeat(33)] {
            assert!(check_participant(bad).is_err(), "{bad:?}");
        }
    }
}
