//! The one-command demo: starts the planner, the simulated arm and the simulated
//! operator as three processes on this machine, runs one reach per task of the
//! shipped scene under `ours`, prints a summary and exits 0 when every reach got to
//! its goal with the planner inferring the right task.
//!
//! `cargo build --workspace --bins && ./target/debug/convey-demo`

use anyhow::{Context, Result};
use clap::Parser;
use convey_launch::{
    NodeProcess, Topology, spawn_ursim, utc_stamp, wait_for_listener, workspace_root,
};
use std::time::Duration;

#[derive(Parser)]
#[command(
    name = "convey-demo",
    about = "Run the full convey stack on this machine: one reach per task"
)]
struct Args {
    /// Scene layout: far, middle or near.
    #[arg(long, default_value = "far")]
    layout: String,
    /// Condition: ours, no-assist, written or teleop.
    #[arg(long, default_value = "ours")]
    condition: String,
    /// Seconds allowed per reach.
    #[arg(long, default_value_t = 30.0)]
    timeout: f64,
    /// The arm: `sim` (kinematic UR10 in the executor) or `ursim` (the executor's
    /// RTDE backend driving the UR controller simulator over its real protocols).
    #[arg(long, default_value = "sim", value_parser = ["sim", "ursim"])]
    backend: String,
    /// Controller simulated with `--backend ursim`: ur10 (CB3) or ur10e.
    #[arg(long, default_value = "ur10", value_parser = ["ur10", "ur10e"])]
    arm: String,
    /// The planner's rerun recording: off, save:PATH, spawn or connect[:URL]
    /// (default: save:runs/<UTC timestamp>.rrd).
    #[arg(long)]
    rerun: Option<String>,
    /// Drive with a study operator model (e.g. `mimic`) instead of the plain simulated
    /// operator; it learns from reach to reach.
    #[arg(long)]
    model: Option<String>,
    /// Reaches per task.
    #[arg(long, default_value_t = 1)]
    rounds: usize,
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::FAILURE,
        Err(e) => {
            eprintln!("convey-demo: {e:#}");
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<bool> {
    let args = Args::parse();
    let topology = Topology::new(&format!("demo-{}", std::process::id()))?;
    let runs = workspace_root().join("runs");
    std::fs::create_dir_all(&runs).context("creating runs/")?;
    let config = runs.join("demo-planner.toml");
    let planner_config = format!(
        "layout = \"{}\"\n{}",
        args.layout,
        convey_planner_config(&args.condition)
    );
    std::fs::write(&config, planner_config)?;
    println!(
        "convey demo: planner, robot ({}) and simulated operator as separate processes; robot id {}, layout {}, condition {}",
        args.backend, topology.robot_id, args.layout, args.condition
    );
    let config_arg = config.display().to_string();
    let rerun = args.rerun.clone().unwrap_or_else(|| {
        format!(
            "save:{}",
            runs.join(format!("{}.rrd", utc_stamp())).display()
        )
    });
    let mut planner = NodeProcess::spawn(
        "planner",
        "convey-planner",
        &topology.planner_args(&[
            "--config",
            &config_arg,
            "--rerun",
            &rerun,
            "--rerun-arm",
            &args.arm,
        ]),
        false,
    )?;
    if !wait_for_listener(topology.planner_port, Duration::from_secs(20)) {
        anyhow::bail!("the planner did not start listening within 20 s");
    }
    let mut ursim = None;
    let robot_config = runs.join("demo-robot.toml");
    let robot_args = if args.backend == "ursim" {
        let (process, host) = spawn_ursim(&args.arm)?;
        println!("UR controller simulator ({}) on {host}", args.arm);
        ursim = Some(process);
        std::fs::write(&robot_config, format!("arm = \"{}\"\n", args.arm))?;
        let host = host.to_string();
        let config_arg = robot_config.display().to_string();
        topology.robot_args(&[
            "--backend",
            "rtde",
            "--controller",
            &host,
            "--config",
            &config_arg,
        ])
    } else {
        topology.robot_args(&[])
    };
    let mut robot = NodeProcess::spawn("robot", "convey-robot", &robot_args, false)?;
    if !wait_for_listener(topology.robot_port, Duration::from_secs(20)) {
        anyhow::bail!("the robot executor did not start listening within 20 s");
    }
    let summary = runs.join("demo-summary.json");
    let summary_arg = summary.display().to_string();
    let timeout = args.timeout.to_string();
    let rounds = args.rounds.to_string();
    let mut operator_args = vec![
        "--timeout",
        &timeout,
        "--summary",
        &summary_arg,
        "--rounds",
        &rounds,
    ];
    if let Some(model) = &args.model {
        operator_args.extend(["--model", model]);
    }
    let mut operator = NodeProcess::spawn(
        "operator",
        "convey-operator",
        &topology.operator_args("episodes", &operator_args),
        false,
    )?;
    let reaches = 2.0 * args.rounds as f64;
    let status = operator.wait(Duration::from_secs_f64(args.timeout * 2.0 * reaches + 30.0));
    let planner_exit = planner.terminate(Duration::from_secs(5));
    let robot_exit = robot.terminate(Duration::from_secs(5));
    if let Some(mut ursim) = ursim {
        ursim.terminate(Duration::from_secs(5));
    }
    let ok = status.is_some_and(|s| s.success());
    println!(
        "summary written to {}; planner {}, robot {} on SIGTERM",
        summary.display(),
        describe(planner_exit),
        describe(robot_exit)
    );
    if let Some(path) = rerun.strip_prefix("save:") {
        println!("rerun recording: {path} (open it with: rerun {path})");
    }
    println!(
        "{}",
        if ok {
            "demo: every reach got to its goal and the planner inferred the task"
        } else {
            "demo: FAILED (see above)"
        }
    );
    Ok(ok)
}

fn describe(exit: Option<std::process::ExitStatus>) -> &'static str {
    match exit {
        Some(s) if s.success() => "stopped cleanly",
        Some(_) => "exited with an error",
        None => "had to be killed",
    }
}

/// The planner's configuration for the demo (the defaults with the chosen condition).
fn convey_planner_config(condition: &str) -> String {
    format!(
        "[assistance]\ncondition = \"{condition}\"\nv_max = 0.25\n[assistance.convention]\nkind = \"boltzmann\"\nbeta = 100.0\n[assistance.epsilon]\nstart = 0.04\ndecay_distance = 0.15\n[assistance.blend]\nkind = \"arbitrated\"\nlow_confidence = 0.4\nhigh_confidence = 0.9\nmin_human_share = 0.3\n"
    )
}
