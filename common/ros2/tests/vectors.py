"""Test vectors for convey-ros2 from independent implementations: PyPI `rosbags`
(CDR, RIHS01 type hashes, ros2msg definitions), `eclipse-zenoh` (zenoh-ext's
serialiser, for the attachment) and `xxhash` (the GID). Prints JSON on stdout;
`tests/tests/ros2.rs` regenerates it and compares with `vectors.json`."""

import json

import numpy as np
import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

from rosbags.typesys import get_types_from_msg

ts = get_typestore(Stores.ROS2_JAZZY)
# convey's own two messages, registered from their .msg text.
CONVEY = {
    "convey_msgs/msg/OperatorCommand": "builtin_interfaces/Time stamp\nuint32 stream_id\nuint64 seq\nfloat64[3] linear\nfloat64[3] angular\nbool linear_in_tool\nbool angular_in_tool\nfloat64 speed_scale\nbool deadman\nuint16 gripper_request\nbool gripper_close\n",
    "convey_msgs/msg/TickInput": "builtin_interfaces/Time stamp\nfloat64 dt\nfloat64[3] position\nfloat64[3] human_action\nfloat64 speed_scale\nbool deadman\nuint8 gripper\n",
}
for name, text in CONVEY.items():
    ts.register(get_types_from_msg(text, name))
T = ts.types
Time = T["builtin_interfaces/msg/Time"]
Header = T["std_msgs/msg/Header"]
Vector3 = T["geometry_msgs/msg/Vector3"]
Twist = T["geometry_msgs/msg/Twist"]


def header(frame):
    return Header(stamp=Time(sec=1765800000, nanosec=123456789), frame_id=frame)


messages = {
    "sensor_msgs/msg/Joy": T["sensor_msgs/msg/Joy"](
        header=header("joy"),
        axes=np.array([0.5, -1.0, 0.0, 0.25, 1.0, -0.125], dtype=np.float32),
        buttons=np.array([0, 1, 0, 0, 1, 0, 0, 0, 0, 0, 0], dtype=np.int32),
    ),
    "sensor_msgs/msg/JointState": T["sensor_msgs/msg/JointState"](
        header=header(""),
        name=["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint"],
        position=np.array([0.1, -1.5, 2.0], dtype=np.float64),
        velocity=np.array([0.0, 0.01, -0.02], dtype=np.float64),
        effort=np.array([], dtype=np.float64),
    ),
    "geometry_msgs/msg/Twist": Twist(
        linear=Vector3(x=0.1, y=-0.2, z=0.3), angular=Vector3(x=0.0, y=0.0, z=1.5)
    ),
    "geometry_msgs/msg/TwistStamped": T["geometry_msgs/msg/TwistStamped"](
        header=header("base"),
        twist=Twist(linear=Vector3(x=0.25, y=0.0, z=-0.05), angular=Vector3(x=0.0, y=0.0, z=0.0)),
    ),
    "std_msgs/msg/String": T["std_msgs/msg/String"](data='{"convention": "boltzmann"}'),
    "convey_msgs/msg/OperatorCommand": T["convey_msgs/msg/OperatorCommand"](
        stamp=Time(sec=1765800000, nanosec=123456789),
        stream_id=0xDEADBEEF,
        seq=12345678901,
        linear=np.array([0.1, -0.2, 0.25], dtype=np.float64),
        angular=np.array([0.0, 0.5, -0.125], dtype=np.float64),
        linear_in_tool=False,
        angular_in_tool=True,
        speed_scale=0.6,
        deadman=True,
        gripper_request=513,
        gripper_close=True,
    ),
    "convey_msgs/msg/TickInput": T["convey_msgs/msg/TickInput"](
        stamp=Time(sec=1765800000, nanosec=123456789),
        dt=0.01,
        position=np.array([0.5, 0.0, 0.4], dtype=np.float64),
        human_action=np.array([0.0, 0.25, 0.0], dtype=np.float64),
        speed_scale=0.5,
        deadman=False,
        gripper=2,
    ),
}

out = {"types": {}}
for name, msg in messages.items():
    out["types"][name] = {
        "hash": ts.hash_rihs01(name),
        "definition": ts.generate_msgdef(name, ros_version=2)[0],
        "cdr": bytes(ts.serialize_cdr(msg, name)).hex(),
    }

token = "@ros2_lv/0/a1b2c3/0/1/MP/%/%/convey_robot/%joint_states/sensor_msgs::msg::dds_::JointState_/RIHS01_a13ee3a330e346c9d87b5aa18d24e11690752bd33a0350f11c5882bc9179260e/::,:,:,:,,"
digest = xxhash.xxh3_128_intdigest(token.encode())
gid = (digest & (2**64 - 1)).to_bytes(8, "little") + (digest >> 64).to_bytes(8, "little")
attachment = zenoh.ext.z_serialize(
    (zenoh.ext.Int64(42), zenoh.ext.Int64(1765800000123456789), gid)
)
out["attachment"] = {
    "token": token,
    "gid": gid.hex(),
    "sequence": 42,
    "source_timestamp": 1765800000123456789,
    "bytes": attachment.to_bytes().hex(),
}
print(json.dumps(out, indent=1, sort_keys=True))
