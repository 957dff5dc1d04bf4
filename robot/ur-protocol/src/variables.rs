//! The controller's RTDE variable names and types (UR's RTDE guide), for recipe
//! set-up: the simulator answers with these types, `NOT_FOUND` for anything else.

use super::protocol::DataType;

const OUTPUTS: &[(&str, DataType)] = &[
    ("timestamp", DataType::Double),
    ("target_q", DataType::Vector6d),
    ("target_qd", DataType::Vector6d),
    ("target_qdd", DataType::Vector6d),
    ("target_current", DataType::Vector6d),
    ("target_moment", DataType::Vector6d),
    ("actual_q", DataType::Vector6d),
    ("actual_qd", DataType::Vector6d),
    ("actual_qdd", DataType::Vector6d),
    ("actual_current", DataType::Vector6d),
    ("actual_current_as_torque", DataType::Vector6d),
    ("joint_control_output", DataType::Vector6d),
    ("actual_TCP_pose", DataType::Vector6d),
    ("actual_TCP_speed", DataType::Vector6d),
    ("actual_TCP_force", DataType::Vector6d),
    ("target_TCP_pose", DataType::Vector6d),
    ("target_TCP_speed", DataType::Vector6d),
    ("actual_digital_input_bits", DataType::Uint64),
    ("joint_temperatures", DataType::Vector6d),
    ("actual_execution_time", DataType::Double),
    ("robot_mode", DataType::Int32),
    ("joint_mode", DataType::Vector6Int32),
    ("safety_mode", DataType::Int32),
    ("safety_status", DataType::Int32),
    ("actual_tool_accelerometer", DataType::Vector3d),
    ("speed_scaling", DataType::Double),
    ("target_speed_fraction", DataType::Double),
    ("actual_momentum", DataType::Double),
    ("actual_main_voltage", DataType::Double),
    ("actual_robot_voltage", DataType::Double),
    ("actual_robot_current", DataType::Double),
    ("actual_joint_voltage", DataType::Vector6d),
    ("actual_digital_output_bits", DataType::Uint64),
    ("runtime_state", DataType::Uint32),
    ("elbow_position", DataType::Vector3d),
    ("elbow_velocity", DataType::Vector3d),
    ("robot_status_bits", DataType::Uint32),
    ("safety_status_bits", DataType::Uint32),
    ("analog_io_types", DataType::Uint32),
    ("standard_analog_input0", DataType::Double),
    ("standard_analog_input1", DataType::Double),
    ("standard_analog_output0", DataType::Double),
    ("standard_analog_output1", DataType::Double),
    ("io_current", DataType::Double),
    ("euromap67_input_bits", DataType::Uint32),
    ("euromap67_output_bits", DataType::Uint32),
    ("euromap67_24V_voltage", DataType::Double),
    ("euromap67_24V_current", DataType::Double),
    ("tool_mode", DataType::Uint32),
    ("tool_analog_input_types", DataType::Uint32),
    ("tool_analog_input0", DataType::Double),
    ("tool_analog_input1", DataType::Double),
    ("tool_output_voltage", DataType::Int32),
    ("tool_output_current", DataType::Double),
    ("tool_temperature", DataType::Double),
    ("tcp_force_scalar", DataType::Double),
    ("output_bit_registers0_to_31", DataType::Uint32),
    ("output_bit_registers32_to_63", DataType::Uint32),
    ("input_bit_registers0_to_31", DataType::Uint32),
    ("input_bit_registers32_to_63", DataType::Uint32),
    ("tool_output_mode", DataType::Uint8),
    ("tool_digital_output0_mode", DataType::Uint8),
    ("tool_digital_output1_mode", DataType::Uint8),
    ("payload", DataType::Double),
    ("payload_cog", DataType::Vector3d),
    ("payload_inertia", DataType::Vector6d),
    ("script_control_line", DataType::Uint32),
    ("ft_raw_wrench", DataType::Vector6d),
    ("joint_position_deviation_ratio", DataType::Double),
    ("collision_detection_ratio", DataType::Double),
];

/// Registers: int and double 0..47, bits 64..127, on both sides.
fn register(name: &str, prefix: &str) -> Option<DataType> {
    let kinds = [
        ("int_register_", DataType::Int32, 0..48),
        ("double_register_", DataType::Double, 0..48),
        ("bit_register_", DataType::Bool, 64..128),
    ];
    let rest = name.strip_prefix(prefix)?;
    kinds.into_iter().find_map(|(kind, t, range)| {
        let n: u32 = rest.strip_prefix(kind)?.parse().ok()?;
        range.contains(&n).then_some(t)
    })
}

/// The type of a controller output (what a client may ask to receive).
pub fn output_type(name: &str) -> Option<DataType> {
    OUTPUTS
        .iter()
        .find(|(n, _)| *n == name)
        .map(|(_, t)| *t)
        .or_else(|| register(name, "output_"))
        .or_else(|| register(name, "input_"))
}

/// The type of a controller input (what a client may write).
pub fn input_type(name: &str) -> Option<DataType> {
    match name {
        "speed_slider_mask" => Some(DataType::Uint32),
        "speed_slider_fraction" => Some(DataType::Double),
        "standard_digital_output_mask" | "standard_digital_output" => Some(DataType::Uint8),
        "configurable_digital_output_mask" | "configurable_digital_output" => Some(DataType::Uint8),
        "tool_digital_output_mask" | "tool_digital_output" => Some(DataType::Uint8),
        "standard_analog_output_mask" | "standard_analog_output_type" => Some(DataType::Uint8),
        "standard_analog_output_0" | "standard_analog_output_1" => Some(DataType::Double),
        "external_force_torque" => Some(DataType::Vector6d),
        _ => register(name, "input_"),
    }
}

/// Register index of `input_<kind>_register_<n>` / `output_...`.
pub fn register_index(name: &str, kind: &str) -> Option<usize> {
    let rest = name
        .strip_prefix("input_")
        .or_else(|| name.strip_prefix("output_"))?;
    rest.strip_prefix(kind)?
        .strip_prefix("_register_")?
        .parse()
        .ok()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn names_resolve_to_types() {
        assert_eq!(output_type("actual_q"), Some(DataType::Vector6d));
        assert_eq!(output_type("output_int_register_47"), Some(DataType::Int32));
        assert_eq!(output_type("output_int_register_48"), None);
        assert_eq!(
            output_type("input_double_register_24"),
            Some(DataType::Double)
        );
        assert_eq!(output_type("output_bit_register_64"), Some(DataType::Bool));
        assert_eq!(output_type("output_bit_register_3"), None);
        assert_eq!(input_type("input_int_register_0"), Some(DataType::Int32));
        assert_eq!(input_type("actual_q"), None);
        assert_eq!(
            register_index("input_double_register_29", "double"),
            Some(29)
        );
        assert_eq!(register_index("output_int_register_7", "int"), Some(7));
    }
}
