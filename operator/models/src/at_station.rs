//! A study model at an operator station (`convey-operator --input model:KIND`, its
//! `episodes --model KIND`, and `convey-study session --in-process KIND`): it holds one
//! style per reach — a stick direction chosen relative to the straight line to its
//! goal on the table plane as seen when the reach starts, held while it brings it
//! closer ([`HeldStyle`]) — lets go of the stick while the planner's status shows the
//! robot carrying it toward its goal, and between reaches learns from what the robot
//! showed (the planner's revealing action while θ* was its goal) and from how much of
//! the way it was carried. One implementation for the station and the in-process
//! session, so that the two drive the same participant.

use crate::styles::rotate;
use crate::{
    HeldStyle, ModelKind, OperatorModel, ParticipantDraw, Perception, Population, RobotView,
    SimRng, StyleSpace, build_model, understood_style,
};
use convey_math::Vector;
use convey_protocol::prompt::StudyPrompt;
use convey_protocol::status::PlannerStatus;
use rand::{Rng, SeedableRng};
use rand_distr::StandardNormal;

/// Stops pushing within this distance of the goal (m).
const TOLERANCE: f64 = 0.02;

/// Mixed into the seed for the motor noise's stream.
const MOTOR_STREAM: u64 = 0x9e37_79b9_7f4a_7c15;

/// What the model does with the stick this tick.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Stick {
    /// Push the stick.
    Velocity {
        /// A linear velocity in the robot's base frame (m/s).
        velocity: Vector,
        /// Whether the deadman is held.
        deadman: bool,
    },
    /// Done: the reach's goal is reached (a prompted model: the session is over).
    Done,
}

/// One participant of a study model at a station.
pub struct ModelOperator {
    model: Box<dyn OperatorModel>,
    draw: ParticipantDraw,
    styles: StyleSpace,
    /// The participant's choices (styles, reading a hint).
    rng: SimRng,
    /// Their hand's noise, drawn every pushed tick: a stream of its own, so that how
    /// many ticks a reach took (the machine's timing) does not change the choices.
    motor: SimRng,
    /// Scene task names, for the model's per-task state.
    tasks: Vec<String>,
    /// The operator's left in the base frame (planar).
    left: Vector,
    max_speed: f64,
    /// The running blend's largest robot share (from the planner's config).
    max_robot_share: f64,
    reach: Option<Reach>,
}

/// The reach in progress.
struct Reach {
    task: usize,
    name: String,
    goal: Vector,
    style: usize,
    held: HeldStyle,
    inputs: u64,
    perception: Perception,
}

/// The styles a study participant tries in the paper's part `part_number` at a
/// station reading its stick `rate_hz` times a second, as the simulated study's
/// default set-up has them (`convey-study --show-default-config`): in part 3 (the
/// drawer and the soup can) seven left-right wiggles up to 0.6 of full tilt, one
/// wiggle every 0.5 s; elsewhere thirteen directions over ±90° of the goal.
pub fn styles_for_part(part_number: u8, rate_hz: f64) -> StyleSpace {
    if part_number == 3 {
        let period = (WIGGLE_PERIOD_S * rate_hz).round().clamp(2.0, 1e6) as u32;
        StyleSpace::wiggle_grid(7, 0.6, period)
    } else {
        StyleSpace::rotation_grid(13, 90.0)
    }
}

/// One wiggle of a part-3 style (s): the simulated study's 25 inputs at 50 Hz.
const WIGGLE_PERIOD_S: f64 = 0.5;

impl ModelOperator {
    /// One participant of `kind` with parameters drawn from `seed`, driving a planner
    /// whose blend gives the robot at most `max_robot_share` of the command; it tries
    /// directions (part 1's styles).
    pub fn new(
        kind: ModelKind,
        tasks: Vec<String>,
        max_speed: f64,
        max_robot_share: f64,
        seed: u64,
    ) -> Self {
        let styles = StyleSpace::rotation_grid(13, 90.0);
        ModelOperator::with_styles(kind, tasks, styles, max_speed, max_robot_share, seed)
    }

    /// [`ModelOperator::new`] trying `styles`.
    pub fn with_styles(
        kind: ModelKind,
        tasks: Vec<String>,
        styles: StyleSpace,
        max_speed: f64,
        max_robot_share: f64,
        seed: u64,
    ) -> Self {
        let population = Population {
            members: vec![(kind, 1.0)],
        };
        let mut rng = SimRng::seed_from_u64(seed);
        let draw = population
            .draw(1, &mut rng)
            .pop()
            .unwrap_or_else(|| fallback_draw(kind));
        ModelOperator {
            model: build_model(&draw, tasks.len().max(1), &styles),
            draw,
            styles,
            rng,
            motor: SimRng::seed_from_u64(seed ^ MOTOR_STREAM),
            tasks,
            left: Vector::new2(0.0, 1.0),
            max_speed,
            max_robot_share,
            reach: None,
        }
    }

    /// Which model this is.
    pub fn kind(&self) -> ModelKind {
        self.draw.kind
    }

    /// Reads the planner's written hint before a reach, as a study participant of a
    /// Written condition does: per task (with its goal, seen from `position` on the
    /// table plane), the style understood, with this participant's reading noise.
    pub fn read_written(&mut self, hint: &str, goals: &[(String, Vector)], position: Vector) {
        let understood: Vec<usize> = self
            .tasks
            .iter()
            .map(|name| {
                let toward = goals.iter().find(|(n, _)| n == name).and_then(|(_, goal)| {
                    let to_goal = *goal - position;
                    Vector::new2(to_goal.get(0), to_goal.get(1)).normalized()
                });
                understood_style(
                    &self.styles,
                    hint,
                    name,
                    toward,
                    &self.left,
                    &self.draw,
                    &mut self.rng,
                )
            })
            .collect();
        self.model.read(&understood);
    }

    /// Starts a reach for the task `name` at `goal`; the model picks its style.
    pub fn begin(&mut self, name: &str, goal: Vector) {
        let task = self.tasks.iter().position(|t| t == name).unwrap_or(0);
        let style = self.model.choose(task, &mut self.rng);
        tracing::info!(
            "{} operator: reaching for {name} with style {:+.0}°",
            self.draw.kind,
            self.styles.value(style)
        );
        self.reach = Some(Reach {
            task,
            name: name.to_string(),
            goal,
            style,
            held: HeldStyle::new(style),
            inputs: 0,
            perception: Perception::new(self.max_robot_share, self.draw.release_share),
        });
    }

    /// Ends the reach and learns from it; returns the stick inputs it made.
    pub fn end(&mut self) -> u64 {
        let Some(reach) = self.reach.take() else {
            return 0;
        };
        let feedback = reach.perception.feedback(&self.styles);
        self.model.learn(reach.task, reach.style, &feedback);
        reach.inputs
    }

    /// The stick this tick, from the style's position and the planner's status.
    pub fn read_with(&mut self, position: Option<Vector>, status: Option<&PlannerStatus>) -> Stick {
        let Some(reach) = self.reach.as_mut() else {
            return Stick::Done;
        };
        let Some(position) = position else {
            return Stick::Velocity {
                velocity: Vector::zeros(3),
                deadman: true,
            };
        };
        let to_goal = reach.goal - position;
        if to_goal.norm() <= TOLERANCE {
            return Stick::Done;
        }
        let planar = Vector::new2(to_goal.get(0), to_goal.get(1));
        let Some(toward) = planar.normalized() else {
            // Straight above or below the goal: only the height is left.
            return Stick::Velocity {
                velocity: Vector::new3(0.0, 0.0, to_goal.get(2).signum() * 0.5 * self.max_speed),
                deadman: true,
            };
        };
        let stick = self.draw.speed * self.max_speed;
        let shown = status.map(|s| Vector::new2(s.robot_action[0], s.robot_action[1]));
        let robot = status.zip(shown.as_ref()).map(|(s, shown)| RobotView {
            robot_share: 1.0 - s.human_share,
            helping_me: s.theta_star == reach.name,
            robot_action: shown,
        });
        let carried = reach
            .perception
            .observe(&self.styles, robot, &toward, &self.left, stick);
        if carried {
            return Stick::Velocity {
                velocity: Vector::zeros(3),
                deadman: true,
            };
        }
        let noise: f64 = self.motor.sample(StandardNormal);
        let planar = rotate(
            reach.held.next(&self.styles, toward, self.left),
            noise * self.draw.motor_noise_deg.to_radians(),
        ) * stick;
        reach.inputs += 1;
        // The height follows the goal in proportion, so the planar style stays the signal.
        let climb = to_goal.get(2) / planar_distance(&to_goal).max(1e-6) * stick;
        Stick::Velocity {
            velocity: Vector::new3(planar.get(0), planar.get(1), climb).clamp_norm(self.max_speed),
            deadman: true,
        }
    }
}

fn planar_distance(v: &Vector) -> f64 {
    (v.get(0).powi(2) + v.get(1).powi(2)).sqrt()
}

/// A fallback participant (a population of one never draws none).
fn fallback_draw(kind: ModelKind) -> ParticipantDraw {
    ParticipantDraw {
        kind,
        speed: 0.85,
        motor_noise_deg: 5.0,
        release_share: 0.6,
        learning_rate: 0.5,
        initial_spread: 0.1,
        trust: 0.6,
        exploration: 0.1,
        reading_noise_deg: 15.0,
        adoption_rate: 0.7,
        exploration_scale: 0.2,
        words: crate::WordSense {
            slight_deg: 15.0,
            plain_deg: 40.0,
            far_deg: 65.0,
            small_wiggle: 0.15,
            plain_wiggle: 0.3,
            wide_wiggle: 0.55,
        },
    }
}

/// A study participant driven by the study session's prompts (`convey-study session`;
/// at a station `--input model:KIND` without `--goal`). Each prompt with a new step ends the
/// reach under way (the model learns from it); a reach prompt starts the next one for
/// its task; a description it has not read yet it reads once, as the session's
/// participant reads the one they are handed; between reaches it lets go; a step that
/// waits for it, it answers ready at once. A new set of task names or a new part (another
/// part's objects, another part's styles: [`styles_for_part`]) is a new model of the
/// same participant.
pub struct PromptedModel {
    kind: ModelKind,
    max_speed: f64,
    max_robot_share: f64,
    seed: u64,
    rate_hz: f64,
    /// The part the model's styles are for.
    part_number: u8,
    /// A ready press not taken yet.
    ready: bool,
    operator: Option<ModelOperator>,
    /// The step being driven (0: none yet).
    step: u32,
    /// The descriptions read so far.
    read: Vec<String>,
    prompt: Option<StudyPrompt>,
    status: Option<PlannerStatus>,
}

impl PromptedModel {
    /// A participant of `kind` drawn from `seed`, at a station whose stick goes up to
    /// `max_speed` and is read `rate_hz` times a second, driving a planner whose blend
    /// gives the robot at most `max_robot_share`; each part's model of them is drawn
    /// from the same seed.
    pub fn new(
        kind: ModelKind,
        max_speed: f64,
        max_robot_share: f64,
        seed: u64,
        rate_hz: f64,
    ) -> Self {
        PromptedModel {
            kind,
            max_speed,
            max_robot_share,
            seed,
            rate_hz,
            part_number: 0,
            ready: false,
            operator: None,
            step: 0,
            read: Vec::new(),
            prompt: None,
            status: None,
        }
    }

    /// Takes up a prompt of a new step.
    fn next_step(&mut self, prompt: &StudyPrompt, position: Vector) {
        self.step = prompt.step;
        if let Some(op) = self.operator.as_mut() {
            op.end();
        }
        // Steps between reaches name no part: the model stays as it is.
        let part_changed = prompt.part_number != 0 && prompt.part_number != self.part_number;
        let names: Vec<String> = prompt.tasks.iter().map(|t| t.name.clone()).collect();
        if part_changed || self.operator.as_ref().is_none_or(|op| op.tasks != names) {
            if prompt.part_number != 0 {
                self.part_number = prompt.part_number;
            }
            self.operator = Some(ModelOperator::with_styles(
                self.kind,
                names,
                styles_for_part(self.part_number, self.rate_hz),
                self.max_speed,
                self.max_robot_share,
                self.seed,
            ));
        }
        if prompt.ready {
            self.ready = true;
        }
        let Some(op) = self.operator.as_mut() else {
            return;
        };
        if let Some(description) = &prompt.description
            && !self.read.contains(description)
        {
            let goals: Vec<(String, Vector)> = prompt
                .tasks
                .iter()
                .map(|t| (t.name.clone(), Vector::from(t.goal)))
                .collect();
            op.read_written(description, &goals, position);
            self.read.push(description.clone());
        }
        if let (Some(task), Some(goal)) = (&prompt.task, prompt.goal()) {
            op.begin(task, Vector::from(goal));
        }
    }
}

impl PromptedModel {
    /// Which model this is.
    pub fn kind(&self) -> ModelKind {
        self.kind
    }

    /// Whether it pressed ready (on a step that waits for it) since the last call.
    pub fn take_ready(&mut self) -> bool {
        std::mem::take(&mut self.ready)
    }

    /// The planner's latest status, given before every [`Self::read`].
    pub fn observe_planner(&mut self, status: Option<&PlannerStatus>) {
        self.status = status.cloned();
    }

    /// The session's latest prompt, if one is in force, given before every [`Self::read`].
    pub fn observe_prompt(&mut self, prompt: Option<&StudyPrompt>) {
        self.prompt = prompt.cloned();
    }

    /// The stick this tick, with the arm at `position` (if known).
    pub fn read(&mut self, position: Option<Vector>) -> Stick {
        let rest = Stick::Velocity {
            velocity: Vector::zeros(3),
            deadman: false,
        };
        let Some(prompt) = self.prompt.take() else {
            return rest;
        };
        if prompt.done {
            if let Some(op) = self.operator.as_mut() {
                op.end();
            }
            tracing::info!("study session ({}): {}", prompt.participant, prompt.text);
            return Stick::Done;
        }
        let Some(position) = position else {
            self.prompt = Some(prompt);
            return rest;
        };
        if prompt.step != self.step {
            self.next_step(&prompt, position);
        }
        let reaching = prompt.task.is_some();
        self.prompt = Some(prompt);
        match self.operator.as_mut() {
            Some(op) if reaching => match op.read_with(Some(position), self.status.as_ref()) {
                // There: let go and wait for the session's next step.
                Stick::Done => rest,
                reading => reading,
            },
            _ => rest,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn status(theta_star: &str, human_share: f64, robot_action: [f64; 3]) -> PlannerStatus {
        PlannerStatus {
            theta_star: theta_star.into(),
            human_share,
            robot_action,
            ..PlannerStatus::default()
        }
    }

    #[test]
    fn pushes_its_style_lets_go_when_carried_and_learns_the_demonstration() {
        let tasks = vec!["soup_can".to_string(), "notepad".to_string()];
        let mut op = ModelOperator::new(ModelKind::Mimic, tasks, 0.25, 0.7, 4);
        let goal = Vector::new3(0.75, 0.35, 0.4);
        let start = Vector::new3(0.5, 0.0, 0.4);
        // Teach it: the robot keeps showing +30° while carrying it to the soup can.
        let shown = rotate(
            Vector::new2(0.25, 0.35).normalized().unwrap(),
            30f64.to_radians(),
        ) * 0.25;
        for _ in 0..8 {
            op.begin("soup_can", goal);
            for _ in 0..5 {
                let s = status("soup_can", 0.9, [shown.get(0), shown.get(1), 0.0]);
                assert!(matches!(
                    op.read_with(Some(start), Some(&s)),
                    Stick::Velocity { deadman: true, .. }
                ));
            }
            op.end();
        }
        op.begin("soup_can", goal);
        let Stick::Velocity { velocity, .. } = op.read_with(Some(start), None) else {
            panic!("no input");
        };
        let toward = Vector::new2(0.25, 0.35).normalized().unwrap();
        let angle =
            crate::styles::signed_angle(&toward, &Vector::new2(velocity.get(0), velocity.get(1)))
                .to_degrees();
        assert!(
            (angle - 30.0).abs() < 20.0,
            "pushes at {angle:.1}° after the lessons"
        );
        // Carried: lets go but keeps the deadman.
        let carried = status("soup_can", 0.3, [0.0; 3]);
        assert_eq!(
            op.read_with(Some(start), Some(&carried)),
            Stick::Velocity {
                velocity: Vector::zeros(3),
                deadman: true
            }
        );
        // At the goal: done.
        assert_eq!(op.read_with(Some(goal), None), Stick::Done);
    }

    /// The styles a participant picks depend on their seed, not on how many ticks
    /// their reaches took: the same seed, reaching with 3 or 40 pushed ticks a reach,
    /// picks the same styles (the stack's reach after reach drew a style toward the
    /// other goal in about half the runs, as the machine's timing changed the count).
    #[test]
    fn the_styles_picked_do_not_depend_on_the_ticks_a_reach_took() {
        let tasks = vec!["soup_can".to_string(), "notepad".to_string()];
        let goal = Vector::new3(0.75, 0.35, 0.1);
        let start = Vector::new3(0.5, 0.0, 0.4);
        let picks = |ticks: usize| -> Vec<usize> {
            let mut op = ModelOperator::new(ModelKind::Mimic, tasks.clone(), 0.25, 0.7, 11);
            (0..40)
                .map(|k| {
                    op.begin(&tasks[k % 2], goal);
                    let style = op.reach.as_ref().map(|r| r.style).unwrap();
                    for _ in 0..ticks {
                        op.read_with(Some(start), None);
                    }
                    op.end();
                    style
                })
                .collect()
        };
        let few = picks(3);
        assert_eq!(few, picks(40));
        let own = few[0];
        assert!(
            few.iter().any(|s| *s != own),
            "every pick the same: {few:?}"
        );
    }

    /// Driven by prompts: it rests until a reach is prompted, pushes toward the
    /// prompted task, lets go between reaches, and ends with the session.
    #[test]
    fn follows_the_sessions_prompts() {
        use convey_protocol::prompt::PromptTask;
        let start = Vector::new3(0.5, 0.0, 0.4);
        let view = |at: Vector| Some(at);
        let tasks = vec![
            PromptTask {
                name: "soup_can".into(),
                goal: [0.9, 0.2, 0.4],
            },
            PromptTask {
                name: "notepad".into(),
                goal: [0.9, -0.2, 0.4],
            },
        ];
        let prompt = |step: u32, task: Option<&str>| StudyPrompt {
            step,
            task: task.map(str::to_string),
            tasks: tasks.clone(),
            ..StudyPrompt::default()
        };
        let mut m = PromptedModel::new(ModelKind::Direct, 0.25, 0.7, 3, 100.0);
        let rests = |r: Stick| matches!(r, Stick::Velocity { velocity, deadman: false } if velocity.norm() == 0.0);
        // No session: at rest.
        m.observe_prompt(None);
        assert!(rests(m.read(view(start))));
        // Between reaches: at rest.
        m.observe_prompt(Some(&prompt(1, None)));
        assert!(rests(m.read(view(start))));
        // A reach for the notepad: pushes toward it (to the right, −y).
        m.observe_prompt(Some(&prompt(2, Some("notepad"))));
        let Stick::Velocity { velocity, deadman } = m.read(view(start)) else {
            panic!("no push");
        };
        assert!(deadman && velocity.get(1) < -0.05, "{velocity:?}");
        // At the goal it lets go and waits for the next step.
        assert!(rests(m.read(view(Vector::new3(0.9, -0.2, 0.4)))));
        m.observe_prompt(Some(&prompt(4, Some("soup_can"))));
        let Stick::Velocity { velocity, .. } = m.read(view(start)) else {
            panic!("no push");
        };
        assert!(velocity.get(1) > 0.05, "{velocity:?}");
        // The session's end ends the source.
        m.observe_prompt(Some(&StudyPrompt {
            done: true,
            ..prompt(u32::MAX, None)
        }));
        assert_eq!(m.read(view(start)), Stick::Done);
    }

    /// A step that waits for the participant is answered ready once; in part 3 the
    /// model wiggles left and right on its way (the paper's part-3 inputs), and in
    /// part 1 it does not.
    #[test]
    fn answers_ready_once_and_wiggles_in_part_3_only() {
        use convey_protocol::prompt::PromptTask;
        let start = Vector::new3(0.5, 0.0, 0.4);
        let tasks = vec![
            PromptTask {
                name: "drawer".into(),
                goal: [0.9, 0.04, 0.4],
            },
            PromptTask {
                name: "soup_can".into(),
                goal: [0.9, -0.04, 0.4],
            },
        ];
        let prompt = |step: u32, ready: bool, task: Option<&str>, part_number: u8| StudyPrompt {
            participant: "P01".into(),
            step,
            ready,
            task: task.map(str::to_string),
            tasks: tasks.clone(),
            part_number,
            ..StudyPrompt::default()
        };
        let lateral_swing = |part_number: u8, seed: u64| {
            let mut m = PromptedModel::new(ModelKind::ExplorerThompson, 0.25, 0.7, seed, 100.0);
            m.observe_prompt(Some(&prompt(1, false, None, part_number)));
            m.read(Some(start));
            assert!(!m.take_ready(), "ready on a step that does not wait");
            m.observe_prompt(Some(&prompt(2, true, None, part_number)));
            m.read(Some(start));
            m.observe_prompt(Some(&prompt(2, true, None, part_number)));
            m.read(Some(start));
            assert!(m.take_ready(), "no ready on the step that waits");
            assert!(!m.take_ready(), "ready twice");
            // The sideways input's part at one wiggle a half-second (50 inputs), the
            // largest over six reaches (the first is the participant's own style: no
            // wiggle; then they explore).
            let mut largest: f64 = 0.0;
            for reach in 0..6 {
                let (mut sin, mut cos, mut n) = (0.0, 0.0, 0.0);
                for i in 0..100 {
                    m.observe_prompt(Some(&prompt(3 + reach, false, Some("drawer"), part_number)));
                    if let Stick::Velocity { velocity, .. } = m.read(Some(start)) {
                        let phase = std::f64::consts::TAU * f64::from(i) / 50.0;
                        sin += velocity.get(1) * phase.sin();
                        cos += velocity.get(1) * phase.cos();
                        n += 1.0;
                    }
                }
                largest = largest.max(2.0 * (sin * sin + cos * cos).sqrt() / n);
            }
            largest
        };
        // Over participants, many wiggle in part 3, none in part 1.
        let part3: Vec<f64> = (1..=20).map(|seed| lateral_swing(3, seed)).collect();
        let part1: Vec<f64> = (1..=20).map(|seed| lateral_swing(1, seed)).collect();
        eprintln!("part 3 {part3:.3?}\npart 1 {part1:.3?}");
        assert!(
            part3.iter().filter(|w| **w > 0.03).count() >= 15,
            "part 3: few wiggle (m/s at a wiggle every 0.5 s: {part3:.3?})"
        );
        assert!(
            part1.iter().all(|w| *w < 0.015),
            "part 1: the sideways input wiggles (m/s at a wiggle every 0.5 s: {part1:.3?})"
        );
    }
}
