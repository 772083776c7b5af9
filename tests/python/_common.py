"""Shared helpers for the ca-record interop scripts (imported, not run)."""
import json
import struct
import sys


def require_packages():
    """Import the third-party readers or exit 2 with a clear message (never skip)."""
    try:
        import mcap  # noqa: F401
        import mcap_ros2  # noqa: F401
        import numpy  # noqa: F401
        import rosbags  # noqa: F401
    except ImportError as exc:
        sys.stderr.write(
            f"missing Python package for the interop test: {exc}. "
            "The Rust tests run these scripts in their own environment (target/python/venv, "
            "made from tests/python/requirements.txt on first need); by hand: "
            "python3 -m venv .venv && .venv/bin/pip install -r tests/python/requirements.txt\n"
        )
        sys.exit(2)


def exact(value):
    """A float as "b:<16 hex digits of its IEEE-754 bits>": exact through JSON."""
    return "b:%016x" % struct.unpack("<Q", struct.pack("<d", float(value)))[0]


def plain(value):
    """Decoded ROS message (mcap_ros2 or rosbags) -> JSON-safe plain data."""
    import numpy as np

    if isinstance(value, (bytes, bytearray, memoryview)):
        return list(bytes(value))
    if isinstance(value, np.ndarray):
        return [plain(v) for v in value.tolist()]
    if isinstance(value, (list, tuple)):
        return [plain(v) for v in value]
    if isinstance(value, (np.floating, float)):
        return exact(value)
    if isinstance(value, (np.integer, int, bool, np.bool_)):
        return value.item() if hasattr(value, "item") else value
    if isinstance(value, str) or value is None:
        return value
    fields = getattr(value, "__dataclass_fields__", None)
    if fields is not None:
        names = [n for n in fields if n != "__msgtype__"]
    else:
        names = [n for n in getattr(value, "__slots__", ()) if not n.startswith("_")]
    return {n: plain(getattr(value, n)) for n in names}


def dump(obj):
    json.dump(obj, sys.stdout)
    sys.stdout.write("\n")
