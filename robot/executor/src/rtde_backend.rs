//! The `rtde` backend: a real UR controller (or the simulator). A connection thread
//! keeps an RTDE session, uploads the control program and keeps the latest joint
//! state and safety words; the control loop reads that state and writes joint
//! velocities into the program's input registers. A gripper on a tool digital output
//! is set in the same input package (`tool_digital_output_mask` /
//! `tool_digital_output`) and read back from `actual_digital_output_bits`.

use crate::backend::{ArmBackend, BackendError, Measured, Refusal};
use crate::config::{RtdeConfig, ToolOutput};
use convey_arm::{Chain, DOF, Joints};
use convey_ur_protocol::client::{ControllerVersion, Recipe, RtdeClient};
use convey_ur_protocol::control_program::{self as program, ControlProgram};
use convey_ur_protocol::protocol::{self, DATA_PACKAGE, ProtocolError, Reader, Value};
use std::io::Write;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, Ordering};
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

const OUTPUTS: [&str; 12] = [
    "timestamp",
    "actual_q",
    "actual_qd",
    "robot_mode",
    "safety_mode",
    "safety_status_bits",
    "runtime_state",
    "robot_status_bits",
    "output_int_register_24",
    "actual_TCP_pose",
    "target_speed_fraction",
    "actual_digital_output_bits",
];

/// The tool digital outputs' place in `actual_digital_output_bits` (0–7 standard,
/// 8–15 configurable, 16–17 tool).
const TOOL_OUTPUT_BIT: u32 = 16;

/// The controller state the executor needs, decoded from each data package.
#[derive(Clone, Copy, Debug, Default)]
struct ControllerState {
    q: Joints,
    qd: Joints,
    robot_mode: i32,
    safety_mode: i32,
    safety_bits: u32,
    runtime_state: u32,
    status_bits: u32,
    program_state: i32,
    /// The controller's own TCP position (m), to cross-check our kinematics.
    tcp: [f64; 3],
    /// The speed slider (0–1): the controller scales the arm's motion by it.
    speed_slider: Option<f64>,
    /// The digital outputs as the controller reports them.
    digital_outputs: Option<u64>,
    received: Option<Instant>,
}

const ROBOT_MODE_RUNNING: i32 = 7;
const RUNTIME_PLAYING: u32 = 2;

impl ControllerState {
    fn refusal(&self, now: Instant, freshness: Duration) -> Option<Refusal> {
        let fresh = self
            .received
            .is_some_and(|t| now.duration_since(t) < freshness);
        if !fresh {
            return Some(Refusal::Disconnected);
        }
        let bits = self.safety_bits;
        if self.safety_mode == 3 || bits & (1 << 2) != 0 {
            return Some(Refusal::ProtectiveStop);
        }
        if matches!(self.safety_mode, 6 | 7) || bits & (0b111 << 5) != 0 {
            return Some(Refusal::EmergencyStop);
        }
        if self.safety_mode == 5 || bits & (1 << 4) != 0 {
            return Some(Refusal::SafeguardStop);
        }
        if matches!(self.safety_mode, 8 | 9) || bits & (0b11 << 8) != 0 {
            return Some(Refusal::SafetyFault);
        }
        if self.robot_mode != ROBOT_MODE_RUNNING {
            return Some(Refusal::NotRunning);
        }
        if !self.program_running() {
            return Some(Refusal::ProgramStopped);
        }
        None
    }

    fn program_running(&self) -> bool {
        const PROGRAM_RUNNING_BIT: u32 = 1 << 1;
        self.runtime_state == RUNTIME_PLAYING
            && self.status_bits & PROGRAM_RUNNING_BIT != 0
            && self.program_state == program::STATE_RUNNING
    }

    fn safe_to_start(&self) -> bool {
        self.safety_mode == 1 && self.robot_mode == ROBOT_MODE_RUNNING
    }
}

struct Shared {
    state: Mutex<ControllerState>,
    /// The session's socket and input recipe id, while connected.
    writer: Mutex<Option<(TcpStream, u8)>>,
    stop: AtomicBool,
}

/// A UR controller over RTDE, with convey's control program on it.
pub struct RtdeArm {
    shared: Arc<Shared>,
    freshness: Duration,
    /// The speed slider as of the last `read` (no second lock per tick).
    speed_slider: Option<f64>,
    /// The gripper's tool output, its commanded level (close: true) and its
    /// read-back as of the last `read`.
    gripper: Option<ToolOutput>,
    gripper_close: bool,
    gripper_read_back: Option<bool>,
    beat: i32,
    package: Vec<u8>,
    payload: Vec<u8>,
    thread: Option<std::thread::JoinHandle<()>>,
}

impl RtdeArm {
    /// Connects (and keeps reconnecting) in the background. Fails only if the
    /// controller address does not resolve.
    pub fn start(
        config: &RtdeConfig,
        chain: &Chain,
        gripper: Option<ToolOutput>,
    ) -> anyhow::Result<RtdeArm> {
        let resolve = |port: u16| -> anyhow::Result<SocketAddr> {
            (config.host.as_str(), port)
                .to_socket_addrs()?
                .next()
                .ok_or_else(|| anyhow::anyhow!("{} does not resolve", config.host))
        };
        let link = Link {
            chain: chain.clone(),
            rtde: resolve(config.rtde_port)?,
            script: resolve(config.script_port)?,
            dashboard: resolve(config.dashboard_port)?,
            program: ControlProgram {
                timeout_s: config.program_timeout_ms / 1000.0,
                acceleration: config.speedj_acceleration,
            },
            timeout: Duration::from_secs_f64(config.connect_timeout_ms / 1000.0),
            gripper,
        };
        let shared = Arc::new(Shared {
            state: Mutex::new(ControllerState::default()),
            writer: Mutex::new(None),
            stop: AtomicBool::new(false),
        });
        let thread_shared = shared.clone();
        let thread = std::thread::Builder::new()
            .name("rtde".into())
            .spawn(move || link.run(&thread_shared))?;
        Ok(RtdeArm {
            shared,
            // A CB3 streams at 125 Hz: allow a few missed packages.
            freshness: Duration::from_millis(50),
            speed_slider: None,
            gripper,
            gripper_close: false,
            gripper_read_back: None,
            beat: 0,
            package: Vec::with_capacity(128),
            payload: Vec::with_capacity(128),
            thread: Some(thread),
        })
    }

    fn send_inputs(&mut self, mode: i32, qd: &Joints) -> Result<(), BackendError> {
        let Ok(mut writer) = self.shared.writer.lock() else {
            return Err(BackendError::WriterLost);
        };
        let Some((stream, recipe)) = writer.as_mut() else {
            return Err(BackendError::NotConnected);
        };
        self.beat = self.beat.wrapping_add(1);
        self.payload.clear();
        self.payload.push(*recipe);
        Value::Int32(self.beat).encode(&mut self.payload);
        Value::Int32(mode).encode(&mut self.payload);
        for v in qd {
            Value::Double(*v).encode(&mut self.payload);
        }
        if let Some(tool) = self.gripper {
            let bit = 1u8 << tool.pin;
            let high = self.gripper_close == tool.close_level;
            Value::Uint8(bit).encode(&mut self.payload);
            Value::Uint8(if high { bit } else { 0 }).encode(&mut self.payload);
        }
        protocol::frame(DATA_PACKAGE, &self.payload, &mut self.package);
        stream.write_all(&self.package)?;
        Ok(())
    }
}

impl ArmBackend for RtdeArm {
    fn name(&self) -> &'static str {
        "rtde"
    }

    fn read(&mut self) -> Measured {
        let state = self.shared.state.lock().map(|s| *s).unwrap_or_default();
        self.speed_slider = state.speed_slider;
        self.gripper_read_back = self.gripper.zip(state.digital_outputs).map(|(tool, bits)| {
            let high = bits & (1 << (TOOL_OUTPUT_BIT + u32::from(tool.pin))) != 0;
            high == tool.close_level
        });
        Measured {
            q: state.q,
            qd: state.qd,
            refused: state.refusal(Instant::now(), self.freshness),
            known: state.received.is_some(),
        }
    }

    fn command(&mut self, qd: &Joints, _dt: f64) -> Result<(), BackendError> {
        self.send_inputs(program::MODE_FOLLOW, qd)
    }

    fn speed_slider(&self) -> Option<f64> {
        self.speed_slider
    }

    fn set_gripper(&mut self, close: bool) {
        self.gripper_close = close;
    }

    fn gripper_output(&self) -> Option<bool> {
        self.gripper_read_back
    }

    fn finish(&mut self) {
        if let Err(e) = self.send_inputs(program::MODE_STOP, &[0.0; DOF]) {
            tracing::warn!("could not ask the control program to stop: {e}");
        }
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Ok(mut w) = self.shared.writer.lock()
            && let Some((stream, _)) = w.take()
        {
            let _ = stream.shutdown(std::net::Shutdown::Both);
        }
        if let Some(t) = self.thread.take() {
            let _ = t.join();
        }
    }
}

struct Link {
    /// Our model of the arm, checked against the controller's TCP at connect.
    chain: Chain,
    rtde: SocketAddr,
    script: SocketAddr,
    dashboard: SocketAddr,
    program: ControlProgram,
    timeout: Duration,
    /// A gripper's tool output, set through the input recipe.
    gripper: Option<ToolOutput>,
}

impl Link {
    fn run(&self, shared: &Shared) {
        let mut warned = false;
        while !shared.stop.load(Ordering::Relaxed) {
            let mut streamed = false;
            match self.session(shared, &mut streamed) {
                Ok(()) => {}
                Err(e) if shared.stop.load(Ordering::Relaxed) => {
                    tracing::debug!("rtde session ended: {e}")
                }
                Err(e) if streamed => {
                    tracing::warn!("lost the UR controller at {}: {e}; reconnecting", self.rtde);
                    warned = false;
                }
                Err(e) if !warned => {
                    tracing::warn!("UR controller at {}: {e}; retrying every second", self.rtde);
                    warned = true;
                }
                Err(e) => tracing::debug!("UR controller at {}: {e}", self.rtde),
            }
            if let Ok(mut w) = shared.writer.lock() {
                *w = None;
            }
            std::thread::sleep(Duration::from_secs(1));
        }
    }

    fn session(&self, shared: &Shared, streamed: &mut bool) -> Result<(), ProtocolError> {
        let mut client = RtdeClient::connect(self.rtde, self.timeout)?;
        client.negotiate_protocol_version()?;
        let version: ControllerVersion = client.controller_version()?;
        let frequency = version.max_frequency();
        let outputs = client.setup_outputs(frequency, &OUTPUTS)?;
        let mut inputs = vec![
            format!("input_int_register_{}", program::HEARTBEAT_REGISTER),
            format!("input_int_register_{}", program::MODE_REGISTER),
        ];
        inputs.extend(
            (0..DOF).map(|i| format!("input_double_register_{}", program::VELOCITY_REGISTERS + i)),
        );
        if self.gripper.is_some() {
            inputs.extend([
                "tool_digital_output_mask".into(),
                "tool_digital_output".into(),
            ]);
        }
        let input_names: Vec<&str> = inputs.iter().map(String::as_str).collect();
        let input_recipe = client.setup_inputs(&input_names)?;
        convey_ur_protocol::dashboard::report(self.dashboard, self.timeout);
        client.start()?;
        *streamed = true;
        tracing::info!(
            "UR controller {} (URControl {version}) streaming at {frequency} Hz",
            self.rtde
        );
        if let Ok(mut w) = shared.writer.lock() {
            *w = Some((client.stream().try_clone()?, input_recipe.id));
        }
        let mut last_upload: Option<Instant> = None;
        let mut model_checked = false;
        while !shared.stop.load(Ordering::Relaxed) {
            let (id, payload) = client.receive()?;
            if id != outputs.id {
                continue;
            }
            let state = decode_state(&outputs, payload)?;
            if !model_checked {
                model_checked = true;
                self.check_model(&state);
            }
            if let Ok(mut s) = shared.state.lock() {
                *s = state;
            }
            // (Re)start the program whenever the controller can run it: at
            // connect, after its timeout, after a protective stop was cleared.
            let due = last_upload.is_none_or(|t| t.elapsed() > Duration::from_secs(2));
            if !state.program_running() && state.safe_to_start() && due {
                last_upload = Some(Instant::now());
                match self.upload() {
                    Ok(()) => tracing::info!("control program sent to {}", self.script),
                    Err(e) => {
                        tracing::warn!("could not send the control program to {}: {e}", self.script)
                    }
                }
            }
        }
        Ok(())
    }

    /// Warns when our forward kinematics disagree with the controller's TCP: the
    /// wrong arm model, or a TCP offset set on the pendant (convey commands the flange).
    fn check_model(&self, state: &ControllerState) {
        let flange = self.chain.forward(&state.q).tip.translation.vector;
        let tcp = nalgebra::Vector3::from(state.tcp);
        let error = (flange - tcp).norm();
        if error > 0.005 {
            tracing::warn!(
                "the controller's TCP is {:.1} mm from our model's flange: check `arm` in the config \
                 and that the pendant's TCP offset is zero",
                error * 1e3
            );
        }
    }

    fn upload(&self) -> std::io::Result<()> {
        let mut stream = TcpStream::connect_timeout(&self.script, self.timeout)?;
        stream.set_write_timeout(Some(self.timeout))?;
        stream.write_all(self.program.script().as_bytes())?;
        stream.flush()
    }
}

fn decode_state(recipe: &Recipe, payload: &[u8]) -> Result<ControllerState, ProtocolError> {
    let mut r = Reader::new(DATA_PACKAGE, payload);
    let mut s = ControllerState {
        received: Some(Instant::now()),
        ..Default::default()
    };
    for (name, t) in recipe.names.iter().zip(&recipe.types) {
        let value = Value::decode(*t, &mut r)?;
        match (name.as_str(), value) {
            ("actual_q", Value::Vector6d(v)) => s.q = v,
            ("actual_qd", Value::Vector6d(v)) => s.qd = v,
            ("robot_mode", Value::Int32(v)) => s.robot_mode = v,
            ("safety_mode", Value::Int32(v)) => s.safety_mode = v,
            ("safety_status_bits", Value::Uint32(v)) => s.safety_bits = v,
            ("runtime_state", Value::Uint32(v)) => s.runtime_state = v,
            ("robot_status_bits", Value::Uint32(v)) => s.status_bits = v,
            ("output_int_register_24", Value::Int32(v)) => s.program_state = v,
            ("actual_TCP_pose", Value::Vector6d(v)) => s.tcp = [v[0], v[1], v[2]],
            ("target_speed_fraction", Value::Double(v)) if (0.0..=1.0).contains(&v) => {
                s.speed_slider = Some(v)
            }
            ("actual_digital_output_bits", Value::Uint64(v)) => s.digital_outputs = Some(v),
            _ => {}
        }
    }
    if !s.q.iter().chain(&s.qd).all(|v| v.is_finite()) {
        return Err(ProtocolError::Refused(
            "the controller sent non-finite joint values".into(),
        ));
    }
    Ok(s)
}
