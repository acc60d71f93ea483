"""Benchmark of physics.render: seconds to render and to encode a Flatland video.

Rolls out the default scene with seeded random actions (3 frames per decision at 30 fps), then times
``render_frames`` and ``write_video`` separately, ``--repeat`` times each, and prints every run, the best
and the median seconds with the machine (the first run is cold: fonts load, fresh memory is touched).
The target is a 300-frame video at size 480 rendered and encoded in about 2 s or less.

    python benchmarks/bench_render.py --frames 300 --size 480 --repeat 3
"""

from __future__ import annotations

import argparse
import math
import os
import platform
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
from results_io import PHYSICS, save_result

from flatland_ppl.physics import DEFAULT_PARAMS, default_scene, rollout
from flatland_ppl.physics.render import render_frames, write_video


def parse_args(args: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--frames", type=int, default=300, help="frames in the video (default 300 = 10 s)")
    parser.add_argument("--size", type=int, default=480, help="image size in pixels (default 480)")
    parser.add_argument("--repeat", type=int, default=3, help="timed repetitions (default 3)")
    parser.add_argument("--trails", type=float, default=1.0, help="seconds of motion trail (default 1.0)")
    parser.add_argument("--supersample", type=int, default=2, help="antialiasing factor, 1 = fast path (default 2)")
    parser.add_argument("--format", choices=("mp4", "gif"), default="mp4", help="video format (default mp4)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the random actions (default 0)")
    parser.add_argument("--keep", type=Path, default=None, help="also keep the last video at this path")
    return parser.parse_args(args)


def _timed(fn, repeat: int) -> tuple[list[float], object]:
    """Seconds of each call of ``fn`` and its last result. The previous result is dropped before each call,
    so later calls may reuse its memory (first-touch page faults of ~200 MB of frames cost 0.5 s on some VMs)."""
    times, result = [], None
    for _ in range(repeat):
        result = None
        start = time.perf_counter()
        result = fn()
        times.append(time.perf_counter() - start)
    return times, result


def main(args: list[str] | None = None) -> int:
    opts = parse_args(args)
    if opts.frames < 1 or opts.repeat < 1:
        raise SystemExit("--frames and --repeat must be >= 1")
    scene = default_scene()
    fps = DEFAULT_PARAMS.fps
    n_decisions = math.ceil(opts.frames / DEFAULT_PARAMS.frames_per_decision)
    actions = np.random.default_rng(opts.seed).integers(0, 12, size=(n_decisions, len(scene.agent_indices)))
    frames = rollout(scene, actions, [20.0] * len(scene.agent_indices))
    frames = type(frames)(*(field[: opts.frames] for field in frames))

    render_times, images = _timed(
        lambda: render_frames(scene, frames, fps=fps, size=opts.size, trails=opts.trails,
                              supersample=opts.supersample), opts.repeat)
    with tempfile.TemporaryDirectory() as tmp:
        path = Path(tmp) / f"bench.{opts.format}"
        encode_times, _ = _timed(lambda: write_video(path, images, fps=fps), opts.repeat)
        size_bytes = path.stat().st_size
        if opts.keep is not None:
            os.replace(path, opts.keep)

    def fmt(ts: list[float]) -> str:
        runs = ", ".join(f"{t:.3f}" for t in ts)
        return f"best {min(ts):.3f} s, median {statistics.median(ts):.3f} s (runs: {runs}; the first is cold)"

    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, "
          f"Python {platform.python_version()}, {platform.system()}")
    print(f"video: {images.shape[0]} frames {images.shape[2]}x{images.shape[1]} at {fps:g} fps, "
          f"trails {opts.trails:g} s, supersample {opts.supersample}, {opts.format} {size_bytes / 1024:.0f} KiB")
    print(f"render: {1000 * min(render_times) / images.shape[0]:.2f} ms/frame; {fmt(render_times)}")
    print(f"encode: {fmt(encode_times)}")
    print(f"total:  best {min(render_times) + min(encode_times):.3f} s, "
          f"cold {render_times[0] + encode_times[0]:.3f} s")
    result = {"frames": int(images.shape[0]), "size": opts.size, "render_best": min(render_times),
              "encode_best": min(encode_times), "total_best": min(render_times) + min(encode_times),
              "total_cold": render_times[0] + encode_times[0],
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
              "command": "benchmarks/bench_render.py " + " ".join(args or [])}
    save_result("render", result, measures=PHYSICS)
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
