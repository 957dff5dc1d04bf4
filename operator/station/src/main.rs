//! `convey-operator`: the operator station. Reads a gamepad, the keyboard, a script
//! or a simulated operator, maps it to an end-effector velocity with a deadman, and
//! publishes it at a fixed rate; shows the robot's belief and, in the Written
//! condition, the plain-language hint.

mod config;
mod episodes;
mod gripper;
mod input;
mod mapping;
mod panel;
mod speed;
mod station;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use config::OperatorConfig;
use convey_math::Vector;
use convey_node::{self as node, NodeArgs};
use convey_protocol::keys::Node;
use convey_protocol::wire::TwistFrames;
use input::{InputSource, Reading, View};
use mapping::Twist;
use station::{Station, StationArgs};
use std::path::PathBuf;
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(name = "convey-operator", version, about = "convey operator station")]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

#[derive(Subcommand)]
enum Command {
    /// Drive the robot from an input source.
    Run {
        #[command(flatten)]
        node: StationArgs,
        /// `gamepad`, `keyboard`, `script:PATH`, `simulated`, `ros2:joy[:TOPIC]`
        /// (sensor_msgs/Joy, default topic `joy`), `ros2:twist[:TOPIC]` (Twist or
        /// TwistStamped, default `cmd_vel`), or `model:KIND` — a study operator model:
        /// adapter, direct, explorer-epsilon-greedy, explorer-ucb, explorer-thompson,
        /// mimic, reader, canceller.
        #[arg(long, default_value = "gamepad", value_name = "SOURCE")]
        input: InputChoice,
        /// The simulated operator's goal (a task name of the running scene). A
        /// `model:KIND` operator without one reaches for what a study session
        /// (`convey-study session`) prompts.
        #[arg(long)]
        goal: Option<String>,
        /// The seed of a `simulated` or `model:KIND` operator (default: the config's
        /// `simulated.seed`): a model participant is drawn from it.
        #[arg(long)]
        seed: Option<u64>,
    },
    /// Run one reach per task with the simulated operator, resetting between reaches,
    /// and print a summary (the one-command demo runs this).
    Episodes {
        #[command(flatten)]
        node: StationArgs,
        /// Give up on a reach after this many seconds.
        #[arg(long, default_value_t = 30.0)]
        timeout: f64,
        /// Write the summary as JSON here as well.
        #[arg(long)]
        summary: Option<PathBuf>,
        /// Drive with a study operator model (e.g. `adapter`) that learns from reach to
        /// reach, instead of the plain simulated operator.
        #[arg(long)]
        model: Option<String>,
        /// Reaches per task (the model learns across them).
        #[arg(long, default_value_t = 1)]
        rounds: usize,
    },
}

/// `--input`: where the station's commands come from.
#[derive(Clone, Debug, PartialEq)]
enum InputChoice {
    Gamepad,
    Keyboard,
    Simulated,
    Script(PathBuf),
    Ros2(input::ros2::Ros2Kind, Option<String>),
    Model(convey_operator_models::ModelKind),
}

impl std::str::FromStr for InputChoice {
    type Err = String;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        match s {
            "gamepad" => Ok(InputChoice::Gamepad),
            "keyboard" => Ok(InputChoice::Keyboard),
            "simulated" => Ok(InputChoice::Simulated),
            _ => {
                if let Some(path) = s.strip_prefix("script:") {
                    if path.is_empty() {
                        return Err("script: needs a file, e.g. script:drive.txt".into());
                    }
                    Ok(InputChoice::Script(PathBuf::from(path)))
                } else if let Some(rest) = s.strip_prefix("ros2:") {
                    let (kind, topic) = match rest.split_once(':') {
                        Some((kind, topic)) => (kind, Some(topic)),
                        None => (rest, None),
                    };
                    let kind = match kind {
                        "joy" => input::ros2::Ros2Kind::Joy,
                        "twist" => input::ros2::Ros2Kind::Twist,
                        other => {
                            return Err(format!(
                                "ros2: expected joy or twist, got {other:?} (e.g. ros2:joy or ros2:twist:/cmd_vel)"
                            ));
                        }
                    };
                    if topic == Some("") {
                        return Err(format!("ros2:{rest}: the topic after ':' is empty"));
                    }
                    Ok(InputChoice::Ros2(kind, topic.map(str::to_string)))
                } else if let Some(kind) = s.strip_prefix("model:") {
                    kind.parse()
                        .map(InputChoice::Model)
                        .map_err(|e| format!("{e}"))
                } else {
                    Err(format!(
                        "expected gamepad, keyboard, script:PATH, simulated, ros2:joy[:TOPIC], ros2:twist[:TOPIC] or model:KIND, got {s:?}"
                    ))
                }
            }
        }
    }
}

fn main() -> std::process::ExitCode {
    if let Err(e) = node::prefer_lean_runtime(1) {
        return node::exit_with("convey-operator", Err(e.into()));
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            node,
            input,
            goal,
            seed,
        } => run(node, input, goal, seed),
        Command::Episodes {
            node,
            timeout,
            summary,
            model,
            rounds,
        } => episodes::run(node, timeout, summary, model.as_deref(), rounds),
    };
    if result.is_err() {
        let _ = crossterm::terminal::disable_raw_mode();
    }
    node::exit_with("convey-operator", result)
}

/// The station's config, or `None` after printing the default one.
pub fn load(node: &NodeArgs) -> Result<Option<OperatorConfig>> {
    if node.show_default_config {
        node::show_default_config(config::ANNOTATED_DEFAULT)?;
        return Ok(None);
    }
    let config: OperatorConfig = node::load_config(node.config.as_deref())?;
    config.validate().context("invalid operator config")?;
    Ok(Some(config))
}

/// SIGINT/SIGTERM set the returned flag.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
    Ok(node::stop_flag()?)
}

/// What the simulated operators need of the planner's live configuration.
pub struct PlannerSetup {
    /// Each task's name and final point.
    pub goals: Vec<(String, Vector)>,
    /// The tasks that end with a grasp, and where (the goal, or a skill's handle).
    pub grasps: Vec<(String, Vector)>,
    /// The robot's largest share of the blended command.
    pub max_robot_share: f64,
}

/// Reads the planner's live configuration, waiting up to `timeout` for a planner.
pub fn planner_setup(station: &Station, timeout: Duration) -> Result<PlannerSetup> {
    tracing::info!(
        "waiting up to {:.0} s for the planner of robot {}",
        timeout.as_secs_f64(),
        station.keys.robot_id()
    );
    planner_setup_over(&station.session, &station.keys, timeout)
}

/// [`planner_setup`] on any session (e.g. from a helper thread).
fn planner_setup_over(
    session: &zenoh::Session,
    keys: &convey_protocol::keys::Keys,
    timeout: Duration,
) -> Result<PlannerSetup> {
    let text = node::query::ask(
        session,
        keys,
        Node::Planner,
        &keys.planner_config(),
        None,
        timeout,
    )?;
    let value: serde_json::Value = serde_json::from_str(&text).context("planner config reply")?;
    let tasks: Vec<convey_math::Task> =
        serde_json::from_value(value.get("tasks").cloned().unwrap_or_default())
            .context("planner config tasks")?;
    let blend: convey_math::Blend =
        serde_json::from_value(value.get("blend").cloned().unwrap_or_default())
            .context("planner config blend")?;
    Ok(PlannerSetup {
        grasps: tasks
            .iter()
            .filter_map(|t| Some((t.name.clone(), t.grasp_point()?)))
            .collect(),
        goals: tasks
            .into_iter()
            .map(|t| (t.name.clone(), t.final_point()))
            .collect(),
        max_robot_share: blend.max_robot_share(),
    })
}

/// The goal of the task `name` among the planner's tasks.
fn goal_named(goals: &[(String, Vector)], name: &str) -> Result<Vector> {
    goals
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, g)| *g)
        .with_context(|| {
            let names: Vec<&str> = goals.iter().map(|(n, _)| n.as_str()).collect();
            format!(
                "no task {name:?} in the planner's layout; its tasks are {}",
                names.join(", ")
            )
        })
}

fn run(
    args: StationArgs,
    input: InputChoice,
    goal: Option<String>,
    seed: Option<u64>,
) -> Result<std::process::ExitCode> {
    node::init_logging();
    let node = &args.node;
    let Some(mut config) = load(node)? else {
        return Ok(std::process::ExitCode::SUCCESS);
    };
    if let Some(seed) = seed {
        config.simulated.seed = seed;
    }
    let mut station = Station::connect(&args)?;
    // What a study session records the station drove with.
    let input_label = match &input {
        InputChoice::Model(kind) => format!("model:{kind} seed {}", config.simulated.seed),
        InputChoice::Gamepad => "gamepad".into(),
        InputChoice::Keyboard => "keyboard".into(),
        InputChoice::Simulated => "simulated".into(),
        InputChoice::Script(_) => "script".into(),
        InputChoice::Ros2(kind, _) => format!("ros2:{kind:?}").to_lowercase(),
    };
    let mut source: Box<dyn InputSource> = match input {
        InputChoice::Gamepad => Box::new(input::gamepad::Gamepad::open(
            input::pad::PadButtons::from_config(&config.gamepad)?,
        )?),
        InputChoice::Keyboard => Box::new(input::keyboard::Keyboard::open()?),
        InputChoice::Simulated => {
            let name = goal.context("--input simulated needs --goal TASK")?;
            let setup = planner_setup(&station, SETUP_TIMEOUT)?;
            if setup.grasps.iter().any(|(task, _)| *task == name) {
                anyhow::bail!(
                    "{name} ends with a grasp, and --input simulated does not grasp: \
                     `convey-operator episodes` drives to the grasp point, closes the gripper \
                     and carries the task out (or write a script with a gripper column)"
                );
            }
            let goals = setup.goals;
            Box::new(input::simulated::Simulated::new(
                &name,
                goal_named(&goals, &name)?,
                config.simulated.clone(),
            ))
        }
        InputChoice::Script(path) => {
            let script = input::script::Script::load(&path)?;
            // A script plays once: not into nothing while no planner is up.
            planner_setup(&station, SETUP_TIMEOUT)
                .context("a script plays only into a running planner")?;
            Box::new(script)
        }
        InputChoice::Ros2(kind, topic) => Box::new(input::ros2::Ros2Input::open(
            station.ros2_node(&args.ros2)?,
            kind,
            topic.as_deref(),
            &config.ros2,
        )?),
        InputChoice::Model(kind) if goal.is_none() => {
            tracing::info!(
                "{kind} operator: no --goal, so it reaches for what a study session \
                 (convey-study session) prompts"
            );
            let setup = planner_setup(&station, SETUP_TIMEOUT)?;
            Box::new(input::model::PromptedInput(
                input::model::PromptedModel::new(
                    kind,
                    config.mapping.max_speed,
                    setup.max_robot_share,
                    config.simulated.seed,
                    config.rate_hz,
                ),
            ))
        }
        InputChoice::Model(kind) => {
            let name = goal.context("--input model:KIND needs --goal TASK")?;
            let setup = planner_setup(&station, SETUP_TIMEOUT)?;
            let position = goal_named(&setup.goals, &name)?;
            let names = setup.goals.iter().map(|(n, _)| n.clone()).collect();
            let mut operator = input::model::ModelOperator::new(
                kind,
                names,
                config.mapping.max_speed,
                setup.max_robot_share,
                config.simulated.seed,
            );
            operator.begin(&name, position);
            Box::new(input::model::ModelInput {
                operator,
                status: None,
            })
        }
    };
    let ready_hint = match source.name() {
        "gamepad" => format!("{} on the pad", config.gamepad.ready_button),
        "keyboard" => "Enter".to_string(),
        "ros2:joy" => format!("Joy button {}", config.ros2.joy_ready_button),
        _ => "the ready button".to_string(),
    };
    let stop = stop_flag()?;
    let interactive = source.interactive();
    let goals = watch_goals(&station, stop.clone());
    let mut pacer = node::Pacer::new(Duration::from_secs_f64(1.0 / config.rate_hz));
    let started = Instant::now();
    let mut speed = speed::SpeedScale::new(&config.speed);
    let mut gripper = gripper::GripperButton::new(config.gripper.mode);
    let mut last_panel = Instant::now() - Duration::from_secs(1);
    tracing::info!(
        "operator for robot {} up: input {}, {} Hz",
        node.robot_id,
        source.name(),
        config.rate_hz
    );
    while !stop.load(Ordering::Relaxed) {
        let status = station.status();
        let view = View {
            elapsed: started.elapsed().as_secs_f64(),
            robot_position: station.robot_position(),
        };
        source.observe_planner(status.as_ref());
        source.observe_prompt(station.prompt().map(|(p, _)| p).as_ref());
        let (twist, frames, deadman) = match source.read(&view) {
            Reading::Axes { axes, deadman } => (
                mapping::map_axes(&config.mapping, axes),
                config.mapping.frames(),
                deadman,
            ),
            Reading::Velocity { velocity, deadman } => (
                Twist {
                    linear: velocity,
                    angular: [0.0; 3],
                }
                .clamped(&config.mapping),
                TwistFrames::BASE,
                deadman,
            ),
            Reading::Twist {
                linear,
                angular,
                deadman,
            } => (
                Twist {
                    linear: Vector::from(linear),
                    angular,
                }
                .clamped(&config.mapping),
                config.mapping.frames(),
                deadman,
            ),
            Reading::Done => break,
        };
        // Between a study session's reaches the stick moves nothing (hands off while
        // the arm goes home; the reach starts when the participant says ready).
        let deadman = deadman && !station.between_reaches();
        // No deadman, no motion.
        let twist = if deadman { twist } else { Twist::zero() };
        match source.take_request() {
            Some(request @ (input::Request::Faster | input::Request::Slower))
                if speed.step(request == input::Request::Faster) =>
            {
                tracing::info!("speed scale {:.0} %", speed.value() * 100.0);
            }
            Some(input::Request::Faster | input::Request::Slower) | None => {}
            Some(input::Request::Gripper(press)) => {
                if gripper.on(press, station.gripper_state()) {
                    let close = gripper.request().close;
                    tracing::info!(
                        "gripper: asking to {}",
                        if close { "close" } else { "open" }
                    );
                }
            }
            Some(input::Request::Ready) => {
                if station.answer_ready(&input_label) {
                    tracing::info!("ready: the reach begins");
                } else {
                    tracing::info!("ready pressed, but no study session step waits for it");
                }
            }
            Some(request) => send_request(&station, request),
        }
        station.repeat_ready();
        station.publish(twist, frames, speed.value(), deadman, gripper.request());
        let panel_period = if interactive {
            Duration::from_millis(100)
        } else {
            Duration::from_secs(1)
        };
        if last_panel.elapsed() >= panel_period {
            let health = station.health();
            let goals = goals.lock().map(|g| g.clone()).unwrap_or_default();
            let prompt = station.prompt();
            let mut lines = panel::render(&panel::PanelInput {
                status: status.as_ref(),
                health: &health,
                source: source.name(),
                deadman,
                speed_scale: speed.value(),
                position: view.robot_position,
                goals: &goals.goals,
                grasp_tasks: &goals.grasp_tasks,
                help: source.help(),
                prompt: prompt.as_ref().map(|(p, age)| (p, *age)),
                ready_hint: &ready_hint,
            });
            let bad = station.bad_statuses();
            if bad > 0 {
                lines.push(format!("{bad} statuses did not decode (see the log)"));
            }
            let dropped = source.dropped();
            if dropped > 0 {
                lines.push(format!(
                    "{dropped} input messages dropped: wrong type, malformed or stale (see the log)"
                ));
            }
            if interactive {
                panel::draw(&lines);
            } else {
                tracing::info!("{}", lines.join(" | "));
            }
            last_panel = Instant::now();
        }
        pacer.wait();
    }
    // Leave the robot at rest.
    station.publish(
        Twist::zero(),
        TwistFrames::BASE,
        speed.value(),
        false,
        gripper.request(),
    );
    let summary = source.summary();
    if let Some(Ok(line)) = &summary {
        tracing::info!("{line}");
    }
    drop(source);
    station.close();
    tracing::info!("operator stopped: the arm was told to rest, the deadman released");
    if let Some(Err(failure)) = summary {
        anyhow::bail!(failure);
    }
    Ok(std::process::ExitCode::SUCCESS)
}

/// How long the station waits for a planner's configuration it cannot drive without.
const SETUP_TIMEOUT: Duration = Duration::from_secs(10);

/// What the panel knows of the tasks: each one's goal, and which end with a grasp.
#[derive(Clone, Debug, Default)]
struct PanelGoals {
    goals: Vec<(String, Vector)>,
    grasp_tasks: Vec<String>,
}

/// The goals for the panel's distances, read from the planner in a helper thread (the
/// control loop never waits on a query), again after each failure.
fn watch_goals(station: &Station, stop: Arc<AtomicBool>) -> Arc<Mutex<PanelGoals>> {
    let goals = Arc::new(Mutex::new(PanelGoals::default()));
    let (slot, session, keys) = (goals.clone(), station.session.clone(), station.keys.clone());
    let spawned = std::thread::Builder::new()
        .name("goals".into())
        .spawn(move || {
            while !stop.load(Ordering::Relaxed) {
                match planner_setup_over(&session, &keys, Duration::from_secs(5)) {
                    Ok(setup) => {
                        if let Ok(mut g) = slot.lock() {
                            *g = PanelGoals {
                                grasp_tasks: setup.grasps.iter().map(|(n, _)| n.clone()).collect(),
                                goals: setup.goals,
                            };
                        }
                        return;
                    }
                    Err(e) => tracing::debug!(
                        "goals for the panel not read yet: {}",
                        convey_node::error_chain(&e)
                    ),
                }
                std::thread::sleep(Duration::from_secs(1));
            }
        });
    if let Err(e) = spawned {
        tracing::warn!("the panel shows no goal distances: {e}");
    }
    goals
}

/// Sends a home or new-interaction request from a helper thread (homing takes
/// seconds; the loop keeps publishing meanwhile) and logs its outcome.
fn send_request(station: &Station, request: input::Request) {
    let (session, keys) = (station.session.clone(), station.keys.clone());
    let (node, key, what) = match request {
        input::Request::Home => (Node::Robot, keys.robot_home(), "homing the arm"),
        input::Request::NewInteraction => (
            Node::Planner,
            keys.planner_reset(),
            "new interaction (belief reset)",
        ),
        // Taken by the loop, not sent.
        input::Request::Faster
        | input::Request::Slower
        | input::Request::Gripper(_)
        | input::Request::Ready => return,
    };
    tracing::info!("{what}…");
    let spawned = std::thread::Builder::new()
        .name("request".into())
        .spawn(move || {
            match node::query::ask(&session, &keys, node, &key, None, Duration::from_secs(30)) {
                Ok(_) => tracing::info!("{what}: done"),
                Err(e) => tracing::warn!("{what}: {e}"),
            }
        });
    if let Err(e) = spawned {
        tracing::warn!("{what}: not sent: {e}");
    }
}
