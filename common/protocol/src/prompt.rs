//! The study session's prompt to the operator (`convey-study session`): what to do now
//! ("reach the soup can"), the task and its goal, and the written description the
//! participant is shown, if any. Published as JSON on `convey/<robot_id>/study/prompt`
//! at each step and every second while the step lasts. The station shows it on its
//! panel; a model operator at the station (`--input model:KIND` without `--goal`)
//! reaches for the prompted task. A step that waits for the participant ([`StudyPrompt::ready`])
//! is answered by the station's ready button with a [`StudyReady`] on
//! `convey/<robot_id>/study/ready`. One encode/decode entry each; readers tolerate
//! fields they do not know.

use serde::{Deserialize, Serialize};
use thiserror::Error;

/// A prompt payload that is not a prompt.
#[derive(Debug, Error)]
#[error("undecodable study prompt: {0}")]
pub struct PromptDecodeError(String);

/// Most tasks a prompt's layout lists.
pub const MAX_TASKS: usize = 64;

/// A session prompts every second while a step lasts: silent for longer, it is gone
/// (the station neither shows its step as current nor holds still for it).
pub const SILENT_AFTER: std::time::Duration = std::time::Duration::from_secs(3);

/// Longest text a station shows of a prompt or a description (characters).
pub const PROMPT_TEXT_MAX: usize = 2000;

/// One task of the layout in force.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct PromptTask {
    /// The task's name.
    pub name: String,
    /// Where it ends (robot base frame, m).
    pub goal: [f64; 3],
}

/// One step of a study session, as the operator is told it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StudyPrompt {
    /// The participant's ID (the only thing that names them).
    pub participant: String,
    /// The step's number in the session, from 1: a new number is a new step.
    pub step: u32,
    /// The part and layout, e.g. "part 1, far".
    pub part: String,
    /// What to do, in words ("Reach the soup can.").
    pub text: String,
    /// The task to reach, when the step is a reach: one of `tasks`.
    pub task: Option<String>,
    /// The layout's tasks, in the planner's order.
    pub tasks: Vec<PromptTask>,
    /// The written description this participant is shown (Written conditions).
    pub description: Option<String>,
    /// Whether the session has ended (or was aborted): nothing more to do.
    pub done: bool,
    /// The step waits for the participant to press the station's ready button; the
    /// reach prompted next starts only then.
    pub ready: bool,
    /// The paper's part the step belongs to (1, 2 or 3; 0 when not said): what a
    /// participant is told of where they are in the protocol.
    pub part_number: u8,
}

impl StudyPrompt {
    /// The prompt as JSON.
    pub fn encode(&self) -> String {
        // Strings, numbers and options of them always serialise.
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Reads a prompt, tolerating unknown fields; refuses one whose texts are longer
    /// than [`PROMPT_TEXT_MAX`], a goal that is not finite, or a task to reach that is
    /// not among the layout's.
    pub fn decode(bytes: &[u8]) -> Result<Self, PromptDecodeError> {
        let prompt: StudyPrompt =
            serde_json::from_slice(bytes).map_err(|e| PromptDecodeError(e.to_string()))?;
        let long = [&prompt.text, &prompt.part, &prompt.participant]
            .into_iter()
            .chain(prompt.description.as_ref())
            .chain(prompt.task.as_ref())
            .chain(prompt.tasks.iter().map(|t| &t.name))
            .any(|t| t.chars().count() > PROMPT_TEXT_MAX);
        if long {
            return Err(PromptDecodeError(format!(
                "a text is longer than {PROMPT_TEXT_MAX} characters"
            )));
        }
        if prompt.tasks.len() > MAX_TASKS {
            return Err(PromptDecodeError(format!("more than {MAX_TASKS} tasks")));
        }
        if let Some(t) = prompt
            .tasks
            .iter()
            .find(|t| t.goal.iter().any(|x| !x.is_finite()))
        {
            return Err(PromptDecodeError(format!(
                "the goal of {:?} is not finite",
                t.name
            )));
        }
        if let Some(task) = &prompt.task
            && prompt.goal_of(task).is_none()
        {
            return Err(PromptDecodeError(format!(
                "the task to reach, {task:?}, is not among the layout's"
            )));
        }
        Ok(prompt)
    }

    /// The goal of the task `name` in the layout.
    pub fn goal_of(&self, name: &str) -> Option<[f64; 3]> {
        self.tasks.iter().find(|t| t.name == name).map(|t| t.goal)
    }

    /// The goal of the task to reach, if this step is a reach.
    pub fn goal(&self) -> Option<[f64; 3]> {
        self.goal_of(self.task.as_deref()?)
    }
}

/// The station's answer to a step that waits for the participant: they pressed the
/// ready button while `step` was shown.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
#[serde(default)]
pub struct StudyReady {
    /// The participant the answered prompt named.
    pub participant: String,
    /// The step answered.
    pub step: u32,
    /// The station's command stream (8 hex digits): which station pressed it.
    pub stream_id: String,
    /// What the station drives with ("gamepad", "keyboard", "model:adapter seed 7"):
    /// a session run by a model station records which.
    pub input: String,
}

impl StudyReady {
    /// The answer as JSON.
    pub fn encode(&self) -> String {
        serde_json::to_string(self).unwrap_or_default()
    }

    /// Reads an answer, tolerating unknown fields; refuses texts longer than
    /// [`PROMPT_TEXT_MAX`] and step 0 (no step).
    pub fn decode(bytes: &[u8]) -> Result<Self, PromptDecodeError> {
        let ready: StudyReady =
            serde_json::from_slice(bytes).map_err(|e| PromptDecodeError(e.to_string()))?;
        if [&ready.participant, &ready.stream_id, &ready.input]
            .iter()
            .any(|t| t.chars().count() > PROMPT_TEXT_MAX)
        {
            return Err(PromptDecodeError(format!(
                "a text is longer than {PROMPT_TEXT_MAX} characters"
            )));
        }
        if ready.step == 0 {
            return Err(PromptDecodeError("a ready answer to step 0".into()));
        }
        Ok(ready)
    }

    /// Whether this answers `prompt` (its participant and step, a step that waits).
    pub fn answers(&self, prompt: &StudyPrompt) -> bool {
        prompt.ready
            && !prompt.done
            && self.step == prompt.step
            && self.participant == prompt.participant
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn round_trips_and_tolerates_unknown_fields() {
        let prompt = StudyPrompt {
            participant: "P07".into(),
            step: 3,
            part: "part 1, far".into(),
            text: "Reach the soup can.".into(),
            task: Some("soup_can".into()),
            tasks: vec![
                PromptTask {
                    name: "soup_can".into(),
                    goal: [0.9, 0.2, 0.4],
                },
                PromptTask {
                    name: "notepad".into(),
                    goal: [0.9, -0.2, 0.4],
                },
            ],
            description: Some("Push left for the soup can.".into()),
            done: false,
            ready: false,
            part_number: 1,
        };
        assert_eq!(
            StudyPrompt::decode(prompt.encode().as_bytes()).unwrap(),
            prompt
        );
        assert_eq!(prompt.goal(), Some([0.9, 0.2, 0.4]));
        let newer = r#"{"step": 2, "text": "Press A when ready.", "colour": "green"}"#;
        let read = StudyPrompt::decode(newer.as_bytes()).unwrap();
        assert_eq!((read.step, read.task), (2, None));
    }

    #[test]
    fn a_ready_answer_round_trips_and_answers_only_its_waiting_step() {
        let waiting = StudyPrompt {
            participant: "P07".into(),
            step: 5,
            text: "Press Start when ready.".into(),
            ready: true,
            ..StudyPrompt::default()
        };
        let ready = StudyReady {
            participant: "P07".into(),
            step: 5,
            stream_id: "0a0b0c0d".into(),
            input: "model:adapter seed 7".into(),
        };
        let read = StudyReady::decode(ready.encode().as_bytes()).unwrap();
        assert_eq!(read, ready);
        assert!(read.answers(&waiting));
        for other in [
            StudyPrompt {
                step: 6,
                ..waiting.clone()
            },
            StudyPrompt {
                participant: "P08".into(),
                ..waiting.clone()
            },
            StudyPrompt {
                ready: false,
                ..waiting.clone()
            },
            StudyPrompt {
                done: true,
                ..waiting.clone()
            },
        ] {
            assert!(!read.answers(&other), "answers {other:?}");
        }
        for bad in [
            "not json".to_string(),
            r#"{"participant": "P07"}"#.to_string(),
            r#"{"step": -1}"#.to_string(),
            format!(
                r#"{{"step": 2, "participant": "{}"}}"#,
                "a".repeat(PROMPT_TEXT_MAX + 1)
            ),
        ] {
            assert!(
                StudyReady::decode(bad.as_bytes()).is_err(),
                "accepted {bad}"
            );
        }
    }

    #[test]
    fn refuses_what_a_station_should_not_show_or_drive_to() {
        for bad in [
            "not json".to_string(),
            r#"{"task": "soup_can"}"#.to_string(),
            r#"{"task": "soup_can", "tasks": [{"name": "notepad", "goal": [0.1, 0.2, 0.3]}]}"#
                .to_string(),
            r#"{"tasks": [{"name": "notepad", "goal": [0.1, 1e999, 0.3]}]}"#.to_string(),
            r#"{"tasks": [{"name": "notepad", "goal": [0.1, 0.3]}]}"#.to_string(),
            format!(r#"{{"text": "{}"}}"#, "a".repeat(PROMPT_TEXT_MAX + 1)),
        ] {
            assert!(
                StudyPrompt::decode(bad.as_bytes()).is_err(),
                "accepted {bad}"
            );
        }
    }
}
