//! `convey-planner replay RUN.mcap`: the planner's own tick over a recorded run's
//! inputs (the bag's `/convey/tick_input`, resets and config changes, in their
//! order), checked against what was recorded — the same commands and beliefs, bit
//! for bit — and, with `--set JSON` (the change requests `planner/config/change`
//! takes), what another convention, ε or task set would have inferred and done on the
//! same operator's inputs. Per configuration: time to θ* correct, time to
//! b(goal) ≥ 0.9 and the robot's share, per interaction and on average; with
//! `--rerun PATH.rrd`, the belief curves side by side.

use crate::bag;
use crate::ros2_out::Decided;
use anyhow::{Context, Result, bail};
use convey_assist::adaptation::OperatorMeasures;
use convey_assist::assistance::SharedAutonomy;
use convey_assist::live_config::{ConfigRequest, LiveConfig};
use convey_assist::reveal::OptimizerSettings;
use convey_math::Vector;
use convey_ros2::Message;
use convey_ros2::msg::{JointState, StringMessage, TickInput, TwistStamped};
use serde::Serialize;
use std::path::PathBuf;

#[derive(Clone, Debug, clap::Args)]
pub struct ReplayArgs {
    /// A planner's bag (`convey-planner run --record RUN.mcap`).
    pub bag: PathBuf,
    /// A counterfactual: a change request applied from the start (JSON, as
    /// `planner/config/change` takes it). Repeat for several.
    #[arg(long = "set", value_name = "JSON")]
    pub sets: Vec<String>,
    /// Write the belief curves of every configuration to this rerun recording
    /// (`PATH.rrd`, or `save:PATH.rrd` as `run --rerun` takes it).
    #[arg(long, value_name = "PATH.rrd")]
    pub rerun: Option<PathBuf>,
    /// Print the table as JSON instead.
    #[arg(long)]
    pub json: bool,
}

/// What the bag says, in order.
enum Event {
    Change(String),
    Reset(String),
    Tick(TickInput),
    Command(TwistStamped),
    Belief(JointState),
}

struct Recorded {
    initial: LiveConfig,
    events: Vec<Event>,
    /// The bag ends early (its planner was killed): its last tick may lack its
    /// recorded decision.
    cut_short: bool,
}

fn load(args: &ReplayArgs) -> Result<Recorded> {
    let contents = convey_bag::read(&args.bag)?;
    if let Some(why) = &contents.cut_short {
        tracing::warn!("{why}; replaying what is there");
    }
    let text = |data: &[u8]| -> Result<String> { Ok(StringMessage::decode(data)?.data) };
    let mut initial = None;
    let mut events = Vec::new();
    for m in &contents.messages {
        let event = match m.topic.as_str() {
            bag::CONFIG if initial.is_none() => {
                let config: LiveConfig = serde_json::from_str(&text(&m.data)?)
                    .context("the bag's first /convey/config")?;
                initial = Some(config);
                continue;
            }
            bag::CONFIG_CHANGE => Event::Change(text(&m.data)?),
            bag::RESET => Event::Reset(text(&m.data)?),
            bag::TICK_INPUT => Event::Tick(TickInput::decode(&m.data).context("a tick input")?),
            bag::COMMAND => Event::Command(TwistStamped::decode(&m.data).context("a command")?),
            bag::BELIEF => Event::Belief(JointState::decode(&m.data).context("a belief")?),
            _ => continue,
        };
        events.push(event);
    }
    let Some(initial) = initial else {
        bail!(
            "{}: no /convey/config — not a planner's bag (record one with `convey-planner run --record RUN.mcap`)",
            args.bag.display()
        );
    };
    Ok(Recorded {
        initial,
        events,
        cut_short: contents.cut_short.is_some(),
    })
}

/// One tick of a replay.
struct Step {
    /// Seconds into its interaction.
    t: f64,
    /// Seconds into the run.
    run_t: f64,
    position: Vector,
    theta_star: usize,
    belief: Vec<f64>,
    robot_share: f64,
    deadman: bool,
}

/// A configuration's replay: its tasks and its ticks, per interaction.
struct Replay {
    tasks: Vec<(String, Vector)>,
    interactions: Vec<Vec<Step>>,
    /// The decisions, one per tick, for the exactness check.
    decided: Vec<(TwistStamped, JointState)>,
}

fn replay(recorded: &Recorded, set: Option<&str>) -> Result<Replay> {
    let mut planner = SharedAutonomy::new(
        recorded.initial.tasks.clone(),
        recorded.initial.assistance.clone(),
        OptimizerSettings::REAL_TIME,
    )
    .map_err(|e| anyhow::anyhow!("the recorded configuration: {e}"))?;
    let apply = |planner: &mut SharedAutonomy, text: &str| -> Result<()> {
        let request: ConfigRequest =
            convey_assist::json_input::parse(text).map_err(convey_node::zenoh_error)?;
        request.apply(planner).map_err(convey_node::zenoh_error)
    };
    if let Some(set) = set {
        apply(&mut planner, set).with_context(|| format!("--set {set}"))?;
    }
    let mut out = Replay {
        tasks: Vec::new(),
        interactions: vec![Vec::new()],
        decided: Vec::new(),
    };
    let (mut t, mut run_t) = (0.0, 0.0);
    let mut decided = Decided::new();
    for event in &recorded.events {
        match event {
            Event::Change(text) => {
                if let Err(e) = apply(&mut planner, text) {
                    tracing::warn!(
                        "a recorded change does not apply here ({}): skipped",
                        convey_node::error_chain(&e)
                    );
                }
            }
            Event::Reset(what) if what == bag::RESET_INTERACTION => {
                planner.reset();
                t = 0.0;
                out.interactions.push(Vec::new());
            }
            Event::Reset(_) => planner.set_measures(OperatorMeasures::default()),
            Event::Tick(input) => {
                let position = Vector::from(input.position);
                t += input.dt;
                run_t += input.dt;
                let Ok(tick) = planner.tick_with_gripper(
                    position,
                    Vector::from(input.human_action),
                    input.dt,
                    bag::gripper_of_code(input.gripper),
                ) else {
                    continue;
                };
                let sent = if input.deadman {
                    tick.blended * input.speed_scale
                } else {
                    Vector::zeros(3)
                };
                decided.update(&sent, &[0.0; 3], &planner, input.stamp_ns);
                out.decided
                    .push((decided.command.clone(), decided.belief.clone()));
                let steps = out.interactions.last_mut().context("interactions")?;
                steps.push(Step {
                    t,
                    run_t,
                    position,
                    theta_star: tick.theta_star,
                    belief: planner.belief().probabilities().collect(),
                    robot_share: 1.0 - tick.human_share,
                    deadman: input.deadman,
                });
            }
            Event::Command(_) | Event::Belief(_) => {}
        }
    }
    out.tasks = planner
        .tasks()
        .iter()
        .map(|t| (t.name.clone(), t.final_point()))
        .collect();
    out.interactions.retain(|steps| !steps.is_empty());
    Ok(out)
}

/// Compares the baseline replay with the recorded decisions; the first difference.
fn check_exact(recorded: &Recorded, baseline: &Replay) -> Result<usize> {
    let mut commands = Vec::new();
    let mut beliefs = Vec::new();
    for event in &recorded.events {
        match event {
            Event::Command(c) => commands.push(c),
            Event::Belief(b) => beliefs.push(b),
            _ => {}
        }
    }
    let decisions = commands.len().min(beliefs.len());
    let complete = decisions == baseline.decided.len() && commands.len() == beliefs.len();
    // A bag cut short may end between a tick's input and its decision.
    let cut_in_a_tick = baseline.decided.len().saturating_sub(decisions) <= 1;
    if !(complete || recorded.cut_short && cut_in_a_tick) {
        bail!(
            "the bag has {} commands and {} beliefs, the replay {} ticks",
            commands.len(),
            beliefs.len(),
            baseline.decided.len()
        );
    }
    for (i, ((command, belief), (c, b))) in baseline
        .decided
        .iter()
        .zip(commands.iter().zip(&beliefs))
        .enumerate()
    {
        // The angular velocity passes through the tick untouched (the operator's,
        // not a decision), and a tick input does not hold it: the linear part and the
        // belief are what the tick decided.
        let same_command = command.header == c.header && command.twist.linear == c.twist.linear;
        if !same_command || belief != *b {
            bail!(
                "tick {i} differs: recorded command {:?} belief {:?}, replayed {:?} {:?}",
                c.twist.linear.to_array(),
                b.position,
                command.twist.linear.to_array(),
                belief.position
            );
        }
    }
    Ok(decisions)
}

/// Per interaction: what the operator reached (the goal nearest its last position).
#[derive(Debug, Serialize)]
struct InteractionRow {
    goal: String,
    seconds: f64,
    theta_star_correct_s: Option<f64>,
    confident_s: Option<f64>,
    robot_share: f64,
}

#[derive(Debug, Serialize)]
struct ConfigRow {
    configuration: String,
    interactions: Vec<InteractionRow>,
    mean_theta_star_correct_s: Option<f64>,
    mean_confident_s: Option<f64>,
    mean_robot_share: f64,
}

/// The goal this interaction ended at.
fn reached(tasks: &[(String, Vector)], steps: &[Step]) -> Option<usize> {
    let last = steps.last()?.position;
    (0..tasks.len()).min_by(|&a, &b| {
        let (da, db) = ((tasks[a].1 - last).norm(), (tasks[b].1 - last).norm());
        da.total_cmp(&db)
    })
}

fn mean(values: impl Iterator<Item = f64>) -> Option<f64> {
    let (sum, n) = values.fold((0.0, 0usize), |(s, n), v| (s + v, n + 1));
    (n > 0).then(|| sum / n as f64)
}

fn summarise(label: &str, replay: &Replay) -> ConfigRow {
    let interactions: Vec<InteractionRow> = replay
        .interactions
        .iter()
        .filter_map(|steps| {
            let goal = reached(&replay.tasks, steps)?;
            // θ* correct: from the first tick after which it never leaves the goal.
            let settled = steps
                .iter()
                .rposition(|s| s.theta_star != goal)
                .map_or(Some(0), |i| (i + 1 < steps.len()).then_some(i + 1));
            let pushed: Vec<&Step> = steps.iter().filter(|s| s.deadman).collect();
            Some(InteractionRow {
                goal: replay.tasks[goal].0.clone(),
                seconds: steps.last().map_or(0.0, |s| s.t),
                theta_star_correct_s: settled.map(|i| steps[i].t),
                confident_s: steps
                    .iter()
                    .find(|s| s.belief.get(goal).is_some_and(|&b| b >= 0.9))
                    .map(|s| s.t),
                robot_share: mean(pushed.iter().map(|s| s.robot_share)).unwrap_or(0.0),
            })
        })
        .collect();
    ConfigRow {
        configuration: label.to_string(),
        mean_theta_star_correct_s: mean(interactions.iter().filter_map(|r| r.theta_star_correct_s)),
        mean_confident_s: mean(interactions.iter().filter_map(|r| r.confident_s)),
        mean_robot_share: mean(interactions.iter().map(|r| r.robot_share)).unwrap_or(0.0),
        interactions,
    }
}

fn seconds(v: Option<f64>) -> String {
    v.map_or("never".into(), |s| format!("{s:.2}"))
}

fn table(rows: &[ConfigRow]) -> String {
    let mut out = String::from(
        "| configuration | interactions | θ* correct (s) | b ≥ 0.9 (s) | robot share |\n|---|---:|---:|---:|---:|\n",
    );
    for row in rows {
        let reached = |f: fn(&InteractionRow) -> Option<f64>| {
            row.interactions.iter().filter(|r| f(r).is_some()).count()
        };
        out += &format!(
            "| {} | {} | {} ({}/{}) | {} ({}/{}) | {:.2} |\n",
            row.configuration,
            row.interactions.len(),
            seconds(row.mean_theta_star_correct_s),
            reached(|r| r.theta_star_correct_s),
            row.interactions.len(),
            seconds(row.mean_confident_s),
            reached(|r| r.confident_s),
            row.interactions.len(),
            row.mean_robot_share
        );
    }
    out
}

fn write_rerun(path: &std::path::Path, runs: &[(String, Replay)]) -> Result<()> {
    let rec = rerun::RecordingStreamBuilder::new("convey-replay")
        .save(path)
        .with_context(|| format!("creating {}", path.display()))?;
    for (label, run) in runs {
        let label = label.replace(['/', ' ', '"', '{', '}', ':', ','], "_");
        for steps in &run.interactions {
            for s in steps {
                rec.set_duration_secs("replay_time", s.run_t);
                for (i, (name, _)) in run.tasks.iter().enumerate() {
                    if let Some(&b) = s.belief.get(i) {
                        rec.log(
                            format!("replay/{label}/belief/{name}"),
                            &rerun::Scalars::single(b),
                        )?;
                    }
                }
            }
        }
    }
    rec.flush_blocking()?;
    Ok(())
}

pub fn run(args: ReplayArgs) -> Result<()> {
    let recorded = load(&args)?;
    let baseline = replay(&recorded, None)?;
    let exact = check_exact(&recorded, &baseline)
        .context("the replay does not reproduce the recorded run")?;
    eprintln!(
        "replayed {} ticks of {}: every command and belief as recorded",
        exact,
        args.bag.display()
    );
    let mut runs = vec![("as recorded".to_string(), baseline)];
    for set in &args.sets {
        runs.push((set.clone(), replay(&recorded, Some(set))?));
    }
    let rows: Vec<ConfigRow> = runs.iter().map(|(l, r)| summarise(l, r)).collect();
    if args.json {
        convey_node::outln!("{}", serde_json::to_string_pretty(&rows)?)?;
    } else {
        print!("{}", table(&rows));
    }
    // `save:PATH` as `run --rerun` takes it, or the bare path.
    let rerun = args.rerun.as_ref().map(|path| {
        path.to_str()
            .and_then(|p| p.strip_prefix("save:"))
            .map_or_else(|| path.clone(), PathBuf::from)
    });
    if let Some(path) = &rerun {
        write_rerun(path, &runs)?;
        eprintln!(
            "belief curves in {} (open with: rerun {})",
            path.display(),
            path.display()
        );
    }
    Ok(())
}
