"""Reads MCAP bags with the independent PyPI readers `mcap` and `mcap-ros2-support`:
every message decoded from its ros2msg schema and CDR payload. argv: bag paths.
Prints one JSON object: per bag, per topic, the count, the schema and the last
message's fields that the test checks."""
import json
import sys

from mcap.reader import make_reader
from mcap_ros2.decoder import DecoderFactory

out = {}
for path in sys.argv[1:]:
    topics = {}
    with open(path, "rb") as f:
        reader = make_reader(f, decoder_factories=[DecoderFactory()])
        summary = reader.get_summary()
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            assert schema.encoding == "ros2msg", schema.encoding
            assert channel.message_encoding == "cdr", channel.message_encoding
            t = topics.setdefault(channel.topic, {"count": 0, "schema": schema.name})
            t["count"] += 1
            if schema.name == "sensor_msgs/msg/JointState":
                t["last"] = {"name": list(decoded.name), "position": list(decoded.position)}
            elif schema.name == "geometry_msgs/msg/TwistStamped":
                v = decoded.twist.linear
                t["last"] = {"linear": [v.x, v.y, v.z], "frame_id": decoded.header.frame_id}
            elif schema.name == "convey_msgs/msg/TickInput":
                t["last"] = {"dt": decoded.dt, "position": list(decoded.position)}
            elif schema.name == "convey_msgs/msg/OperatorCommand":
                t["last"] = {"seq": decoded.seq, "deadman": decoded.deadman}
            elif schema.name == "std_msgs/msg/String":
                t["last"] = {"json": json.loads(decoded.data) if decoded.data[:1] == "{" else decoded.data}
    out[path] = {
        "topics": topics,
        "chunks": len(summary.chunk_indexes) if summary else 0,
        "indexed": bool(summary and summary.chunk_indexes),
    }
print(json.dumps(out))
