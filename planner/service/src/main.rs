//! `convey-planner`: the planner service and its tools.

mod bag;
mod command_period;
mod config;
mod config_command;
mod failover;
mod fleet;
mod gripper_relay;
mod planner_core;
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
        recording: convey_viz::RerunArgs,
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
        #[command(flatten)]
        fleet: FleetArgs,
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
    /// Print the running planner's status: one readable line (belief, θ*, ε, what
    /// was sent, conflicts), `--follow` for every one, `--json` for scripts.
    Status(convey_node::status_watch::WatchArgs),
    /// Start a new interaction: the belief back to the prior (what the station's
    /// reset button does).
    Reset(convey_node::status_watch::AskArgs),
    /// Run the tick again over a recorded bag (`run --record RUN.mcap`): check it
    /// reproduces the run exactly, and compare other configurations (`--set JSON`).
    Replay(replay::ReplayArgs),
}

/// Which robots one planner process serves, and with whom it shares them.
#[derive(clap::Args)]
struct FleetArgs {
    /// Serve these robot ids from this one process (in place of --robot-id), each with
    /// its own belief, config, status and recordings, e.g. --robots ur10-a,ur10-b.
    #[arg(
        long,
        value_delimiter = ',',
        value_name = "ID,...",
        conflicts_with_all = ["all_robots", "robot_id"]
    )]
    robots: Vec<convey_protocol::keys::RobotId>,
    /// Serve every robot whose executor comes up (its liveliness token), at most
    /// --max-robots of them.
    #[arg(long, conflicts_with = "robot_id")]
    all_robots: bool,
    /// With --all-robots: the most robots served; executors beyond are logged and
    /// left unserved.
    #[arg(long, default_value_t = 64, value_name = "N", requires = "all_robots",
          value_parser = clap::value_parser!(u16).range(1..=1024))]
    max_robots: u16,
    /// One robot's own config file, in place of --config (repeatable): ID=FILE.
    #[arg(long = "robot-config", value_name = "ID=FILE", value_parser = parse_robot_config)]
    robot_configs: Vec<(convey_protocol::keys::RobotId, PathBuf)>,
    /// Share the robots with other planner processes started with --failover: each
    /// robot is commanded by one of them; the others stand by and take over, with a
    /// fresh belief, when it dies (see the book: docs/src/fleet.md).
    #[arg(long)]
    failover: bool,
}

fn parse_robot_config(text: &str) -> Result<(convey_protocol::keys::RobotId, PathBuf), String> {
    let (id, file) = text
        .split_once('=')
        .ok_or_else(|| format!("{text:?} is not ID=FILE"))?;
    let id = id.parse().map_err(|e| format!("{id:?}: {e}"))?;
    if file.is_empty() {
        return Err(format!("{text:?} names no file"));
    }
    Ok((id, PathBuf::from(file)))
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
            fleet,
        } => run(node, recording, drawn_arm, ros2, bag, scene, layout, fleet),
        Command::Solve { scenarios } => solve(&scenarios),
        Command::Config(args) => config_command::run(args),
        Command::Status(args) => {
            let key = convey_protocol::keys::Keys::new(&args.robot_id).planner_status();
            convey_node::status_watch::watch(&args, &key, "planner status", |payload| {
                convey_protocol::status::PlannerStatus::decode(payload)
                    .map(|s| s.line())
                    .map_err(|e| e.to_string())
            })
        }
        Command::Reset(args) => convey_node::status_watch::ask(
            &args,
            std::time::Duration::from_secs(5),
            convey_protocol::keys::Node::Planner,
            convey_protocol::keys::Keys::planner_reset,
            "resetting the belief",
        )
        .and_then(|_| {
            Ok(convey_node::outln!(
                "{}: belief reset to the prior",
                args.robot_id
            )?)
        }),
        Command::Replay(args) => {
            convey_node::init_logging();
            replay::run(args)
        }
    };
    convey_node::exit_with("convey-planner", result.map(|()| ExitCode::SUCCESS))
}

#[allow(clippy::too_many_arguments)] // the run command's argument groups, once
fn run(
    node: convey_node::NodeArgs,
    recording: convey_viz::RerunArgs,
    drawn_arm: convey_viz::DrawnArmArgs,
    ros2: convey_node::ros2::Ros2Args,
    bag: convey_bag::BagArgs,
    scene: Option<PathBuf>,
    layout: Option<String>,
    fleet: FleetArgs,
) -> Result<()> {
    use service::PlannerServiceConfig;
    if node.show_default_config {
        return convey_node::show_default_config(service::ANNOTATED_DEFAULT);
    }
    let base: PlannerServiceConfig = convey_node::load_config(node.config.as_deref())?;
    let mut per_robot = std::collections::BTreeMap::new();
    for (id, file) in &fleet.robot_configs {
        let config: PlannerServiceConfig = convey_node::load_config(Some(file))
            .with_context(|| format!("the config of robot {id}"))?;
        if per_robot.insert(id.clone(), config).is_some() {
            anyhow::bail!("--robot-config names robot {id} twice");
        }
    }
    let robots = if fleet.all_robots {
        fleet::Robots::Seen {
            max: usize::from(fleet.max_robots),
        }
    } else if fleet.robots.is_empty() {
        fleet::Robots::Listed(vec![node.robot_id.clone()])
    } else {
        fleet::Robots::Listed(fleet.robots)
    };
    let setup = fleet::Setup {
        base,
        per_robot,
        scene,
        layout,
        recording,
        drawn_arm,
        ros2,
        bag: bag.record,
        failover: fleet.failover,
    };
    let runtime = convey_node::async_runtime(2).context("starting the async runtime")?;
    runtime.block_on(fleet::run(&node.zenoh, robots, setup))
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
    convey_node::outln!("{}", serde_json::to_string(&solution)?)?;
    Ok(())
}
