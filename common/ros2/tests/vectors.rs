//! convey-ros2 against vectors from independent implementations (`vectors.py`: PyPI
//! rosbags for CDR, type hashes and definitions; eclipse-zenoh's serialiser for the
//! attachment; xxhash for the GID). `tests/tests/ros2.rs` regenerates the vectors
//! with those packages and checks they still equal `vectors.json`.
#![allow(clippy::unwrap_used, clippy::expect_used, missing_docs)]

use convey_ros2::attachment::{Attachment, gid_of};
use convey_ros2::msg::{
    Header, JointState, Joy, OperatorCommand, StringMessage, TickInput, Time, Twist, TwistStamped,
    Vector3,
};
use convey_ros2::{Message, Ros2Error};
use serde_json::Value;

fn vectors() -> Value {
    serde_json::from_str(include_str!("vectors.json")).unwrap()
}

fn hex(s: &str) -> Vec<u8> {
    (0..s.len())
        .step_by(2)
        .map(|i| u8::from_str_radix(&s[i..i + 2], 16).unwrap())
        .collect()
}

fn header(frame: &str) -> Header {
    Header {
        stamp: Time {
            sec: 1_765_800_000,
            nanosec: 123_456_789,
        },
        frame_id: frame.into(),
    }
}

/// Encodes like the reference, decodes the reference back, and agrees on name, hash
/// and definition.
fn check<M: Message + PartialEq + std::fmt::Debug>(message: M) {
    let v = &vectors()["types"][M::NAME];
    assert!(v.is_object(), "no vector for {}", M::NAME);
    let reference = hex(v["cdr"].as_str().unwrap());
    assert_eq!(message.encode(), reference, "{} CDR", M::NAME);
    assert_eq!(
        M::decode(&reference).unwrap(),
        message,
        "{} decode",
        M::NAME
    );
    assert_eq!(M::HASH, v["hash"].as_str().unwrap(), "{} hash", M::NAME);
    assert_eq!(
        M::definition(),
        v["definition"].as_str().unwrap(),
        "{} definition",
        M::NAME
    );
    // Every truncation is an error, never a panic.
    for cut in 0..reference.len().saturating_sub(7) {
        assert!(
            M::decode(&reference[..cut]).is_err(),
            "{} cut at {cut}",
            M::NAME
        );
    }
}

#[test]
fn joy() {
    check(Joy {
        header: header("joy"),
        axes: vec![0.5, -1.0, 0.0, 0.25, 1.0, -0.125],
        buttons: vec![0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0],
    });
}

#[test]
fn joint_state() {
    check(JointState {
        header: header(""),
        name: ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"]
            .map(String::from)
            .to_vec(),
        position: vec![0.1, -1.5, 2.0],
        velocity: vec![0.0, 0.01, -0.02],
        effort: vec![],
    });
}

#[test]
fn twist() {
    check(Twist {
        linear: Vector3::from_array([0.1, -0.2, 0.3]),
        angular: Vector3::from_array([0.0, 0.0, 1.5]),
    });
}

#[test]
fn twist_stamped() {
    check(TwistStamped {
        header: header("base"),
        twist: Twist {
            linear: Vector3::from_array([0.25, 0.0, -0.05]),
            angular: Vector3::default(),
        },
    });
}

#[test]
fn string() {
    check(StringMessage {
        data: r#"{"convention": "boltzmann"}"#.into(),
    });
}

const STAMP: Time = Time {
    sec: 1_765_800_000,
    nanosec: 123_456_789,
};

#[test]
fn operator_command() {
    check(OperatorCommand {
        header: convey_protocol::wire::Header {
            stamp_ns: STAMP.to_nanos().unwrap(),
            stream_id: 0xDEAD_BEEF,
            seq: 12_345_678_901,
        },
        linear: [0.1, -0.2, 0.25],
        angular: [0.0, 0.5, -0.125],
        frames: convey_protocol::wire::TwistFrames {
            linear: convey_protocol::wire::Frame::Base,
            angular: convey_protocol::wire::Frame::Tool,
        },
        speed_scale: 0.6,
        deadman: true,
        gripper: convey_protocol::wire::GripperRequest {
            id: 513,
            close: true,
        },
    });
}

#[test]
fn tick_input() {
    check(TickInput {
        stamp_ns: STAMP.to_nanos().unwrap(),
        dt: 0.01,
        position: [0.5, 0.0, 0.4],
        human_action: [0.0, 0.25, 0.0],
        speed_scale: 0.5,
        deadman: false,
        gripper: TickInput::GRIPPER_CLOSED,
    });
}

/// A tick input of an older bag, written before the gripper field, still reads (the
/// gripper as unknown); a gripper byte is read as given.
#[test]
fn a_tick_input_without_the_gripper_field_reads_as_unknown() {
    let message = TickInput {
        stamp_ns: STAMP.to_nanos().unwrap(),
        dt: 0.01,
        gripper: TickInput::GRIPPER_OPEN,
        ..TickInput::default()
    };
    let bytes = message.encode();
    assert_eq!(TickInput::decode(&bytes).unwrap(), message);
    let older = &bytes[..bytes.len() - 1];
    assert_eq!(
        TickInput::decode(older).unwrap().gripper,
        TickInput::GRIPPER_UNKNOWN
    );
}

#[test]
fn attachment_and_gid() {
    let v = &vectors()["attachment"];
    let gid = gid_of(v["token"].as_str().unwrap());
    assert_eq!(gid.to_vec(), hex(v["gid"].as_str().unwrap()));
    let a = Attachment {
        sequence: v["sequence"].as_i64().unwrap(),
        source_timestamp: v["source_timestamp"].as_i64().unwrap(),
        gid,
    };
    let reference = hex(v["bytes"].as_str().unwrap());
    assert_eq!(a.encode().to_vec(), reference);
    assert_eq!(Attachment::decode(&reference).unwrap(), a);
}

#[test]
fn a_joint_state_with_a_forged_count_is_refused() {
    let mut bytes = JointState::default().encode();
    // The name count (after stamp and the empty frame id) claims a billion names.
    let at: usize = 4 + 8 + 4 + 1;
    let at = at.next_multiple_of(4);
    bytes[at..at + 4].copy_from_slice(&1_000_000_000u32.to_le_bytes());
    assert!(matches!(
        JointState::decode(&bytes),
        Err(Ros2Error::Truncated { field: "name", .. })
    ));
}

mod arbitrary_bytes {
    use super::*;
    use proptest::prelude::*;

    fn decodes_or_errs<M: Message>(bytes: &[u8]) {
        let _ = M::decode(bytes);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(2000))]
        /// Any payload (a valid header, then anything) decodes or is an error, for
        /// every type: never a panic, never an allocation beyond the payload's size.
        #[test]
        fn never_panic(body in proptest::collection::vec(any::<u8>(), 0..256)) {
            let mut bytes = convey_ros2::cdr::ENCAPSULATION.to_vec();
            bytes.extend_from_slice(&body);
            decodes_or_errs::<Joy>(&bytes);
            decodes_or_errs::<JointState>(&bytes);
            decodes_or_errs::<Twist>(&bytes);
            decodes_or_errs::<TwistStamped>(&bytes);
            decodes_or_errs::<StringMessage>(&bytes);
            decodes_or_errs::<OperatorCommand>(&bytes);
            decodes_or_errs::<TickInput>(&bytes);
            let _ = Attachment::decode(&body);
        }
    }
}
