//! The one-command demo: starts the planner, the simulated arm and the simulated
//! operator as three processes on this machine, runs one reach per task of the
//! shipped scene under `ours` (by default the `grasp` layout: pick up the soup can,
//! open the drawer, with a gripper on the arm's tool output), prints a summary and
//! exits 0 when every reach got to its goal — grasp tasks holding what they grasped —
//! with the planner inferring the right task. Its children are stopped on
//! any exit — an error, SIGINT or SIGTERM — and a child that dies is reported at once.
//!
//! `bash tools/demo.sh` (builds the stack's programs, then runs this)

use anyhow::{Context, Result};
use clap::Parser;
use convey_launch::{NodeProcess, Topology, spawn_ursim, utc_stamp, workspace_root};
use std::path::PathBuf;
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

#[derive(Parser)]
#[command(
    name = "convey-demo",
    about = "Run the full convey stack on this machine: one reach per task"
)]
struct Args {
    /// Layout of the shipped scene: `grasp` (pick up the soup can, open the drawer) or
    /// the paper's reaching layouts `far`, `middle`, `near`.
    #[arg(long, default_value = "grasp", value_parser = ["grasp", "far", "middle", "near"])]
    layout: String,
    /// Condition.
    #[arg(long, default_value = "ours", value_parser = ["ours", "no-assist", "written", "teleop"])]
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
    /// Drive with a study operator model (e.g. `adapter`) instead of the plain simulated
    /// operator; it learns from reach to reach.
    #[arg(long)]
    model: Option<String>,
    /// Reaches per task.
    #[arg(long, default_value_t = 1, value_parser = clap::value_parser!(u16).range(1..=1000))]
    rounds: u16,
    /// Where the run's directory is made (`DIR/<UTC timestamp>/`: summary, configs,
    /// bags, recording); relative to the working directory.
    #[arg(long, default_value = "runs", value_name = "DIR")]
    out: PathBuf,
}

/// A directory of this run's own under `out` (`out/<UTC timestamp>`, `-2`, `-3`, …
/// when that one exists): what the run writes never replaces an earlier run's files.
fn run_directory(out: &std::path::Path) -> Result<PathBuf> {
    std::fs::create_dir_all(out).with_context(|| format!("creating {}", out.display()))?;
    let stamp = utc_stamp();
    for n in 1..1000 {
        let dir = if n == 1 {
            out.join(&stamp)
        } else {
            out.join(format!("{stamp}-{n}"))
        };
        match std::fs::create_dir(&dir) {
            Ok(()) => return Ok(dir),
            Err(e) if e.kind() == std::io::ErrorKind::AlreadyExists => continue,
            Err(e) => return Err(e).with_context(|| format!("creating {}", dir.display())),
        }
    }
    anyhow::bail!("{} holds 999 runs of {stamp} already", out.display())
}

/// Deletes a recording the run did not get to fill (a failed start), unless kept.
struct Recording {
    path: Option<PathBuf>,
    keep: bool,
}

impl Drop for Recording {
    fn drop(&mut self) {
        if let (Some(path), false) = (&self.path, self.keep) {
            let _ = std::fs::remove_file(path);
        }
    }
}

fn main() -> std::process::ExitCode {
    match run() {
        Ok(true) => std::process::ExitCode::SUCCESS,
        Ok(false) => std::process::ExitCode::FAILURE,
        Err(e) => {
            eprintln!("convey-demo: {}", convey_node::error_chain(&e));
            std::process::ExitCode::FAILURE
        }
    }
}

fn run() -> Result<bool> {
    let args = Args::parse();
    // SIGINT / SIGTERM set the flag; every wait below watches it, and the children
    // (killed when dropped) go with the demo whichever way it ends.
    let stop = Arc::new(AtomicBool::new(false));
    for signal in [signal_hook::consts::SIGINT, signal_hook::consts::SIGTERM] {
        signal_hook::flag::register(signal, stop.clone()).context("installing signal handlers")?;
    }
    let topology = Topology::new(&format!("demo-{}", std::process::id()))?;
    let runs = run_directory(&args.out)?;
    let config = runs.join("planner.toml");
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
    let rerun = args
        .rerun
        .clone()
        .unwrap_or_else(|| format!("save:{}", runs.join("planner.rrd").display()));
    let mut recording = Recording {
        path: rerun.strip_prefix("save:").map(PathBuf::from),
        keep: false,
    };
    // The planner's and the executor's MCAP bags, next to the rerun recording.
    let planner_bag = runs.join("planner.mcap");
    let robot_bag = runs.join("robot.mcap");
    let (planner_bag_arg, robot_bag_arg) = (
        planner_bag.display().to_string(),
        robot_bag.display().to_string(),
    );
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
            "--record",
            &planner_bag_arg,
        ]),
        false,
    )?;
    planner.wait_listening(topology.planner_port, Duration::from_secs(20), &stop)?;
    let mut ursim = None;
    // The arm carries a gripper on tool digital output 0 (simulated by the kinematic
    // arm, or by the controller simulator over RTDE), and is kept clear of the layout's
    // objects.
    let robot_config = runs.join("robot.toml");
    std::fs::write(&robot_config, robot_config_text(&args.arm, &args.layout)?)?;
    let robot_config_arg = robot_config.display().to_string();
    let robot_args = if args.backend == "ursim" {
        let (process, host) = spawn_ursim(&args.arm)?;
        println!("UR controller simulator ({}) on {host}", args.arm);
        ursim = Some(process);
        let host = host.to_string();
        topology.robot_args(&[
            "--backend",
            "rtde",
            "--controller",
            &host,
            "--config",
            &robot_config_arg,
            "--record",
            &robot_bag_arg,
        ])
    } else {
        topology.robot_args(&["--config", &robot_config_arg, "--record", &robot_bag_arg])
    };
    let mut robot = NodeProcess::spawn("robot", "convey-robot", &robot_args, false)?;
    robot.wait_listening(topology.robot_port, Duration::from_secs(20), &stop)?;
    let summary = runs.join("summary.json");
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
    recording.keep = true;
    let reaches = 2.0 * f64::from(args.rounds);
    let limit = Duration::from_secs_f64(args.timeout * 2.0 * reaches + 30.0);
    let status = watch(&mut operator, &mut [&mut planner, &mut robot], limit, &stop)?;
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
        "MCAP bags: {} and {} (replay the planner's with: convey-planner replay {})",
        planner_bag.display(),
        robot_bag.display(),
        planner_bag.display()
    );
    println!(
        "{}",
        if ok {
            "demo: every reach got to its goal (holding what it grasped) and the planner inferred the task"
        } else {
            "demo: FAILED (see above)"
        }
    );
    Ok(ok)
}

/// The executor's configuration for the demo: the arm, a gripper on tool digital
/// output 0, and the objects of the shipped scene's `layout` as its obstacles.
fn robot_config_text(arm: &str, layout: &str) -> Result<String> {
    #[derive(serde::Serialize)]
    struct Obstacles<'a> {
        obstacles: &'a [convey_arm::collision::Obstacle],
    }
    let scene =
        convey_assist::scene::Scene::load(&workspace_root().join("deploy/scenes/paper.toml"))?;
    let objects = &scene.layout(layout)?.objects;
    Ok(format!(
        "arm = \"{arm}\"\n{}\n[gripper]\ndriver = \"tool_digital_output\"\npin = 0\n",
        toml::to_string(&Obstacles { obstacles: objects })
            .context("the scene's objects as TOML")?
    ))
}

/// Waits for the operator to finish, reporting at once a planner or robot that dies
/// meanwhile, and stopping on a signal.
fn watch(
    operator: &mut NodeProcess,
    others: &mut [&mut NodeProcess],
    limit: Duration,
    stop: &AtomicBool,
) -> Result<Option<std::process::ExitStatus>> {
    let deadline = Instant::now() + limit;
    while Instant::now() < deadline {
        if let Some(status) = operator.exited() {
            return Ok(Some(status));
        }
        for other in others.iter_mut() {
            if let Some(status) = other.exited() {
                anyhow::bail!(
                    "the {} died during the run ({status}); its error is above",
                    other.name
                );
            }
        }
        if stop.load(Ordering::Relaxed) {
            anyhow::bail!(
                "stopped by a signal; the planner, the robot and the operator are stopped"
            );
        }
        std::thread::sleep(Duration::from_millis(50));
    }
    eprintln!(
        "convey-demo: the operator did not finish within {} s",
        limit.as_secs()
    );
    Ok(None)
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
        "[assistance]\ncondition = \"{condition}\"\nv_max = 0.25\n[assistance.convention]\nkind = \"boltzmann\"\nbeta = 100.0\n[assistance.epsilon]\nstart = 0.04\ndecay_distance = 0.15\n[assistance.blend]\nkind = \"arbitrated\"\nlow_certainty = 0.2\nhigh_certainty = 0.8\nmin_human_share = 0.3\n"
    )
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Runs started in the same second get directories of their own, and an earlier
    /// run's files stay as they were.
    #[test]
    fn each_run_gets_a_directory_of_its_own() {
        let out = tempfile::tempdir().unwrap();
        let first = run_directory(out.path()).unwrap();
        std::fs::write(first.join("summary.json"), "first").unwrap();
        let second = run_directory(out.path()).unwrap();
        let third = run_directory(out.path()).unwrap();
        assert!(first != second && second != third && first != third);
        assert_eq!(
            std::fs::read_to_string(first.join("summary.json")).unwrap(),
            "first"
        );
        assert!(first.starts_with(out.path()));
    }
}
