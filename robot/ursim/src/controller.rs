//! The simulated UR controller: a kinematic UR10 stepped at the controller rate
//! (125 Hz CB3, 500 Hz e-Series), its modes and safety words, the RTDE registers,
//! and the programs it knows how to run. It does not interpret URScript: it
//! recognises the register protocols of convey's control program and of ur-rtde's
//! control script, and executes the motion they would command.

use convey_arm::{ArmModel, Chain, DOF, Joints};
use convey_ur_protocol::client::ControllerVersion;
use convey_ur_protocol::control_program::{self as convey, ControlProgram};
use convey_ur_protocol::protocol::Value;
use convey_ur_protocol::variables;

pub const REGISTERS: usize = 48;

/// ur-rtde's command ids on `input_int_register_0` and its answers on
/// `output_int_register_0`.
mod ur_rtde {
    pub const NO_COMMAND: i32 = 0;
    pub const SPEEDJ: i32 = 9;
    pub const SERVOJ: i32 = 11;
    pub const SPEED_STOP: i32 = 15;
    pub const STOPJ: i32 = 34;
    pub const STOP_SCRIPT: i32 = 255;
    pub const READY: i32 = 1;
    pub const DONE: i32 = 2;
    /// The script's marker line.
    pub const PROGRAM_LINE: &str = "def rtde_control():";
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum Program {
    Convey {
        program: ControlProgram,
        last_beat: i32,
        silent: f64,
        /// Set once the program decided to stop (stopj, then halt).
        halting: bool,
    },
    UrRtde {
        last_command: i32,
        motion: UrRtdeMotion,
    },
}

#[derive(Clone, Copy, Debug, PartialEq)]
enum UrRtdeMotion {
    Idle,
    Speed { qd: Joints, acceleration: f64 },
    Servo { q: Joints },
    Stop { acceleration: f64 },
}

pub const ROBOT_MODE_RUNNING: i32 = 7;
pub const SAFETY_NORMAL: i32 = 1;
pub const SAFETY_PROTECTIVE_STOP: i32 = 3;
pub const RUNTIME_STOPPED: u32 = 1;
pub const RUNTIME_PLAYING: u32 = 2;

pub struct Controller {
    pub arm: ArmModel,
    chain: Chain,
    pub step_time: f64,
    pub time: f64,
    pub q: Joints,
    pub qd: Joints,
    pub robot_mode: i32,
    pub safety_mode: i32,
    program: Option<Program>,
    pub program_name: String,
    pub in_int: [i32; REGISTERS],
    pub in_double: [f64; REGISTERS],
    pub in_bits: u64,
    pub out_int: [i32; REGISTERS],
    pub out_double: [f64; REGISTERS],
    pub out_bits: u64,
    /// The speed slider (`target_speed_fraction`, 0–1), set on a real arm at the
    /// teach pendant or over RTDE (`speed_slider_mask` = 1 with
    /// `speed_slider_fraction`). Reported, not applied: the simulated arm moves at
    /// the commanded speed whatever the slider says.
    pub speed_slider: f64,
    speed_slider_mask: u32,
    /// The digital outputs (`actual_digital_output_bits`: 0–7 standard, 8–15
    /// configurable, 16–17 tool), set over RTDE with a mask and a value per group. A
    /// gripper on a tool output is simulated by this read-back alone.
    pub digital_outputs: u64,
    /// Each group's latest mask (standard, configurable, tool).
    output_masks: [u8; 3],
    /// ur-rtde command ids this simulator does not execute, reported once each.
    unsupported_reported: Vec<i32>,
    /// Until when the RTDE connections read nothing (`simulate input stall` on the
    /// dashboard): a controller whose socket fills, for the executor's tests.
    pub input_stall_until: Option<std::time::Instant>,
}

impl Controller {
    pub fn new(arm: ArmModel, chain: Chain, q: Joints) -> Controller {
        Controller {
            arm,
            chain,
            step_time: 1.0 / arm.rtde_frequency(),
            time: 0.0,
            q,
            qd: [0.0; DOF],
            robot_mode: ROBOT_MODE_RUNNING,
            safety_mode: SAFETY_NORMAL,
            program: None,
            program_name: String::new(),
            in_int: [0; REGISTERS],
            in_double: [0.0; REGISTERS],
            in_bits: 0,
            out_int: [0; REGISTERS],
            out_double: [0.0; REGISTERS],
            out_bits: 0,
            speed_slider: 1.0,
            speed_slider_mask: 0,
            digital_outputs: 0,
            output_masks: [0; 3],
            unsupported_reported: Vec::new(),
            input_stall_until: None,
        }
    }

    pub fn version(&self) -> ControllerVersion {
        match self.arm {
            ArmModel::Ur10 => ControllerVersion {
                major: 3,
                minor: 15,
                bugfix: 7,
                build: 106331,
            },
            ArmModel::Ur10e => ControllerVersion {
                major: 5,
                minor: 12,
                bugfix: 2,
                build: 1101534,
            },
        }
    }

    pub fn runtime_state(&self) -> u32 {
        if self.program.is_some() {
            RUNTIME_PLAYING
        } else {
            RUNTIME_STOPPED
        }
    }

    pub fn safety_status_bits(&self) -> u32 {
        match self.safety_mode {
            SAFETY_PROTECTIVE_STOP => 1 << 2,
            _ => 1,
        }
    }

    pub fn robot_status_bits(&self) -> u32 {
        let power = (self.robot_mode >= 4) as u32;
        let running = (self.program.is_some() as u32) << 1;
        power | running
    }

    /// A script arrived on a script port. Returns what happened, for the log.
    pub fn load_program(&mut self, script: &str) -> String {
        if self.safety_mode != SAFETY_NORMAL || self.robot_mode != ROBOT_MODE_RUNNING {
            return "program refused: the robot is not running normally (clear the stop first)"
                .into();
        }
        if let Some(program) = ControlProgram::recognise(script) {
            self.program = Some(Program::Convey {
                program,
                last_beat: self.in_int[convey::HEARTBEAT_REGISTER],
                silent: 0.0,
                halting: false,
            });
            self.program_name = convey::PROGRAM_NAME.into();
            self.out_int[convey::STATE_REGISTER] = convey::STATE_RUNNING;
            return format!(
                "running {} (timeout {} s, acceleration {} rad/s²)",
                convey::PROGRAM_NAME,
                program.timeout_s,
                program.acceleration
            );
        }
        if script
            .lines()
            .any(|l| l.trim_end() == ur_rtde::PROGRAM_LINE)
        {
            self.program = Some(Program::UrRtde {
                last_command: ur_rtde::NO_COMMAND,
                motion: UrRtdeMotion::Idle,
            });
            self.program_name = "rtde_control".into();
            self.out_int[0] = ur_rtde::READY;
            return "running ur-rtde's rtde_control".into();
        }
        // A controller would stop the running program and run this one; we cannot
        // run it, so the arm is left at rest with no program.
        let first = script.lines().find(|l| !l.trim().is_empty()).unwrap_or("");
        let replaced = self.program.take().is_some();
        format!(
            "program not simulated (only convey_control and ur-rtde's rtde_control are): {first:?}{}",
            if replaced {
                "; the running program was stopped, as a controller replaces it"
            } else {
                ""
            }
        )
    }

    /// Dashboard `stop`.
    pub fn stop_program(&mut self) {
        self.program = None;
    }

    pub fn protective_stop(&mut self) {
        self.safety_mode = SAFETY_PROTECTIVE_STOP;
        self.program = None;
    }

    pub fn unlock_protective_stop(&mut self) -> bool {
        if self.safety_mode == SAFETY_PROTECTIVE_STOP {
            self.safety_mode = SAFETY_NORMAL;
            true
        } else {
            false
        }
    }

    /// One controller step.
    pub fn step(&mut self) -> Option<String> {
        let dt = self.step_time;
        self.time += dt;
        let mut event = None;
        let mut target = [0.0; DOF];
        // A protective stop brakes hard (category 2: controlled, then held).
        let mut acceleration = 40.0;
        let mut servo: Option<Joints> = None;
        match &mut self.program {
            None => {}
            Some(Program::Convey {
                program,
                last_beat,
                silent,
                halting,
            }) => {
                acceleration = program.acceleration;
                if !*halting {
                    let beat = self.in_int[convey::HEARTBEAT_REGISTER];
                    if beat != *last_beat {
                        *last_beat = beat;
                        *silent = 0.0;
                    } else {
                        *silent += dt;
                    }
                    if *silent > program.timeout_s {
                        *halting = true;
                        self.out_int[convey::STATE_REGISTER] = convey::STATE_TIMED_OUT;
                        event = Some(format!(
                            "{}: no command within the timeout, arm stopped",
                            convey::PROGRAM_NAME
                        ));
                    } else if self.in_int[convey::MODE_REGISTER] == convey::MODE_STOP {
                        *halting = true;
                        self.out_int[convey::STATE_REGISTER] = convey::STATE_STOPPED;
                        event = Some(format!("{}: stopped on request", convey::PROGRAM_NAME));
                    } else {
                        target.copy_from_slice(
                            &self.in_double
                                [convey::VELOCITY_REGISTERS..convey::VELOCITY_REGISTERS + DOF],
                        );
                    }
                }
                if *halting && self.qd.iter().all(|v| *v == 0.0) {
                    self.program = None;
                }
            }
            Some(Program::UrRtde {
                last_command,
                motion,
            }) => {
                let command = self.in_int[0];
                if command != *last_command {
                    *last_command = command;
                    let d = &self.in_double;
                    match command {
                        ur_rtde::NO_COMMAND => self.out_int[0] = ur_rtde::READY,
                        ur_rtde::SPEEDJ => {
                            let mut qd = [0.0; DOF];
                            qd.copy_from_slice(&d[..DOF]);
                            *motion = UrRtdeMotion::Speed {
                                qd,
                                acceleration: d[6],
                            };
                        }
                        ur_rtde::SERVOJ => {
                            let mut q = [0.0; DOF];
                            q.copy_from_slice(&d[..DOF]);
                            *motion = UrRtdeMotion::Servo { q };
                        }
                        ur_rtde::STOPJ | ur_rtde::SPEED_STOP => {
                            *motion = UrRtdeMotion::Stop { acceleration: d[0] };
                            self.out_int[0] = ur_rtde::DONE;
                        }
                        ur_rtde::STOP_SCRIPT => {
                            self.program = None;
                            self.out_int[0] = 0;
                            return Some("rtde_control: script stopped by the client".into());
                        }
                        other => {
                            self.out_int[0] = ur_rtde::DONE;
                            if !self.unsupported_reported.contains(&other) {
                                self.unsupported_reported.push(other);
                                event = Some(format!(
                                    "rtde_control: command {other} is not simulated; answered done"
                                ));
                            }
                        }
                    }
                }
                match *motion {
                    UrRtdeMotion::Idle => {}
                    UrRtdeMotion::Speed {
                        qd,
                        acceleration: a,
                    } => {
                        target = qd;
                        acceleration = if a > 0.0 { a } else { 1.4 };
                    }
                    UrRtdeMotion::Servo { q } => servo = Some(q),
                    UrRtdeMotion::Stop { acceleration: a } => {
                        acceleration = if a > 0.0 { a } else { 2.0 }
                    }
                }
            }
        }
        for i in 0..DOF {
            let (lower, upper, max_speed) = {
                let spec = &self.chain.joints[i];
                (spec.lower, spec.upper, spec.max_speed)
            };
            let wanted = match servo {
                Some(q) if q[i].is_finite() => {
                    ((q[i] - self.q[i]) / dt).clamp(-max_speed, max_speed)
                }
                Some(_) => 0.0,
                None if target[i].is_finite() => target[i].clamp(-max_speed, max_speed),
                None => 0.0,
            };
            let change = (wanted - self.qd[i]).clamp(-acceleration * dt, acceleration * dt);
            self.qd[i] = if servo.is_some() {
                wanted
            } else {
                self.qd[i] + change
            };
            let next = self.q[i] + self.qd[i] * dt;
            if next < lower || next > upper {
                self.q[i] = next.clamp(lower, upper);
                self.qd = [0.0; DOF];
                self.protective_stop();
                return Some(format!(
                    "protective stop: joint {} reached its position limit",
                    self.chain.joints[i].name
                ));
            }
            self.q[i] = next;
        }
        event
    }

    /// The value of an RTDE output variable (zero for what the simulator does not model).
    pub fn output(&self, name: &str) -> Option<Value> {
        let t = variables::output_type(name)?;
        let frames = self.chain.forward(&self.q);
        let tcp = || {
            let p = frames.tip.translation.vector;
            let r = frames.tip.rotation.scaled_axis();
            [p.x, p.y, p.z, r.x, r.y, r.z]
        };
        let value = match name {
            "timestamp" => Value::Double(self.time),
            "actual_q" | "target_q" => Value::Vector6d(self.q),
            "actual_qd" | "target_qd" => Value::Vector6d(self.qd),
            "actual_TCP_pose" | "target_TCP_pose" => Value::Vector6d(tcp()),
            "actual_TCP_speed" | "target_TCP_speed" => {
                let j = self.chain.jacobian(&frames);
                let v = j * nalgebra::Vector6::from(self.qd);
                Value::Vector6d([v[0], v[1], v[2], v[3], v[4], v[5]])
            }
            "elbow_position" => {
                let e = frames.joint[2].translation.vector;
                Value::Vector3d([e.x, e.y, e.z])
            }
            "robot_mode" => Value::Int32(self.robot_mode),
            "safety_mode" | "safety_status" => Value::Int32(self.safety_mode),
            "safety_status_bits" => Value::Uint32(self.safety_status_bits()),
            "runtime_state" => Value::Uint32(self.runtime_state()),
            "robot_status_bits" => Value::Uint32(self.robot_status_bits()),
            "joint_mode" => Value::Vector6Int32([253; 6]),
            // No reduced mode is simulated, so the scaling is the slider's.
            "speed_scaling" | "target_speed_fraction" => Value::Double(self.speed_slider),
            "actual_main_voltage" | "actual_robot_voltage" => Value::Double(48.0),
            "actual_joint_voltage" => Value::Vector6d([48.0; 6]),
            "joint_temperatures" => Value::Vector6d([30.0; 6]),
            "tool_temperature" => Value::Double(30.0),
            "actual_digital_output_bits" => Value::Uint64(self.digital_outputs),
            _ => self.register(name).unwrap_or(Value::zero(t)),
        };
        Some(value)
    }

    fn register(&self, name: &str) -> Option<Value> {
        let output = name.starts_with("output_");
        if let Some(i) = variables::register_index(name, "int") {
            return Some(Value::Int32(if output {
                self.out_int[i]
            } else {
                self.in_int[i]
            }));
        }
        if let Some(i) = variables::register_index(name, "double") {
            return Some(Value::Double(if output {
                self.out_double[i]
            } else {
                self.in_double[i]
            }));
        }
        if let Some(i) = variables::register_index(name, "bit") {
            let bits = if output { self.out_bits } else { self.in_bits };
            return Some(Value::Bool(bits & (1 << (i - 64)) != 0));
        }
        None
    }

    /// A digital output group's mask or value: the value sets the masked outputs (the
    /// mask and the value of one package apply together whatever their order in the
    /// recipe: each write reapplies the group's latest value under its latest mask).
    fn set_digital_outputs(&mut self, name: &str, v: u8) {
        const GROUPS: [&str; 3] = ["standard", "configurable", "tool"];
        let Some((group, mask)) = GROUPS.iter().enumerate().find_map(|(i, g)| {
            let rest = name.strip_suffix("_digital_output_mask");
            if rest == Some(g) {
                return Some((i, true));
            }
            (name.strip_suffix("_digital_output") == Some(g)).then_some((i, false))
        }) else {
            return;
        };
        // Only two tool outputs exist.
        let width = if group == 2 { 0b11 } else { 0xff };
        let shift = 8 * group as u32;
        if mask {
            self.output_masks[group] = v & width;
        } else {
            let m = u64::from(self.output_masks[group]) << shift;
            self.digital_outputs = (self.digital_outputs & !m) | ((u64::from(v) << shift) & m);
        }
    }

    /// Writes an RTDE input variable (registers, the speed slider, digital outputs;
    /// other inputs are accepted and ignored).
    pub fn set_input(&mut self, name: &str, value: Value) {
        match (name, value) {
            ("speed_slider_mask", Value::Uint32(mask)) => {
                self.speed_slider_mask = mask;
                return;
            }
            ("speed_slider_fraction", Value::Double(fraction)) => {
                // Taken only with the mask set, and only a fraction the pendant could show.
                if self.speed_slider_mask & 1 != 0 && (0.0..=1.0).contains(&fraction) {
                    self.speed_slider = fraction;
                }
                return;
            }
            _ => {}
        }
        if let Value::Uint8(v) = value {
            self.set_digital_outputs(name, v);
            return;
        }
        match value {
            Value::Int32(v) => {
                if let Some(i) = variables::register_index(name, "int") {
                    self.in_int[i] = v;
                }
            }
            Value::Double(v) => {
                if let Some(i) = variables::register_index(name, "double") {
                    // A NaN on a register reaches the program as it is; the
                    // motion code treats non-finite targets as zero.
                    self.in_double[i] = v;
                }
            }
            Value::Bool(b) => {
                if let Some(i) = variables::register_index(name, "bit") {
                    let bit = 1u64 << (i - 64);
                    if b {
                        self.in_bits |= bit
                    } else {
                        self.in_bits &= !bit
                    }
                }
            }
            _ => {}
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn controller() -> Controller {
        let chain = ArmModel::Ur10e.chain().unwrap();
        Controller::new(
            ArmModel::Ur10e,
            chain,
            [0.0, -1.57, 1.57, -1.57, -1.57, 0.0],
        )
    }

    #[test]
    fn convey_program_follows_registers_and_stops_on_its_timeout() {
        let mut c = controller();
        let program = ControlProgram {
            timeout_s: 0.1,
            acceleration: 15.0,
        };
        assert!(c.load_program(&program.script()).starts_with("running"));
        c.in_double[24] = 0.5;
        for k in 0..100 {
            c.in_int[24] = k;
            c.step();
        }
        assert!((c.qd[0] - 0.5).abs() < 1e-12);
        // The executor goes silent: within timeout + braking the arm is at rest and
        // the program has ended.
        let mut steps = 0;
        while c.qd[0] != 0.0 || c.runtime_state() == RUNTIME_PLAYING {
            c.step();
            steps += 1;
            assert!(steps < 200);
        }
        let elapsed = steps as f64 * c.step_time;
        assert!(
            elapsed > 0.1 && elapsed < 0.1 + 0.5 / 15.0 + 0.01,
            "{elapsed}"
        );
        assert_eq!(c.out_int[24], convey::STATE_TIMED_OUT);
    }

    /// Tool output 0 set and cleared under its mask, read back at bit 16; a write
    /// without the mask changes nothing, and other groups are left alone.
    #[test]
    fn digital_outputs_follow_their_masks() {
        let mut c = controller();
        c.set_input("tool_digital_output", Value::Uint8(1));
        assert_eq!(c.digital_outputs, 0);
        c.set_input("tool_digital_output_mask", Value::Uint8(1));
        c.set_input("tool_digital_output", Value::Uint8(3));
        assert_eq!(
            c.output("actual_digital_output_bits"),
            Some(Value::Uint64(1 << 16))
        );
        c.set_input("standard_digital_output_mask", Value::Uint8(0x80));
        c.set_input("standard_digital_output", Value::Uint8(0xff));
        c.set_input("tool_digital_output", Value::Uint8(0));
        assert_eq!(c.digital_outputs, 0x80);
    }

    #[test]
    fn protective_stop_halts_and_refuses_programs_until_unlocked() {
        let mut c = controller();
        let program = ControlProgram {
            timeout_s: 0.1,
            acceleration: 15.0,
        }
        .script();
        c.load_program(&program);
        c.protective_stop();
        assert_eq!(c.runtime_state(), RUNTIME_STOPPED);
        assert!(c.load_program(&program).starts_with("program refused"));
        assert!(c.unlock_protective_stop());
        assert!(c.load_program(&program).starts_with("running"));
    }
}
