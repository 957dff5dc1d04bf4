//! `convey-planner`: the planner service and its tools.

mod bag;
mod config_command;
mod replay;
mod ros2_out;
mod service;

use anyhow::{Context, Result};
use clap::{Parser, Subcommand};
use convey_assist::json_input;
use convey_assist::scenario::Scenario;
use std::io::Read;
use std::path::PathBuf;
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "convey-planner",
    version,
    about = "convey planner: infers the operator's task and reveals the robot's convention"
)]
struct Cli {
    #[command(subcommand)]
    command: Command,
}

// Parsed once at start-up, so the size difference between variants costs nothing.
#[allow(clippy::large_enum_variant)]
#[derive(Subcommand)]
enum Command {
    /// Run the planner service.
    Run {
        #[command(flatten)]
        node: convey_node::NodeArgs,
        #[command(flatten)]
        recording: convey_viz::RecordingArgs,
        #[command(flatten)]
        drawn_arm: convey_viz::DrawnArmArgs,
        #[command(flatten)]
        ros2: convey_node::ros2::Ros2Args,
        #[command(flatten)]
        bag: convey_bag::BagArgs,
        /// Scene file (overrides the config's `scene`).
        #[arg(long)]
        scene: Option<PathBuf>,
        /// Layout of the scene (overrides the config's `layout`).
        #[arg(long)]
        layout: Option<String>,
    },
    /// Solve scenarios of eq. (opt) and print each result as one JSON line, in the
    /// order given (the audit contract; see planner/examples/).
    Solve {
        /// Scenario JSON files, or `-` for standard input.
        #[arg(required = true, num_args = 1..)]
        scenarios: Vec<PathBuf>,
    },
    /// Read a running planner's configuration, or change it live with `--set JSON`.
    Config(config_command::ConfigArgs),
    /// Run the tick again over a recorded bag (`run --record RUN.mcap`): check it
    /// reproduces the run exactly, and compare other configurations (`--set JSON`).
    Replay(replay::ReplayArgs),
}

fn main() -> ExitCode {
    if let Err(e) = convey_node::prefer_lean_runtime(1) {
        return convey_node::exit_with("convey-planner", Err(e.into()));
    }
    convey_node::init_logging();
    let cli = Cli::parse();
    let result = match cli.command {
        Command::Run {
            node,
            recording,
            drawn_arm,
            ros2,
            bag,
            scene,
            layout,
        } => run(node, recording, drawn_arm, ros2, bag, scene, layout),
        Command::Solve { scenarios } => solve(&scenarios),
        Command::Config(args) => config_command::run(args),
        Command::Replay(args) => {
            convey_node::init_logging();
            replay::run(args)
        }
    };
    convey_node::exit_with("convey-planner", result.map(|()| ExitCode::SUCCESS))
}

fn run(
    node: convey_node::NodeArgs,
    recording: convey_viz::RecordingArgs,
    drawn_arm: convey_viz::DrawnArmArgs,
    ros2: convey_node::ros2::Ros2Args,
    bag: convey_bag::BagArgs,
    scene: Option<PathBuf>,
    layout: Option<String>,
) -> Result<()> {
    use service::PlannerServiceConfig;
    if node.show_default_config {
        return convey_node::show_default_config(service::ANNOTATED_DEFAULT);
    }
    let config: PlannerServiceConfig = convey_node::load_config(node.config.as_deref())?;
    let runtime = tokio::runtime::Builder::new_multi_thread()
        .worker_threads(2)
        .enable_all()
        .build()
        .context("starting the async runtime")?;
    // The recording starts once the planner is up, so a failed start leaves none.
    let robot_id = node.robot_id.clone();
    let start_recording = move || {
        let recorder = convey_viz::Recorder::start(
            &recording.rerun,
            "planner",
            &convey_viz::recording_id(&robot_id),
            drawn_arm.rerun_arm,
        )
        .context("starting the rerun recording")?;
        if let convey_viz::RerunTarget::Save(path) = &recording.rerun {
            tracing::info!(
                "rerun recording to {} (open it with: rerun {})",
                path.display(),
                path.display()
            );
        }
        Ok(recorder)
    };
    runtime.block_on(service::run(
        node.robot_id.clone(),
        &node.zenoh,
        service::Outputs {
            ros2: &ros2,
            bag: bag.record.as_deref(),
        },
        start_recording,
        config,
        scene,
        layout,
    ))
}

/// Solves each scenario in turn, one JSON line each; the first bad one stops with an
/// error naming its file (the lines before it are already printed).
fn solve(paths: &[PathBuf]) -> Result<()> {
    for path in paths {
        solve_one(path).with_context(|| format!("scenario {}", path.display()))?;
    }
    Ok(())
}

fn solve_one(path: &PathBuf) -> Result<()> {
    let text = if path.as_os_str() == "-" {
        let mut text = String::new();
        std::io::stdin()
            .read_to_string(&mut text)
            .context("reading the scenario from stdin")?;
        text
    } else {
        std::fs::read_to_string(path).with_context(|| format!("reading {}", path.display()))?
    };
    let scenario: Scenario = json_input::parse(&text).context("invalid scenario")?;
    let solution = scenario.solve().context("invalid scenario")?;
    println!("{}", serde_json::to_string(&solution)?);
    Ok(())
}
