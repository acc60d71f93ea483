"""Trajectories made elsewhere (another simulator, a hand-animated clip, tracked video) as stimuli.

The JSON format ``flatland-trajectories`` (version 1), every length in room units and every time in seconds::

    {"format": "flatland-trajectories", "version": 1,
     "room": {"width": 20, "height": 20},
     "walls": [{"start": [x, y], "end": [x, y], "thickness": 0.4}, ...],          # optional; one thickness
     "landmarks": [{"name": "red", "colour": "#d62728", "position": [x, y], "size": [w, h]}, ...],
     "entities": [{"name": "orange", "kind": "agent", "colour": "#ff7f0e",
                   "shape": {"circle": {"radius": 0.8}}                  # or {"polygon": [[dx, dy], ...]}
                   "mass": 2.0}, ...],                                    # mass optional (density 1)
     "frames": [{"t": 0.0, "positions": {"orange": [x, y], ...},
                 "velocities": {...},                                     # optional, every frame or none
                 "attached": {"orange": "ball"}}, ...]}                   # optional: what an agent holds

``position`` of a landmark is its centre; the room's corner is (0, 0); frames come at any rate, the first at
t = 0 (the initial state), times strictly increasing.

Conversion (``trajectories_to_stimulus``), each step recorded in the stimulus's ``metadata["import"]``:
- a **polygon** (vertices relative to the entity's recorded position, not rotating) becomes the circle of
  equal area, sqrt(A / pi), centred on the polygon's centroid: the recorded positions are shifted by the
  centroid's offset;
- the world has one wall thickness: walls of different thicknesses are refused;
- frames are **resampled** to the stimulus's frame times k / fps (30 fps, k >= 1) by linear interpolation, to
  whole decision steps (0.1 s; the recording's tail shorter than a step is dropped); **velocities** where
  missing are estimated by finite differences of the recorded positions (``numpy.gradient`` on the recorded
  times); what an agent holds is the last recorded value at or before each frame time;
- **contacts** the recording makes are accepted: an entity may reach into a wall, beyond the room's edge or
  into another entity by up to ``tolerance`` (default ``POSITION_TOLERANCE``, 0.15). The initial state is moved
  by at most that much to where the world can start from (the move is recorded). What is further is
  physically impossible and refused, naming the file's frame, its time, the entity and the reason.
``stimulus_to_trajectories`` writes a stimulus in this format, so a stimulus exported and imported back is the
same within the resampling error.
"""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np

from flatland_ppl.errors import SceneError, StimulusError
from flatland_ppl.physics.params import DEFAULT_PARAMS, PhysicsParams
from flatland_ppl.physics.scene import EntitySpec, Landmark, SceneSpec, Wall, validate_scene
from flatland_ppl.physics.validation import (
    MAX_ENTITIES,
    MAX_FRAMES,
    MAX_MAGNITUDE,
    POSITION_TOLERANCE,
    WALL_SLACK,
    check_positions,
    is_finite_number,
    parse_json,
)
from flatland_ppl.physics.world import NO_ATTACHMENT, Frames

FORMAT = "flatland-trajectories"
VERSION = 1
DEFAULT_TOLERANCE = POSITION_TOLERANCE  # the contact slack every stimulus file allows
MAX_FILE_BYTES = 512_000_000  # a recording of MAX_FRAMES frames of a few entities, written as JSON
DEFAULT_COLOURS = {"agent": ("#ff7f0e", "#9467bd", "#2ca02c", "#8c564b"), "object": ("#7f7f7f", "#bcbd22")}
_TOP = ("format", "version", "room", "walls", "landmarks", "entities", "frames")


class _Reader:
    """Field checks that name the file and the field."""

    def __init__(self, where: str):
        self.where = where

    def fail(self, message: str):
        raise StimulusError(f"{self.where}: {message}")

    def keys(self, data, required, optional, field: str) -> dict:
        if not isinstance(data, dict):
            self.fail(f"{field} must be an object, got {type(data).__name__}")
        missing = [k for k in required if k not in data]
        if missing:
            self.fail(f"{field}: missing field(s) {', '.join(missing)}")
        extra = sorted(set(data) - set(required) - set(optional))
        if extra:
            self.fail(f"{field}: unknown field(s) {', '.join(extra)}")
        return data

    def number(self, value, field: str, *, positive: bool = False) -> float:
        if not is_finite_number(value, MAX_MAGNITUDE):
            self.fail(f"{field} must be a finite number of magnitude at most {MAX_MAGNITUDE:g}, got "
                      f"{str(value)[:40]}")
        if positive and value <= 0:
            self.fail(f"{field} must be positive, got {value!r}")
        return float(value)

    def pair(self, value, field: str) -> tuple[float, float]:
        if not (isinstance(value, (list, tuple)) and len(value) == 2):
            self.fail(f"{field} must be a pair of numbers [x, y], got {value!r}")
        return self.number(value[0], field), self.number(value[1], field)

    def string(self, value, field: str) -> str:
        if not isinstance(value, str) or not value:
            self.fail(f"{field} must be a non-empty string, got {value!r}")
        return value

    def items(self, value, field: str) -> list:
        if not isinstance(value, list):
            self.fail(f"{field} must be a list, got {type(value).__name__}")
        return value


def _polygon(r: _Reader, vertices, field: str) -> tuple[float, np.ndarray]:
    """(area, centroid) of a simple polygon by the shoelace formula."""
    pts = np.array([r.pair(v, f"{field}[{k}]") for k, v in enumerate(r.items(vertices, field))])
    if len(pts) < 3:
        r.fail(f"{field}: a polygon needs at least 3 vertices, got {len(pts)}")
    x, y = pts[:, 0], pts[:, 1]
    cross = x * np.roll(y, -1) - np.roll(x, -1) * y
    area = cross.sum() / 2
    if abs(area) < 1e-12:
        r.fail(f"{field}: the polygon has no area")
    centroid = np.array([((x + np.roll(x, -1)) * cross).sum(), ((y + np.roll(y, -1)) * cross).sum()]) / (6 * area)
    return abs(float(area)), centroid


def _entities(r: _Reader, data) -> tuple[list[dict], list[dict]]:
    out, notes, counts = [], [], {"agent": 0, "object": 0}
    for k, e in enumerate(r.items(data, "entities")):
        field = f"entities[{k}]"
        r.keys(e, ("name", "kind", "shape"), ("colour", "mass"), field)
        name, kind = r.string(e["name"], f"{field}.name"), r.string(e["kind"], f"{field}.kind")
        if kind not in counts:
            r.fail(f"{field}.kind: {kind!r} is not 'agent' or 'object'")
        shape = r.keys(e["shape"], (), ("circle", "polygon"), f"{field}.shape")
        if len(shape) != 1:
            r.fail(f"{field}.shape: give exactly one of circle or polygon")
        offset = np.zeros(2)
        if "circle" in shape:
            circle = r.keys(shape["circle"], ("radius",), (), f"{field}.shape.circle")
            radius = r.number(circle["radius"], f"{field}.shape.circle.radius", positive=True)
        else:
            area, offset = _polygon(r, shape["polygon"], f"{field}.shape.polygon")
            radius = math.sqrt(area / math.pi)
            notes.append({"entity": name, "rule": "polygon -> circle of equal area at its centroid",
                          "area": area, "radius": radius, "centroid_offset": offset.tolist()})
        colours = DEFAULT_COLOURS[kind]
        colour = r.string(e["colour"], f"{field}.colour") if "colour" in e else colours[counts[kind] % len(colours)]
        counts[kind] += 1
        density = 1.0
        if "mass" in e:
            density = r.number(e["mass"], f"{field}.mass", positive=True) / (math.pi * radius ** 2)
        out.append({"name": name, "kind": kind, "radius": radius, "colour": colour, "density": density,
                    "offset": offset})
    if not out:
        r.fail("entities: a scene needs at least one entity")
    if len(out) > MAX_ENTITIES:
        r.fail(f"entities: {len(out)} entities, more than the limit of {MAX_ENTITIES}")
    names = [e["name"] for e in out]
    if len(set(names)) != len(names):
        r.fail(f"entities: names must be unique, got {names}")
    return out, notes


def _walls(r: _Reader, data) -> tuple[tuple[Wall, ...], float]:
    walls, thickness = [], None
    for k, w in enumerate(r.items(data, "walls")):
        field = f"walls[{k}]"
        r.keys(w, ("start", "end", "thickness"), (), field)
        t = r.number(w["thickness"], f"{field}.thickness", positive=True)
        if thickness is not None and abs(t - thickness) > 1e-9:
            r.fail(f"{field}.thickness: {t:g} differs from the other walls' {thickness:g}; the world has one wall "
                   "thickness")
        thickness = t
        walls.append(Wall(r.pair(w["start"], f"{field}.start"), r.pair(w["end"], f"{field}.end")))
    return tuple(walls), (DEFAULT_PARAMS.wall_radius * 2 if thickness is None else thickness)


def _landmarks(r: _Reader, data) -> tuple[Landmark, ...]:
    out = []
    for k, lm in enumerate(r.items(data, "landmarks")):
        field = f"landmarks[{k}]"
        r.keys(lm, ("name", "colour", "position", "size"), (), field)
        cx, cy = r.pair(lm["position"], f"{field}.position")
        size = lm["size"]
        w, h = (size, size) if isinstance(size, (int, float)) and not isinstance(size, bool) else \
            r.pair(size, f"{field}.size")
        w, h = r.number(w, f"{field}.size", positive=True), r.number(h, f"{field}.size", positive=True)
        out.append(Landmark(r.string(lm["name"], f"{field}.name"), r.string(lm["colour"], f"{field}.colour"),
                            (cx - w / 2, cy - h / 2), (cx + w / 2, cy + h / 2)))
    return tuple(out)


def _frames(r: _Reader, data, entities: list[dict]):
    """Recorded times (T,), positions (T, n, 2), velocities (T, n, 2) or None, attached names (T, m)."""
    names = [e["name"] for e in entities]
    agents = [e["name"] for e in entities if e["kind"] == "agent"]
    frames = r.items(data, "frames")
    if len(frames) < 2:
        r.fail(f"frames: at least 2 frames are needed, got {len(frames)}")
    if len(frames) > MAX_FRAMES:
        r.fail(f"frames: {len(frames):,} frames, more than the limit of {MAX_FRAMES:,}")
    times, positions, velocities, attached = [], [], [], []
    with_velocities = None
    for f, frame in enumerate(frames):
        field = f"frames[{f}]"
        r.keys(frame, ("t", "positions"), ("velocities", "attached"), field)
        t = r.number(frame["t"], f"{field}.t")
        if f == 0 and t != 0:
            r.fail(f"{field}.t: the first frame is the initial state, at t = 0, got {t:g}")
        if times and t <= times[-1]:
            r.fail(f"{field}.t: times must increase, got {t:g} after {times[-1]:g}")
        times.append(t)
        pos = r.keys(frame["positions"], names, (), f"{field}.positions")
        positions.append([r.pair(pos[n], f"{field}.positions.{n}") for n in names])
        if with_velocities is None:
            with_velocities = "velocities" in frame
        if ("velocities" in frame) != with_velocities:
            r.fail(f"{field}: give velocities in every frame or in none")
        if with_velocities:
            vel = r.keys(frame["velocities"], names, (), f"{field}.velocities")
            velocities.append([r.pair(vel[n], f"{field}.velocities.{n}") for n in names])
        held = r.keys(frame.get("attached", {}), (), agents, f"{field}.attached")
        row = []
        for a in agents:
            target = held.get(a)
            if target is not None and (target not in names or target == a):
                r.fail(f"{field}.attached.{a}: {target!r} is not another entity of the scene")
            row.append(-1 if target is None else names.index(target))
        attached.append(row)
    pos = np.array(positions) + np.array([e["offset"] for e in entities])[None]
    vel = np.array(velocities) if with_velocities else None
    return np.array(times), pos, vel, np.array(attached, dtype=np.int64)


def _impossible(scene: SceneSpec, positions: np.ndarray, times: np.ndarray, tolerance: float, r: _Reader) -> None:
    """Refuse the first entity further than ``tolerance`` into a wall, beyond the room or into another."""
    at = lambda f: f"frame {f} (t = {times[f]:g} s)"  # noqa: E731
    check_positions(r.where, scene, positions, StimulusError, tolerance=tolerance, frame_label=at)
    for i, e in enumerate(scene.entities):
        for j in range(i + 1, len(scene.entities)):
            other = scene.entities[j]
            overlap = e.radius + other.radius - np.linalg.norm(positions[:, i] - positions[:, j], axis=-1)
            if (overlap > tolerance).any():
                f = int(np.argmax(overlap > tolerance))
                r.fail(f"{at(f)}: entities {e.name!r} and {other.name!r} overlap by {overlap[f]:.3f} "
                       f"(tolerance {tolerance:g})")


def _settled(scene: SceneSpec, start: np.ndarray) -> np.ndarray:
    """The initial positions moved (by at most the tolerance, already checked) to where the world can start."""
    p = start.copy()
    for _ in range(20):
        moved = False
        for i, e in enumerate(scene.entities):
            lo, hi = np.array([e.radius, e.radius]), np.array([scene.width - e.radius, scene.height - e.radius])
            q = np.clip(p[i], lo, hi)
            for wall in scene.walls:
                a, b = np.array(wall.start), np.array(wall.end)
                ab = b - a
                t = 0.0 if not ab @ ab else float(np.clip((q - a) @ ab / (ab @ ab), 0, 1))
                away = q - (a + t * ab)
                d, need = float(np.linalg.norm(away)), e.radius + scene.wall_radius - WALL_SLACK + 1e-9
                if d < need and d > 0:
                    q = a + t * ab + away / d * need
            for j in range(len(scene.entities)):
                if j != i:
                    gap = q - p[j]
                    d, need = float(np.linalg.norm(gap)), e.radius + scene.entities[j].radius + 1e-9
                    if 0 < d < need:
                        q = q + gap / d * (need - d) / 2 + 1e-12
            if not np.allclose(q, p[i], atol=0, rtol=0):
                p[i], moved = q, True
        if not moved:
            break
    return p


def trajectories_to_stimulus(data: dict, *, tolerance: float = DEFAULT_TOLERANCE, name: str = "imported",
                             params: PhysicsParams = DEFAULT_PARAMS, where: str = "trajectories"):
    """A ``Stimulus`` from the dict form of the format (see the module docstring); a ``StimulusError`` naming
    the field, or the frame, entity and reason, if the recording cannot be one."""
    from flatland_ppl.physics.stimulus import Stimulus, validate_stimulus

    r = _Reader(where)
    if not (isinstance(tolerance, (int, float)) and 0 <= tolerance <= DEFAULT_TOLERANCE):
        r.fail(f"tolerance must be in [0, {DEFAULT_TOLERANCE}] (the slack a stimulus file allows), got {tolerance!r}")
    r.keys(data, ("format", "version", "room", "entities", "frames"), ("walls", "landmarks"), "the file")
    if data["format"] != FORMAT:
        r.fail(f"format: expected {FORMAT!r}, got {data['format']!r}")
    if data["version"] != VERSION:
        r.fail(f"version: this Flatland reads version {VERSION}, got {data['version']!r}")
    room = r.keys(data["room"], ("width", "height"), (), "room")
    width, height = (r.number(room[k], f"room.{k}", positive=True) for k in ("width", "height"))
    walls, thickness = _walls(r, data.get("walls", []))
    landmarks = _landmarks(r, data.get("landmarks", []))
    entities, notes = _entities(r, data["entities"])
    times, positions, velocities, attached = _frames(r, data["frames"], entities)
    specs = tuple(EntitySpec(e["name"], e["kind"], e["radius"], e["colour"], (0.0, 0.0), density=e["density"])
                  for e in entities)
    scene = SceneSpec(width, height, walls, landmarks, specs, layout="imported", wall_radius=thickness / 2)
    _impossible(scene, positions, times, tolerance, r)

    fps = 1.0 / (params.dt * params.steps_per_frame)
    n_frames = int(math.floor(times[-1] * fps + 1e-9)) // params.frames_per_decision * params.frames_per_decision
    if n_frames == 0:
        r.fail(f"frames: the recording lasts {times[-1]:g} s; a stimulus needs at least one decision step "
               f"({params.frames_per_decision / fps:g} s)")
    if velocities is None:
        velocities = np.gradient(positions, times, axis=0)
        notes.append({"rule": "velocities estimated by finite differences of the recorded positions"})
    grid = np.arange(1, n_frames + 1) / fps
    interp = lambda a: np.stack([[np.interp(grid, times, a[:, i, c]) for c in range(2)]  # noqa: E731
                                 for i in range(a.shape[1])]).transpose(2, 0, 1)
    new_pos, new_vel = interp(positions), interp(velocities)
    held = attached[np.searchsorted(times, grid + 1e-12, side="right") - 1]
    start = _settled(scene, positions[0])
    if not np.array_equal(start, positions[0]):
        moves = np.linalg.norm(start - positions[0], axis=1)
        notes.append({"rule": "initial state moved out of contact", "moved": {
            e.name: float(m) for e, m in zip(specs, moves) if m > 0}})
    scene = scene.with_positions(start, velocities[0])
    try:
        validate_scene(scene)
    except SceneError as exc:
        r.fail(f"frame 0 (t = 0 s): {exc}")
    n = len(specs)
    frames = Frames(new_pos, new_vel, np.zeros((n_frames, n)), np.zeros((n_frames, n)),
                    held.astype(np.int64).reshape(n_frames, len(scene.agent_indices)))
    notes.append({"rule": "resampled", "recorded_frames": int(len(times)), "recorded_seconds": float(times[-1]),
                  "fps": fps, "frames": n_frames, "tolerance": float(tolerance)})
    stim = Stimulus(scene=scene, params=params, frames=frames, actions=None, ground_truth=None,
                    metadata={"name": name, "created_by": "flatland import", "import": notes})
    try:
        return validate_stimulus(stim, where=where)
    except StimulusError as exc:  # pragma: no cover - the checks above come first
        raise StimulusError(str(exc)) from None


def load_trajectories(path: str | os.PathLike, **kwargs):
    """``trajectories_to_stimulus`` of a JSON file (its name is the stimulus's name unless given)."""
    path = Path(path)
    if not path.is_file():
        raise StimulusError(f"{path}: no such file")
    if path.stat().st_size > MAX_FILE_BYTES:
        raise StimulusError(f"{path}: {path.stat().st_size:,} bytes, more than the limit of {MAX_FILE_BYTES:,}")
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError:
        raise StimulusError(f"{path}: not a UTF-8 text file") from None
    data = parse_json(text, str(path), StimulusError, max_bytes=MAX_FILE_BYTES)
    kwargs.setdefault("name", path.stem)
    return trajectories_to_stimulus(data, where=str(path), **kwargs)


def stimulus_to_trajectories(stim) -> dict:
    """A stimulus in the format: the initial state at t = 0, then every frame at its time."""
    scene = stim.scene
    names = scene.entity_names
    agents = [names[i] for i in scene.agent_indices]
    starts = [(e.position, e.velocity) for e in scene.entities]

    def frame(t, positions, velocities, attached):
        out = {"t": float(t), "positions": {n: [float(v) for v in p] for n, p in zip(names, positions)},
               "velocities": {n: [float(v) for v in p] for n, p in zip(names, velocities)}}
        held = {a: names[int(h)] for a, h in zip(agents, attached) if int(h) != NO_ATTACHMENT}
        if held:
            out["attached"] = held
        return out

    frames = [frame(0.0, [p for p, _ in starts], [v for _, v in starts], [NO_ATTACHMENT] * len(agents))]
    frames += [frame((k + 1) / stim.fps, stim.frames.positions[k], stim.frames.velocities[k], stim.frames.attached[k])
               for k in range(stim.n_frames)]
    return {
        "format": FORMAT, "version": VERSION, "room": {"width": scene.width, "height": scene.height},
        "walls": [{"start": list(w.start), "end": list(w.end), "thickness": 2 * scene.wall_radius}
                  for w in scene.walls],
        "landmarks": [{"name": lm.name, "colour": lm.colour, "position": list(lm.centre),
                       "size": [lm.upper[0] - lm.lower[0], lm.upper[1] - lm.lower[1]]} for lm in scene.landmarks],
        "entities": [{"name": e.name, "kind": e.kind, "colour": e.colour, "shape": {"circle": {"radius": e.radius}},
                      "mass": e.mass} for e in scene.entities],
        "frames": frames,
    }


__all__ = ["DEFAULT_TOLERANCE", "FORMAT", "VERSION", "load_trajectories", "stimulus_to_trajectories",
           "trajectories_to_stimulus"]
