"""Time what the ARKit receiver does per frame, and how many frames a loopback stream carries, and print a table.

The baseline, measured in the same process, is ``cv2.imdecode`` of the frame's JPEG alone: the least any
receiver must do. The rows are the receiver's whole boundary work for one message (framing, header
validation, JPEG decode, pose and joint conversion: ``ArkitLink._on_message``) and the end-to-end rate of the
fake phone streaming unpaced to the receiver over 127.0.0.1 (WebSocket framing, both event loops, the
decode), in frames per second against the phone's 30 and 60 Hz. Times are medians of ``--repeats`` runs.

    python bench/arkit_stream.py --frames 200 --repeats 5
"""

from __future__ import annotations

import argparse
import asyncio
import statistics
import sys
import time
from pathlib import Path

# ``python bench/arkit_stream.py`` puts bench/ on the path; drop it so the project's packages are found.
_HERE = Path(__file__).resolve().parent
sys.path[:] = [p for p in sys.path if Path(p or ".").resolve() != _HERE]

import cv2  # noqa: E402
import numpy as np  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))  # this checkout, not an installed copy

from backends.loopback.arkit_sender import ArkitSender  # noqa: E402
from hardware.arkit.link import ArkitLink, LinkConfig  # noqa: E402
from hardware.arkit.protocol import encode_message, header_dict  # noqa: E402
from hardware.clock import WallClock  # noqa: E402

JOINT_NAMES = ("hips_joint", "spine_5_joint", "head_joint") + tuple(f"joint_{i}" for i in range(88))  # 91 joints


def frame_message(width: int, height: int, sequence: int = 0) -> bytes:
    """A frame like the phone's: a textured image as JPEG (quality 85) and a 91-joint body."""
    rng = np.random.default_rng(sequence)
    yy, xx = np.mgrid[0:height, 0:width]
    image = np.stack([(xx * 255 // width), (yy * 255 // height), ((xx + yy) % 256)], axis=-1).astype(np.int16)
    image = np.clip(image + rng.normal(0, 12, image.shape), 0, 255).astype(np.uint8)
    jpeg = cv2.imencode(".jpg", image, [cv2.IMWRITE_JPEG_QUALITY, 85])[1].tobytes()
    joints = {name: rng.normal(0, 1, 3) + [0, 0, -3] for name in JOINT_NAMES}
    header = header_dict(sequence=sequence, timestamp=100.0 + sequence / 30, intrinsics=(0.9 * width, 0.9 * width,
                         width / 2, height / 2), image_size=(width, height), camera_to_world=np.eye(4),
                         tracking="normal", joints_world=joints)
    return encode_message(header, jpeg)


def median_ms(fn, repeats: int, n: int) -> float:
    """Median milliseconds per call over ``repeats`` passes of ``n`` calls."""
    runs = []
    for _ in range(repeats):
        start = time.perf_counter()
        for _ in range(n):
            fn()
        runs.append((time.perf_counter() - start) / n * 1e3)
    return statistics.median(runs)


def loopback_fps(message: bytes, frames: int) -> float:
    """Frames per second the fake phone streams unpaced to the receiver on 127.0.0.1."""
    def source():
        async def stream():
            for _ in range(frames):
                yield message
                await asyncio.sleep(0)
        return stream()

    sender = ArkitSender(source)
    port = sender.start()
    link = ArkitLink(LinkConfig(f"ws://127.0.0.1:{port}", silence_s=10.0), clock=WallClock())
    start = time.perf_counter()
    link.start()
    while link.counts.frames < frames and time.perf_counter() - start < 60.0:
        time.sleep(0.002)
    elapsed = time.perf_counter() - start
    got = link.counts.frames
    link.close()
    sender.stop()
    return got / elapsed


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=200)
    parser.add_argument("--repeats", type=int, default=5)
    args = parser.parse_args()
    print(f"{'per frame':<46}{'size':>11}{'ms':>9}{'x baseline':>12}{'frames/s':>10}")
    for width, height in ((640, 480), (1920, 1440)):
        message = frame_message(width, height)
        jpeg = message[4 + int.from_bytes(message[:4], "big"):]
        n = max(5, args.frames // (10 if width > 1000 else 1))
        base = median_ms(lambda: cv2.imdecode(np.frombuffer(jpeg, np.uint8), cv2.IMREAD_COLOR), args.repeats, n)
        link = ArkitLink(LinkConfig("ws://127.0.0.1:1"), clock=WallClock())
        receive = median_ms(lambda: link._on_message(message), args.repeats, n)
        fps = loopback_fps(message, n)
        size = f"{width}x{height}"
        print(f"{'cv2.imdecode of the JPEG (baseline)':<46}{size:>11}{base:>9.2f}{1.0:>12.2f}{1e3 / base:>10.0f}")
        print(f"{'receiver: validate, decode, convert':<46}{size:>11}{receive:>9.2f}{receive / base:>12.2f}"
              f"{1e3 / receive:>10.0f}")
        print(f"{'loopback stream, end to end (unpaced)':<46}{size:>11}{1e3 / fps:>9.2f}{1e3 / fps / base:>12.2f}"
              f"{fps:>10.0f}")
    print(f"JPEG sizes: 640x480 {len(frame_message(640, 480)) // 1024} KiB, "
          f"1920x1440 {len(frame_message(1920, 1440)) // 1024} KiB (quality 85, 91 joints)")


if __name__ == "__main__":
    main()
