//! The Written condition's plain-language instruction, generated from the convention
//! and the scene, e.g. "To ask for the notepad, push forward and to the right."
//!
//! For direction-based conventions the hint describes the most informative input for
//! each task at the scene's start: the purely revealing action of eq. (opt) (ε large)
//! for Boltzmann and cosine, the task's own direction for a directional convention. For
//! the amplitude convention it describes how widely to wiggle the stick left-right.

use crate::reveal::{OptimizerSettings, RevealRequest, RevealingOptimizer, Weighting};
use crate::scene::OperatorFrame;
use convey_math::{ActionSet, ConventionSpec, InputHistory, Situation, Task, Vector};

/// A task name as a person reads it: `soup_can` → `soup can`.
fn spoken(name: &str) -> String {
    name.replace(['_', '-'], " ")
}

fn frame_vector(v: [f64; 3]) -> Vector {
    Vector::from(v).normalized().unwrap_or(Vector::zeros(3))
}

/// A direction in the operator's words: "forward and to the left", "down".
pub fn describe_direction(direction: &Vector, frame: &OperatorFrame) -> String {
    let Some(d) = direction.normalized() else {
        return "nowhere in particular".into();
    };
    let parts = [
        (d.dot(&frame_vector(frame.forward)), "forward", "back"),
        (
            d.dot(&frame_vector(frame.left)),
            "to the left",
            "to the right",
        ),
        (d.dot(&frame_vector(frame.up)), "up", "down"),
    ];
    let strongest = parts.iter().map(|p| p.0.abs()).fold(0.0, f64::max);
    let words: Vec<&str> = parts
        .iter()
        .filter(|p| p.0.abs() >= 0.4 * strongest && p.0.abs() > 0.2)
        .map(|p| if p.0 > 0.0 { p.1 } else { p.2 })
        .collect();
    match words.as_slice() {
        [] => "nowhere in particular".into(),
        [one] => (*one).into(),
        [init @ .., last] => format!("{} and {last}", init.join(", ")),
    }
}

/// Where and how the operator will push: what the hint is worked out for.
#[derive(Clone, Copy, Debug)]
pub struct HintContext<'a> {
    /// Where the reaches start.
    pub start: Vector,
    /// The control period the convention is read at (s).
    pub dt: f64,
    /// The inputs the robot reads (the speed ball, or a listed set).
    pub actions: &'a ActionSet,
    /// Full stick tilt (m/s).
    pub v_max: f64,
    /// The operator's forward, left and up.
    pub frame: &'a OperatorFrame,
}

/// The hint for every task, as one paragraph.
pub fn written_hint(spec: &ConventionSpec, tasks: &[Task], context: &HintContext) -> String {
    let HintContext {
        start,
        dt,
        actions,
        v_max,
        frame,
    } = *context;
    let sentences: Vec<String> = match spec {
        ConventionSpec::Amplitude { amplitudes, .. } => tasks
            .iter()
            .zip(amplitudes)
            .map(|(t, a)| {
                let fraction = (a / v_max * 100.0).round();
                let how = if fraction < 35.0 { "a little" } else { "widely" };
                format!(
                    "To ask for the {}, wiggle the stick left and right {how} (about {fraction:.0}% of full tilt).",
                    spoken(&t.name)
                )
            })
            .collect(),
        ConventionSpec::Directional { directions, .. } => tasks
            .iter()
            .zip(directions)
            .map(|(t, d)| format!("To ask for the {}, push {}.", spoken(&t.name), describe_direction(d, frame)))
            .collect(),
        ConventionSpec::Boltzmann { .. } | ConventionSpec::Cosine { .. } => {
            let Ok(convention) = spec.build(tasks) else {
                return String::new();
            };
            let history = InputHistory::with_capacity(1);
            let mut optimizer = RevealingOptimizer::new(OptimizerSettings::THOROUGH);
            (0..tasks.len())
                .map(|target| {
                    let revealed = optimizer.solve(&RevealRequest {
                        convention: convention.as_ref(),
                        situation: Situation { state: start, dt, elapsed: 0.0, tasks, history: &history },
                        actions,
                        target,
                        epsilon: f64::MAX / 4.0,
                        weighting: Weighting::Uniform,
                        belief: None,
                        warm_start: None,
                        log_normalizers: None,
                    });
                    format!(
                        "To ask for the {}, push {}.",
                        spoken(&tasks[target].name),
                        describe_direction(&revealed.action, frame)
                    )
                })
                .collect()
        }
    };
    sentences.join(" ")
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn directions_in_words() {
        let f = OperatorFrame::default();
        assert_eq!(
            describe_direction(&Vector::new3(1.0, 0.0, 0.0), &f),
            "forward"
        );
        assert_eq!(
            describe_direction(&Vector::new3(0.7, -0.7, 0.0), &f),
            "forward and to the right"
        );
        assert_eq!(
            describe_direction(&Vector::new3(0.0, 0.1, -1.0), &f),
            "down"
        );
    }

    #[test]
    fn boltzmann_hint_points_away_from_the_other_goal() {
        let tasks = vec![
            Task::reach("soup_can", Vector::new3(0.75, 0.1, 0.1)),
            Task::reach("notepad", Vector::new3(0.75, -0.1, 0.1)),
        ];
        let hint = written_hint(
            &ConventionSpec::Boltzmann { beta: 100.0 },
            &tasks,
            &HintContext {
                start: Vector::new3(0.3, 0.0, 0.4),
                dt: 0.02,
                actions: &ActionSet::Ball { v_max: 0.25 },
                v_max: 0.25,
                frame: &OperatorFrame::default(),
            },
        );
        eprintln!("hint: {hint}");
        let sentence = |task: &str| {
            hint.split(". ")
                .find(|s| s.contains(&format!("the {task}, push")))
                .unwrap_or_else(|| panic!("no sentence for {task}: {hint}"))
                .to_string()
        };
        let soup = sentence("soup can");
        let notepad = sentence("notepad");
        assert!(
            soup.contains("to the left") && !soup.contains("right"),
            "{soup}"
        );
        assert!(
            notepad.contains("to the right") && !notepad.contains("left"),
            "{notepad}"
        );
    }
}
