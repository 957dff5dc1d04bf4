//! One reach per task (or `rounds` of them) with a simulated operator, as the paper's
//! interactions: home the arm, reset the planner's belief, drive until the goal is
//! reached (or time runs out), then record time, operator inputs and the final belief.
//! The operator is the plain simulated one, or a study model that learns from reach
//! to reach (`--model`).

use crate::input::model::ModelOperator;
use crate::input::simulated::Simulated;
use crate::input::{InputSource, Reading, View};
use crate::mapping::Twist;
use crate::station::Station;
use crate::station::StationArgs;
use crate::{load, planner_setup, stop_flag};
use anyhow::Result;
use convey_node as node;
use convey_protocol::keys::Node;
use convey_protocol::wire::TwistFrames;
use serde::Serialize;
use std::path::PathBuf;
use std::sync::atomic::Ordering;
use std::time::{Duration, Instant};

#[derive(Debug, Serialize)]
pub struct Episode {
    pub task: String,
    pub round: usize,
    pub reached: bool,
    pub seconds: f64,
    /// Commands sent with the stick pushed (at the station's rate, whatever the
    /// operator: the plain simulated one or a study model).
    pub pushed_commands: u64,
    /// The same as time: seconds with the stick pushed.
    pub pushed_seconds: f64,
    pub theta_star: String,
    pub belief_in_task: f64,
    pub final_distance: f64,
}

pub fn run(
    args: StationArgs,
    timeout: f64,
    summary: Option<PathBuf>,
    model: Option<&str>,
    rounds: usize,
) -> Result<std::process::ExitCode> {
    node::init_logging();
    let model: Option<convey_operator_models::ModelKind> = model.map(str::parse).transpose()?;
    anyhow::ensure!((1..=1000).contains(&rounds), "--rounds: between 1 and 1000");
    let Some(config) = load(&args.node)? else {
        return Ok(std::process::ExitCode::SUCCESS);
    };
    let mut station = Station::connect(&args)?;
    let stop = stop_flag()?;
    // The planner may still be starting: wait for it (once, reported once).
    let setup = planner_setup(&station, Duration::from_secs(20))?;
    let period = Duration::from_secs_f64(1.0 / config.rate_hz);
    let tolerance = config.simulated.tolerance;
    let mut operator = model.map(|kind| {
        ModelOperator::new(
            kind,
            setup.goals.iter().map(|(n, _)| n.clone()).collect(),
            config.mapping.max_speed,
            setup.max_robot_share,
            config.simulated.seed,
        )
    });
    let goals = setup.goals;
    let mut results = Vec::new();
    let reaches = (0..rounds).flat_map(|round| goals.iter().map(move |g| (round, g)));
    for (i, (round, (task, goal))) in reaches.enumerate() {
        if stop.load(Ordering::Relaxed) {
            break;
        }
        if let Err(e) = station.ask(
            Node::Robot,
            &station.keys.robot_home(),
            None,
            Duration::from_secs(5),
        ) {
            tracing::warn!("could not home the arm: {e:#}");
        }
        station.ask(
            Node::Planner,
            &station.keys.planner_reset(),
            None,
            Duration::from_secs(5),
        )?;
        // Wait for a fresh state from the arm at its start.
        let waiting = Instant::now();
        while station.robot_position().is_none() && waiting.elapsed() < Duration::from_secs(10) {
            station.publish(Twist::zero(), TwistFrames::BASE, config.speed.start, false);
            std::thread::sleep(period);
        }
        let mut simulated = Simulated::new(*goal, seeded(&config.simulated, i));
        if let Some(op) = operator.as_mut() {
            // Under Written, or once the planner has added the hint for this operator,
            // the operator reads it before every reach.
            if let (Some(status), Some(position)) = (station.status(), station.robot_position())
                && (status.condition == "written" || status.adaptation.written_added)
                && !status.hint.is_empty()
            {
                op.read_written(&status.hint, &goals, position);
            }
            op.begin(task, *goal);
        }
        let started = Instant::now();
        let mut pushed = 0u64;
        let mut pacer = node::Pacer::new(period);
        let mut settled_since: Option<Instant> = None;
        while started.elapsed().as_secs_f64() < timeout && !stop.load(Ordering::Relaxed) {
            let position = station.robot_position();
            let view = View {
                elapsed: started.elapsed().as_secs_f64(),
                robot_position: position,
            };
            let reading = match operator.as_mut() {
                Some(op) => op.read_with(position, station.status().as_ref()),
                None => simulated.read(&view),
            };
            match reading {
                Reading::Velocity { velocity, deadman } => {
                    settled_since = None;
                    if deadman && velocity.norm() > 0.0 {
                        pushed += 1;
                    }
                    let twist = Twist {
                        linear: velocity,
                        angular: [0.0; 3],
                    };
                    station.publish(
                        twist.clamped(&config.mapping),
                        TwistFrames::BASE,
                        config.speed.start,
                        deadman,
                    );
                }
                // At the goal: let go of the stick; done once the arm has settled there.
                _ => {
                    station.publish(Twist::zero(), TwistFrames::BASE, config.speed.start, false);
                    let since = *settled_since.get_or_insert_with(Instant::now);
                    if since.elapsed() > Duration::from_millis(300) {
                        break;
                    }
                }
            }
            pacer.wait();
        }
        station.publish(Twist::zero(), TwistFrames::BASE, config.speed.start, false);
        if let Some(op) = operator.as_mut() {
            op.end();
        }
        let seconds = started.elapsed().as_secs_f64();
        std::thread::sleep(Duration::from_millis(100));
        let position = station.robot_position();
        let final_distance = position.map(|p| p.distance(goal)).unwrap_or(f64::INFINITY);
        let status = station.status();
        let (theta_star, belief_in_task) = status
            .map(|s| {
                (
                    s.theta_star.clone(),
                    s.belief.get(task).copied().unwrap_or(0.0),
                )
            })
            .unwrap_or_default();
        let episode = Episode {
            task: task.clone(),
            round,
            reached: final_distance <= 2.0 * tolerance,
            seconds,
            pushed_commands: pushed,
            pushed_seconds: pushed as f64 * period.as_secs_f64(),
            theta_star,
            belief_in_task,
            final_distance,
        };
        tracing::info!("{episode:?}");
        results.push(episode);
    }
    println!(
        "{:<14} {:>8} {:>8} {:>9} {:>14} {:>10}",
        "task", "reached", "time s", "pushed s", "θ* (final)", "b(task)"
    );
    for e in &results {
        println!(
            "{:<14} {:>8} {:>8.2} {:>9.2} {:>14} {:>10.3}",
            e.task,
            if e.reached { "yes" } else { "NO" },
            e.seconds,
            e.pushed_seconds,
            e.theta_star,
            e.belief_in_task
        );
    }
    if let Some(path) = summary {
        std::fs::write(&path, serde_json::to_string_pretty(&results)?)?;
    }
    station.close();
    let ok = results.len() == goals.len() * rounds
        && results.iter().all(|e| e.reached && e.theta_star == e.task);
    Ok(if ok {
        std::process::ExitCode::SUCCESS
    } else {
        std::process::ExitCode::FAILURE
    })
}

/// The same simulated operator settings with a per-episode seed.
fn seeded(
    config: &crate::config::SimulatedConfig,
    episode: usize,
) -> crate::config::SimulatedConfig {
    let mut c = config.clone();
    c.seed = config.seed.wrapping_add(episode as u64 * 7919);
    c
}
