//! The control loop: at a fixed rate, read the arm, take the watchdog's target (or
//! rest, or homing), run the control tick, command the backend, hand the robot state
//! on. It shares no lock with the network (commands arrive through the watchdog's
//! wait-free mailbox, reports leave as atomics; the RTDE backend hands its state and
//! its input packages through triple buffers too), allocates nothing per tick and logs
//! only changes. On shutdown it brings the arm to rest before returning. The
//! gripper's requests are decided on the same tick, from the same command.

use crate::alloc_guard::tick_log;
use crate::arm_control::{ArmController, ControlStep, Motion};
use crate::backend::{ArmBackend, Measured, Refusal};
use crate::command_gate::{Target, Watchdog};
use crate::gripper::{ArmSituation, GripperControl, GripperDecision, GripperRefusal};
use crate::holdback::Holdback;
use convey_node::{Now, Pacer};
use convey_protocol::wire::{GripperState, Header, RobotState, StateFlags};
use std::sync::atomic::{AtomicBool, AtomicU8, AtomicU64, Ordering};
use std::time::Duration;

/// The control loop and everything it drives.
pub struct Executor {
    /// The arm.
    pub backend: Box<dyn ArmBackend>,
    /// The control tick.
    pub controller: ArmController,
    /// The gripper's requests and state.
    pub gripper: GripperControl,
    /// Control rate (Hz).
    pub rate_hz: f64,
    /// Robot state publish rate (Hz).
    pub state_rate_hz: f64,
    /// This executor's stream id in the robot states it publishes.
    pub stream_id: u32,
    /// SCHED_FIFO priority for the control thread, if any.
    pub priority: Option<i32>,
}

impl Executor {
    /// The executor of `config` on `backend`, the arm's `chain` starting from `home`,
    /// publishing robot states as stream `stream_id`.
    pub fn from_config(
        backend: Box<dyn ArmBackend>,
        config: &crate::config::RobotConfig,
        chain: convey_arm::Chain,
        home: convey_arm::Joints,
        stream_id: u32,
    ) -> Executor {
        Executor {
            backend,
            controller: config.controller(chain, home),
            gripper: GripperControl::new(&config.gripper),
            rate_hz: config.rate_hz,
            state_rate_hz: config.state_rate_hz,
            stream_id,
            priority: config.control_thread_priority,
        }
    }
}

/// Gives the calling thread SCHED_FIFO `priority`.
#[allow(unsafe_code)] // sched_setscheduler(2): see the SAFETY note
pub fn set_realtime_priority(priority: i32) -> std::io::Result<()> {
    let param = libc::sched_param {
        sched_priority: priority,
    };
    // SAFETY: sched_setscheduler(2) on the calling thread (pid 0) with a valid,
    // initialised parameter struct; no memory is shared with the kernel afterwards.
    let rc = unsafe { libc::sched_setscheduler(0, libc::SCHED_FIFO, &param) };
    if rc == 0 {
        Ok(())
    } else {
        Err(std::io::Error::last_os_error())
    }
}

/// Requests from other threads to the control loop.
#[derive(Default)]
pub struct Requests {
    /// Bring the arm to rest and stop.
    pub shutdown: AtomicBool,
    /// Move the joints home; cleared by the loop when there.
    pub home: AtomicBool,
    /// Hold the arm at rest (`robot/hold`) whatever is commanded, homing included,
    /// until cleared.
    pub hold: AtomicBool,
}

/// What the loop reports to the status publisher: atomics only, so the control
/// thread never waits for a reader.
pub struct LoopReport {
    /// Ticks run.
    pub ticks: AtomicU64,
    /// Ticks that ended after the next was due.
    pub deadline_misses: AtomicU64,
    /// Worst lateness of a tick past its deadline (µs).
    pub worst_lateness_us: AtomicU64,
    /// Commands that did not reach the controller.
    pub backend_errors: AtomicU64,
    /// Robot states the publisher could not take in time (dropped, not queued).
    pub states_dropped: AtomicU64,
    /// Heap allocations made inside ticks (see [`crate::alloc_guard`]); 0 unless a
    /// change broke the tick's promise.
    pub tick_allocations: AtomicU64,
    tick_allocations_told: AtomicU64,
    refusal: AtomicU8,
    manipulability_bits: AtomicU64,
    speed_slider_bits: AtomicU64,
    /// The latest [`Holdback`] (its code) and the tick it was last seen on.
    holdback: AtomicU64,
    holdback_tick: AtomicU64,
    /// The gripper: what became of the requests, and its state.
    pub gripper: GripperReport,
}

/// The gripper's counters and state for the status publisher.
#[derive(Default)]
pub struct GripperReport {
    /// Requests carried out.
    pub done: AtomicU64,
    /// Requests refused, by reason (see [`GripperRefusal`]).
    pub refused_moving: AtomicU64,
    #[allow(missing_docs)]
    pub refused_stopped: AtomicU64,
    #[allow(missing_docs)]
    pub refused_absent: AtomicU64,
    /// The latest refusal: 0 none, else 1 + its place in [`GRIPPER_REFUSALS`].
    last_refusal: AtomicU8,
    state: AtomicU8,
}

/// The refusals in the order of their codes.
const GRIPPER_REFUSALS: [GripperRefusal; 3] = [
    GripperRefusal::Moving,
    GripperRefusal::Stopped,
    GripperRefusal::Absent,
];

impl GripperReport {
    fn refused(&self, why: GripperRefusal) {
        let counter = match why {
            GripperRefusal::Moving => &self.refused_moving,
            GripperRefusal::Stopped => &self.refused_stopped,
            GripperRefusal::Absent => &self.refused_absent,
        };
        counter.fetch_add(1, Ordering::Relaxed);
        let code = GRIPPER_REFUSALS.iter().position(|r| *r == why).unwrap_or(0) as u8 + 1;
        self.last_refusal.store(code, Ordering::Relaxed);
    }

    /// Why the latest refused request was refused.
    pub fn last_refusal(&self) -> Option<GripperRefusal> {
        let code = self.last_refusal.load(Ordering::Relaxed);
        code.checked_sub(1)
            .and_then(|i| GRIPPER_REFUSALS.get(usize::from(i)).copied())
    }

    /// The gripper's state at the last published robot state.
    pub fn state(&self) -> GripperState {
        GripperState::from_code(self.state.load(Ordering::Relaxed)).unwrap_or_default()
    }
}

impl Default for LoopReport {
    fn default() -> Self {
        LoopReport {
            ticks: AtomicU64::new(0),
            deadline_misses: AtomicU64::new(0),
            worst_lateness_us: AtomicU64::new(0),
            backend_errors: AtomicU64::new(0),
            states_dropped: AtomicU64::new(0),
            tick_allocations: AtomicU64::new(0),
            tick_allocations_told: AtomicU64::new(0),
            refusal: AtomicU8::new(0),
            manipulability_bits: AtomicU64::new(f64::NAN.to_bits()),
            speed_slider_bits: AtomicU64::new(f64::NAN.to_bits()),
            holdback: AtomicU64::new(0),
            holdback_tick: AtomicU64::new(0),
            gripper: GripperReport::default(),
        }
    }
}

impl LoopReport {
    /// Why the controller refuses motion, if it does.
    pub fn refusal(&self) -> Option<Refusal> {
        Refusal::from_code(self.refusal.load(Ordering::Relaxed))
    }

    /// The allocations inside ticks so far, if there are more than when this was
    /// last asked (the status publisher logs them, outside the tick).
    pub fn tick_allocations_grew(&self) -> Option<u64> {
        let now = self.tick_allocations.load(Ordering::Relaxed);
        let told = self.tick_allocations_told.swap(now, Ordering::Relaxed);
        (now > told).then_some(now)
    }

    /// |det J| at the last published state (NaN before the first).
    pub fn manipulability(&self) -> f64 {
        f64::from_bits(self.manipulability_bits.load(Ordering::Relaxed))
    }

    /// The controller's speed slider (0–1), if the backend has one.
    pub fn speed_slider(&self) -> Option<f64> {
        let v = f64::from_bits(self.speed_slider_bits.load(Ordering::Relaxed));
        v.is_finite().then_some(v)
    }

    /// What held a fresh command back within the last `within` ticks, if anything.
    pub fn holdback(&self, within: u64) -> Option<Holdback> {
        let seen = self.holdback_tick.load(Ordering::Relaxed);
        let now = self.ticks.load(Ordering::Relaxed);
        if now.saturating_sub(seen) > within {
            return None;
        }
        Holdback::from_code(self.holdback.load(Ordering::Relaxed))
    }

    fn note_holdback(&self, holdback: Holdback, tick: u64) {
        self.holdback.store(holdback.code(), Ordering::Relaxed);
        self.holdback_tick.store(tick, Ordering::Relaxed);
    }

    /// Counts a tick that ended `late` past its deadline (nothing if not late).
    fn note_lateness(&self, late: Duration) {
        if late > Duration::ZERO {
            self.deadline_misses.fetch_add(1, Ordering::Relaxed);
            self.worst_lateness_us
                .fetch_max(late.as_micros() as u64, Ordering::Relaxed);
        }
    }

    fn set_refusal(&self, refusal: Option<Refusal>) {
        self.refusal
            .store(Refusal::code(refusal), Ordering::Relaxed);
    }
}

/// One arm of [`Executor::run_many`]: its loop, and what it shares with the network.
pub struct PooledArm {
    /// The arm's loop.
    pub executor: Executor,
    /// Its end of the command gate.
    pub watchdog: Watchdog,
    /// Requests from the network side.
    pub requests: std::sync::Arc<Requests>,
    /// What the network side reports.
    pub report: std::sync::Arc<LoopReport>,
}

/// Whether the loop goes on after a tick.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Tick {
    /// Keep going.
    Continue,
    /// Shutting down and the arm is at rest.
    Done,
}

/// What a tick reads: the arm, the watchdog's target, the other threads' requests.
#[derive(Clone, Copy, Debug)]
struct Sensed {
    measured: Measured,
    target: Target,
    shutting_down: bool,
    homing: bool,
    held: bool,
}

/// What a tick decided: the control step, what the published state says of it, and
/// the gripper's request.
#[derive(Clone, Copy, Debug)]
struct Decided {
    step: ControlStep,
    watchdog_fired: bool,
    last_seq: u64,
    gripper: GripperDecision,
}

/// The loop's own state between ticks.
pub struct LoopState {
    dt: f64,
    publish_every: u64,
    tick: u64,
    seq: u64,
    last_refusal: Option<Refusal>,
    backend_failing: bool,
    /// Seconds since the loop started (the gripper's clock).
    elapsed_s: f64,
}

impl Executor {
    /// Runs until `requests.shutdown` and the arm is at rest, calling `publish` with
    /// each robot state (it must not block: hand the state to another thread).
    pub fn run(
        mut self,
        mut watchdog: Watchdog,
        requests: &Requests,
        report: &LoopReport,
        mut publish: impl FnMut(&RobotState),
    ) {
        if let Some(priority) = self.priority {
            match set_realtime_priority(priority) {
                Ok(()) => tracing::info!("control thread at SCHED_FIFO priority {priority}"),
                Err(e) => tracing::warn!(
                    "control thread keeps normal scheduling: SCHED_FIFO {priority} refused ({e}); \
                     grant CAP_SYS_NICE or an rtprio limit (systemd LimitRTPRIO=)"
                ),
            }
        }
        let mut state = self.start(report);
        let mut pacer = Pacer::new(Duration::from_secs_f64(state.dt));
        while self.tick(
            Now::read(),
            &mut state,
            &mut watchdog,
            requests,
            report,
            &mut publish,
        ) == Tick::Continue
        {
            report.note_lateness(pacer.wait());
        }
        self.backend.finish();
    }

    /// Runs several executors in one thread at the first one's rate (simulated arms
    /// standing in for a fleet: one thread, not one per arm), until each has been
    /// asked to shut down and is at rest. `publish` gets each state with its arm's
    /// index; a late tick counts as a deadline miss of every arm.
    pub fn run_many(arms: &mut [PooledArm], mut publish: impl FnMut(usize, &RobotState)) {
        let Some(dt) = arms.first().map(|arm| 1.0 / arm.executor.rate_hz) else {
            return;
        };
        let mut states: Vec<(LoopState, bool)> = arms
            .iter_mut()
            .map(|arm| (arm.executor.start(&arm.report), false))
            .collect();
        let mut pacer = Pacer::new(Duration::from_secs_f64(dt));
        loop {
            let mut running = false;
            let now = Now::read();
            for (i, (arm, (state, done))) in arms.iter_mut().zip(&mut states).enumerate() {
                if *done {
                    continue;
                }
                let mut one = |s: &RobotState| publish(i, s);
                let PooledArm {
                    executor,
                    watchdog,
                    requests,
                    report,
                } = arm;
                *done =
                    executor.tick(now, state, watchdog, requests, report, &mut one) == Tick::Done;
                running |= !*done;
            }
            if !running {
                break;
            }
            let late = pacer.wait();
            for arm in arms.iter() {
                arm.report.note_lateness(late);
            }
        }
        for arm in arms.iter_mut() {
            arm.executor.backend.finish();
        }
    }

    /// The loop's state before the first tick.
    pub fn start(&mut self, report: &LoopReport) -> LoopState {
        // The state at start-up (e.g. not yet connected) is not news; changes are.
        let measured = self.backend.read();
        let last_refusal = measured.refused;
        report.set_refusal(last_refusal);
        // The arm is wherever it is: hold the orientation it has.
        self.controller.reset_to(&measured);
        LoopState {
            dt: 1.0 / self.rate_hz,
            publish_every: (self.rate_hz / self.state_rate_hz).round().max(1.0) as u64,
            tick: 0,
            seq: 0,
            last_refusal,
            backend_failing: false,
            elapsed_s: 0.0,
        }
    }

    /// One control tick at `now`: [`read`](Self::read) the arm and the target,
    /// [`decide`](Self::decide) the motion, [`actuate`](Self::actuate) it, and
    /// [`report`](Self::report) the state (published every `publish_every` ticks).
    /// Allocates nothing (the allocation guard counts any allocation in
    /// `tick_allocations`) and logs only on changes; the caller paces it and reads
    /// the clock.
    pub fn tick(
        &mut self,
        now: Now,
        state: &mut LoopState,
        watchdog: &mut Watchdog,
        requests: &Requests,
        report: &LoopReport,
        publish: &mut impl FnMut(&RobotState),
    ) -> Tick {
        let mut outcome = Tick::Done;
        let allocations = crate::alloc_guard::measured(|| {
            let sensed = self.read(now, watchdog, requests);
            let decided = self.decide(&sensed, state, report);
            self.actuate(&decided, state, report);
            outcome = self.report(now, &sensed, &decided, state, requests, report, publish);
        });
        if allocations > 0 {
            report
                .tick_allocations
                .fetch_add(allocations, Ordering::Relaxed);
        }
        outcome
    }

    /// What the tick starts from: the arm as measured, the watchdog's target, the
    /// other threads' requests.
    fn read(&mut self, now: Now, watchdog: &mut Watchdog, requests: &Requests) -> Sensed {
        Sensed {
            measured: self.backend.read(),
            target: watchdog.target(now.instant),
            shutting_down: requests.shutdown.load(Ordering::Relaxed),
            homing: requests.home.load(Ordering::Relaxed),
            held: requests.hold.load(Ordering::Relaxed),
        }
    }

    /// The motion for this tick: rest, home or the target, through the control step
    /// and its limits; why a fresh command is held back; what becomes of a gripper
    /// request. Touches no backend.
    fn decide(&mut self, sensed: &Sensed, state: &mut LoopState, report: &LoopReport) -> Decided {
        let dt = state.dt;
        let Sensed {
            measured,
            target,
            shutting_down,
            homing,
            held,
        } = *sensed;
        let gripper_request = match target {
            Target::Follow { gripper, .. } => Some(gripper),
            Target::Rest { gripper, .. } => gripper,
        };
        let (motion, watchdog_fired, last_seq) = match target {
            _ if shutting_down || measured.refused.is_some() => (Motion::Rest, false, 0),
            // Held: to rest under the limits, a fresh command's number kept.
            Target::Follow { seq, .. } if held => (Motion::Rest, false, seq),
            Target::Rest {
                watchdog, last_seq, ..
            } if held => (Motion::Rest, watchdog, last_seq),
            Target::Rest {
                watchdog, last_seq, ..
            } if homing => (Motion::Home, watchdog, last_seq),
            Target::Follow { seq, .. } if homing => (Motion::Home, false, seq),
            Target::Follow {
                linear,
                angular,
                speed_scale,
                seq,
                ..
            } => (
                Motion::Follow {
                    linear,
                    angular,
                    speed_scale,
                },
                false,
                seq,
            ),
            Target::Rest {
                watchdog, last_seq, ..
            } => (Motion::Rest, watchdog, last_seq),
        };
        if measured.refused != state.last_refusal {
            match measured.refused {
                Some(r) => tick_log!(warn!(
                    "{}: the controller refuses motion ({})",
                    self.backend.name(),
                    r.as_str()
                )),
                None => tick_log!(info!(
                    "{}: the controller accepts motion again",
                    self.backend.name()
                )),
            }
            report.set_refusal(measured.refused);
            state.last_refusal = measured.refused;
        }
        let step = if measured.refused.is_some() {
            self.controller.reset_to(&measured);
            let mut step = self.controller.step(&measured, Motion::Rest, dt);
            step.qd = [0.0; 6];
            step
        } else {
            self.controller.step(&measured, motion, dt)
        };
        let motion_wanted = match motion {
            Motion::Home => true,
            Motion::Follow {
                linear, angular, ..
            } => linear.norm() > 0.0 || angular.iter().any(|w| *w != 0.0),
            Motion::Rest => false,
        };
        // Why a fresh command that asks for motion is not followed, if it is not.
        let commanded = matches!(target, Target::Follow { linear, angular, .. }
            if linear.norm() > 0.0 || angular.iter().any(|w| *w != 0.0));
        if commanded && !shutting_down {
            let slowed = self
                .backend
                .speed_slider()
                .is_some_and(|slider| slider < 0.5);
            let why = if measured.refused.is_some() {
                Some(Holdback::Refused)
            } else if held {
                Some(Holdback::Held)
            } else if homing {
                Some(Holdback::Homing)
            } else {
                step.holdback.or(slowed.then_some(Holdback::SpeedSlider))
            };
            if let Some(why) = why {
                report.note_holdback(why, state.tick);
            }
        }
        let situation = ArmSituation {
            motion_refused: measured.refused.is_some() || held,
            speed: step.linear_velocity.norm(),
            angular_speed: step
                .angular_velocity
                .iter()
                .map(|w| w * w)
                .sum::<f64>()
                .sqrt(),
            motion_wanted,
        };
        let gripper = self.gripper.decide(gripper_request, &situation);
        Decided {
            step,
            watchdog_fired,
            last_seq,
            gripper,
        }
    }

    /// Drives the arm: the gripper's output if it was decided, the joint velocities.
    fn actuate(&mut self, decided: &Decided, state: &mut LoopState, report: &LoopReport) {
        match decided.gripper {
            GripperDecision::Nothing => {}
            GripperDecision::Carry { close } => {
                self.backend.set_gripper(close);
                report.gripper.done.fetch_add(1, Ordering::Relaxed);
                tick_log!(info!(
                    "{}: gripper {}",
                    self.backend.name(),
                    if close { "closing" } else { "opening" }
                ));
            }
            GripperDecision::Refuse(why) => {
                report.gripper.refused(why);
                tick_log!(warn!("gripper request refused: {}", why.as_str()));
            }
        }
        match self.backend.command(&decided.step.qd, state.dt) {
            Ok(()) if state.backend_failing => {
                tick_log!(info!(
                    "{}: commands reach the controller again",
                    self.backend.name()
                ));
                state.backend_failing = false;
            }
            Ok(()) => {}
            Err(e) => {
                report.backend_errors.fetch_add(1, Ordering::Relaxed);
                if !state.backend_failing {
                    tick_log!(warn!(
                        "{}: commands do not reach the controller ({e}); counting them in robot/status",
                        self.backend.name()
                    ));
                    state.backend_failing = true;
                }
            }
        }
    }

    /// Hands the tick's outcome on: homing done, the robot state when one is due (and
    /// the figures the status shows), the tick count; whether the loop goes on.
    #[allow(clippy::too_many_arguments)] // the tick's stages share its inputs
    fn report(
        &mut self,
        now: Now,
        sensed: &Sensed,
        decided: &Decided,
        state: &mut LoopState,
        requests: &Requests,
        report: &LoopReport,
        publish: &mut impl FnMut(&RobotState),
    ) -> Tick {
        let Decided {
            step,
            watchdog_fired,
            last_seq,
            ..
        } = *decided;
        let measured = &sensed.measured;
        if sensed.homing && step.at_home {
            tick_log!(info!("{} arm homed", self.backend.name()));
            requests.home.store(false, Ordering::Relaxed);
        }
        let at_rest = step.qd.iter().all(|v| *v == 0.0);
        state.elapsed_s += state.dt;
        let gripper = self
            .gripper
            .state(self.backend.gripper_output(), state.elapsed_s);
        // Until the controller has reported a state there is no pose to publish (an
        // RTDE backend's joints read zero then: its FK is not where the arm is).
        let due =
            state.tick.is_multiple_of(state.publish_every) || (sensed.shutting_down && at_rest);
        if due && measured.known {
            state.seq += 1;
            let mut f = StateFlags::empty();
            if watchdog_fired {
                f |= StateFlags::WATCHDOG;
            }
            if measured.refused.is_some() {
                f |= StateFlags::MOTION_REFUSED;
            }
            if step.limited {
                f |= StateFlags::LIMITED;
            }
            publish(&RobotState {
                header: Header {
                    stream_id: self.stream_id,
                    seq: state.seq,
                    stamp_ns: now.wall_ns,
                },
                position: step.position.to_array3(),
                orientation: step.orientation,
                linear_velocity: step.linear_velocity.to_array3(),
                angular_velocity: step.angular_velocity,
                joints: measured.q,
                flags: f,
                last_command_seq: last_seq,
                gripper,
            });
            report.gripper.state.store(gripper as u8, Ordering::Relaxed);
            report
                .manipulability_bits
                .store(step.manipulability.to_bits(), Ordering::Relaxed);
            let slider = self.backend.speed_slider().unwrap_or(f64::NAN);
            report
                .speed_slider_bits
                .store(slider.to_bits(), Ordering::Relaxed);
        }
        if sensed.shutting_down && at_rest {
            return Tick::Done;
        }
        state.tick += 1;
        report.ticks.store(state.tick, Ordering::Relaxed);
        Tick::Continue
    }
}
