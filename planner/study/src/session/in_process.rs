//! `convey-study session --in-process KIND`: the session on a stack inside this
//! process, on a simulated clock — the study model a station runs
//! ([`convey_operator_models::at_station`], the same code), the planner's tick
//! ([`SharedAutonomy`], set up and changed live from the same requests) and the
//! executor's control tick on the kinematic arm ([`convey_robot::arm_control`], the
//! sim backend's) — at the live stack's rates: the station and the planner's ticks at
//! 100 Hz, the planner's status at 25 Hz, the arm at the robot configuration's rate.
//! What it leaves out is the network and the processes: no latency, no lost or late
//! messages, no clock of its own per node. A study run on it and one on the live stack
//! with the same models and seeds should then measure the same (`convey-study
//! compare`).

use super::bag::{ReachBag, pushed};
use super::stack::Stack;
use anyhow::{Context, Result, anyhow, ensure};
use convey_arm::{DOF, Joints};
use convey_assist::assistance::{AssistanceConfig, SharedAutonomy, TickOutput};
use convey_assist::live_config::{ConfigRequest, LiveConfig, live_config};
use convey_assist::reveal::OptimizerSettings;
use convey_math::{Task, Vector};
use convey_operator_models::ModelKind;
use convey_operator_models::at_station::{PromptedModel, Stick};
use convey_protocol::prompt::StudyPrompt;
use convey_protocol::status::{PlannerStatus, stream_id_text};
use convey_protocol::wire::{GripperRequest, Header, OperatorCommand, TwistFrames};
use convey_robot::arm_control::{ArmController, Motion};
use convey_robot::backend::Measured;
use convey_robot::config::RobotConfig;
use std::cell::RefCell;
use std::sync::Arc;
use std::time::Duration;

/// The station's command period (its default 100 Hz); the planner ticks on each.
const STATION_PERIOD: Duration = Duration::from_millis(10);

/// The planner's status period (its default 25 Hz).
const STATUS_PERIOD: Duration = Duration::from_millis(40);

/// The station's stream id, as its commands and the planner's status name it.
const STATION_STREAM: u32 = 0x5e55_1011;

/// The planner's.
const PLANNER_STREAM: u32 = 0x91a0_0001;

/// The robot id its statuses name.
const ROBOT_ID: &str = "in-process";

/// What the in-process stack is built from.
pub struct InProcessSetup {
    /// The model at the station …
    pub model: ModelKind,
    /// … and its seed (the station's `simulated.seed`).
    pub seed: u64,
    /// The station's largest stick speed (its `mapping.max_speed`, m/s).
    pub max_speed: f64,
    /// The planner's configuration before the session changes it (as
    /// `planner/config` replies it); `None`: the planner's built-in one.
    pub planner: Option<LiveConfig>,
    /// The executor's configuration (its limits, rate and home).
    pub robot: RobotConfig,
    /// The tasks the built-in planner configuration starts with.
    pub tasks: Vec<Task>,
}

/// Reads the planner's configuration to start from: JSON as `planner/config`
/// replies it, or a session.json (its `planner_config`, the one that session's
/// planner ran).
pub fn read_planner_config(path: &std::path::Path) -> Result<LiveConfig> {
    let text = std::fs::read_to_string(path)
        .with_context(|| format!("reading the planner configuration {}", path.display()))?;
    let mut value: serde_json::Value =
        serde_json::from_str(&text).with_context(|| format!("{} is not JSON", path.display()))?;
    if let Some(inner) = value.get_mut("planner_config") {
        value = inner.take();
    }
    serde_json::from_value(value).with_context(|| {
        format!(
            "{} is not a planner configuration (as planner/config replies it) nor a session.json",
            path.display()
        )
    })
}

/// The stack (see the module).
pub struct InProcess {
    inner: RefCell<Inner>,
}

struct Inner {
    model: PromptedModel,
    /// The model said it is done (the session is over).
    finished: bool,
    planner: SharedAutonomy,
    arm: Arm,
    /// The simulated clock, and when the station and the status are next due.
    now: Duration,
    /// The wall time (ns since the epoch) the clock started at.
    epoch_ns: u64,
    next_command: Duration,
    next_status: Duration,
    prompt: Option<StudyPrompt>,
    status: Option<PlannerStatus>,
    status_seq: u64,
    command_seq: u64,
    last_tick: Option<TickOutput>,
    /// What the executor was last told: move by this, or rest.
    motion: Option<Vector>,
    bag: Option<Arc<ReachBag>>,
    pushes: u64,
    /// The last step the model answered ready.
    ready: Option<u32>,
    /// Held at rest (the session's abort).
    held: bool,
    /// What the station drives with, as a live one says it.
    input: String,
}

/// The kinematic arm and the executor's control tick.
struct Arm {
    controller: ArmController,
    home: Joints,
    q: Joints,
    qd: Joints,
    position: Vector,
    dt: f64,
}

impl Arm {
    fn new(config: &RobotConfig) -> Result<Arm> {
        let chain = config.chain()?;
        let home = config.home_joints(&chain)?;
        ensure!(
            config.rate_hz.is_finite() && config.rate_hz >= 100.0,
            "the robot configuration's rate_hz must be at least 100 (got {})",
            config.rate_hz
        );
        let mut arm = Arm {
            controller: config.controller(chain, home),
            home,
            q: home,
            qd: [0.0; DOF],
            position: Vector::zeros(3),
            dt: 1.0 / config.rate_hz,
        };
        arm.go_home();
        Ok(arm)
    }

    fn measured(&self) -> Measured {
        Measured {
            q: self.q,
            qd: self.qd,
            refused: None,
            known: true,
        }
    }

    /// At home and at rest (the live executor's homing ends there).
    fn go_home(&mut self) {
        self.q = self.home;
        self.qd = [0.0; DOF];
        let measured = self.measured();
        self.controller.reset_to(&measured);
        let tip = self
            .controller
            .chain
            .forward(&self.q)
            .tip
            .translation
            .vector;
        self.position = Vector::new3(tip.x, tip.y, tip.z);
    }

    /// One control tick toward `motion`.
    fn step(&mut self, motion: Option<Vector>) {
        let motion = match motion {
            Some(linear) => Motion::Follow {
                linear,
                angular: [0.0; 3],
                speed_scale: 1.0,
            },
            None => Motion::Rest,
        };
        let step = self.controller.step(&self.measured(), motion, self.dt);
        for i in 0..DOF {
            self.q[i] += step.qd[i] * self.dt;
        }
        self.qd = step.qd;
        self.position = step.position;
    }
}

impl InProcess {
    /// The stack of `setup`, the arm at home.
    pub fn new(setup: InProcessSetup) -> Result<InProcess> {
        let (tasks, assistance) = match setup.planner {
            Some(live) => (live.tasks, live.assistance),
            None => (setup.tasks, AssistanceConfig::paper_defaults()),
        };
        let planner = SharedAutonomy::new(tasks, assistance, OptimizerSettings::REAL_TIME)
            .map_err(|e| anyhow!("the planner configuration: {e}"))?;
        // As the station does: the robot's largest share from the planner it found.
        let max_robot_share = planner.config().blend.max_robot_share();
        let model = PromptedModel::new(
            setup.model,
            setup.max_speed,
            max_robot_share,
            setup.seed,
            1.0 / STATION_PERIOD.as_secs_f64(),
        );
        Ok(InProcess {
            inner: RefCell::new(Inner {
                model,
                finished: false,
                planner,
                arm: Arm::new(&setup.robot).context("the in-process arm")?,
                now: Duration::ZERO,
                epoch_ns: convey_protocol::clock::now_ns(),
                next_command: Duration::ZERO,
                next_status: Duration::ZERO,
                prompt: None,
                status: None,
                status_seq: 0,
                command_seq: 0,
                last_tick: None,
                motion: None,
                bag: None,
                pushes: 0,
                ready: None,
                held: false,
                input: format!("model:{} seed {}", setup.model, setup.seed),
            }),
        })
    }
}

impl Inner {
    /// The station's tick: the model reads the arm and the planner's latest status and
    /// pushes; the planner ticks on the command and tells the executor.
    fn station_tick(&mut self) -> Result<()> {
        self.model.observe_planner(self.status.as_ref());
        self.model.observe_prompt(self.prompt.as_ref());
        // A station ends with its source: after the session's end, only rest.
        let stick = if self.finished {
            Stick::Done
        } else {
            self.model.read(Some(self.arm.position))
        };
        let (velocity, deadman) = match stick {
            Stick::Velocity { velocity, deadman } => (velocity, deadman),
            Stick::Done => {
                self.finished = true;
                (Vector::zeros(3), false)
            }
        };
        // As the station: a step that waits is answered, and between reaches the stick
        // moves nothing.
        if self.model.take_ready()
            && let Some(prompt) = self.prompt.as_ref().filter(|p| p.ready)
        {
            self.ready = Some(prompt.step);
        }
        let between_reaches = self
            .prompt
            .as_ref()
            .is_some_and(|p| !p.done && p.task.is_none());
        let deadman = deadman && !between_reaches;
        let velocity = if deadman { velocity } else { Vector::zeros(3) };
        self.command_seq += 1;
        let command = OperatorCommand {
            header: Header {
                stream_id: STATION_STREAM,
                seq: self.command_seq,
                stamp_ns: self.stamp_ns(),
            },
            linear: velocity.to_array3(),
            angular: [0.0; 3],
            frames: TwistFrames::BASE,
            speed_scale: 1.0,
            deadman,
            gripper: GripperRequest::default(),
        };
        if let Some(bag) = &self.bag {
            bag.command(&command);
        }
        if pushed(&command) {
            self.pushes += 1;
        }
        let human = if deadman { velocity } else { Vector::zeros(3) };
        let tick = self
            .planner
            .tick(self.arm.position, human, STATION_PERIOD.as_secs_f64())
            .map_err(|e| anyhow!("the planner's tick failed: {e}"))?;
        self.last_tick = Some(tick);
        // Held, the arm rests whatever is commanded (as the executor's hold).
        self.motion = (deadman && !self.held).then_some(tick.blended);
        Ok(())
    }

    /// The simulated clock as a wall time: from when the stack was made.
    fn stamp_ns(&self) -> u64 {
        self.epoch_ns
            .saturating_add(u64::try_from(self.now.as_nanos()).unwrap_or(u64::MAX))
    }

    /// The planner's status, as the service fills what a session and a station read.
    fn publish_status(&mut self) {
        self.status_seq += 1;
        let mut status = PlannerStatus {
            seq: self.status_seq,
            stamp_ns: self.stamp_ns(),
            robot_id: ROBOT_ID.into(),
            stream_id: stream_id_text(PLANNER_STREAM),
            robot_position: Some(self.arm.position.to_array3()),
            // The station is up from the start, as a live session waits for one.
            following_operator: Some(stream_id_text(STATION_STREAM)),
            speed_scale: Some(1.0),
            ..PlannerStatus::default()
        };
        convey_assist::status::describe(
            &mut status,
            &self.planner,
            self.last_tick.as_ref(),
            self.motion.map_or([0.0; 3], |v| v.to_array3()),
        );
        if let Some(bag) = &self.bag {
            bag.status(status.encode().as_bytes(), status.stamp_ns);
        }
        self.status = Some(status);
    }

    /// Runs the stack for `d`, one control tick of the arm at a time.
    fn run_for(&mut self, d: Duration) -> Result<()> {
        let end = self.now + d;
        let tick = Duration::from_secs_f64(self.arm.dt);
        while self.now < end {
            if self.now >= self.next_command {
                self.station_tick()?;
                self.next_command += STATION_PERIOD;
            }
            if self.now >= self.next_status {
                self.publish_status();
                self.next_status += STATUS_PERIOD;
            }
            self.arm.step(self.motion);
            self.now += tick;
        }
        Ok(())
    }
}

impl Stack for InProcess {
    fn planner_config(&self, _timeout: Duration) -> Result<serde_json::Value> {
        let inner = self.inner.borrow();
        Ok(serde_json::to_value(live_config(&inner.planner))?)
    }

    fn station_up(&self, _timeout: Duration) -> Result<()> {
        Ok(())
    }

    fn home(&self, home: Option<&Vector>) -> Result<Vector> {
        let mut inner = self.inner.borrow_mut();
        ensure!(
            !inner.held,
            "the arm is held at rest: release it before homing"
        );
        inner.arm.go_home();
        inner.motion = None;
        let at = inner.arm.position;
        if let Some(h) = home {
            ensure!(
                at.distance(h) <= 0.01,
                "the in-process arm's home is not the session's"
            );
        }
        Ok(at)
    }

    fn prompt(&self, prompt: StudyPrompt) -> Result<()> {
        let mut inner = self.inner.borrow_mut();
        if let Some(bag) = &inner.bag {
            bag.prompt(&prompt.encode());
        }
        inner.prompt = Some(prompt);
        inner.ready = None;
        Ok(())
    }

    fn change(&self, request: &serde_json::Value) -> Result<()> {
        let request: ConfigRequest = convey_assist::json_input::parse(&request.to_string())
            .context("changing the planner's layout and condition")?;
        let mut inner = self.inner.borrow_mut();
        request
            .apply(&mut inner.planner)
            .map_err(|e| anyhow!("changing the planner's layout and condition: {e}"))
    }

    fn reset(&self) -> Result<()> {
        let mut inner = self.inner.borrow_mut();
        inner.planner.reset();
        inner.last_tick = None;
        Ok(())
    }

    fn ready(&self, step: u32) -> Option<String> {
        let inner = self.inner.borrow();
        (inner.ready == Some(step)).then(|| inner.input.clone())
    }

    fn hold(&self, reason: Option<&str>) -> Result<()> {
        let mut inner = self.inner.borrow_mut();
        inner.held = reason.is_some();
        if inner.held {
            inner.motion = None;
        }
        Ok(())
    }

    fn record(&self, bag: Option<Arc<ReachBag>>) -> Option<Arc<ReachBag>> {
        let mut inner = self.inner.borrow_mut();
        // A bag starts with the planner's latest status (whom it follows), as live.
        if inner.status.is_none() {
            inner.publish_status();
        }
        if let (Some(bag), Some(status)) = (&bag, &inner.status) {
            bag.status(status.encode().as_bytes(), status.stamp_ns);
        }
        std::mem::replace(&mut inner.bag, bag)
    }

    fn pushes(&self) -> u64 {
        self.inner.borrow().pushes
    }

    fn belief(&self, task: &str) -> Option<(u64, f64)> {
        let inner = self.inner.borrow();
        let status = inner.status.as_ref()?;
        Some((status.seq, status.belief.get(task).copied().unwrap_or(0.0)))
    }

    fn position(&self) -> Option<Vector> {
        Some(self.inner.borrow().arm.position)
    }

    fn written_added(&self) -> bool {
        let inner = self.inner.borrow();
        inner
            .status
            .as_ref()
            .is_some_and(|s| s.adaptation.written_added)
    }

    fn theta_star(&self) -> String {
        let inner = self.inner.borrow();
        inner
            .status
            .as_ref()
            .map(|s| s.theta_star.clone())
            .unwrap_or_default()
    }

    fn now(&self) -> Duration {
        self.inner.borrow().now
    }

    fn wait(&self, d: Duration) -> Result<()> {
        self.inner.borrow_mut().run_for(d)
    }
}
