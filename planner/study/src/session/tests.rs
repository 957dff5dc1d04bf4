//! The session's steps against a stack that answers at once: the ready step before
//! each reach, the part named in every prompt, and Auto-Written's hand-over of the
//! description once the planner says it detected fighting.
#![allow(clippy::unwrap_used, clippy::expect_used)] // tests fail loudly

use super::bag::ReachBag;
use super::stack::Stack;
use super::*;
use clap::Parser;
use std::cell::{Cell, RefCell};
use std::sync::Arc;
use std::sync::atomic::AtomicBool;

/// A stack whose arm is at the prompted task's goal as soon as a reach is prompted
/// (at home otherwise), whose station answers every ready step, and whose planner
/// says "written added" from its `written_from`-th reach on.
struct Answering {
    home: Vector,
    prompts: RefCell<Vec<StudyPrompt>>,
    reaches: Cell<usize>,
    written_from: usize,
    held: RefCell<Vec<Option<String>>>,
}

impl Answering {
    fn current(&self) -> StudyPrompt {
        self.prompts.borrow().last().cloned().unwrap_or_default()
    }
}

impl Stack for Answering {
    fn planner_config(&self, _: Duration) -> Result<serde_json::Value> {
        Ok(serde_json::json!({"built_in": true}))
    }
    fn station_up(&self, _: Duration) -> Result<()> {
        Ok(())
    }
    fn home(&self, _: Option<&Vector>) -> Result<Vector> {
        Ok(self.home)
    }
    fn prompt(&self, prompt: StudyPrompt) -> Result<()> {
        if prompt.task.is_some() {
            self.reaches.set(self.reaches.get() + 1);
        }
        self.prompts.borrow_mut().push(prompt);
        Ok(())
    }
    fn change(&self, _: &serde_json::Value) -> Result<()> {
        Ok(())
    }
    fn reset(&self) -> Result<()> {
        Ok(())
    }
    fn ready(&self, step: u32) -> Option<String> {
        let p = self.current();
        (p.ready && p.step == step).then(|| "model:test seed 1".to_string())
    }
    fn hold(&self, reason: Option<&str>) -> Result<()> {
        self.held.borrow_mut().push(reason.map(str::to_string));
        Ok(())
    }
    fn record(&self, _: Option<Arc<ReachBag>>) -> Option<Arc<ReachBag>> {
        None
    }
    fn pushes(&self) -> u64 {
        7 * self.reaches.get() as u64
    }
    fn belief(&self, _: &str) -> Option<(u64, f64)> {
        None
    }
    fn position(&self) -> Option<Vector> {
        let p = self.current();
        Some(p.goal().map_or(self.home, Vector::from))
    }
    fn written_added(&self) -> bool {
        self.reaches.get() >= self.written_from
    }
    fn theta_star(&self) -> String {
        String::new()
    }
    fn now(&self) -> Duration {
        Duration::ZERO
    }
    fn wait(&self, _: Duration) -> Result<()> {
        Ok(())
    }
}

#[derive(Parser)]
struct Command {
    #[command(flatten)]
    session: SessionArgs,
}

#[test]
fn each_reach_waits_for_ready_and_auto_written_hands_the_description_over_once_detected() {
    let dir = std::env::temp_dir().join(format!("convey-session-steps-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    let args = Command::parse_from([
        "session",
        "--study-dir",
        dir.to_str().unwrap(),
        "--participant",
        "P01",
        "--condition",
        "ours_auto_written",
    ])
    .session;
    let config = crate::StudyConfig::default();
    let home = Vector::new3(config.start.get(0), config.start.get(1), 0.4);
    let stack = Answering {
        home,
        prompts: RefCell::default(),
        reaches: Cell::new(0),
        written_from: 5,
        held: RefCell::default(),
    };
    let participant_dir = record::session_dir(&args.study_dir, &args.participant);
    let done = session(
        &args,
        &config,
        "0".repeat(64).as_str(),
        None,
        &participant_dir,
        &stack,
        &AtomicBool::new(false),
    )
    .unwrap();
    assert!(done);
    let prompts = stack.prompts.borrow();
    let reaches: Vec<&StudyPrompt> = prompts.iter().filter(|p| p.task.is_some()).collect();
    assert_eq!(reaches.len(), 16);
    // Each reach is asked for right after its own ready step, which names its task.
    for (i, p) in prompts.iter().enumerate().filter(|(_, p)| p.task.is_some()) {
        let before = &prompts[i - 1];
        assert!(
            before.ready && before.step + 1 == p.step && before.task.is_none(),
            "reach step {} not preceded by its ready step: {before:?}",
            p.step
        );
        let task = p.task.as_deref().unwrap().replace('_', " ");
        assert!(before.text.contains(&task), "{}", before.text);
        assert!((1..=3).contains(&p.part_number), "{p:?}");
    }
    // The description: none for the first five reaches, then the pool's, shown.
    let record = SessionRecord::load(&participant_dir.join(record::SESSION_FILE)).unwrap();
    assert_eq!(record.description_handed_at, Some(5), "{record:?}");
    assert_eq!(record.station_inputs, ["model:test seed 1"]);
    let descriptions = record.descriptions.as_ref().unwrap();
    for (k, p) in reaches.iter().enumerate() {
        let part1 = Some(descriptions.part1_text.as_str());
        let part3 = Some(descriptions.part3_text.as_str());
        let expected = match (k >= 5, p.part_number) {
            (false, _) | (true, 2) => None,
            (true, 1) => part1,
            (true, _) => part3,
        };
        assert_eq!(p.description.as_deref(), expected, "reach {}: {p:?}", k + 1);
    }
    // The session began by lifting any hold.
    assert_eq!(stack.held.borrow().first(), Some(&None));
    let _ = std::fs::remove_dir_all(&dir);
}
