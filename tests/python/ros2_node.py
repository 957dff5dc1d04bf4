"""Acts as a ROS 2 node on rmw_zenoh's wire with independent implementations only
(PyPI eclipse-zenoh for the session, tokens and attachment; rosbags for CDR and type
hashes; xxhash for the GID), against the running convey stack:

- announces a node `teleop` and a Joy publisher on /joy as rmw_zenoh does;
- publishes sensor_msgs/Joy in phases: a proper one (stick up, deadman held), then
  ones convey must not act on — without the attachment, with a stale stamp, with a
  wrong type hash;
- subscribes to /joint_states, /convey/command and /convey/belief, decodes them with
  rosbags and checks their attachments;
- lists the ROS graph's liveliness tokens.

With "mode": "twist" it is a teleop_twist_joy instead: geometry_msgs/Twist on
/cmd_vel, the proper one then the bad ones (no attachment, wrong hash, malformed CDR,
a NaN velocity).

argv: JSON {"endpoints": [...], "phase_s": s, "gap_s": s, "mode": "joy"|"twist"}.
Prints one JSON object.
"""
import json
import sys
import time

import numpy as np
import xxhash
import zenoh
from rosbags.typesys import Stores, get_typestore

args = json.loads(sys.argv[1])
ts = get_typestore(Stores.ROS2_JAZZY)
T = ts.types
DOMAIN = 0


def dds(name):
    package, _, last = name.rpartition("/")
    return package.replace("/", "::") + "::dds_::" + last + "_"


def topic_key(topic, name, hash_=None):
    return f"{DOMAIN}/{topic.strip('/')}/{dds(name)}/{hash_ or ts.hash_rihs01(name)}"


conf = zenoh.Config()
conf.insert_json5("mode", '"peer"')
conf.insert_json5("scouting/multicast/enabled", "false")
conf.insert_json5("connect/endpoints", json.dumps(args["endpoints"]))
conf.insert_json5("listen/endpoints", "[]")
session = zenoh.open(conf)
zid = str(session.zid())

JOY = "sensor_msgs/msg/Joy"
TWIST = "geometry_msgs/msg/Twist"
MODE = args.get("mode", "joy")
IN_TYPE, IN_TOPIC = (JOY, "/joy") if MODE == "joy" else (TWIST, "/cmd_vel")
node_token = f"@ros2_lv/{DOMAIN}/{zid}/0/0/NN/%/%/teleop"
pub_token = (
    f"@ros2_lv/{DOMAIN}/{zid}/0/1/MP/%/%/teleop/{IN_TOPIC.replace('/', '%')}/{dds(IN_TYPE)}/{ts.hash_rihs01(IN_TYPE)}/2::,5:,:,:,,"
)
tokens = [session.liveliness().declare_token(node_token), session.liveliness().declare_token(pub_token)]
digest = xxhash.xxh3_128_intdigest(pub_token.encode())
gid = (digest & (2**64 - 1)).to_bytes(8, "little") + (digest >> 64).to_bytes(8, "little")

received = {"joint_states": [], "command": [], "belief": []}
bad = []


def listener(name, topic, type_name):
    def on_sample(sample):
        try:
            key = str(sample.key_expr)
            assert key == topic_key(topic, type_name), f"key {key}"
            assert sample.attachment is not None, "no attachment"
            seq, stamp, their_gid = zenoh.ext.z_deserialize(
                tuple[zenoh.ext.Int64, zenoh.ext.Int64, bytes], sample.attachment
            )
            assert len(their_gid) == 16, "gid length"
            msg = ts.deserialize_cdr(sample.payload.to_bytes(), type_name)
            entry = {"seq": int(seq), "stamp": int(stamp), "t": time.time_ns()}
            if type_name == "sensor_msgs/msg/JointState":
                entry["name"] = list(msg.name)
                entry["position"] = [float(x) for x in msg.position]
                entry["header_ns"] = msg.header.stamp.sec * 10**9 + msg.header.stamp.nanosec
            else:
                entry["linear"] = [msg.twist.linear.x, msg.twist.linear.y, msg.twist.linear.z]
            received[name].append(entry)
        except Exception as e:  # noqa: BLE001 - reported, then the test fails
            bad.append(f"{name}: {e!r}")

    return on_sample


def belief_listener(sample):
    try:
        msg = ts.deserialize_cdr(sample.payload.to_bytes(), "sensor_msgs/msg/JointState")
        assert sample.attachment is not None
        received["belief"].append({"name": list(msg.name), "p": [float(x) for x in msg.position]})
    except Exception as e:  # noqa: BLE001
        bad.append(f"belief: {e!r}")


subs = [
    session.declare_subscriber(
        topic_key("/joint_states", "sensor_msgs/msg/JointState"),
        listener("joint_states", "/joint_states", "sensor_msgs/msg/JointState"),
    ),
    session.declare_subscriber(
        topic_key("/convey/command", "geometry_msgs/msg/TwistStamped"),
        listener("command", "/convey/command", "geometry_msgs/msg/TwistStamped"),
    ),
    session.declare_subscriber(
        topic_key("/convey/belief", "sensor_msgs/msg/JointState"), belief_listener
    ),
]
publisher = session.declare_publisher(topic_key(IN_TOPIC, IN_TYPE))
wrong = session.declare_publisher(topic_key(IN_TOPIC, IN_TYPE, "RIHS01_" + "0" * 64))

seq = 0


def joy(axes, stamp_ns):
    msg = T[JOY](
        header=T["std_msgs/msg/Header"](
            stamp=T["builtin_interfaces/msg/Time"](
                sec=stamp_ns // 10**9, nanosec=stamp_ns % 10**9
            ),
            frame_id="joy",
        ),
        axes=np.array(axes, dtype=np.float32),
        buttons=np.array([0, 0, 0, 0, 1, 0, 0, 0, 0, 0, 0], dtype=np.int32),
    )
    return bytes(ts.serialize_cdr(msg, JOY))


def attachment(stamp_ns):
    global seq
    seq += 1
    return zenoh.ext.z_serialize((zenoh.ext.Int64(seq), zenoh.ext.Int64(stamp_ns), gid))


UP = [0.0, 1.0, 0.0, 0.0, 0.0, 0.0]
LEFT = [1.0, 0.0, 0.0, 0.0, 0.0, 0.0]
phases = []


def phase(name, send):
    start = time.time_ns()
    end = time.time() + args["phase_s"]
    while time.time() < end:
        send(time.time_ns())
        time.sleep(0.02)
    phases.append({"name": name, "start": start, "end": time.time_ns()})
    time.sleep(args["gap_s"])


# Wait for convey's joint states, so the stack is up.
deadline = time.time() + 20
while not received["joint_states"] and time.time() < deadline:
    time.sleep(0.1)
def twist(x, y):
    V = T["geometry_msgs/msg/Vector3"]
    msg = T[TWIST](linear=V(x=x, y=y, z=0.0), angular=V(x=0.0, y=0.0, z=0.0))
    return bytes(ts.serialize_cdr(msg, TWIST))


GARBAGE = b"\x00\x01\x00\x00\xff\xff\xff\x7f"
if MODE == "joy":
    phase("joy", lambda now: publisher.put(joy(UP, now), attachment=attachment(now)))
    phase("no_attachment", lambda now: publisher.put(joy(LEFT, now)))
    phase("stale", lambda now: publisher.put(joy(LEFT, now - 10**10), attachment=attachment(now)))
    phase("wrong_hash", lambda now: wrong.put(joy(LEFT, now), attachment=attachment(now)))
else:
    phase("twist", lambda now: publisher.put(twist(0.2, 0.0), attachment=attachment(now)))
    phase("no_attachment", lambda now: publisher.put(twist(0.0, 0.2)))
    phase("wrong_hash", lambda now: wrong.put(twist(0.0, 0.2), attachment=attachment(now)))
    phase("nan", lambda now: publisher.put(twist(float("nan"), 0.2), attachment=attachment(now)))
phase("malformed", lambda now: publisher.put(GARBAGE, attachment=attachment(now)))

graph = sorted(str(r.ok.key_expr) for r in session.liveliness().get(f"@ros2_lv/{DOMAIN}/**", timeout=3) if r.ok)
js = received["joint_states"]
print(
    json.dumps(
        {
            "phases": phases,
            "graph": graph,
            "bad": bad[:10],
            "joint_states": len(js),
            "joint_names": js[-1]["name"] if js else [],
            "joint_seq_increasing": all(b["seq"] > a["seq"] for a, b in zip(js, js[1:])),
            "joint_stamp_matches_header": all(j["stamp"] == j["header_ns"] for j in js),
            "commands": [[c["t"], *c["linear"]] for c in received["command"]],
            "belief": received["belief"][-1] if received["belief"] else None,
            "beliefs": len(received["belief"]),
        }
    )
)
for s in subs:
    s.undeclare()
session.close()
