"""Reads a Beeline recording with the official MCAP readers for Python (`mcap`, and
`mcap-ros2-support` to decode the CDR messages from the schemas in the file), and prints what
it found as JSON: messages per topic, the record's ticks, a few decoded fields (the first scene's
entities among them), whether the file
is indexed. `--stream` reads front to back without the index (a file cut by a crash).

Usage: python read_recording.py FILE [--stream]
"""

import json
import sys

from mcap.reader import NonSeekingReader, make_reader
from mcap_ros2.decoder import DecoderFactory


def main() -> None:
    path = sys.argv[1]
    stream = "--stream" in sys.argv[2:]
    out = {"topics": {}, "ticks": [], "indexed": False, "first": None, "log": None, "schemas": {}}
    with open(path, "rb") as f:
        if stream:
            reader = NonSeekingReader(f, decoder_factories=[DecoderFactory()])
        else:
            reader = make_reader(f, decoder_factories=[DecoderFactory()])
            summary = reader.get_summary()
            out["indexed"] = summary is not None and len(summary.chunk_indexes) > 0
        try:
            read_all(reader, out)
        except Exception as e:  # a cut file ends in the middle of a record
            if not stream:
                raise
            out["cut"] = f"{type(e).__name__}: {e}"
    json.dump(out, sys.stdout)


def read_all(reader, out) -> None:
    # In file order: a stream reader asked for log-time order would hold every message back
    # until the end of the file, which a cut file never reaches.
    for schema, channel, message, decoded in reader.iter_decoded_messages(log_time_order=False):
        out["topics"][channel.topic] = out["topics"].get(channel.topic, 0) + 1
        out["schemas"][channel.topic] = schema.name
        if channel.topic == "/beeline/record":
            out["ticks"].append(decoded.tick)
            if out["first"] is None:
                out["first"] = {
                    "tick": decoded.tick,
                    "time_s": decoded.time_s,
                    "state": decoded.state,
                    "position_m": [decoded.position_m.x, decoded.position_m.y,
                                   decoded.position_m.z],
                    "attitude_w": decoded.attitude_wxyz.w,
                    "voltages_v": list(decoded.voltages_v),
                    "mode": [decoded.mode.controller, decoded.mode.estimator],
                }
        elif channel.topic == "/beeline/pose" and "pose" not in out:
            out["pose"] = {
                "frame_id": decoded.frame_id,
                "position": [decoded.pose.position.x, decoded.pose.position.y,
                             decoded.pose.position.z],
                "orientation_w": decoded.pose.orientation.w,
                "sec": decoded.timestamp.sec,
            }
        elif channel.topic == "/tf" and "tf" not in out:
            out["tf"] = [decoded.parent_frame_id, decoded.child_frame_id]
        elif channel.topic == "/beeline/scene" and "scene" not in out:
            out["scene"] = [
                {"id": e.id, "frame_id": e.frame_id, "frame_locked": e.frame_locked,
                 "cubes": len(e.cubes), "points": [len(line.points) for line in e.lines],
                 "metadata": {kv.key: kv.value for kv in e.metadata}}
                for e in decoded.entities
            ]
        elif channel.topic == "/beeline/mocap" and "mocap" not in out:
            out["mocap"] = {"tracker": decoded.tracker, "sent_sec": decoded.sent.sec,
                            "position": [decoded.position.x, decoded.position.y,
                                         decoded.position.z],
                            "reported_x": decoded.reported_position[0],
                            "verdict": decoded.verdict}
        elif channel.topic == "/beeline/events" and out["log"] is None:
            out["log"] = {"level": decoded.level, "name": decoded.name,
                          "message": decoded.message}


if __name__ == "__main__":
    main()
