"""A stimulus as a live stream: an append-only JSON-lines file that a reader can follow while it is written.

Format ``flatland-stream/1`` (one JSON object per line, floats written losslessly):
- line 1, the header: ``{"format": "flatland-stream/1", "scene": scene_to_dict(...), "physics": params.to_dict()}``;
- one line per recorded frame: ``{"frame": k, "positions": [[x, y], ...], "velocities": ..., "angles": ...,
  "angular_velocities": ..., "attached": [...]}`` (the fields of :class:`physics.world.Frames` at frame k);
- optionally a last line ``{"end": true, "ground_truth": {...}}``; without it a follower waits for more frames
  until its ``timeout``.

A follower only consumes complete lines (ending in a newline), so it never sees a half-written frame.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path
from typing import Iterator, NamedTuple

import numpy as np

from flatland_ppl.errors import StreamError

from .params import PhysicsParams
from .scene import SceneSpec, scene_from_dict, scene_to_dict
from .world import Frames, WorldState, frozen_state

FORMAT = "flatland-stream/1"
FIELDS = Frames._fields



class StreamHeader(NamedTuple):
    scene: SceneSpec
    params: PhysicsParams


class StreamWriter:
    """Append frames to a stream file, flushing each one so followers see it at once."""

    def __init__(self, path: str | os.PathLike, scene: SceneSpec, params: PhysicsParams):
        self.path = Path(path)
        self._file = open(self.path, "w", encoding="utf-8")
        self._frames = 0
        self._write({"format": FORMAT, "scene": scene_to_dict(scene), "physics": params.to_dict()})

    def _write(self, obj: dict) -> None:
        self._file.write(json.dumps(obj, allow_nan=False) + "\n")
        self._file.flush()

    def write_frame(self, state: WorldState) -> None:
        self._write({"frame": self._frames, **{k: np.asarray(getattr(state, k)).tolist() for k in FIELDS}})
        self._frames += 1

    def close(self, ground_truth: dict | None = None) -> None:
        """Write the end marker (with the ground truth, if any) and close."""
        if not self._file.closed:
            self._write({"end": True, "ground_truth": ground_truth})
            self._file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def write_stream(path: str | os.PathLike, stim, *, frame_seconds: float = 0.0) -> Path:
    """Write a whole stimulus as a stream; ``frame_seconds`` > 0 paces it (1 / fps plays it in real time)."""
    with StreamWriter(path, stim.scene, stim.params) as writer:
        for k in range(stim.n_frames):
            writer.write_frame(stim.frames.state(k))
            if frame_seconds > 0:
                time.sleep(frame_seconds)
        writer.close(stim.ground_truth)
    return Path(path)


def _lines(path: Path, *, follow: bool, poll: float, timeout: float) -> Iterator[tuple[int, str]]:
    """Complete lines of ``path`` with their numbers; when following, wait up to ``timeout`` s for more."""
    waited = 0.0
    number = 0
    buffer = ""
    with open(path, encoding="utf-8") as fh:
        while True:
            chunk = fh.readline()
            if chunk:
                buffer += chunk
                if not buffer.endswith("\n"):
                    continue  # a line still being written
                number += 1
                waited = 0.0
                yield number, buffer
                buffer = ""
                continue
            if not follow:
                if buffer:
                    raise StreamError(f"{path}:{number + 1}: truncated line (the stream ended mid-frame)")
                return
            if waited >= timeout:
                raise StreamError(f"{path}: no new frame for {timeout:g} s and no end marker (is the writer still "
                                  "running?)")
            time.sleep(poll)
            waited += poll


def read_stream(path: str | os.PathLike, *, follow: bool = True, poll: float = 0.02,
                timeout: float = 30.0) -> tuple[StreamHeader, Iterator[WorldState]]:
    """The stream's header and an iterator of its frames as :class:`WorldState`, following a growing file."""
    path = Path(path)
    if not path.exists():
        raise StreamError(f"{path}: no such stream file")
    lines = _lines(path, follow=follow, poll=poll, timeout=timeout)
    try:
        number, first = next(lines)
    except StopIteration:
        raise StreamError(f"{path}: empty stream file") from None
    header = _parse(path, number, first)
    if header.get("format") != FORMAT:
        raise StreamError(f"{path}:1: not a {FORMAT} stream (format {header.get('format')!r})")
    try:
        scene = scene_from_dict(header["scene"], where=f"{path}:1: scene")
        params = PhysicsParams.from_dict(header["physics"])
    except (KeyError, TypeError, ValueError) as err:
        raise StreamError(f"{path}:1: bad header: {err}") from None
    n, m = len(scene.entities), len(scene.agent_indices)
    shapes = {"positions": (n, 2), "velocities": (n, 2), "angles": (n,), "angular_velocities": (n,),
              "attached": (m,)}

    def frames() -> Iterator[WorldState]:
        expected = 0
        for number, line in lines:
            obj = _parse(path, number, line)
            if obj.get("end"):
                return
            if obj.get("frame") != expected:
                raise StreamError(f"{path}:{number}: expected frame {expected}, got {obj.get('frame')!r}")
            arrays = {}
            for name, shape in shapes.items():
                dtype = np.int64 if name == "attached" else np.float64
                try:
                    arr = np.asarray(obj[name], dtype=dtype)
                except (KeyError, TypeError, ValueError):
                    raise StreamError(f"{path}:{number}: frame {expected}: missing or non-numeric {name!r}") from None
                if arr.shape != shape or (dtype == np.float64 and not np.isfinite(arr).all()):
                    raise StreamError(f"{path}:{number}: frame {expected}: {name!r} must be finite with shape {shape}")
                arrays[name] = arr
            expected += 1
            yield frozen_state(*(arrays[name] for name in FIELDS))

    return StreamHeader(scene, params), frames()


def _parse(path: Path, number: int, line: str) -> dict:
    try:
        obj = json.loads(line)
    except json.JSONDecodeError as err:
        raise StreamError(f"{path}:{number}: not JSON: {err.msg}") from None
    if not isinstance(obj, dict):
        raise StreamError(f"{path}:{number}: each line must be a JSON object")
    return obj


__all__ = ["FORMAT", "StreamError", "StreamHeader", "StreamWriter", "write_stream", "read_stream"]
