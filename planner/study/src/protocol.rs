//! One participant through the paper's protocol under one condition:
//! part 2 before (no assistance), part 1 (three layouts, three interactions each),
//! part 2 after, part 3 (amplitude convention), and the long REG(k) run from a fresh
//! start. The operator's task in each interaction is drawn at random.
//!
//! Written conditions read the planner's hint at each new layout (with reading
//! noise) before they start there.

use super::config::{StudyConfig, StudyLayout};
use super::interaction::{Outcome, Setup, run_interaction, toward};
use anyhow::{Context, Result};
use convey_assist::assistance::{AssistanceConfig, Condition, SharedAutonomy};
use convey_assist::hint::written_hint;
use convey_assist::reveal::{OptimizerSettings, RevealRequest, RevealingOptimizer, Weighting};
use convey_assist::scene::OperatorFrame;
use convey_math::{ConventionSpec, EpsilonSchedule, InputHistory};
use convey_math::{Situation, Task, Vector};
use convey_operator_models::styles::rotate;
use convey_operator_models::{
    OperatorModel, ParticipantDraw, ReadHint, SimRng, StyleSpace, build_model, read_hint,
};
use rand::Rng;
use rand_distr::StandardNormal;
use serde::{Deserialize, Serialize};
use strum::{IntoStaticStr, VariantArray};

/// The study's conditions, in report order.
#[derive(
    Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize, IntoStaticStr, VariantArray,
)]
#[serde(rename_all = "snake_case")]
#[strum(serialize_all = "snake_case")]
pub enum StudyCondition {
    /// Assistance toward θ*, no hint.
    NoAssist,
    /// Assistance toward θ* and the written hint.
    Written,
    /// Revealing assistance.
    Ours,
    /// Revealing assistance and the written hint.
    OursWritten,
}

impl StudyCondition {
    /// Every condition, in report order.
    pub const ALL: &'static [StudyCondition] = <StudyCondition as VariantArray>::VARIANTS;

    /// The key in results.json (serde's).
    pub fn key(&self) -> &'static str {
        self.into()
    }

    /// The name in tables and plots.
    pub fn label(&self) -> &'static str {
        match self {
            StudyCondition::NoAssist => "No Assist",
            StudyCondition::Written => "Written",
            StudyCondition::Ours => "Ours",
            StudyCondition::OursWritten => "Ours+Written",
        }
    }

    fn planner_condition(&self) -> Condition {
        match self {
            StudyCondition::NoAssist | StudyCondition::Written => Condition::NoAssist,
            StudyCondition::Ours | StudyCondition::OursWritten => Condition::Ours,
        }
    }

    fn reads(&self) -> bool {
        matches!(self, StudyCondition::Written | StudyCondition::OursWritten)
    }
}

/// One interaction as recorded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct InteractionRecord {
    pub task: usize,
    pub style: usize,
    /// The convention's most informative style for the task (what Ours reveals).
    pub correct_style: usize,
    pub completed: bool,
    pub inputs: u32,
    pub ticks: u32,
    pub mean_belief: f64,
}

/// Everything one participant did under one condition.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ParticipantRecord {
    /// Part 1, per layout.
    pub part1: Vec<Vec<InteractionRecord>>,
    /// Part 2 before part 1.
    pub part2_before: Vec<InteractionRecord>,
    /// Part 2 after part 1.
    pub part2_after: Vec<InteractionRecord>,
    /// Part 3.
    pub part3: Vec<InteractionRecord>,
    /// The REG run.
    pub regret_run: Vec<InteractionRecord>,
    /// Planner ticks simulated.
    pub ticks: u64,
}

/// The per-part pieces that do not change between participants.
struct Stage<'a> {
    layout: &'a StudyLayout,
    convention: &'a ConventionSpec,
    epsilon: EpsilonSchedule,
    styles: &'a StyleSpace,
    /// Per task: the style the convention reveals at the start.
    correct: Vec<usize>,
}

/// Every stage of the protocol, worked out once for all participants.
pub struct Stages<'a> {
    part1: Vec<Stage<'a>>,
    part2: Stage<'a>,
    part3: Stage<'a>,
    regret: Stage<'a>,
}

impl<'a> Stages<'a> {
    pub fn new(config: &'a StudyConfig) -> Result<Stages<'a>> {
        let part1 = config
            .part1
            .layouts
            .iter()
            .map(|l| {
                stage(
                    config,
                    l,
                    &config.part1.convention,
                    config.part1.epsilon,
                    &config.part1.styles,
                )
            })
            .collect::<Result<_>>()?;
        Ok(Stages {
            part1,
            part2: stage(
                config,
                &config.part2.layout,
                &config.part1.convention,
                config.part1.epsilon,
                &config.part1.styles,
            )?,
            part3: stage(
                config,
                &config.part3.layout,
                &config.part3.convention,
                config.part3.epsilon,
                &config.part3.styles,
            )?,
            regret: stage(
                config,
                config.regret_layout()?,
                &config.part1.convention,
                config.regret.epsilon,
                &config.part1.styles,
            )?,
        })
    }
}

/// Runs the whole protocol for one participant. `rng` should be the participant's own
/// stream, so results do not depend on the order participants are simulated in.
pub fn run_participant(
    config: &StudyConfig,
    stages: &Stages,
    condition: StudyCondition,
    draw: &ParticipantDraw,
    interactions: usize,
    rng: &mut SimRng,
) -> Result<ParticipantRecord> {
    let Stages {
        part1,
        part2,
        part3,
        regret,
    } = stages;
    let mut run = Runner {
        config,
        draw,
        rng,
        ticks: 0,
    };
    let assisted = condition.planner_condition();
    let reads = condition.reads();
    let observed = Block {
        condition: Condition::Teleop,
        reads: false,
        count: config.part2.interactions,
    };
    let mut model = build_model(draw, 2, &config.part1.styles);
    let part2_before = run.block(part2, &observed, &mut *model)?;
    let part1_block = Block {
        condition: assisted,
        reads,
        count: config.part1.interactions_per_layout,
    };
    let part1_records = part1
        .iter()
        .map(|stage| run.block(stage, &part1_block, &mut *model))
        .collect::<Result<Vec<_>>>()?;
    let part2_after = run.block(part2, &observed, &mut *model)?;

    let mut model = build_model(draw, 2, &config.part3.styles);
    let part3_block = Block {
        condition: assisted,
        reads,
        count: config.part3.interactions,
    };
    let part3_records = run.block(part3, &part3_block, &mut *model)?;

    let mut model = build_model(draw, 2, &config.part1.styles);
    let regret_block = Block {
        condition: assisted,
        reads,
        count: interactions,
    };
    let regret_run = run.block(regret, &regret_block, &mut *model)?;
    let ticks = run.ticks;
    Ok(ParticipantRecord {
        part1: part1_records,
        part2_before,
        part2_after,
        part3: part3_records,
        regret_run,
        ticks,
    })
}

fn stage<'a>(
    config: &StudyConfig,
    layout: &'a StudyLayout,
    convention: &'a ConventionSpec,
    epsilon: EpsilonSchedule,
    styles: &'a StyleSpace,
) -> Result<Stage<'a>> {
    let correct = (0..layout.tasks.len())
        .map(|task| correct_style(config, &layout.tasks, convention, epsilon, styles, task))
        .collect::<Result<_>>()
        .with_context(|| format!("layout {:?}", layout.name))?;
    Ok(Stage {
        layout,
        convention,
        epsilon,
        styles,
        correct,
    })
}

/// The style of the convention's most informative input for `task` at the start: the
/// solution of eq. (opt) for θ* = task with ε at the start (what Ours reveals there),
/// read in the operator's style space.
fn correct_style(
    config: &StudyConfig,
    tasks: &[Task],
    spec: &ConventionSpec,
    epsilon: EpsilonSchedule,
    styles: &StyleSpace,
    task: usize,
) -> Result<usize> {
    let convention = spec.build(tasks)?;
    let actions = config.actions.build(2, config.v_max)?;
    let history = InputHistory::with_capacity(spec.window().max(1));
    let start = config.start;
    let mut optimizer = RevealingOptimizer::new(OptimizerSettings::THOROUGH);
    let revealed = optimizer.solve(&RevealRequest {
        convention: convention.as_ref(),
        situation: Situation {
            state: start,
            dt: config.dt,
            tasks,
            history: &history,
        },
        actions: &actions,
        target: task,
        epsilon: epsilon.rate(tasks[task].cost_to_go(&start)) * config.dt,
        weighting: Weighting::Uniform,
        belief: None,
        warm_start: None,
        log_normalizers: None,
    });
    let direction = toward(&tasks[task], &start).context("the start is at the task's end")?;
    let value = styles
        .measure(&revealed.action, &direction, &lateral(), config.v_max)
        .context("the revealed action is zero")?;
    Ok(styles.nearest(value))
}

fn lateral() -> Vector {
    Vector::new2(0.0, 1.0)
}

/// How a block of interactions runs: the planner's condition, whether the
/// participant first reads the hint, and how many interactions.
struct Block {
    condition: Condition,
    reads: bool,
    count: usize,
}

/// One participant's simulation state across blocks.
struct Runner<'a> {
    config: &'a StudyConfig,
    draw: &'a ParticipantDraw,
    rng: &'a mut SimRng,
    /// Planner ticks simulated so far.
    ticks: u64,
}

impl Runner<'_> {
    /// A block of interactions on one stage; the model learns from each unless the
    /// planner only observes (no assistance, nothing to learn from).
    fn block(
        &mut self,
        stage: &Stage,
        block: &Block,
        model: &mut dyn OperatorModel,
    ) -> Result<Vec<InteractionRecord>> {
        let config = self.config;
        let tasks = &stage.layout.tasks;
        let assistance = AssistanceConfig {
            condition: block.condition,
            convention: stage.convention.clone(),
            epsilon: stage.epsilon,
            blend: config.blend,
            actions: config.actions.clone(),
            v_max: config.v_max,
            ..AssistanceConfig::paper_defaults()
        };
        let mut planner =
            SharedAutonomy::new(tasks.clone(), assistance, OptimizerSettings::REAL_TIME)
                .with_context(|| format!("planner for layout {:?}", stage.layout.name))?;
        if block.reads {
            let understood = read_the_hint(config, stage, self.draw, self.rng);
            model.read(&understood);
        }
        let setup = Setup {
            tasks,
            start: config.start,
            dt: config.dt,
            v_max: config.v_max,
            goal_tolerance: config.goal_tolerance,
            max_ticks: config.max_ticks(),
            lateral: lateral(),
            styles: stage.styles,
            max_robot_share: config.blend.max_robot_share(),
        };
        let learns = block.condition != Condition::Teleop;
        let mut records = Vec::with_capacity(block.count);
        for _ in 0..block.count {
            let task = self.rng.random_range(0..tasks.len());
            let style = model.choose(task, self.rng);
            let outcome: Outcome =
                run_interaction(&mut planner, &setup, task, style, self.draw, self.rng)?;
            if learns {
                model.learn(task, style, &outcome.feedback);
            }
            self.ticks += u64::from(outcome.ticks);
            records.push(InteractionRecord {
                task,
                style,
                correct_style: stage.correct[task],
                completed: outcome.completed,
                inputs: outcome.inputs,
                ticks: outcome.ticks,
                mean_belief: outcome.mean_belief,
            });
        }
        Ok(records)
    }
}

/// What this participant understands from the planner's hint for the stage, per task:
/// the style nearest to what they read, with reading noise. Own convention for a task
/// the hint says nothing readable about.
fn read_the_hint(
    config: &StudyConfig,
    stage: &Stage,
    draw: &ParticipantDraw,
    rng: &mut SimRng,
) -> Vec<usize> {
    let tasks = &stage.layout.tasks;
    let hint = written_hint(
        stage.convention,
        tasks,
        config.start,
        config.v_max,
        &OperatorFrame::default(),
    );
    let sigma = draw.reading_noise_deg.max(0.0);
    tasks
        .iter()
        .map(|task| {
            let own = stage.styles.own_style();
            match read_hint(&hint, &task.name) {
                Some(ReadHint::Direction { forward, left, .. }) => {
                    let Some(read) = Vector::new2(forward, left).normalized() else {
                        return own;
                    };
                    let Some(direction) = toward(task, &config.start) else {
                        return own;
                    };
                    let z: f64 = rng.sample(StandardNormal);
                    let read = rotate(read, (z * sigma).to_radians());
                    stage
                        .styles
                        .measure(&read, &direction, &lateral(), 1.0)
                        .map_or(own, |v| stage.styles.nearest(v))
                }
                Some(ReadHint::Wiggle { amplitude }) => {
                    let z: f64 = rng.sample(StandardNormal);
                    let factor = (z * sigma / 60.0).exp();
                    stage.styles.nearest(amplitude * factor / draw.speed)
                }
                None => own,
            }
        })
        .collect()
}
