"""A stimulus as a live stream: an append-only JSON-lines file that a reader can follow while it is written.

Format ``flatland-stream/1`` (one JSON object per line, floats written losslessly):
- line 1, the header: ``{"format": "flatland-stream/1", "scene": scene_to_dict(...), "physics": params.to_dict()}``;
- one line per recorded frame: ``{"frame": k, "positions": [[x, y], ...], "velocities": ..., "angles": ...,
  "angular_velocities": ..., "attached": [...]}`` (the fields of :class:`physics.world.Frames` at frame k);
- optionally a last line ``{"end": true, "ground_truth": {...}}``; without it a follower waits for more frames
  until its ``timeout``.

A follower only consumes complete lines (ending in a newline), so it never sees a half-written frame.

Every frame is checked as a stimulus file's frames are, by the same code (:mod:`physics.validation`):
positions inside the room and clear of walls, speeds, jumps from the frame before, overlaps, what an agent
holds and how far away; a line longer than ``MAX_LINE`` characters or nested deeper than the JSON limit is
refused. Every error names the file, the line and the reason.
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
from .validation import MAX_SPEED, check_motion, parse_json
from .world import Frames, WorldState, frozen_state

FORMAT = "flatland-stream/1"
FIELDS = Frames._fields
MAX_LINE = 4_000_000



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
            try:
                chunk = fh.readline(MAX_LINE + 1)
            except UnicodeDecodeError:
                raise StreamError(f"{path}:{number + 1}: not UTF-8 text") from None
            if len(chunk) > MAX_LINE:
                raise StreamError(f"{path}:{number + 1}: line longer than {MAX_LINE} characters")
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
    except (KeyError, TypeError, ValueError, OverflowError, AttributeError) as err:
        raise StreamError(f"{path}:1: bad header: {err}") from None
    n, m = len(scene.entities), len(scene.agent_indices)
    shapes = {"positions": (n, 2), "velocities": (n, 2), "angles": (n,), "angular_velocities": (n,),
              "attached": (m,)}

    def frames() -> Iterator[WorldState]:
        expected, previous = 0, None
        for number, line in lines:
            obj = _parse(path, number, line)
            if obj.get("end"):
                return
            if obj.get("frame") != expected:
                raise StreamError(f"{path}:{number}: expected frame {expected}, got {obj.get('frame')!r}")
            arrays = {}
            where = f"{path}:{number}"
            for name, shape in shapes.items():
                if name == "attached":
                    raw = obj.get(name)
                    if (not isinstance(raw, list) or len(raw) != m
                            or any(isinstance(v, bool) or not isinstance(v, int) or abs(v) > 2 ** 62 for v in raw)):
                        raise StreamError(f"{where}: frame {expected}: 'attached' must be {m} integers")
                    arrays[name] = np.asarray(raw, dtype=np.int64)
                    continue
                try:
                    arr = np.asarray(obj[name], dtype=np.float64)
                except (KeyError, TypeError, ValueError, OverflowError):
                    raise StreamError(f"{where}: frame {expected}: missing or non-numeric {name!r}") from None
                if arr.shape != shape or not np.isfinite(arr).all():
                    raise StreamError(f"{where}: frame {expected}: {name!r} must be finite with shape {shape}")
                arrays[name] = arr
            check_motion(where, scene, arrays["positions"][None], arrays["velocities"][None],
                         arrays["attached"][None], StreamError, previous=previous, first_frame=expected)
            previous = arrays["positions"]
            expected += 1
            yield frozen_state(*(arrays[name] for name in FIELDS))

    return StreamHeader(scene, params), frames()


def _parse(path: Path, number: int, line: str) -> dict:
    obj = parse_json(line, f"{path}:{number}", StreamError)
    if not isinstance(obj, dict):
        raise StreamError(f"{path}:{number}: each line must be a JSON object")
    return obj


__all__ = ["MAX_LINE", "MAX_SPEED", "FORMAT", "StreamError", "StreamHeader", "StreamWriter", "write_stream", "read_stream"]
