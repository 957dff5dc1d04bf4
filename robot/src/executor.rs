//! The control loop: at a fixed rate, take the gate's target (or rest), apply the
//! Cartesian limits, step the backend, publish the robot state. On shutdown it brings
//! the arm to rest before returning.

use crate::backend::ArmBackend;
use crate::command_gate::{CommandGate, Target};
use crate::limits::CartesianLimits;
use convey_common::Vector;
use convey_common::node::Pacer;
use convey_common::wire::{self, Header, RobotState, flags};
use std::sync::Arc;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::{Duration, Instant};

pub struct Executor {
    pub backend: Box<dyn ArmBackend>,
    pub gate: Arc<CommandGate>,
    pub limits: CartesianLimits,
    pub rate_hz: f64,
    pub state_rate_hz: f64,
    pub session: u32,
}

/// Requests from other threads to the control loop.
#[derive(Default)]
pub struct Requests {
    pub shutdown: AtomicBool,
    pub home: AtomicBool,
}

impl Executor {
    /// Runs until `requests.shutdown`, calling `publish` with each robot state.
    pub fn run(mut self, requests: &Requests, mut publish: impl FnMut(&RobotState)) {
        let dt = 1.0 / self.rate_hz;
        let mut pacer = Pacer::new(Duration::from_secs_f64(dt));
        let publish_every = (self.rate_hz / self.state_rate_hz).round().max(1.0) as u64;
        let mut velocity = Vector::zeros(3);
        let mut tick: u64 = 0;
        let mut seq: u64 = 0;
        loop {
            let now = Instant::now();
            let shutting_down = requests.shutdown.load(Ordering::Relaxed);
            let state = self.backend.state();
            let (target, watchdog, last_seq) = match self.gate.target(now) {
                _ if shutting_down || state.motion_refused => (Vector::zeros(3), false, 0),
                Target::Follow { velocity, seq } => (velocity, false, seq),
                Target::Rest { watchdog, last_seq } => (Vector::zeros(3), watchdog, last_seq),
            };
            let stopping = target.norm() == 0.0;
            let (applied, limited) =
                self.limits
                    .apply(target, velocity, state.position, dt, stopping);
            velocity = applied;
            let state = self.backend.step(velocity, dt);
            if requests.home.load(Ordering::Relaxed) && velocity.norm() == 0.0 {
                match self.backend.home() {
                    Ok(()) => tracing::info!("{} arm homed", self.backend.name()),
                    Err(e) => tracing::warn!("home refused: {e}"),
                }
                requests.home.store(false, Ordering::Relaxed);
            }
            if tick.is_multiple_of(publish_every) || (shutting_down && velocity.norm() == 0.0) {
                seq += 1;
                let mut f = 0;
                if watchdog {
                    f |= flags::WATCHDOG;
                }
                if state.motion_refused {
                    f |= flags::MOTION_REFUSED;
                }
                if limited {
                    f |= flags::LIMITED;
                }
                let p = state.position;
                let v = state.velocity;
                publish(&RobotState {
                    header: Header {
                        session: self.session,
                        seq,
                        stamp_ns: wire::now_ns(),
                    },
                    position: [p.get(0), p.get(1), p.get(2)],
                    velocity: [v.get(0), v.get(1), v.get(2)],
                    joints: state.joints,
                    flags: f,
                    last_command_seq: last_seq,
                });
            }
            if shutting_down && velocity.norm() == 0.0 {
                return;
            }
            tick += 1;
            pacer.wait();
        }
    }
}
