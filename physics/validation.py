"""One validation for recorded motion, shared by the stimulus loader, the stream reader and the importer.

Every reader of motion — :func:`physics.stimulus.load_stimulus` (``.npz`` files),
:func:`physics.stream.read_stream` (``.jsonl`` streams, frame by frame) and
:func:`physics.trajectories.load_trajectories` (``flatland-trajectories`` JSON) — checks its input here, so a
limit or an invariant holds, and is worded, the same way whichever way the motion arrives.

Limits, checked before anything of that size is allocated:

=====================  ==============  ==================================================================
limit                  value           what it bounds
=====================  ==============  ==================================================================
``MAX_ENTITIES``       64              entities in a scene (the pairwise checks are quadratic)
``MAX_FRAMES``         216,000         recorded frames (two hours at 30 fps)
``MAX_JSON_DEPTH``     64              nesting of any JSON text (metadata, a stream line, an import file)
``MAX_META_BYTES``     16,000,000      a stimulus's ``meta`` text, a stream line, an import file
``MAX_ARRAY_BYTES``    221,184,000     an array a ``.npy`` header may declare (the largest positions)
``MAX_MAGNITUDE``      1e12            any coordinate, velocity or size (an integer of 400 digits is not one)
=====================  ==============  ==================================================================

Physical invariants of recorded motion (:func:`check_motion`; frame by frame for a stream):

- every position and velocity finite; every entity inside the room and clear of walls, within
  ``POSITION_TOLERANCE`` (0.15, the contact slack of a recording);
- speeds at most ``MAX_SPEED`` (1,000 room units per second; a push of 45 moves a ball about 10 per second);
- at most ``MAX_JUMP`` (3 room units) between two frames, the first frame against the scene's start;
- no two entities' centres closer than ``MIN_CENTRE_FRACTION`` (half) of their radii's sum;
- what an agent holds is another entity's index (or -1), at a surface gap of at most ``MAX_HOLD_GAP`` (0.6;
  the grab reach is 0.3).

Each check raises the caller's error class (:class:`StimulusError`, :class:`StreamError`) with a message
that starts with ``where`` (the file, or the stream's file and line) and names the field, the frame, the
entity and the reason.
"""

from __future__ import annotations

import json
import math

import numpy as np

from flatland_ppl.errors import SceneError

MAX_ENTITIES = 64
MAX_FRAMES = 216_000
MAX_JSON_DEPTH = 64
MAX_META_BYTES = 16_000_000
MAX_ARRAY_BYTES = MAX_FRAMES * MAX_ENTITIES * 2 * 8
MAX_MAGNITUDE = 1e12
POSITION_TOLERANCE = 0.15
MAX_SPEED = 1000.0
MAX_JUMP = 3.0
MAX_HOLD_GAP = 0.6
MIN_CENTRE_FRACTION = 0.5
WALL_SLACK = 0.05  # scene.check_position's own allowance at walls

NO_ATTACHMENT = -1


def json_depth_ok(text: str, limit: int = MAX_JSON_DEPTH) -> bool:
    """Whether no JSON container in ``text`` nests deeper than ``limit`` (brackets outside strings)."""
    if text.count("[") + text.count("{") <= limit:  # cannot nest deeper: no scan (every frame of a stream)
        return True
    depth, in_string, escaped = 0, False, False
    for ch in text:
        if in_string:
            if escaped:
                escaped = False
            elif ch == "\\":
                escaped = True
            elif ch == '"':
                in_string = False
        elif ch == '"':
            in_string = True
        elif ch in "[{":
            depth += 1
            if depth > limit:
                return False
        elif ch in "]}":
            depth -= 1
    return True


def parse_json(text: str, where: str, error: type[Exception], what: str = "", *,
               max_bytes: int = MAX_META_BYTES) -> object:
    """``json.loads(text)`` within the size and nesting limits; every failure one ``error`` naming ``where``."""
    prefix = f"{where}: {what}: " if what else f"{where}: "
    if len(text) > max_bytes:
        raise error(f"{prefix}{len(text):,} characters of JSON, more than the limit of {max_bytes:,}")
    if not json_depth_ok(text):
        raise error(f"{prefix}JSON nested deeper than {MAX_JSON_DEPTH} levels")
    try:
        return json.loads(text)
    except json.JSONDecodeError as exc:
        raise error(f"{prefix}not valid JSON ({exc.msg} at line {exc.lineno} column {exc.colno})") from None
    except (ValueError, RecursionError) as exc:  # e.g. an integer of more than 4,300 digits
        raise error(f"{prefix}cannot be read ({str(exc)[:160]})") from None


def is_number(value) -> bool:
    """A JSON number a float can hold (an integer of 400 digits is not; neither is ``true``)."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        return False
    try:
        float(value)
    except OverflowError:
        return False
    return True


def is_finite_number(value, limit: float = math.inf) -> bool:
    """A number that is finite and at most ``limit`` in magnitude."""
    return is_number(value) and math.isfinite(value) and abs(value) <= limit


def _segment_distances(points: np.ndarray, start, end) -> np.ndarray:
    """Distance of each point (..., 2) to the segment ``start``–``end``."""
    a, b = np.asarray(start, dtype=float), np.asarray(end, dtype=float)
    ab = b - a
    denom = float(ab @ ab)
    t = np.zeros(points.shape[:-1]) if denom == 0 else np.clip((points - a) @ ab / denom, 0.0, 1.0)
    return np.linalg.norm(points - (a + t[..., None] * ab), axis=-1)


def segment_distance(point, start, end) -> float:
    """Euclidean distance from ``point`` to the segment ``start``-``end``."""
    p, a, b = (np.asarray(x, dtype=float) for x in (point, start, end))
    ab = b - a
    denom = float(ab @ ab)
    t = 0.0 if denom == 0 else float(np.clip((p - a) @ ab / denom, 0.0, 1.0))
    return float(np.linalg.norm(p - (a + t * ab)))


def check_position(scene, index: int, position, *, where: str, tolerance: float = 1e-6) -> None:
    """Raise SceneError if entity ``index`` of ``scene`` (a SceneSpec) at ``position`` is outside the room or inside
    a wall."""
    ent = scene.entities[index]
    x, y = (float(v) for v in position)
    if not (math.isfinite(x) and math.isfinite(y)):
        raise SceneError(f"{where}: entity {ent.name!r} has a non-finite position ({x}, {y})")
    r = ent.radius
    reach = max(r - x, x - (scene.width - r), r - y, y - (scene.height - r))
    if reach > tolerance:
        raise SceneError(f"{where}: entity {ent.name!r} at ({x:.3f}, {y:.3f}) is outside the "
                         f"{scene.width:g}x{scene.height:g} room by {reach:.3f} (allowed {tolerance:g})")
    for k, wall in enumerate(scene.walls):
        depth = r + scene.wall_radius - 0.05 - segment_distance((x, y), wall.start, wall.end)
        if depth > tolerance:
            raise SceneError(f"{where}: entity {ent.name!r} at ({x:.3f}, {y:.3f}) is inside wall {k} by "
                             f"{depth:.3f} (allowed {tolerance:g})")


def check_positions(where: str, scene, positions: np.ndarray, error: type[Exception], *,
                    tolerance: float = POSITION_TOLERANCE, first_frame: int = 0, frame_label=None) -> None:
    """Every entity in every frame (F, n, 2) inside the room and clear of walls, within ``tolerance``."""
    loose = tolerance - 1e-9  # a looser filter than check_position's (reach > tolerance), as at the walls below
    radii = np.array([e.radius for e in scene.entities])
    x, y = positions[..., 0], positions[..., 1]
    suspect = ((x < radii - loose) | (x > scene.width - radii + loose)
               | (y < radii - loose) | (y > scene.height - radii + loose))
    for wall in scene.walls:
        dist = _segment_distances(positions, wall.start, wall.end)
        suspect |= dist < radii + scene.wall_radius - WALL_SLACK - tolerance + 1e-9
    for frame, i in np.argwhere(suspect):  # the vectorised filter is looser; check_position has the last word
        label = frame_label(int(frame)) if frame_label else f"positions: frame {first_frame + int(frame)}"
        try:
            check_position(scene, int(i), positions[frame, i], where=label, tolerance=tolerance)
        except SceneError as exc:
            raise error(f"{where}: {exc}") from None


def check_motion(where: str, scene, positions: np.ndarray, velocities: np.ndarray, attached: np.ndarray,
                 error: type[Exception], *, previous: np.ndarray | None = None, first_frame: int = 0) -> None:
    """The physical invariants (module docstring) of frames ``first_frame ...`` of a recording.

    ``positions`` and ``velocities`` are (F, n, 2) floats, ``attached`` (F, m) integers; ``previous`` is the
    positions (n, 2) of the frame before the first one (the scene's start when omitted).
    """
    with np.errstate(over="ignore", invalid="ignore"):  # magnitudes of 1e308 are refused, not warned about
        _check_motion(where, scene, positions, velocities, attached, error, previous, first_frame)


def _check_motion(where, scene, positions, velocities, attached, error, previous, first_frame) -> None:
    names = [e.name for e in scene.entities]
    n, agents = len(names), list(scene.agent_indices)

    def fail(field: str, f: int, message: str):
        raise error(f"{where}: {field}: frame {first_frame + f}: {message}")

    for field, arr in (("positions", positions), ("velocities", velocities)):
        bad = ~np.isfinite(arr)
        if bad.any():
            f, e, c = (int(v) for v in np.argwhere(bad)[0])
            fail(field, f, f"entity {names[e]!r} has a non-finite value {arr[f, e, c]}")
    check_positions(where, scene, positions, error, first_frame=first_frame)

    speed = np.hypot(velocities[..., 0], velocities[..., 1])
    if speed.size and speed.max() > MAX_SPEED:
        f, e = (int(v) for v in np.unravel_index(int(np.argmax(speed)), speed.shape))
        fail("velocities", f, f"entity {names[e]!r} moves at {speed[f, e]:.3g} room units per second, above "
                              f"{MAX_SPEED:g}")
    before = (np.array([e.position for e in scene.entities], dtype=float) if previous is None
              else np.asarray(previous, dtype=float))
    jump = np.linalg.norm(np.diff(np.concatenate([before[None], positions]), axis=0), axis=-1)
    if jump.size and jump.max() > MAX_JUMP:
        f, e = (int(v) for v in np.unravel_index(int(np.argmax(jump)), jump.shape))
        fail("positions", f, f"entity {names[e]!r} jumps {jump[f, e]:.3g} room units in one frame (at most "
                             f"{MAX_JUMP:g})")
    radii = np.array([e.radius for e in scene.entities])
    for a in range(n):
        for b in range(a + 1, n):
            d = np.linalg.norm(positions[:, a] - positions[:, b], axis=-1)
            bad = d < MIN_CENTRE_FRACTION * (radii[a] + radii[b])
            if bad.any():
                f = int(np.argmax(bad))
                fail("positions", f, f"entities {names[a]!r} and {names[b]!r} overlap (centres {d[f]:.3g} apart, "
                                     f"radii {radii[a]:.3g} and {radii[b]:.3g})")

    if not agents:
        return
    bad = (attached < NO_ATTACHMENT) | (attached >= n)
    if bad.any():
        f, k = (int(v) for v in np.argwhere(bad)[0])
        fail("attached", f, f"agent {names[agents[k]]!r} holds entity index {int(attached[f, k])}, outside "
                            f"-1..{n - 1}")
    selfs = attached == np.array(agents)[None, :]
    if selfs.any():
        f, k = (int(v) for v in np.argwhere(selfs)[0])
        fail("attached", f, f"agent {names[agents[k]]!r} is attached to itself")
    for k, agent in enumerate(agents):
        frames_held = np.flatnonzero(attached[:, k] >= 0)
        held = attached[frames_held, k]
        gaps = (np.linalg.norm(positions[frames_held, agent] - positions[frames_held, held], axis=-1)
                - radii[agent] - radii[held])
        if gaps.size and gaps.max() > MAX_HOLD_GAP:
            i = int(np.argmax(gaps > MAX_HOLD_GAP))
            fail("attached", int(frames_held[i]), f"{names[agent]!r} holds {names[int(held[i])]!r} "
                                                  f"{gaps[i]:.3g} room units away (at most {MAX_HOLD_GAP:g})")


__all__ = [
    "MAX_ARRAY_BYTES", "MAX_ENTITIES", "MAX_FRAMES", "MAX_HOLD_GAP", "MAX_JSON_DEPTH", "MAX_JUMP",
    "MAX_MAGNITUDE", "MAX_META_BYTES", "MAX_SPEED", "MIN_CENTRE_FRACTION", "POSITION_TOLERANCE",
    "check_motion", "check_position", "check_positions", "segment_distance", "is_finite_number", "is_number", "json_depth_ok", "parse_json",
]
