"""Read a ca recording with two independent third-party readers; print what they decode.

Usage: python3 tests/python/check_ca_recording.py FILE.mcap

1. `mcap` with CRC validation + `mcap-ros2-support` decoding (the schema text in the file).
2. `rosbags` (its own MCAP storage reader, types registered from the file's schema text),
   and, per message, rosbags' CDR serializer applied to the decoded message must give back
   the exact bytes in the file (our encoder checked byte for byte against a real one).

Prints one JSON object: header/profile, schemas, channels, metadata records (name and
map, in file order, as the `mcap` reader sees them), and per topic the list of
messages decoded by each reader. Exits non-zero on any reader error.
"""
import sys
from pathlib import Path

from _common import dump, plain, require_packages

require_packages()

from mcap.reader import make_reader  # noqa: E402
from mcap_ros2.decoder import DecoderFactory  # noqa: E402
from rosbags.highlevel import AnyReader  # noqa: E402


def read_with_mcap(path):
    out = {"topics": {}, "schemas": {}, "channels": {}}
    with open(path, "rb") as f:
        reader = make_reader(f, validate_crcs=True, decoder_factories=[DecoderFactory()])
        header = reader.get_header()
        out["profile"] = header.profile
        out["library"] = header.library
        summary = reader.get_summary()
        for sid, schema in summary.schemas.items():
            out["schemas"][schema.name] = {"encoding": schema.encoding,
                                           "text": schema.data.decode()}
        for cid, ch in summary.channels.items():
            out["channels"][ch.topic] = {
                "message_encoding": ch.message_encoding,
                "schema": summary.schemas[ch.schema_id].name,
                "metadata": dict(ch.metadata),
            }
        out["metadata"] = [{"name": m.name, "metadata": dict(m.metadata)}
                           for m in reader.iter_metadata()]
        for schema, channel, message, decoded in reader.iter_decoded_messages():
            entry = {"log_time": message.log_time, "publish_time": message.publish_time,
                     "msg": plain(decoded)}
            out["topics"].setdefault(channel.topic, []).append(entry)
    return out


def read_with_rosbags(path):
    out = {"topics": {}, "cdr_identical": {}, "cdr_different": {}}
    with AnyReader([Path(path)]) as reader:
        for conn, timestamp, raw in reader.messages():
            msg = reader.deserialize(raw, conn.msgtype)
            out["topics"].setdefault(conn.topic, []).append(
                {"log_time": timestamp, "msg": plain(msg)})
            again = reader.typestore.serialize_cdr(msg, conn.msgtype)
            key = "cdr_identical" if bytes(again) == bytes(raw) else "cdr_different"
            out[key][conn.topic] = out[key].get(conn.topic, 0) + 1
    return out


def main():
    path = sys.argv[1]
    dump({"mcap": read_with_mcap(path), "rosbags": read_with_rosbags(path)})


if __name__ == "__main__":
    main()
