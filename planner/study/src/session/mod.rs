//! `convey-study session`: one participant through the paper's protocol on the live
//! stack — a station (a person at a pad, or a study model with `--input model:KIND`),
//! the planner and the executor, on any backend. The condition is assigned between
//! subjects, balanced over the study directory (or forced); part 2 before, part 1's
//! layouts, part 2 after and part 3 are run reach by reach: the layout and condition
//! switched live through `planner/config/change`, the arm homed and the interaction
//! reset before each reach, the participant asked to press the station's ready button
//! and the reach begun when they do, the operator prompted on the station's panel
//! ("Reach the soup can."), with the written description for the conditions that show
//! one. Every reach is kept in `STUDY_DIR/<participant>/session.json` as soon as it
//! ends, with a bag of what was heard during it ([`bag`]); Ctrl-C stops the session —
//! the arm held at rest by the executor (`robot/hold`), the station told to let go —
//! and `--resume` goes on from the first reach not done.

pub mod analyze;
pub mod bag;
pub mod compare;
pub mod in_process;
pub mod live;
pub mod plan;
pub mod record;
pub mod stack;
#[cfg(test)]
mod tests;

use crate::StudyCondition;
use anyhow::{Context, Result, bail, ensure};
use clap::Args;
use convey_math::{Task, Vector};
use convey_node::ZenohArgs;
use convey_protocol::keys::RobotId;
use convey_protocol::prompt::{PromptTask, StudyPrompt};
use in_process::{InProcess, InProcessSetup};
use live::Live;
use plan::Part;
use record::{Descriptions, ReachRecord, SessionRecord};
use sha2::{Digest, Sha256};
use stack::Stack;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::Duration;

/// `convey-study session`'s command line.
#[derive(Args, Debug)]
pub struct SessionArgs {
    /// How to reach the stack.
    #[command(flatten)]
    pub zenoh: ZenohArgs,
    /// The robot whose stack runs the session.
    #[arg(long, default_value = "ur10", value_parser = clap::value_parser!(RobotId))]
    pub robot_id: RobotId,
    /// The study's directory: a folder per participant, each with its session.json.
    #[arg(long, value_name = "DIR")]
    pub study_dir: PathBuf,
    /// The participant's ID (e.g. P07; letters, digits, '-', '_': never a name).
    #[arg(long, value_name = "ID")]
    pub participant: String,
    /// Give this participant this condition instead of the least used one.
    #[arg(long, value_parser = parse_condition)]
    pub condition: Option<StudyCondition>,
    /// The conditions a new participant is balanced over, in the order ties go.
    #[arg(long, value_delimiter = ',', value_parser = parse_condition,
          default_value = "no_assist,written,ours")]
    pub conditions: Vec<StudyCondition>,
    /// Study set-up (TOML; `convey-study --show-default-config`): the layouts, the
    /// conventions, ε, the reaches per part and the descriptions.
    #[arg(long)]
    pub config: Option<PathBuf>,
    /// Go on with this participant's session from its first reach not done.
    #[arg(long)]
    pub resume: bool,
    /// At most this many reaches per layout and part (a shortened session).
    #[arg(long, value_parser = clap::value_parser!(u32).range(1..=100))]
    pub reaches: Option<u32>,
    /// Give up on a reach after this many seconds (it counts as not completed).
    #[arg(long, default_value_t = 60.0)]
    pub reach_timeout: f64,
    /// Before the session and each reach, wait this many seconds for an operator
    /// station to be up; without one the session stops (a reach prompted to nobody
    /// would be recorded as failed).
    #[arg(long, default_value_t = 30.0)]
    pub station_wait: f64,
    /// Before each reach, wait at most this many seconds for the participant to press
    /// ready, then stop the session (default: as long as they take).
    #[arg(long, value_name = "S")]
    pub ready_wait: Option<f64>,
    /// Run the session on a stack inside this process instead of the live one.
    #[command(flatten)]
    pub in_process: InProcessArgs,
}

/// `convey-study session --in-process KIND`: the session on a stack inside this
/// process (a dry run of the protocol, or the live pipeline's reference).
#[derive(Args, Debug)]
pub struct InProcessArgs {
    /// Run the session in this process, on a simulated clock, with this study model at
    /// the station (as `convey-operator run --input model:KIND`), the planner's tick and
    /// the executor's control tick on the kinematic arm; no zenoh.
    #[arg(long, value_name = "KIND", value_parser = parse_model)]
    pub in_process: Option<convey_operator_models::ModelKind>,
    /// With --in-process: the model's seed (the station's `simulated.seed`; default 1).
    #[arg(long)]
    pub seed: Option<u64>,
    /// With --in-process: the station's largest stick speed (its `mapping.max_speed`,
    /// m/s; default 0.25).
    #[arg(long)]
    pub max_speed: Option<f64>,
    /// With --in-process: the planner's configuration before the session (JSON as
    /// `planner/config` replies it, or a session.json whose `planner_config` to take);
    /// default: the planner's built-in one.
    #[arg(long, value_name = "FILE")]
    pub planner_config: Option<PathBuf>,
    /// With --in-process: the executor's configuration (TOML; default: the built-in one).
    #[arg(long, value_name = "FILE")]
    pub robot_config: Option<PathBuf>,
}

fn parse_condition(s: &str) -> Result<StudyCondition, String> {
    StudyCondition::ALL
        .iter()
        .copied()
        .find(|c| c.key() == s)
        .ok_or_else(|| {
            let names: Vec<&str> = StudyCondition::ALL.iter().map(|c| c.key()).collect();
            format!("{s:?} is not a condition; one of {}", names.join(", "))
        })
}

fn parse_model(s: &str) -> Result<convey_operator_models::ModelKind, String> {
    s.parse()
        .map_err(|e: convey_operator_models::PopulationError| e.to_string())
}

/// The longest wait the session's options take (s): a year.
const SECONDS_MAX: f64 = 365.0 * 24.0 * 3600.0;

/// How close to the study's start the arm's home must be (m): the layouts are laid out
/// from it.
const START_TOLERANCE: f64 = 0.01;

/// Runs (or resumes) one participant's session.
pub fn run(args: SessionArgs) -> Result<()> {
    record::check_participant(&args.participant)?;
    let ip = &args.in_process;
    ensure!(
        ip.in_process.is_some()
            || (ip.seed.is_none()
                && ip.max_speed.is_none()
                && ip.planner_config.is_none()
                && ip.robot_config.is_none()),
        "--seed, --max-speed, --planner-config and --robot-config set up an in-process \
         stack: they go with --in-process KIND (a live station takes its own seed: \
         convey-operator run --seed N)"
    );
    ensure!(
        !(args.resume && args.in_process.in_process.is_some()),
        "--resume with --in-process: an in-process session runs whole (its model's \
         learning is not kept between runs); run it again under a new ID"
    );
    // Each a number of seconds a Duration can hold (at most a year: 1e20 is no wait).
    let in_range = |s: f64| s.is_finite() && s <= SECONDS_MAX;
    ensure!(
        in_range(args.reach_timeout) && args.reach_timeout > 0.0,
        "--reach-timeout: a positive number of seconds, at most {SECONDS_MAX:.0}"
    );
    ensure!(!args.conditions.is_empty(), "--conditions: at least one");
    ensure!(
        in_range(args.station_wait) && args.station_wait >= 0.0,
        "--station-wait: a number of seconds, at most {SECONDS_MAX:.0}"
    );
    ensure!(
        args.ready_wait.is_none_or(|s| in_range(s) && s > 0.0),
        "--ready-wait: a positive number of seconds, at most {SECONDS_MAX:.0}"
    );
    let config = crate::command::load_config(args.config.as_deref(), None)?;
    let dir = record::session_dir(&args.study_dir, &args.participant);
    let existing = dir.join(record::SESSION_FILE);
    let previous = if existing.exists() {
        let record = SessionRecord::load(&existing)?;
        if !args.resume {
            let what = if record.complete() {
                "give another ID"
            } else if record.stack != record::LIVE {
                "an in-process session cannot be resumed: give another ID"
            } else {
                "--resume to go on with it, or give another ID"
            };
            bail!(
                "participant {} already has a session in {} ({} of {} reaches done{}): {what}",
                args.participant,
                dir.display(),
                record.reaches.len(),
                record.plan.len(),
                if record.aborted { ", stopped" } else { "" }
            );
        }
        ensure!(
            !record.complete(),
            "participant {}'s session in {} is complete: nothing to resume",
            args.participant,
            dir.display()
        );
        Some(record)
    } else {
        ensure!(
            !args.resume,
            "--resume: participant {} has no session in {} to go on with",
            args.participant,
            args.study_dir.display()
        );
        None
    };
    let config_text = toml::to_string(&config).context("writing the study set-up as TOML")?;
    let config_sha256 = hex(&Sha256::digest(config_text.as_bytes()));
    if let Some(p) = &previous {
        ensure!(
            p.study_config_sha256 == config_sha256,
            "the study set-up is not the one participant {}'s session started with \
             (its SHA-256 {}); resume with that --config",
            args.participant,
            p.study_config_sha256
        );
        if let Some(forced) = args.condition {
            ensure!(
                forced == p.condition,
                "--condition {}: participant {} was given {} when the session started",
                forced.key(),
                args.participant,
                p.condition.key()
            );
        }
    }

    let stop = convey_node::stop_flag()?;
    let stack: Box<dyn Stack> = match args.in_process.in_process {
        Some(model) => Box::new(in_process_stack(&args.in_process, model, &config)?),
        None => Box::new(Live::connect(&args.zenoh, &args.robot_id)?),
    };
    let live = stack.as_ref();
    let outcome = session(&args, &config, &config_sha256, previous, &dir, live, &stop);
    // Stopped or failed once begun: the arm is held at rest, whatever the station
    // still sends (a session refused before its first reach leaves the arm alone).
    let held = match &outcome {
        Ok(true) => None,
        _ if !existing.exists() => None,
        _ => Some(
            live.hold(Some(&format!("study session {} stopped", args.participant)))
                .map_err(|e| {
                    tracing::error!(
                        "the arm could not be held ({}): it stops only when the stick is let go",
                        convey_node::error_chain(&e)
                    );
                })
                .is_ok(),
        ),
    };
    // Whatever happened: the station lets go.
    let text = match &outcome {
        Ok(true) => "The session is over. Thank you!",
        _ if held == Some(true) => "The session stopped and the arm is held: let go of the stick.",
        _ => "The session stopped: let go of the stick.",
    };
    let _ = live.prompt(StudyPrompt {
        participant: args.participant.clone(),
        step: u32::MAX,
        text: text.into(),
        done: true,
        ..StudyPrompt::default()
    });
    // Let the station see it before the session goes.
    let _ = live.wait(Duration::from_millis(300));
    stack.close();
    let kept = if existing.exists() {
        format!(
            "what was done is kept in {} — go on with --resume",
            existing.display()
        )
    } else {
        "nothing was recorded (no reach had begun)".to_string()
    };
    let kept = if held == Some(true) {
        format!(
            "{kept}; the arm is held at rest (`convey-robot release`, or the next session, \
             lets it move)"
        )
    } else {
        kept
    };
    match outcome {
        Ok(true) => Ok(()),
        Ok(false) => bail!("stopped; {kept}"),
        Err(e) => Err(e.context(format!("the session stopped; {kept}"))),
    }
}

fn hex(bytes: &[u8]) -> String {
    bytes.iter().map(|b| format!("{b:02x}")).collect()
}

fn unix_now() -> f64 {
    std::time::SystemTime::now()
        .duration_since(std::time::UNIX_EPOCH)
        .map_or(0.0, |d| d.as_secs_f64())
}

/// The seed of a participant's reach order: from their ID, so the same ID walks the
/// same reaches.
fn seed_of(participant: &str) -> u64 {
    let digest = Sha256::digest(participant.as_bytes());
    u64::from_le_bytes(digest[..8].try_into().unwrap_or([0; 8]))
}

/// The reaches themselves; `Ok(false)` when stopped.
fn session(
    args: &SessionArgs,
    config: &crate::StudyConfig,
    config_sha256: &str,
    previous: Option<SessionRecord>,
    dir: &std::path::Path,
    live: &dyn Stack,
    stop: &std::sync::atomic::AtomicBool,
) -> Result<bool> {
    let planner_config = live
        .planner_config(Duration::from_secs(20))
        .context("the session needs a running planner (convey-planner run)")?;
    let station_wait = Duration::from_secs_f64(args.station_wait);
    // A hold an earlier session's stop left on the arm is the experimenter's to lift,
    // which starting a session is.
    live.hold(None)?;
    live.station_up(station_wait)?;
    let home = live.home(None)?;
    let start = config.start;
    let home_on_plane = Vector::new2(home.get(0), home.get(1));
    ensure!(
        home_on_plane.distance(&start) <= START_TOLERANCE,
        "the arm's home ({:.3}, {:.3}) is not the study's start ({:.3}, {:.3}): the study's \
         layouts are laid out from it (set `start` in the study config, or the executor's home)",
        home.get(0),
        home.get(1),
        start.get(0),
        start.get(1)
    );
    let mut record = match previous {
        Some(mut p) => {
            tracing::info!(
                "resuming participant {} at reach {} of {}",
                p.participant,
                p.reaches.len() + 1,
                p.plan.len()
            );
            // A reach begun and not ended (a crash, a stop) is run again from its start.
            if p.in_progress.take().is_some() {
                p.interrupted += 1;
            }
            p.started_unix_s.push(unix_now());
            p.aborted = false;
            p
        }
        None => new_record(args, config, config_sha256, planner_config, &home)?,
    };
    std::fs::create_dir_all(dir).with_context(|| format!("creating {}", dir.display()))?;
    record.save(dir)?;
    tracing::info!(
        "participant {}: {} ({}), {} reaches",
        record.participant,
        record.condition.label(),
        record.assigned,
        record.plan.len()
    );
    let height = home.get(2);
    let mut layout_in_force: Option<(Part, String)> = None;
    while record.reaches.len() < record.plan.len() {
        if stop.load(Ordering::Relaxed) {
            record.aborted = true;
            record.save(dir)?;
            return Ok(false);
        }
        let index = record.reaches.len();
        let reach = record.plan[index].clone();
        let layout = plan::layout_of(config, &reach)
            .with_context(|| format!("reach {}: no layout {:?}", index + 1, reach.layout))?;
        let tasks: Vec<Task> = layout
            .tasks
            .iter()
            .map(|t| plan::lift_task(t, height))
            .collect::<Result<_>>()?;
        // Three steps a reach: hands off while the arm goes home, ready, the reach.
        let step = 3 * index as u32 + 1;
        let prompt_tasks: Vec<PromptTask> = tasks
            .iter()
            .map(|t| {
                let p = t.final_point();
                PromptTask {
                    name: t.name.clone(),
                    goal: [p.get(0), p.get(1), p.get(2)],
                }
            })
            .collect();
        let base = StudyPrompt {
            participant: record.participant.clone(),
            part: format!("{}, {}", reach.part.label(), reach.layout),
            tasks: prompt_tasks,
            description: description_for(&record, reach.part, index),
            part_number: reach.part.number(),
            ..StudyPrompt::default()
        };
        live.prompt(StudyPrompt {
            step,
            text: "Hands off the stick: the arm goes back to its start.".into(),
            ..base.clone()
        })?;
        let here = (reach.part, reach.layout.clone());
        if layout_in_force.as_ref() != Some(&here) {
            live.change(&planner_request(
                config,
                record.condition,
                reach.part,
                &tasks,
            ))
            .with_context(|| format!("reach {}: {}", index + 1, base.part))?;
            layout_in_force = Some(here);
        }
        let task = tasks
            .iter()
            .find(|t| t.name == reach.task)
            .with_context(|| format!("reach {}: no task {:?}", index + 1, reach.task))?;
        let waits = Waits {
            station: station_wait,
            ready: args.ready_wait.map(Duration::from_secs_f64),
        };
        let Some(input) = get_ready(live, stop, &home, &base, step + 1, task, waits)? else {
            record.aborted = true;
            record.save(dir)?;
            return Ok(false);
        };
        if !record.station_inputs.contains(&input) {
            if let Some(before) = record.station_inputs.last() {
                tracing::warn!(
                    "participant {}'s station now drives with {input} (it drove with {before})",
                    record.participant
                );
            }
            record.station_inputs.push(input);
        }
        record.in_progress = Some(index);
        record.save(dir)?;
        let reach_bag = std::sync::Arc::new(bag::ReachBag::create(
            dir,
            &bag::BagHeader {
                kind: bag::BAG_KIND.into(),
                participant: record.participant.clone(),
                study_config_sha256: record.study_config_sha256.clone(),
                index,
                reach: reach.clone(),
            },
        )?);
        // The bag and the live count start and end together: they count the same pushes.
        live.record(Some(reach_bag.clone()));
        let outcome = one_reach(args, live, stop, task, &base, step + 2);
        live.record(None);
        reach_bag.finish()?;
        let outcome = outcome?;
        let Some(done) = outcome else {
            record.aborted = true;
            record.save(dir)?;
            return Ok(false);
        };
        tracing::info!(
            "reach {} of {} ({}, {}): {} in {:.1} s, {} inputs",
            index + 1,
            record.plan.len(),
            base.part,
            reach.task,
            if done.completed {
                "reached"
            } else {
                "NOT reached"
            },
            done.seconds,
            done.inputs
        );
        record.reaches.push(ReachRecord { index, ..done });
        record.in_progress = None;
        // Auto-Written, as the simulated study: once the planner has seen this
        // participant fight, the description is handed over from the next reach.
        if record.condition.detects()
            && record.description_handed_at.is_none()
            && live.written_added()
        {
            tracing::info!(
                "participant {}: the planner detected fighting; the description is shown \
                 from reach {} on",
                record.participant,
                index + 2
            );
            record.description_handed_at = Some(index + 1);
        }
        record.save(dir)?;
    }
    record.finished_unix_s = Some(unix_now());
    record.save(dir)?;
    Ok(true)
}

/// Before a reach: the arm home, a new interaction, the participant asked to say
/// ready (`step`) and waited for — as long as they take — and the arm checked still
/// at home then (homed again and asked again if it is not). What the station drives
/// with, or `None` when stopped.
fn get_ready(
    live: &dyn Stack,
    stop: &std::sync::atomic::AtomicBool,
    home: &Vector,
    base: &StudyPrompt,
    step: u32,
    task: &Task,
    waits: Waits,
) -> Result<Option<String>> {
    loop {
        live.home(Some(home))?;
        live.reset()?;
        live.station_up(waits.station)?;
        live.prompt(StudyPrompt {
            step,
            text: format!(
                "Next: the {}. Hands on the stick, and press ready when you are ready.",
                task.name.replace('_', " ")
            ),
            ready: true,
            ..base.clone()
        })?;
        let asked = live.now();
        let mut told = asked;
        let input = loop {
            if let Some(input) = live.ready(step) {
                break input;
            }
            if stop.load(Ordering::Relaxed) {
                return Ok(None);
            }
            if let Some(limit) = waits.ready
                && live.now() - asked >= limit
            {
                bail!(
                    "participant {} did not press ready within {:.0} s (--ready-wait): is the \
                     station's ready button the one its panel names, and may the station \
                     answer (in the secure profile, the operator identity's study/ready)?",
                    base.participant,
                    limit.as_secs_f64()
                );
            }
            if live.now() - told >= READY_REMINDER {
                told = live.now();
                tracing::info!(
                    "waiting {:.0} s for participant {} to press ready",
                    (told - asked).as_secs_f64(),
                    base.participant
                );
            }
            live.wait(Duration::from_millis(10))?;
        };
        match live.position() {
            Some(at) if at.distance(home) <= 0.01 => return Ok(Some(input)),
            at => tracing::warn!(
                "the arm left its start before the reach began ({}): homing it again",
                at.map_or("position not known".to_string(), |a| format!(
                    "{:.1} cm away",
                    a.distance(home) * 100.0
                ))
            ),
        }
    }
}

/// How long a session waits, for a station and for the participant's ready.
#[derive(Clone, Copy)]
struct Waits {
    station: Duration,
    ready: Option<Duration>,
}

/// How often the log says that the session waits for the participant.
const READY_REMINDER: Duration = Duration::from_secs(30);

/// Prompts one reach and waits for its end; `None` when stopped.
fn one_reach(
    args: &SessionArgs,
    live: &dyn Stack,
    stop: &std::sync::atomic::AtomicBool,
    task: &Task,
    base: &StudyPrompt,
    step: u32,
) -> Result<Option<ReachRecord>> {
    let pushes = live.pushes();
    let started_unix_s = unix_now();
    let started = live.now();
    live.prompt(StudyPrompt {
        step,
        text: format!("Reach the {}.", task.name.replace('_', " ")),
        task: Some(task.name.clone()),
        ..base.clone()
    })?;
    let timeout = Duration::from_secs_f64(args.reach_timeout);
    let mut distance = f64::INFINITY;
    // The belief in the task, over the planner's statuses during the reach.
    let mut last_seq = live.belief(&task.name).map(|(seq, _)| seq);
    let (mut belief_sum, mut beliefs) = (0.0, 0u32);
    let completed = loop {
        if stop.load(Ordering::Relaxed) {
            return Ok(None);
        }
        if let Some((seq, belief)) = live.belief(&task.name)
            && Some(seq) != last_seq
        {
            last_seq = Some(seq);
            belief_sum += belief;
            beliefs += 1;
        }
        if let Some(at) = live.position() {
            distance = task.cost_to_go(&at);
            if distance <= 1.5 * task.tolerance {
                break true;
            }
        }
        if live.now() - started >= timeout {
            break false;
        }
        live.wait(Duration::from_millis(10))?;
    };
    let inputs = live.pushes() - pushes;
    Ok(Some(ReachRecord {
        index: 0,
        completed,
        inputs,
        seconds: (live.now() - started).as_secs_f64(),
        final_distance: distance,
        mean_belief: (beliefs > 0).then(|| belief_sum / f64::from(beliefs)),
        theta_star: live.theta_star(),
        started_unix_s,
    }))
}

/// The in-process stack of `args`, for the study set-up `config`.
fn in_process_stack(
    args: &InProcessArgs,
    model: convey_operator_models::ModelKind,
    config: &crate::StudyConfig,
) -> Result<InProcess> {
    let max_speed = args.max_speed.unwrap_or(0.25);
    ensure!(
        max_speed.is_finite() && max_speed > 0.0,
        "--max-speed: a positive speed (m/s)"
    );
    let planner = args
        .planner_config
        .as_deref()
        .map(in_process::read_planner_config)
        .transpose()?;
    let robot: convey_robot::config::RobotConfig =
        convey_node::load_config(args.robot_config.as_deref())?;
    // The built-in planner starts on part 1's first layout, as a planner started on
    // the study's scene would; the session changes it before the first reach anyway.
    let height = robot.start[2];
    let tasks = config
        .part1
        .layouts
        .first()
        .context("the study set-up has no part-1 layout")?
        .tasks
        .iter()
        .map(|t| plan::lift_task(t, height))
        .collect::<Result<_>>()?;
    InProcess::new(InProcessSetup {
        model,
        seed: args.seed.unwrap_or(1),
        max_speed,
        planner,
        robot,
        tasks,
    })
}

/// The planner's set-up for a reach of `part` under `condition`: the layout's tasks,
/// the part's convention and ε, the study's blend, and the remedies of the condition.
fn planner_request(
    config: &crate::StudyConfig,
    condition: StudyCondition,
    part: Part,
    tasks: &[Task],
) -> serde_json::Value {
    let (convention, epsilon) = match part {
        Part::Part3 => (&config.part3.convention, config.part3.epsilon),
        _ => (&config.part1.convention, config.part1.epsilon),
    };
    let planner_condition = if part.assisted() {
        condition.planner_condition()
    } else {
        convey_assist::assistance::Condition::Teleop
    };
    let fighting = if condition.detects() {
        serde_json::to_value(config.fighting).unwrap_or(serde_json::Value::Bool(true))
    } else {
        serde_json::Value::Bool(false)
    };
    serde_json::json!({
        "tasks": tasks,
        "condition": planner_condition,
        "convention": plan::lift_convention(convention),
        "epsilon": epsilon,
        "blend": config.blend,
        "adaptive_epsilon": condition.adaptive(),
        "fighting": fighting,
    })
}

/// The description shown in `part` at reach `index`, if the participant's condition
/// shows one (Auto-Written: from the reach it was handed over on).
fn description_for(record: &SessionRecord, part: Part, index: usize) -> Option<String> {
    let shown = record.condition.reads()
        || record
            .description_handed_at
            .is_some_and(|from| index >= from);
    if !shown {
        return None;
    }
    let d = record.descriptions.as_ref()?;
    match part {
        Part::Part1 => Some(d.part1_text.clone()),
        Part::Part3 => Some(d.part3_text.clone()),
        Part::Part2Before | Part::Part2After => None,
    }
}

/// A new participant's record: condition, descriptions, plan.
fn new_record(
    args: &SessionArgs,
    config: &crate::StudyConfig,
    config_sha256: &str,
    planner_config: serde_json::Value,
    home: &Vector,
) -> Result<SessionRecord> {
    let sessions = record::sessions(&args.study_dir)?;
    let (condition, assigned) = match args.condition {
        Some(c) => (c, "forced"),
        None => (record::balanced(&args.conditions, &sessions), "balanced"),
    };
    // One description per participant, in turn through each pool (Auto-Written's is
    // kept until the planner hands it over).
    let descriptions = (condition.reads() || condition.detects()).then(|| {
        let n = sessions.len();
        let part1 = n % config.part1.descriptions.len();
        let part3 = n % config.part3.descriptions.len();
        Descriptions {
            part1,
            part1_text: config.part1.descriptions[part1].clone(),
            part3,
            part3_text: config.part3.descriptions[part3].clone(),
        }
    });
    let seed = seed_of(&args.participant);
    Ok(SessionRecord {
        kind: record::SESSION_KIND.into(),
        participant: args.participant.clone(),
        condition,
        assigned: assigned.into(),
        seed,
        descriptions,
        description_handed_at: None,
        station_inputs: Vec::new(),
        software: format!("convey-study {}", env!("CARGO_PKG_VERSION")),
        stack: match args.in_process.in_process {
            Some(model) => format!(
                "in-process: model {model} seed {} at the station",
                args.in_process.seed.unwrap_or(1)
            ),
            None => record::LIVE.into(),
        },
        study_config_sha256: config_sha256.into(),
        planner_config,
        home: [home.get(0), home.get(1), home.get(2)],
        started_unix_s: vec![unix_now()],
        finished_unix_s: None,
        aborted: false,
        interrupted: 0,
        in_progress: None,
        plan: plan::plan(config, seed, args.reaches.map(|r| r as usize)),
        reaches: Vec::new(),
    })
}
