"""Read the given topics of a recording with the third-party `mcap` reader (CRC validation)
and `mcap-ros2-support` decoding; print per topic what each message is, without its pixels.

Usage: python3 tests/python/camera_topics.py FILE.mcap TOPIC...

Prints one JSON object: topic → list of {log_time, stamp, frame_id, width, height,
encoding, bytes (length of `data`), children (a TFMessage's child frame ids)}, the keys a
message has. Exits non-zero on any reader error.
"""
import json
import sys

from _common import require_packages

require_packages()

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402


def describe(message, decoded):
    entry = {"log_time": message.log_time}
    if hasattr(decoded, "header"):
        stamp = decoded.header.stamp
        entry["stamp"] = stamp.sec * 1_000_000_000 + stamp.nanosec
        entry["frame_id"] = decoded.header.frame_id
    for key in ("width", "height", "encoding"):
        if hasattr(decoded, key):
            entry[key] = getattr(decoded, key)
    if hasattr(decoded, "data"):
        entry["bytes"] = len(decoded.data)
    if hasattr(decoded, "transforms"):
        entry["children"] = [t.child_frame_id for t in decoded.transforms]
    return entry


def main():
    path, topics = sys.argv[1], sys.argv[2:]
    out = {}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        for _, channel, message, decoded in reader.iter_decoded_messages(topics=topics):
            out.setdefault(channel.topic, []).append(describe(message, decoded))
    print(json.dumps(out))


if __name__ == "__main__":
    main()
