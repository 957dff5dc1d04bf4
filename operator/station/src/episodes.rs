//! One reach per task (or `rounds` of them) with a simulated operator, as the paper's
//! interactions: home the arm, reset the planner's belief, drive until the goal is
//! reached (or time runs out), then record time, operator inputs and the final belief.
//! The operator is the plain simulated one, or a study model that learns from reach
//! to reach (`--model`).

use crate::gripper::{GripperButton, GripperInput};
use crate::input::model::ModelOperator;
use crate::input::simulated::Simulated;
use crate::input::{InputSource, Reading, View};
use crate::mapping::Twist;
use crate::station::Station;
use crate::station::StationArgs;
use crate::{load, planner_setup, stop_flag};
use anyhow::{Context, Result};
use convey_node as node;
use convey_protocol::keys::Node;
use convey_protocol::wire::{GripperState, TwistFrames};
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
    /// For a task that ends with a grasp: whether the gripper closed at the grasp
    /// point and still held at the goal.
    pub grasped: Option<bool>,
}

/// What one reach drives with: the station, the clock, the gripper.
struct Drive<'a> {
    station: &'a mut Station,
    config: &'a crate::config::OperatorConfig,
    period: Duration,
    deadline: Instant,
    stop: &'a std::sync::atomic::AtomicBool,
    gripper: &'a mut GripperButton,
    /// Commands sent with the stick pushed.
    pushed: u64,
}

impl Drive<'_> {
    fn out_of_time(&self) -> bool {
        Instant::now() >= self.deadline || self.stop.load(Ordering::Relaxed)
    }

    /// Sends what `read` says (given the arm's position, the view and the planner's
    /// status) until it is done and the arm has settled, or time runs out; whether it
    /// got done.
    fn run(
        &mut self,
        mut read: impl FnMut(
            Option<convey_math::Vector>,
            &View,
            Option<&convey_protocol::status::PlannerStatus>,
        ) -> Reading,
    ) -> bool {
        let started = Instant::now();
        let mut pacer = node::Pacer::new(self.period);
        let mut settled_since: Option<Instant> = None;
        while !self.out_of_time() {
            let position = self.station.robot_position();
            let view = View {
                elapsed: started.elapsed().as_secs_f64(),
                robot_position: position,
            };
            let status = self.station.status();
            match read(position, &view, status.as_ref()) {
                Reading::Velocity { velocity, deadman } => {
                    settled_since = None;
                    if deadman && velocity.norm() > 0.0 {
                        self.pushed += 1;
                    }
                    let twist = Twist {
                        linear: velocity,
                        angular: [0.0; 3],
                    };
                    self.station.publish(
                        twist.clamped(&self.config.mapping),
                        TwistFrames::BASE,
                        self.config.speed.start,
                        deadman,
                        self.gripper.request(),
                    );
                }
                // There: let go of the stick; done once the arm has settled.
                _ => {
                    self.rest();
                    let since = *settled_since.get_or_insert_with(Instant::now);
                    if since.elapsed() > Duration::from_millis(300) {
                        return true;
                    }
                }
            }
            pacer.wait();
        }
        false
    }

    /// One command with the deadman released (the arm rests).
    fn rest(&mut self) {
        self.station.publish(
            Twist::zero(),
            TwistFrames::BASE,
            self.config.speed.start,
            false,
            self.gripper.request(),
        );
    }

    /// With the deadman released (the arm still), asks the gripper to close (or open)
    /// and waits until the robot reports it done; whether it got there in time.
    fn grip(&mut self, close: bool) -> bool {
        self.gripper
            .on(GripperInput::Set { close }, self.station.gripper_state());
        let want = if close {
            GripperState::Closed
        } else {
            GripperState::Open
        };
        let mut pacer = node::Pacer::new(self.period);
        while !self.out_of_time() {
            self.rest();
            if self.station.gripper_state() == Some(want) {
                return true;
            }
            pacer.wait();
        }
        false
    }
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
    let setup_grasps = setup.grasps;
    let mut gripper = GripperButton::new(config.gripper.mode);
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
            tracing::warn!("could not home the arm: {}", convey_node::ErrorChain(&e));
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
            station.publish(
                Twist::zero(),
                TwistFrames::BASE,
                config.speed.start,
                false,
                gripper.request(),
            );
            std::thread::sleep(period);
        }
        let grasp = setup_grasps
            .iter()
            .find(|(name, _)| name == task)
            .map(|(_, point)| *point);
        if grasp.is_some() && operator.is_some() {
            tracing::warn!(
                "{task}: the study's operator models do not grasp; driving to the goal only"
            );
        }
        let grasp = grasp.filter(|_| operator.is_none());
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
        let mut drive = Drive {
            station: &mut station,
            config: &config,
            period,
            deadline: started + Duration::from_secs_f64(timeout),
            stop: &stop,
            gripper: &mut gripper,
            pushed: 0,
        };
        // A grasp task: to the grasp point, close there, then on to the goal (lift the
        // can, pull the drawer) holding it.
        let mut grasped = None;
        if let Some(point) = grasp {
            let mut to_grasp = Simulated::new(task, point, seeded(&config.simulated, i));
            let there = drive.run(|_, view, _| to_grasp.read(view));
            grasped = Some(there && drive.grip(true));
        }
        if grasped != Some(false) {
            let mut simulated = Simulated::new(task, *goal, seeded(&config.simulated, i + 1000));
            drive.run(|position, view, status| match operator.as_mut() {
                Some(op) => op.read_with(position, status).into(),
                None => simulated.read(view),
            });
        }
        let pushed = drive.pushed;
        drive.station.publish(
            Twist::zero(),
            TwistFrames::BASE,
            config.speed.start,
            false,
            drive.gripper.request(),
        );
        if let Some(op) = operator.as_mut() {
            op.end();
        }
        let seconds = started.elapsed().as_secs_f64();
        std::thread::sleep(Duration::from_millis(100));
        let position = drive.station.robot_position();
        let final_distance = position.map(|p| p.distance(goal)).unwrap_or(f64::INFINITY);
        // Still holding it at the goal?
        let held = grasped.map(|g| {
            g && drive
                .station
                .gripper_state()
                .is_some_and(|s| s == GripperState::Closed)
        });
        // What the planner inferred, read before the gripper opens: opening ends the
        // interaction, and the belief starts again.
        let status = drive.station.status();
        if grasped.is_some() {
            // Let go before the next reach (and before homing).
            drive.deadline = Instant::now() + Duration::from_secs(5);
            if !drive.grip(false) {
                tracing::warn!("{task}: the gripper did not open after the reach");
            }
        }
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
            reached: final_distance <= 2.0 * tolerance && held != Some(false),
            grasped: held,
            seconds,
            pushed_commands: pushed,
            pushed_seconds: pushed as f64 * period.as_secs_f64(),
            theta_star,
            belief_in_task,
            final_distance,
        };
        tracing::info!(
            "{} round {}: {} in {:.1} s ({:.1} s pushed), {:.1} cm from it{}; θ* {}, b({}) {:.2}",
            episode.task,
            episode.round,
            if episode.reached {
                "reached"
            } else {
                "not reached"
            },
            episode.seconds,
            episode.pushed_seconds,
            episode.final_distance * 100.0,
            match episode.grasped {
                Some(true) => ", grasped",
                Some(false) => ", not grasped",
                None => "",
            },
            episode.theta_star,
            episode.task,
            episode.belief_in_task
        );
        results.push(episode);
    }
    let mut table = vec![format!(
        "{:<14} {:>8} {:>8} {:>8} {:>9} {:>14} {:>10}",
        "task", "reached", "grasped", "time s", "pushed s", "θ* (final)", "b(task)"
    )];
    for e in &results {
        table.push(format!(
            "{:<14} {:>8} {:>8} {:>8.2} {:>9.2} {:>14} {:>10.3}",
            e.task,
            if e.reached { "yes" } else { "NO" },
            match e.grasped {
                None => "-",
                Some(true) => "yes",
                Some(false) => "NO",
            },
            e.seconds,
            e.pushed_seconds,
            e.theta_star,
            e.belief_in_task
        ));
    }
    node::print_line(&table.join("\n")).context("printing the episodes' table")?;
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
