#!/usr/bin/env python3
"""Writes the seed corpora of the fuzz targets into fuzz/corpus/<target>/ (from the repo's
fixtures and configs; needs the `mcap` package of tests/python/requirements.txt)."""
import pathlib
import struct
import zlib

from mcap.reader import make_reader

ROOT = pathlib.Path(__file__).resolve().parent.parent
CORPUS = ROOT / "fuzz" / "corpus"


def put(target, name, data):
    d = CORPUS / target
    d.mkdir(parents=True, exist_ok=True)
    (d / name).write_bytes(data)


def png16(width, height, rows):
    def chunk(kind, data):
        return struct.pack(">I", len(data)) + kind + data + struct.pack(">I", zlib.crc32(kind + data))
    ihdr = struct.pack(">IIBBBBB", width, height, 16, 0, 0, 0, 0)
    raw = b"".join(b"\0" + b"".join(struct.pack(">H", v) for v in row) for row in rows)
    return b"\x89PNG\r\n\x1a\n" + chunk(b"IHDR", ihdr) + chunk(b"IDAT", zlib.compress(raw)) + chunk(b"IEND", b"")


def main():
    put("depth_png", "small16.png", png16(8, 4, [[1000 * (r + 1) + c for c in range(8)] for r in range(4)]))
    put("depth_png", "grey8_vga.png", (ROOT / "fixtures/depth_frames/grey8_vga.png").read_bytes())
    # depth_raw: width, height (u16 LE), step (u32 LE), bpp, big-endian, step mode; pixels.
    put("depth_raw", "u16_4x2.bin", struct.pack("<HHIBBB", 4, 2, 8, 2, 0, 0) + bytes(range(16)))
    put("depth_raw", "f32_2x2_be.bin", struct.pack("<HHIBBB", 2, 2, 8, 4, 1, 0) + struct.pack(">4f", 1.5, 0.0, -1.0, 2.0))
    for bag in ["fixtures/bags/ca_sample.mcap", "fixtures/bags/rosbags_depth/rosbags_depth.mcap"]:
        path = ROOT / bag
        put("mcap_reader", path.name, path.read_bytes())
        seen = set()
        with open(path, "rb") as f:
            for _, channel, message in make_reader(f).iter_messages():
                if channel.topic not in seen:
                    seen.add(channel.topic)
                    name = channel.topic.strip("/").replace("/", "_") + ".cdr"
                    put("cdr_decoders", name, message.data)
    for cfg in sorted((ROOT / "config").rglob("*.toml")):
        put("config", cfg.name, cfg.read_bytes())
    put("config", "overrides.txt", b"[session]\nduration_s = 1.0\n--set trajectory.max_jerk_rad_s3=[0,60,70,70,100,100,100]\n--set perception.lockstep_latency_ms=1e300\n")


if __name__ == "__main__":
    main()
