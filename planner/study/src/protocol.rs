//! One participant through the paper's protocol under one condition:
//! part 2 before (no assistance), part 1 (three layouts, three interactions each),
//! part 2 after, part 3 (amplitude convention), and the long REG(k) runs, one per
//! part-1 layout, each from a fresh start. The operator's task in each interaction is drawn at random.
//!
//! Reading conditions hand each participant one lay description per part, drawn from
//! the part's pool ([`crate::config::Part1::descriptions`]), as the paper gave its
//! Written participants one of 15 crowd-sourced texts: they read it once, at the start
//! of part 1 and of part 3 (and of each REG run, a fresh start), through their own
//! sense of its words ([`convey_operator_models::description`]). With the fighting
//! detector the description is handed over once it fires, read then and at the start
//! of each later part.

use super::config::{StudyConfig, StudyLayout};
use super::discriminability::{LayoutCosts, layout_costs};
use super::interaction::{Outcome, Setup, run_interaction, toward};
use anyhow::{Context, Result};
use convey_assist::adaptation::{AdaptiveEpsilon, OperatorMeasures};
use convey_assist::assistance::{AssistanceConfig, Condition, SharedAutonomy};
use convey_assist::reveal::{OptimizerSettings, RevealRequest, RevealingOptimizer, Weighting};
use convey_math::{ConventionSpec, EpsilonSchedule, InputHistory};
use convey_math::{Situation, Task, Vector};
use convey_operator_models::description::understood;
use convey_operator_models::{OperatorModel, ParticipantDraw, SimRng, StyleSpace, build_model};
use rand::Rng;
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
    /// Revealing assistance with adaptive ε (the paper's first proposed remedy).
    OursAdaptive,
    /// Revealing assistance; the hint is added once the planner detects that the
    /// operator fights the guidance (the paper's second).
    OursAutoWritten,
    /// Both remedies.
    OursAdaptiveAutoWritten,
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
            StudyCondition::OursAdaptive => "Ours adaptive ε",
            StudyCondition::OursAutoWritten => "Ours+auto-Written",
            StudyCondition::OursAdaptiveAutoWritten => "Ours adaptive+auto",
        }
    }

    /// The planner's condition for it (Written is No Assist with a description).
    pub fn planner_condition(&self) -> Condition {
        match self {
            StudyCondition::NoAssist | StudyCondition::Written => Condition::NoAssist,
            _ => Condition::Ours,
        }
    }

    /// Whether the paper ran this condition (its success bar pools only these).
    pub fn in_paper(&self) -> bool {
        matches!(
            self,
            StudyCondition::NoAssist | StudyCondition::Written | StudyCondition::Ours
        )
    }

    /// Whether ε adapts to the operator (the first remedy).
    pub fn adaptive(&self) -> bool {
        matches!(
            self,
            StudyCondition::OursAdaptive | StudyCondition::OursAdaptiveAutoWritten
        )
    }

    /// Whether the planner watches for an operator who fights the guidance and then
    /// adds the hint.
    pub fn detects(&self) -> bool {
        matches!(
            self,
            StudyCondition::OursAutoWritten | StudyCondition::OursAdaptiveAutoWritten
        )
    }

    /// Whether the participant is handed a written description at the start of each part.
    pub fn reads(&self) -> bool {
        matches!(self, StudyCondition::Written | StudyCondition::OursWritten)
    }
}

/// One interaction as recorded.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct InteractionRecord {
    pub task: usize,
    pub style: usize,
    /// The style Ours shows for the task at the start (eq. (opt) with the part's ε).
    pub shown_style: usize,
    /// Whether the held style is informative for the task: REG(k)'s correct input
    /// ([`crate::discriminability`]).
    pub informative: bool,
    pub completed: bool,
    pub inputs: u32,
    pub ticks: u32,
    pub mean_belief: f64,
    /// The fighting detector's judgement of the reach, where it judged it.
    pub mirror: Option<Judgement>,
}

/// How the fighting detector judged one reach, against the goal it ended at.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Judgement {
    /// The share of the reach's scored pushes that lay in the mirror band.
    pub score: f64,
    /// At least the detector's `mirroring_share` of them did: a mirroring reach.
    pub mirrored: bool,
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
    /// The REG runs, one per part-1 layout in their order, each from a fresh start.
    pub regret_runs: Vec<Vec<InteractionRecord>>,
    /// Planner ticks simulated.
    pub ticks: u64,
    /// When the fighting detector fired, in the conditions that run it.
    pub fighting_detected: Option<Detection>,
    /// The descriptions this participant was handed, if they read: indices into
    /// part 1's and part 3's pools.
    pub descriptions: (usize, usize),
}

/// When the fighting detector fired for a participant: counted from their first
/// assisted input (part 1), over every assisted reach up to the firing input.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Detection {
    /// Assisted reaches before the one in which it fired.
    pub reaches: u32,
    /// Stick inputs up to and including the firing one.
    pub inputs: u32,
    /// Time of assisted teleoperation up to it (s).
    pub seconds: f64,
    /// Assisted reaches on a task the robot had already demonstrated for, up to and
    /// including the one in which it fired: the detector's own delay, since it scores
    /// nothing before a demonstration.
    pub after_shown: u32,
}

/// The per-part pieces that do not change between participants.
struct Stage<'a> {
    layout: &'a StudyLayout,
    convention: &'a ConventionSpec,
    epsilon: EpsilonSchedule,
    styles: &'a StyleSpace,
    /// Per task: the style Ours shows at the start.
    shown: Vec<usize>,
    /// Inputs to confidence per style, and which styles are informative.
    costs: LayoutCosts,
    /// The part's pool of lay descriptions.
    descriptions: &'a [String],
}

/// Every stage of the protocol, worked out once for all participants.
pub struct Stages<'a> {
    part1: Vec<Stage<'a>>,
    part2: Stage<'a>,
    part3: Stage<'a>,
    regret: Vec<Stage<'a>>,
}

impl<'a> Stages<'a> {
    pub fn new(config: &'a StudyConfig) -> Result<Stages<'a>> {
        let part1_stage = |l: &'a StudyLayout, epsilon| {
            stage(
                config,
                l,
                &config.part1.convention,
                epsilon,
                &config.part1.styles,
                &config.part1.descriptions,
            )
        };
        Ok(Stages {
            part1: config
                .part1
                .layouts
                .iter()
                .map(|l| part1_stage(l, config.part1.epsilon))
                .collect::<Result<_>>()?,
            part2: part1_stage(&config.part2.layout, config.part1.epsilon)?,
            part3: stage(
                config,
                &config.part3.layout,
                &config.part3.convention,
                config.part3.epsilon,
                &config.part3.styles,
                &config.part3.descriptions,
            )?,
            regret: config
                .part1
                .layouts
                .iter()
                .map(|l| part1_stage(l, config.regret.epsilon))
                .collect::<Result<_>>()?,
        })
    }

    /// The discriminability rows: part 1's layouts, part 2's, part 3's.
    pub fn discriminability(&self) -> Vec<LayoutCosts> {
        self.part1
            .iter()
            .chain([&self.part2, &self.part3])
            .map(|s| s.costs.clone())
            .collect()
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
    let descriptions = (
        rng.random_range(0..config.part1.descriptions.len()),
        rng.random_range(0..config.part3.descriptions.len()),
    );
    let mut run = Runner {
        config,
        draw,
        rng,
        handed: false,
        after_shown: 0,
        ticks: 0,
        measures: OperatorMeasures::default(),
        measured_tasks: Vec::new(),
        assisted: (0, 0, 0),
        detection: None,
        adaptive: condition.adaptive(),
        detects: condition.detects(),
    };
    let assisted = condition.planner_condition();
    let reads = condition.reads();
    let observed = Block {
        condition: Condition::Teleop,
        reads: false,
        description: 0,
        count: config.part2.interactions,
    };
    let mut model = build_model(draw, 2, &config.part1.styles);
    let part2_before = run.block(part2, &observed, &mut *model)?;
    // Part 1 is read once, before its first layout.
    let part1_block = |first: bool| Block {
        condition: assisted,
        reads: reads && first,
        description: descriptions.0,
        count: config.part1.interactions_per_layout,
    };
    let part1_records = part1
        .iter()
        .enumerate()
        .map(|(k, stage)| run.block(stage, &part1_block(k == 0), &mut *model))
        .collect::<Result<Vec<_>>>()?;
    let part2_after = run.block(part2, &observed, &mut *model)?;

    let mut model = build_model(draw, 2, &config.part3.styles);
    let part3_block = Block {
        condition: assisted,
        reads,
        description: descriptions.1,
        count: config.part3.interactions,
    };
    let part3_records = run.block(part3, &part3_block, &mut *model)?;

    let regret_block = Block {
        condition: assisted,
        reads,
        description: descriptions.0,
        count: interactions,
    };
    // The detection delay is that of the protocol proper; each REG run is a fresh start.
    let fighting_detected = run.detection;
    let regret_runs = regret
        .iter()
        .map(|stage| {
            let mut model = build_model(draw, 2, &config.part1.styles);
            run.measures = OperatorMeasures::default();
            run.measured_tasks = Vec::new();
            run.handed = false;
            run.block(stage, &regret_block, &mut *model)
        })
        .collect::<Result<Vec<_>>>()?;
    let ticks = run.ticks;
    Ok(ParticipantRecord {
        part1: part1_records,
        part2_before,
        part2_after,
        part3: part3_records,
        regret_runs,
        ticks,
        fighting_detected,
        descriptions,
    })
}

fn stage<'a>(
    config: &StudyConfig,
    layout: &'a StudyLayout,
    convention: &'a ConventionSpec,
    epsilon: EpsilonSchedule,
    styles: &'a StyleSpace,
    descriptions: &'a [String],
) -> Result<Stage<'a>> {
    let tasks = &layout.tasks;
    let revealed = |epsilon_step: &dyn Fn(usize) -> f64| {
        (0..tasks.len())
            .map(|task| revealed_style(config, tasks, convention, epsilon_step(task), styles, task))
            .collect::<Result<Vec<_>>>()
            .with_context(|| format!("layout {:?}", layout.name))
    };
    let shown = revealed(&|task| epsilon.rate(tasks[task].cost_to_go(&config.start)) * config.dt)?;
    let most_informative = revealed(&|_| UNBOUNDED_EPSILON)?;
    let costs = layout_costs(
        config,
        &layout.name,
        tasks,
        convention,
        styles,
        &shown,
        &most_informative,
    )?;
    Ok(Stage {
        layout,
        convention,
        epsilon,
        styles,
        shown,
        costs,
        descriptions,
    })
}

/// An ε step no action comes near: eq. (opt) then reveals only.
const UNBOUNDED_EPSILON: f64 = f64::MAX / 4.0;

/// The style of the revealing action for `task` at the start, eq. (opt) for θ* = task
/// with the step `epsilon` (m/s · dt), read in the operator's style space. A
/// convention read from a rhythm shows a wiggle on the robot's clock: it is read at
/// the wiggle's peak, a quarter period in.
fn revealed_style(
    config: &StudyConfig,
    tasks: &[Task],
    spec: &ConventionSpec,
    epsilon: f64,
    styles: &StyleSpace,
    task: usize,
) -> Result<usize> {
    let convention = spec.build(tasks)?;
    let actions = config.actions.build(2, config.v_max)?;
    let history = InputHistory::with_capacity(spec.history_needed().max(1));
    let start = config.start;
    let mut optimizer = RevealingOptimizer::new(OptimizerSettings::THOROUGH);
    let revealed = optimizer.solve(&RevealRequest {
        convention: convention.as_ref(),
        situation: Situation {
            state: start,
            dt: config.dt,
            elapsed: spec.period_s().map_or(0.0, |period| period / 4.0),
            tasks,
            history: &history,
        },
        actions: &actions,
        target: task,
        epsilon,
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
/// participant first reads their description (which of the stage's pool), and how
/// many interactions.
struct Block {
    condition: Condition,
    reads: bool,
    description: usize,
    count: usize,
}

/// One participant's simulation state across blocks.
struct Runner<'a> {
    config: &'a StudyConfig,
    draw: &'a ParticipantDraw,
    rng: &'a mut SimRng,
    /// Planner ticks simulated so far.
    ticks: u64,
    /// What the planner measured of this participant, carried from block to block.
    measures: OperatorMeasures,
    /// The tasks the measures' demonstrations were shown for.
    measured_tasks: Vec<Task>,
    /// Assisted reaches, inputs and ticks so far (for the detection delay).
    assisted: (u32, u32, u64),
    /// When the fighting detector fired.
    detection: Option<Detection>,
    /// Adaptive ε on.
    adaptive: bool,
    /// The fighting detector on; the description is handed over once it fires.
    detects: bool,
    /// The detector fired and the participant was handed the description.
    handed: bool,
    /// Assisted reaches on a task the planner had demonstrated for before.
    after_shown: u32,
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
        let assisted = block.condition == Condition::Ours;
        let assistance = AssistanceConfig {
            condition: block.condition,
            convention: stage.convention.clone(),
            epsilon: stage.epsilon,
            blend: config.blend,
            actions: config.actions.clone(),
            v_max: config.v_max,
            // The paper's loop alone: the interaction ends at the goal, no hold there.
            arrival: convey_assist::assistance::Arrival {
                hold: false,
                ..Default::default()
            },
            adaptive_epsilon: self.adaptive.then(AdaptiveEpsilon::default),
            fighting: self.detects.then_some(config.fighting),
            ..AssistanceConfig::paper_defaults()
        };
        let mut planner =
            SharedAutonomy::new(tasks.clone(), assistance, OptimizerSettings::REAL_TIME)
                .with_context(|| format!("planner for layout {:?}", stage.layout.name))?;
        // A demonstration stays with its object (part 1 moves the same two).
        self.measures
            .carry_demonstrations(&self.measured_tasks, tasks);
        self.measured_tasks.clone_from(tasks);
        planner.set_measures(self.measures);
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
        model.assisted(learns);
        let mut records = Vec::with_capacity(block.count);
        // Read once at the start of a reading part, and at the start of each part
        // after the detector handed the description over.
        let text = &stage.descriptions[block.description.min(stage.descriptions.len() - 1)];
        if block.condition != Condition::Teleop && (block.reads || self.handed) {
            let understood = read_description(config, stage, text, self.draw, self.rng);
            model.read(&understood);
        }
        for _ in 0..block.count {
            // Handed over, and read, once the planner has seen this operator fight.
            if self.detects && !self.handed && planner.measures().fighting_detected {
                self.handed = true;
                let understood = read_description(config, stage, text, self.draw, self.rng);
                model.read(&understood);
            }
            let task = self.rng.random_range(0..tasks.len());
            // The detector scores a reach only on a task it demonstrated for before.
            let shown_before = planner.measures().was_demonstrated(task);
            let style = model.choose(task, self.rng);
            let judged_before = planner.measures().judged_reaches;
            let outcome: Outcome =
                run_interaction(&mut planner, &setup, task, style, self.draw, self.rng)?;
            if learns {
                model.learn(task, style, &outcome.feedback);
            }
            if assisted {
                if shown_before {
                    self.after_shown += 1;
                }
                let (reaches, inputs, ticks) = self.assisted;
                if self.detection.is_none()
                    && let Some((at_input, at_tick)) = outcome.fighting_detected_at
                {
                    self.detection = Some(Detection {
                        reaches,
                        inputs: inputs + at_input,
                        seconds: (ticks + u64::from(at_tick)) as f64 * config.dt,
                        after_shown: self.after_shown,
                    });
                }
                self.assisted = (
                    reaches + 1,
                    inputs + outcome.inputs,
                    ticks + u64::from(outcome.ticks),
                );
            }
            self.ticks += u64::from(outcome.ticks);
            records.push(InteractionRecord {
                task,
                style,
                shown_style: stage.shown[task],
                informative: stage.costs.tasks[task].informative[style],
                completed: outcome.completed,
                inputs: outcome.inputs,
                ticks: outcome.ticks,
                mean_belief: outcome.mean_belief,
                mirror: (planner.measures().judged_reaches > judged_before).then(|| Judgement {
                    score: planner.measures().fighting,
                    mirrored: planner.measures().mirrored,
                }),
            });
        }
        self.measures = *planner.measures();
        Ok(records)
    }
}

/// What this participant understands from `text` for the stage, per task: the style
/// nearest to their reading of its words, with reading noise. Own convention for a
/// task the text says nothing readable about.
fn read_description(
    config: &StudyConfig,
    stage: &Stage,
    text: &str,
    draw: &ParticipantDraw,
    rng: &mut SimRng,
) -> Vec<usize> {
    let names: Vec<&str> = stage.layout.tasks.iter().map(|t| t.name.as_str()).collect();
    stage
        .layout
        .tasks
        .iter()
        .map(|task| {
            understood(
                stage.styles,
                text,
                &task.name,
                &names,
                toward(task, &config.start),
                &Vector::new2(1.0, 0.0),
                &draw.words,
                draw.reading_noise_deg,
                rng,
            )
        })
        .collect()
}
