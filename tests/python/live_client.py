"""A Foxglove WebSocket client (protocol foxglove.sdk.v1) for the live-view tests.

usage: live_client.py URL MODE SECONDS
  MODE read:  subscribe to every channel, read and decode for SECONDS, print one JSON line
              with what arrived per topic (counts, stamps, image sizes and encodings).
  MODE stall: subscribe to every channel, then stop reading (the socket stays open) for
              SECONDS; print {"stalled": true}.
Messages are decoded with mcap-ros2-support from the schema text the server advertised.
"""
import asyncio
import json
import struct
import sys

from _common import require_packages


def stamp_ns(msg):
    header = getattr(msg, "header", None)
    if header is None:
        return None
    return header.stamp.sec * 1_000_000_000 + header.stamp.nanosec


async def session(url, mode, seconds):
    import websockets
    from mcap_ros2._dynamic import generate_dynamic

    async with websockets.connect(
        url, subprotocols=["foxglove.sdk.v1"], max_size=None, compression=None
    ) as ws:
        channels = {}
        # serverInfo, then one or more advertise messages.
        # At least the 12 channels every session has; then whatever else comes within a
        # moment (a second camera's channels, advertised with the others).
        deadline = asyncio.get_running_loop().time() + 5.0
        while asyncio.get_running_loop().time() < deadline:
            try:
                wait = 5.0 if len(channels) < 12 else 0.05
                raw = await asyncio.wait_for(ws.recv(), timeout=wait)
            except asyncio.TimeoutError:
                if len(channels) >= 12:
                    break
                raise
            if isinstance(raw, str):
                op = json.loads(raw)
                if op.get("op") == "advertise":
                    for c in op["channels"]:
                        channels[c["id"]] = c
        subs = [{"id": i, "channelId": cid} for i, cid in enumerate(sorted(channels))]
        await ws.send(json.dumps({"op": "subscribe", "subscriptions": subs}))
        if mode == "stall":
            # Stop reading: the kernel buffers fill, then the server's queue for us. The
            # session may end (and close the socket) before `seconds` are over.
            ws.transport.pause_reading()
            await asyncio.sleep(seconds)
            return {"stalled": True, "channels": len(channels)}
        by_sub = {}
        for s in subs:
            c = channels[s["channelId"]]
            if c["encoding"] != "cdr" or c["schemaEncoding"] != "ros2msg":
                raise SystemExit(f"channel {c['topic']}: {c['encoding']}/{c['schemaEncoding']}")
            decoders = generate_dynamic(c["schemaName"], c["schema"])
            by_sub[s["id"]] = (c["topic"], decoders[c["schemaName"]])
        topics = {}
        end = asyncio.get_running_loop().time() + seconds
        while True:
            left = end - asyncio.get_running_loop().time()
            if left <= 0:
                break
            try:
                raw = await asyncio.wait_for(ws.recv(), timeout=left)
            except (asyncio.TimeoutError, websockets.exceptions.ConnectionClosed):
                break  # the time is up, or the session ended
            if isinstance(raw, str) or raw[0] != 0x01:
                continue
            sub_id, log_time = struct.unpack_from("<IQ", raw, 1)
            topic, decode = by_sub[sub_id]
            msg = decode(raw[13:])
            t = topics.setdefault(topic, {"count": 0, "stamps": [], "log_times": []})
            t["count"] += 1
            t["stamps"].append(stamp_ns(msg))
            t["log_times"].append(log_time)
            if topic.endswith("/depth/image_raw") or topic.endswith("/self_filter/mask"):
                t["width"], t["height"], t["encoding"] = msg.width, msg.height, msg.encoding
                t["data_len"], t["step"] = len(msg.data), msg.step
            if topic in ("/tf", "/tf_static"):
                # Over all messages (a second camera's mount comes in a record of its own).
                children = set(t.get("children", [])) | {tr.child_frame_id for tr in msg.transforms}
                t["children"] = sorted(children)
            if topic == "/ca/markers":
                t["namespaces"] = sorted({m.ns for m in msg.markers})
                t["markers"] = len(msg.markers)
            if topic == "/ca/distances":
                t["points"] = len(msg.points)
        return {"channels": sorted(c["topic"] for c in channels.values()), "topics": topics}


def main():
    require_packages()
    url, mode, seconds = sys.argv[1], sys.argv[2], float(sys.argv[3])
    result = asyncio.run(session(url, mode, seconds))
    json.dump(result, sys.stdout)
    sys.stdout.write("\n")


if __name__ == "__main__":
    main()
