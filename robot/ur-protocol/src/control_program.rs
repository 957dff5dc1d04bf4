//! The URScript program the executor runs on the controller: it reads joint
//! velocities and a heartbeat from input registers 24.. (the external-client range)
//! and runs `speedj` every control step. Its own read timeout is the controller-side
//! fail-safe: no new heartbeat for `timeout_s` and it calls `stopj` and halts, so a
//! dead or cut-off executor never leaves the arm moving.
//!
//! The register protocol, shared with the controller simulator:
//! - `input_int_register_24`: heartbeat, changed by every command;
//! - `input_int_register_25`: mode, 1 follow, 2 stop and end the program;
//! - `input_double_register_24..29`: joint velocities (rad/s);
//! - `output_int_register_24`: program state, 1 running, 2 stopped by its timeout,
//!   3 stopped on request.

/// The URScript program's name.
pub const PROGRAM_NAME: &str = "convey_control";
/// The input int register of the heartbeat.
pub const HEARTBEAT_REGISTER: usize = 24;
/// The input int register of the mode.
pub const MODE_REGISTER: usize = 25;
/// The first of six input double registers of the joint velocities.
pub const VELOCITY_REGISTERS: usize = 24;
/// The output int register of the program's state.
pub const STATE_REGISTER: usize = 24;

/// Mode: follow the joint velocities.
pub const MODE_FOLLOW: i32 = 1;
/// Mode: stop and end the program.
pub const MODE_STOP: i32 = 2;
/// State: running.
pub const STATE_RUNNING: i32 = 1;
/// State: stopped by its heartbeat timeout.
pub const STATE_TIMED_OUT: i32 = 2;
/// State: stopped on request.
pub const STATE_STOPPED: i32 = 3;

/// convey's control program with its parameters.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ControlProgram {
    /// Read timeout (s).
    pub timeout_s: f64,
    /// speedj / stopj acceleration (rad/s²).
    pub acceleration: f64,
}

impl ControlProgram {
    /// The URScript text sent to the secondary port.
    pub fn script(&self) -> String {
        let t = self.timeout_s;
        let a = self.acceleration;
        let velocities: Vec<String> = (0..6)
            .map(|i| format!("read_input_float_register({})", VELOCITY_REGISTERS + i))
            .collect();
        format!(
            "def {PROGRAM_NAME}():\n\
             \x20 global convey_timeout = {t:.4}\n\
             \x20 global convey_acceleration = {a:.4}\n\
             \x20 textmsg(\"{PROGRAM_NAME}: started\")\n\
             \x20 write_output_integer_register({STATE_REGISTER}, {STATE_RUNNING})\n\
             \x20 step = get_steptime()\n\
             \x20 last_beat = read_input_integer_register({HEARTBEAT_REGISTER})\n\
             \x20 silent = 0.0\n\
             \x20 while True:\n\
             \x20   beat = read_input_integer_register({HEARTBEAT_REGISTER})\n\
             \x20   if beat != last_beat:\n\
             \x20     last_beat = beat\n\
             \x20     silent = 0.0\n\
             \x20   else:\n\
             \x20     silent = silent + step\n\
             \x20   end\n\
             \x20   if silent > convey_timeout:\n\
             \x20     stopj(convey_acceleration)\n\
             \x20     write_output_integer_register({STATE_REGISTER}, {STATE_TIMED_OUT})\n\
             \x20     textmsg(\"{PROGRAM_NAME}: no command within the timeout, arm stopped\")\n\
             \x20     halt\n\
             \x20   end\n\
             \x20   if read_input_integer_register({MODE_REGISTER}) == {MODE_STOP}:\n\
             \x20     stopj(convey_acceleration)\n\
             \x20     write_output_integer_register({STATE_REGISTER}, {STATE_STOPPED})\n\
             \x20     halt\n\
             \x20   end\n\
             \x20   speedj([{}], convey_acceleration, step)\n\
             \x20 end\n\
             end\n",
            velocities.join(", ")
        )
    }

    /// Recognises this program in a script sent to the controller, with its
    /// parameters (what the simulator needs instead of interpreting URScript).
    pub fn recognise(script: &str) -> Option<ControlProgram> {
        if !script
            .lines()
            .any(|l| l.trim_end() == format!("def {PROGRAM_NAME}():"))
        {
            return None;
        }
        let value = |name: &str| -> Option<f64> {
            script.lines().find_map(|l| {
                let rest = l.trim().strip_prefix("global ")?.strip_prefix(name)?;
                rest.trim().strip_prefix('=')?.trim().parse().ok()
            })
        };
        let program = ControlProgram {
            timeout_s: value("convey_timeout")?,
            acceleration: value("convey_acceleration")?,
        };
        (program.timeout_s > 0.0 && program.acceleration > 0.0).then_some(program)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_script_is_a_program_and_is_recognised() {
        let p = ControlProgram {
            timeout_s: 0.1,
            acceleration: 15.0,
        };
        let s = p.script();
        assert!(s.starts_with("def convey_control():\n"));
        assert!(s.ends_with("end\n"));
        assert!(s.contains("stopj(convey_acceleration)"));
        assert_eq!(ControlProgram::recognise(&s), Some(p));
        assert_eq!(
            ControlProgram::recognise("def other():\n  halt\nend\n"),
            None
        );
    }
}
