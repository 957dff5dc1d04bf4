//! The `rtde` backend: a real UR controller (or the simulator). A connection thread
//! keeps an RTDE session, uploads the control program and hands each data package's
//! joint state and safety words to the control loop; the control loop hands the joint
//! velocities for the program's input registers to a writer thread, which sends them.
//! Both hand-offs are lock-free latest-value slots (triple buffers), so the control
//! thread takes no lock and never waits on the network: a controller that stops
//! reading its socket blocks only the writer, the loop reports it ("controller not
//! taking commands") and the program's own timeout stops the arm. A gripper on a tool
//! digital output is set in the same input package (`tool_digital_output_mask` /
//! `tool_digital_output`) and read back from `actual_digital_output_bits`.

use crate::backend::{ArmBackend, BackendError, Measured, Refusal};
use crate::config::{RtdeConfig, ToolOutput};
use convey_arm::{Chain, DOF, Joints};
use convey_ur_protocol::client::{ControllerVersion, Recipe, RtdeClient};
use convey_ur_protocol::control_program::{self as program, ControlProgram};
use convey_ur_protocol::protocol::{self, DATA_PACKAGE, ProtocolError, Reader, Value};
use std::io::Write;
use std::net::{SocketAddr, TcpStream, ToSocketAddrs};
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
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
    /// Why the controller will not move the arm now; `stalled`: it has not taken our
    /// last input package for a while.
    fn refusal(&self, now: Instant, freshness: Duration, stalled: bool) -> Option<Refusal> {
        let fresh = self
            .received
            .is_some_and(|t| now.duration_since(t) < freshness);
        if !fresh {
            return Some(Refusal::Disconnected);
        }
        if stalled {
            return Some(Refusal::CommandsStalled);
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

/// What the control thread and the two network threads share: flags and clocks only.
struct Shared {
    stop: AtomicBool,
    /// Whether a session streams (the control thread's "connected").
    connected: AtomicBool,
    /// The session's socket and input recipe id, for the writer (taken by the
    /// connection and writer threads, never by the control thread).
    session: Mutex<Option<(TcpStream, u8)>>,
    /// Bumped at each session's start and end, so the writer takes up the new socket.
    generation: AtomicU64,
    /// When the write in progress began (ns since `epoch`, plus one), 0 if none.
    writing_since: AtomicU64,
    epoch: Instant,
}

impl Shared {
    fn since_epoch(&self, at: Instant) -> u64 {
        at.saturating_duration_since(self.epoch).as_nanos() as u64 + 1
    }

    /// Whether a write has been waiting on the socket for longer than `limit`.
    fn stalled(&self, now: Instant, limit: Duration) -> bool {
        let since = self.writing_since.load(Ordering::Acquire);
        since != 0 && self.since_epoch(now).saturating_sub(since) > limit.as_nanos() as u64
    }
}

/// One input package's values, as the control thread hands them to the writer.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
struct Inputs {
    beat: i32,
    mode: i32,
    qd: Joints,
    /// The gripper's tool output: its bit and whether it is driven high.
    tool: Option<(u8, bool)>,
}

/// How much the kernel may queue toward the controller: about 0.1 s of input
/// packages at 500 Hz. More would only hold commands that are stale by the time a
/// slow controller reads them.
const SEND_BUFFER: usize = 4096;

/// A UR controller over RTDE, with convey's control program on it.
pub struct RtdeArm {
    shared: Arc<Shared>,
    freshness: Duration,
    /// The connection thread's latest controller state.
    state: triple_buffer::Output<ControllerState>,
    /// The latest input package's values, for the writer thread.
    inputs: triple_buffer::Input<Inputs>,
    /// The speed slider as of the last `read`.
    speed_slider: Option<f64>,
    /// The gripper's tool output, its commanded level (close: true) and its
    /// read-back as of the last `read`.
    gripper: Option<ToolOutput>,
    gripper_close: bool,
    gripper_read_back: Option<bool>,
    beat: i32,
    connection: Option<std::thread::JoinHandle<()>>,
    writer: Option<std::thread::JoinHandle<()>>,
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
            stop: AtomicBool::new(false),
            connected: AtomicBool::new(false),
            session: Mutex::new(None),
            generation: AtomicU64::new(0),
            writing_since: AtomicU64::new(0),
            epoch: Instant::now(),
        });
        let (state_in, state) = triple_buffer::triple_buffer(&ControllerState::default());
        let (inputs, inputs_out) = triple_buffer::triple_buffer(&Inputs::default());
        let thread_shared = shared.clone();
        let connection = std::thread::Builder::new()
            .name("rtde".into())
            .spawn(move || link.run(&thread_shared, state_in))?;
        let thread_shared = shared.clone();
        let writer = std::thread::Builder::new()
            .name("rtde-writer".into())
            .spawn(move || write_inputs(&thread_shared, inputs_out))?;
        Ok(RtdeArm {
            shared,
            // A CB3 streams at 125 Hz: allow a few missed packages.
            freshness: Duration::from_millis(50),
            state,
            inputs,
            speed_slider: None,
            gripper,
            gripper_close: false,
            gripper_read_back: None,
            beat: 0,
            connection: Some(connection),
            writer: Some(writer),
        })
    }

    /// Hands the next input package to the writer: no lock, no wait.
    fn send_inputs(&mut self, mode: i32, qd: &Joints) -> Result<(), BackendError> {
        if !self.shared.connected.load(Ordering::Acquire) {
            return Err(BackendError::NotConnected);
        }
        self.beat = self.beat.wrapping_add(1);
        let tool = self.gripper.map(|tool| {
            let bit = 1u8 << tool.pin;
            (bit, self.gripper_close == tool.close_level)
        });
        self.inputs.write(Inputs {
            beat: self.beat,
            mode,
            qd: *qd,
            tool,
        });
        if let Some(writer) = &self.writer {
            writer.thread().unpark();
        }
        if self.shared.stalled(Instant::now(), self.freshness) {
            return Err(BackendError::Stalled);
        }
        Ok(())
    }
}

/// The writer thread: sends the latest input package whenever the control thread
/// hands one over. A write that blocks (the controller stopped reading) blocks only
/// this thread, and the newest package is the next one sent.
fn write_inputs(shared: &Shared, mut inputs: triple_buffer::Output<Inputs>) {
    let mut socket: Option<(u64, TcpStream, u8)> = None;
    let mut payload = Vec::with_capacity(128);
    let mut package = Vec::with_capacity(128);
    while !shared.stop.load(Ordering::Relaxed) {
        if !inputs.updated() {
            std::thread::park_timeout(Duration::from_millis(100));
            continue;
        }
        let values = *inputs.read();
        let generation = shared.generation.load(Ordering::Acquire);
        if socket.as_ref().map(|(g, _, _)| *g) != Some(generation) {
            socket = shared.session.lock().ok().and_then(|session| {
                let (stream, recipe) = session.as_ref()?;
                Some((generation, stream.try_clone().ok()?, *recipe))
            });
        }
        let Some((_, stream, recipe)) = socket.as_mut() else {
            continue;
        };
        payload.clear();
        payload.push(*recipe);
        Value::Int32(values.beat).encode(&mut payload);
        Value::Int32(values.mode).encode(&mut payload);
        for v in values.qd {
            Value::Double(v).encode(&mut payload);
        }
        if let Some((bit, high)) = values.tool {
            Value::Uint8(bit).encode(&mut payload);
            Value::Uint8(if high { bit } else { 0 }).encode(&mut payload);
        }
        protocol::frame(DATA_PACKAGE, &payload, &mut package);
        shared
            .writing_since
            .store(shared.since_epoch(Instant::now()), Ordering::Release);
        let written = stream.write_all(&package);
        shared.writing_since.store(0, Ordering::Release);
        if let Err(e) = written {
            // The session is unusable: end it (the connection thread reconnects).
            tracing::warn!("the UR controller did not take an input package: {e}");
            let _ = stream.shutdown(std::net::Shutdown::Both);
            socket = None;
        }
    }
}

/// Caps the kernel's send queue of `stream` (see [`SEND_BUFFER`]).
fn limit_send_buffer(stream: &TcpStream) -> std::io::Result<()> {
    socket2::SockRef::from(stream).set_send_buffer_size(SEND_BUFFER)
}

impl ArmBackend for RtdeArm {
    fn name(&self) -> &'static str {
        "rtde"
    }

    fn read(&mut self) -> Measured {
        let state = *self.state.read();
        let now = Instant::now();
        let stalled = self.shared.stalled(now, self.freshness);
        self.speed_slider = state.speed_slider;
        self.gripper_read_back = self.gripper.zip(state.digital_outputs).map(|(tool, bits)| {
            let high = bits & (1 << (TOOL_OUTPUT_BIT + u32::from(tool.pin))) != 0;
            high == tool.close_level
        });
        Measured {
            q: state.q,
            qd: state.qd,
            refused: state.refusal(now, self.freshness, stalled),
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
        match self.send_inputs(program::MODE_STOP, &[0.0; DOF]) {
            Ok(()) => {
                // The writer sends it within a moment, unless the controller stalls.
                let asked = Instant::now();
                while !self.inputs.consumed()
                    || self.shared.writing_since.load(Ordering::Acquire) != 0
                {
                    if asked.elapsed() > self.freshness {
                        tracing::warn!(
                            "could not ask the control program to stop: the controller does not take commands"
                        );
                        break;
                    }
                    std::thread::sleep(Duration::from_millis(1));
                }
            }
            Err(e) => tracing::warn!("could not ask the control program to stop: {e}"),
        }
        self.shared.stop.store(true, Ordering::Relaxed);
        if let Ok(mut session) = self.shared.session.lock()
            && let Some((stream, _)) = session.take()
        {
            let _ = stream.shutdown(std::net::Shutdown::Both);
        }
        for thread in [self.writer.take(), self.connection.take()]
            .into_iter()
            .flatten()
        {
            thread.thread().unpark();
            let _ = thread.join();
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
    fn run(&self, shared: &Shared, mut state: triple_buffer::Input<ControllerState>) {
        let mut warned = false;
        while !shared.stop.load(Ordering::Relaxed) {
            let mut streamed = false;
            match self.session(shared, &mut state, &mut streamed) {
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
            shared.connected.store(false, Ordering::Release);
            if let Ok(mut session) = shared.session.lock() {
                *session = None;
            }
            shared.generation.fetch_add(1, Ordering::AcqRel);
            std::thread::sleep(Duration::from_secs(1));
        }
    }

    fn session(
        &self,
        shared: &Shared,
        state_out: &mut triple_buffer::Input<ControllerState>,
        streamed: &mut bool,
    ) -> Result<(), ProtocolError> {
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
        let writer = client.stream().try_clone()?;
        if let Err(e) = limit_send_buffer(&writer) {
            tracing::debug!("the controller socket keeps its send buffer: {e}");
        }
        if let Ok(mut session) = shared.session.lock() {
            *session = Some((writer, input_recipe.id));
        }
        shared.generation.fetch_add(1, Ordering::AcqRel);
        shared.connected.store(true, Ordering::Release);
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
            state_out.write(state);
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
