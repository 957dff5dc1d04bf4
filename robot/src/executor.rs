//! The control loop: at a fixed rate, read the arm, take the gate's target (or rest,
//! or homing), run the control tick, command the backend, publish the robot state.
//! On shutdown it brings the arm to rest before returning.

use crate::arm_control::{ArmController, Goal};
use crate::backend::{ArmBackend, Refusal};
use crate::command_gate::{CommandGate, Target};
use convey_common::node::Pacer;
use convey_common::wire::{self, Header, RobotState, flags};
use std::sync::Arc;
use std::sync::Mutex;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::time::{Duration, Instant};

pub struct Executor {
    pub backend: Box<dyn ArmBackend>,
    pub controller: ArmController,
    pub gate: Arc<CommandGate>,
    pub rate_hz: f64,
    pub state_rate_hz: f64,
    pub session: u32,
    /// SCHED_FIFO priority for the control thread, if any.
    pub priority: Option<i32>,
}

/// Gives the calling thread SCHED_FIFO `priority`.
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
    pub shutdown: AtomicBool,
    pub home: AtomicBool,
}

/// What the loop reports to the status publisher.
#[derive(Default)]
pub struct LoopReport {
    pub ticks: AtomicU64,
    pub deadline_misses: AtomicU64,
    /// Worst lateness of a tick past its deadline (µs).
    pub worst_lateness_us: AtomicU64,
    pub backend_errors: AtomicU64,
    pub refusal: Mutex<Option<Refusal>>,
    pub manipulability: Mutex<f64>,
}

impl Executor {
    /// Runs until `requests.shutdown`, calling `publish` with each robot state.
    pub fn run(
        mut self,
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
        let dt = 1.0 / self.rate_hz;
        let mut pacer = Pacer::new(Duration::from_secs_f64(dt));
        let publish_every = (self.rate_hz / self.state_rate_hz).round().max(1.0) as u64;
        let mut tick: u64 = 0;
        let mut seq: u64 = 0;
        // The state at start-up (e.g. not yet connected) is not news; changes are.
        let mut last_refusal = self.backend.read().refused;
        if let Ok(mut slot) = report.refusal.lock() {
            *slot = last_refusal;
        }
        loop {
            let now = Instant::now();
            let shutting_down = requests.shutdown.load(Ordering::Relaxed);
            let measured = self.backend.read();
            let homing = requests.home.load(Ordering::Relaxed);
            let (goal, watchdog, last_seq) = match self.gate.target(now) {
                _ if shutting_down || measured.refused.is_some() => (Goal::Rest, false, 0),
                Target::Rest { watchdog, last_seq } if homing => (Goal::Home, watchdog, last_seq),
                Target::Follow { seq, .. } if homing => (Goal::Home, false, seq),
                Target::Follow { velocity, seq } => (Goal::Follow(velocity), false, seq),
                Target::Rest { watchdog, last_seq } => (Goal::Rest, watchdog, last_seq),
            };
            if measured.refused != last_refusal {
                match measured.refused {
                    Some(r) => tracing::warn!(
                        "{}: the controller refuses motion ({})",
                        self.backend.name(),
                        r.as_str()
                    ),
                    None => tracing::info!(
                        "{}: the controller accepts motion again",
                        self.backend.name()
                    ),
                }
                if let Ok(mut slot) = report.refusal.lock() {
                    *slot = measured.refused;
                }
                last_refusal = measured.refused;
            }
            let step = if measured.refused.is_some() {
                self.controller.reset_to(&measured);
                let mut step = self.controller.step(&measured, Goal::Rest, dt);
                step.qd = [0.0; 6];
                step
            } else {
                self.controller.step(&measured, goal, dt)
            };
            if let Err(e) = self.backend.command(&step.qd, dt) {
                report.backend_errors.fetch_add(1, Ordering::Relaxed);
                tracing::debug!("{}: command not sent: {e}", self.backend.name());
            }
            if homing && step.at_home {
                tracing::info!("{} arm homed", self.backend.name());
                requests.home.store(false, Ordering::Relaxed);
            }
            let at_rest = step.qd.iter().all(|v| *v == 0.0);
            if tick.is_multiple_of(publish_every) || (shutting_down && at_rest) {
                seq += 1;
                let mut f = 0;
                if watchdog {
                    f |= flags::WATCHDOG;
                }
                if measured.refused.is_some() {
                    f |= flags::MOTION_REFUSED;
                }
                if step.limited {
                    f |= flags::LIMITED;
                }
                let p = step.position;
                let v = step.velocity;
                publish(&RobotState {
                    header: Header {
                        session: self.session,
                        seq,
                        stamp_ns: wire::now_ns(),
                    },
                    position: [p.get(0), p.get(1), p.get(2)],
                    velocity: [v.get(0), v.get(1), v.get(2)],
                    joints: measured.q,
                    flags: f,
                    last_command_seq: last_seq,
                });
                if let Ok(mut m) = report.manipulability.try_lock() {
                    *m = step.manipulability;
                }
            }
            if shutting_down && at_rest {
                self.backend.finish();
                return;
            }
            tick += 1;
            report.ticks.store(tick, Ordering::Relaxed);
            let late = pacer.wait();
            if late > Duration::ZERO {
                report.deadline_misses.fetch_add(1, Ordering::Relaxed);
                report
                    .worst_lateness_us
                    .fetch_max(late.as_micros() as u64, Ordering::Relaxed);
            }
        }
    }
}
