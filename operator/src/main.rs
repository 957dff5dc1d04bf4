//! `convey-operator`: the operator station. Reads a gamepad, the keyboard, a script
//! or a simulated operator, maps it to an end-effector velocity with a deadman, and
//! publishes it at a fixed rate; shows the robot's belief and, in the Written
//! condition, the plain-language hint.

mod config;
mod episodes;
mod input;
mod mapping;
mod panel;
mod station;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use config::OperatorConfig;
use convey_common::Vector;
use convey_common::node::{self, NodeArgs};
use input::{InputSource, Reading, View};
use station::Station;
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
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
        node: NodeArgs,
        /// `gamepad`, `keyboard`, `script:PATH`, `simulated`, or `model:KIND` — a study
        /// operator model: direct, explorer-epsilon-greedy, explorer-ucb,
        /// explorer-thompson, mimic, reader, canceller.
        #[arg(long, default_value = "gamepad")]
        input: String,
        /// The simulated operator's goal (a task name of the running scene).
        #[arg(long)]
        goal: Option<String>,
    },
    /// Run one reach per task with the simulated operator, resetting between reaches,
    /// and print a summary (the one-command demo runs this).
    Episodes {
        #[command(flatten)]
        node: NodeArgs,
        /// Give up on a reach after this many seconds.
        #[arg(long, default_value_t = 30.0)]
        timeout: f64,
        /// Write the summary as JSON here as well.
        #[arg(long)]
        summary: Option<PathBuf>,
        /// Drive with a study operator model (e.g. `mimic`) that learns from reach to
        /// reach, instead of the plain simulated operator.
        #[arg(long)]
        model: Option<String>,
        /// Reaches per task (the model learns across them).
        #[arg(long, default_value_t = 1)]
        rounds: usize,
    },
}

fn main() -> std::process::ExitCode {
    if let Err(e) = node::prefer_lean_runtime(1) {
        return node::exit_with("convey-operator", Err(e.into()));
    }
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run { node, input, goal } => run(node, &input, goal),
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

pub fn load(node: &NodeArgs) -> Result<Option<OperatorConfig>> {
    if node.show_default_config {
        node::show_default_config::<OperatorConfig>()?;
        return Ok(None);
    }
    let config: OperatorConfig = node::load_config(node.config.as_deref())?;
    config.validate().context("invalid operator config")?;
    Ok(Some(config))
}

/// SIGINT/SIGTERM set the returned flag.
pub fn stop_flag() -> Result<Arc<AtomicBool>> {
    let flag = Arc::new(AtomicBool::new(false));
    let set = flag.clone();
    let runtime = tokio::runtime::Builder::new_current_thread()
        .enable_all()
        .build()?;
    std::thread::Builder::new()
        .name("signals".into())
        .spawn(move || {
            runtime.block_on(node::shutdown_signal());
            set.store(true, Ordering::Relaxed);
        })?;
    Ok(flag)
}

/// Task goals from the planner's live configuration.
pub fn task_goals(station: &Station) -> Result<Vec<(String, Vector)>> {
    let text = station.query(&station.keys.planner_config(), None, Duration::from_secs(5))?;
    let value: serde_json::Value = serde_json::from_str(&text).context("planner config reply")?;
    let tasks: Vec<convey_common::Task> =
        serde_json::from_value(value.get("tasks").cloned().unwrap_or_default())
            .context("planner config tasks")?;
    Ok(tasks
        .into_iter()
        .map(|t| (t.name.clone(), t.final_point()))
        .collect())
}

/// The goal of the task `name` among the planner's tasks.
fn goal_named(goals: &[(String, Vector)], name: &str) -> Result<Vector> {
    goals
        .iter()
        .find(|(n, _)| n == name)
        .map(|(_, g)| *g)
        .with_context(|| format!("no task {name:?} in the planner's scene"))
}

fn run(node: NodeArgs, input: &str, goal: Option<String>) -> Result<std::process::ExitCode> {
    node::init_logging();
    let Some(config) = load(&node)? else {
        return Ok(std::process::ExitCode::SUCCESS);
    };
    let mut station = Station::connect(&node)?;
    let mut source: Box<dyn InputSource> = match input {
        "gamepad" => Box::new(input::gamepad::Gamepad::open(
            input::gamepad::parse_button(&config.gamepad.deadman_button)?,
        )?),
        "keyboard" => Box::new(input::keyboard::Keyboard::open()?),
        "simulated" => {
            let name = goal.context("--input simulated needs --goal TASK")?;
            let goals = task_goals(&station)?;
            Box::new(input::simulated::Simulated::new(
                goal_named(&goals, &name)?,
                config.simulated.clone(),
            ))
        }
        other => {
            if let Some(path) = other.strip_prefix("script:") {
                Box::new(input::script::Script::load(std::path::Path::new(path))?)
            } else if let Some(kind) = other.strip_prefix("model:") {
                let kind: convey_common::operator_model::ModelKind = kind.parse()?;
                let name = goal.context("--input model:KIND needs --goal TASK")?;
                let goals = task_goals(&station)?;
                let position = goal_named(&goals, &name)?;
                let names = goals.iter().map(|(n, _)| n.clone()).collect();
                let mut operator = input::model::ModelOperator::new(
                    kind,
                    names,
                    config.mapping.max_speed,
                    config.simulated.seed,
                );
                operator.begin(&name, position);
                Box::new(input::model::ModelInput {
                    operator,
                    status: None,
                })
            } else {
                anyhow::bail!(
                    "unknown --input {other:?} (gamepad, keyboard, script:PATH, simulated, model:KIND)"
                )
            }
        }
    };
    let stop = stop_flag()?;
    let interactive = source.interactive();
    let mut pacer = node::Pacer::new(Duration::from_secs_f64(1.0 / config.rate_hz));
    let started = Instant::now();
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
        let (velocity, deadman) = match source.read(&view) {
            Reading::Axes { axes, deadman } => (mapping::map_axes(&config.mapping, axes), deadman),
            Reading::Velocity { velocity, deadman } => {
                (velocity.clamp_norm(config.mapping.max_speed), deadman)
            }
            Reading::Done => break,
        };
        // No deadman, no motion.
        station.publish(if deadman { velocity } else { Vector::zeros(3) }, deadman);
        let panel_period = if interactive {
            Duration::from_millis(100)
        } else {
            Duration::from_secs(1)
        };
        if last_panel.elapsed() >= panel_period {
            let lines = panel::render(status.as_ref(), source.name(), deadman);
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
    station.publish(Vector::zeros(3), false);
    drop(source);
    station.close();
    tracing::info!("operator stopped: deadman released, recording closed");
    Ok(std::process::ExitCode::SUCCESS)
}
