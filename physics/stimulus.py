"""Stimulus files: one documented, versioned ``.npz`` format for recorded Flatland stimuli.

A stimulus is a scene, the physics parameters it was simulated with, the recorded frames, and optionally
the actions that produced them, the generator's ground truth and free-form metadata. It is stored as ONE
``.npz`` archive (``numpy.savez_compressed``; read with ``numpy.load(path, allow_pickle=False)``, so no
pickle is involved anywhere) with these entries (F = frames, n = entities, m = agents, D = decisions):

=======================  ============  =========  ==========================================================
entry                    shape         dtype      meaning
=======================  ============  =========  ==========================================================
``meta``                 ()            unicode    JSON text, described below
``positions``            (F, n, 2)     float64    entity centres (room units, y up)
``velocities``           (F, n, 2)     float64    entity velocities (room units per second)
``angles``               (F, n)        float64    body angles (radians)
``angular_velocities``   (F, n)        float64    angular velocities (radians per second)
``attached``             (F, m)        int64      entity index held by each agent, -1 for none
``actions``              (D, m)        int64      action index (0..11) each agent took at each decision;
                                                  present if and only if ``meta.has_actions`` is true
=======================  ============  =========  ==========================================================

Frame ``k`` is the world state after ``k + 1`` frame intervals, i.e. at time ``(k + 1) / fps``; the
initial state (time 0) is not stored: it is the scene's entity positions and velocities with zero angles,
zero angular velocities and nothing attached (``physics.world.reset(scene, params)``). F is a positive
multiple of ``frames_per_decision`` and D = F / frames_per_decision. Agents are the scene's entities of kind
``"agent"`` in scene order.

``meta`` is a JSON object with exactly these fields:

- ``format``: the string ``"flatland-stimulus"``.
- ``version``: the integer format version, currently ``1``.
- ``scene``: the scene in the dict form of :func:`physics.scene.scene_to_dict`.
- ``physics``: the :class:`~physics.params.PhysicsParams` as a dict (every field, no others).
- ``fps``: frames per second, equal to ``1 / (dt * steps_per_frame)`` of ``physics`` (redundant, checked).
- ``n_frames``, ``n_entities``, ``n_agents``: F, n and m (redundant, checked against arrays and scene).
- ``has_actions``: whether the ``actions`` entry is present.
- ``ground_truth``: null, or an object with required keys ``strengths`` (m positive numbers), ``goals``
  (m goal objects: ``{"type": "on" | "touch" | "avoid"}`` plus optional ``"entity"``/``"target"`` naming scene entities and
  ``"landmark"`` naming a scene landmark), ``alpha`` (m x m numbers), ``seed`` (integer or null), and
  optional ``relationship`` (string), ``generator`` and ``outcomes`` (free-form objects).
- ``metadata``: a free-form object, e.g. ``{"name": ..., "created_by": ...}``.

Version policy: any change to the entries or to ``meta`` bumps ``version``. This loader reads version 1
only and rejects any other version with a message saying which versions it supports.

Validation: :func:`load_stimulus` checks everything (structure, dtypes, shapes, finiteness, positions
inside the room and clear of walls, attachments, actions, ground truth) and raises :class:`StimulusError`
whose message starts with the file name and names the field. :func:`save_stimulus` runs the same in-memory
checks (:func:`validate_stimulus`) before writing, so it never writes a file the loader would reject, and
writes atomically. A save/load round trip is lossless (bit-identical arrays, equal dataclasses and dicts).

Limits, checked before any array is read: at most ``MAX_FRAMES`` (216,000: two hours at 30 fps) frames and
``MAX_ENTITIES`` (64) entities; ``meta`` at most ``MAX_META_BYTES`` (16 MB) of JSON nested at most
``MAX_JSON_DEPTH`` (64) deep; no array whose ``.npy`` header declares more than ``MAX_ARRAY_BYTES`` (the
positions of the largest stimulus) is read. Recorded motion must be physical: speeds up to ``MAX_SPEED``,
at most ``MAX_JUMP`` per frame, no two entities' centres closer than half their radii's sum, and a held
entity within ``MAX_HOLD_GAP`` of its holder. Whatever else goes wrong while reading is still a one-line :class:`StimulusError`.
"""

from __future__ import annotations

import json
import math
import os
import zipfile
import zlib
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from flatland_ppl.errors import SettingsError, StimulusError
from flatland_ppl.vocabulary import GOAL_KINDS

from .actions import N_ACTIONS
from .files import atomic_open
from .params import PhysicsParams
from .scene import SceneError, SceneSpec, scene_from_dict, scene_to_dict
from .validation import (
    MAX_ARRAY_BYTES,
    MAX_ENTITIES,
    MAX_FRAMES,
    MAX_HOLD_GAP,
    MAX_JSON_DEPTH,
    MAX_JUMP,
    MAX_META_BYTES,
    MAX_SPEED,
    POSITION_TOLERANCE,
    check_motion,
    is_number,
    parse_json,
)
from .world import Frames, WorldState, reset

FORMAT_NAME = "flatland-stimulus"
FORMAT_VERSION = 1
SUPPORTED_VERSIONS = (1,)

META_FIELDS = ("format", "version", "scene", "physics", "fps", "n_frames", "n_entities", "n_agents",
               "has_actions", "ground_truth", "metadata")
FRAME_ENTRIES = Frames._fields  # positions, velocities, angles, angular_velocities, attached
_FLOAT_ENTRIES = ("positions", "velocities", "angles", "angular_velocities")

GROUND_TRUTH_REQUIRED = ("strengths", "goals", "alpha", "seed")
GROUND_TRUTH_OPTIONAL = ("relationship", "generator", "outcomes")
GOAL_KEYS = ("type", "entity", "target", "landmark")

_READ_ERRORS = (zipfile.BadZipFile, EOFError, OSError, ValueError, zlib.error, KeyError)
_UNEXPECTED = (OverflowError, RecursionError, MemoryError, ValueError, TypeError, KeyError, IndexError,
               AttributeError, UnicodeError, zlib.error, zipfile.BadZipFile, EOFError)


def _array_header(where: str, archive, name: str) -> tuple[tuple, np.dtype]:
    """(shape, dtype) of an archive member from its .npy header, read without loading the array."""
    try:
        with archive.zip.open(f"{name}.npy") as fh:
            version = np.lib.format.read_magic(fh)
            shape, _, dtype = (np.lib.format.read_array_header_1_0(fh) if version == (1, 0)
                               else np.lib.format.read_array_header_2_0(fh))
    except (KeyError, ValueError, SyntaxError, OSError, EOFError, zipfile.BadZipFile, zlib.error) as exc:
        _fail(where, f"{name}: the array header cannot be read; the file is truncated or corrupt ({exc})")
    except Exception as exc:  # a corrupt header can make numpy's header parser raise anything
        _fail(where, f"{name}: the array header cannot be read ({type(exc).__name__}: {exc})")
    return tuple(shape), dtype


@dataclass(frozen=True)
class Stimulus:
    """A recorded stimulus: scene, physics, frames, and optionally actions, ground truth and metadata.

    ``frames[k]`` is the state at time ``(k + 1) / fps``; the state at time 0 is ``reset(scene, params)``.
    ``actions`` has shape (n_decisions, n_agents), int64, or is None when unknown. Equality compares
    every field (arrays by shape, dtype and value). Unhashable.
    """

    scene: SceneSpec
    params: PhysicsParams
    frames: Frames
    actions: np.ndarray | None = None
    ground_truth: dict | None = None
    metadata: dict = field(default_factory=dict)

    def __eq__(self, other) -> bool:
        if not isinstance(other, Stimulus):
            return NotImplemented
        if (self.actions is None) != (other.actions is None):
            return False
        arrays = list(zip(self.frames, other.frames))
        if self.actions is not None:
            arrays.append((self.actions, other.actions))
        return (self.scene == other.scene and self.params == other.params
                and self.ground_truth == other.ground_truth and self.metadata == other.metadata
                and len(self.frames) == len(other.frames)
                and all(_same_array(a, b) for a, b in arrays))

    @property
    def n_frames(self) -> int:
        return int(self.frames.positions.shape[0])

    @property
    def n_entities(self) -> int:
        return len(self.scene.entities)

    @property
    def n_agents(self) -> int:
        return len(self.scene.agent_indices)

    @property
    def n_decisions(self) -> int:
        return self.n_frames // self.params.frames_per_decision

    @property
    def fps(self) -> float:
        return self.params.fps

    @property
    def duration(self) -> float:
        """Length in seconds (n_frames / fps)."""
        return self.n_frames / self.fps

    def decision_state(self, d: int) -> WorldState:
        """The world state at the start of decision ``d`` (0..n_decisions; n_decisions is the final state)."""
        if isinstance(d, bool) or not isinstance(d, (int, np.integer)) or not 0 <= int(d) <= self.n_decisions:
            raise SettingsError(f"decision index {d!r} is outside 0..{self.n_decisions}")
        d = int(d)
        if d == 0:
            return reset(self.scene, self.params)
        return self.frames.state(d * self.params.frames_per_decision - 1)


Stimulus.__hash__ = None  # unhashable: it holds mutable arrays (set after @dataclass, which would add one)


def _same_array(a, b) -> bool:
    return (isinstance(a, np.ndarray) and isinstance(b, np.ndarray) and a.dtype == b.dtype
            and a.shape == b.shape and bool(np.array_equal(a, b)))


def _fail(where: str, message: str):
    raise StimulusError(f"{where}: {message}")


# -- in-memory validation ---------------------------------------------------------------------------------------

def _check_array(where: str, name: str, arr, dtype, shape: tuple[int, ...], what: str = "") -> None:
    kind = "a float" if dtype == np.float64 else "an integer"
    if not isinstance(arr, np.ndarray):
        _fail(where, f"{name}: expected a numpy array ({np.dtype(dtype).name}), got {type(arr).__name__}")
    if arr.dtype != dtype:
        _fail(where, f"{name}: expected dtype {np.dtype(dtype).name} ({kind} array), got {arr.dtype}")
    if arr.shape != shape:
        _fail(where, f"{name}: expected shape {shape}{what}, got {arr.shape}")


def _json_lossless(where: str, name: str, value) -> None:
    """``value`` must survive a JSON round trip unchanged (no tuples, NaN, non-string keys, numpy ints...)."""
    try:
        text = json.dumps(value, allow_nan=False)
    except (TypeError, ValueError) as exc:
        _fail(where, f"{name}: not JSON-serialisable ({exc})")
    if json.loads(text) != value:
        _fail(where, f"{name}: does not survive a JSON round trip unchanged (use lists, not tuples, "
                     f"and string keys)")


def _check_number_list(where: str, name: str, value, length: int, *, positive: bool = False) -> None:
    if not isinstance(value, list) or len(value) != length:
        got = f"a list of {len(value)}" if isinstance(value, list) else type(value).__name__
        _fail(where, f"{name}: expected a list of {length} numbers (one per agent), got {got}")
    for k, v in enumerate(value):
        if not is_number(v) or not math.isfinite(v):
            _fail(where, f"{name}[{k}]: expected a finite number, got {v!r}")
        if positive and not v > 0:
            _fail(where, f"{name}[{k}]: expected a positive number, got {v!r}")


def _check_goal(where: str, k: int, goal, scene: SceneSpec) -> None:
    name = f"ground_truth.goals[{k}]"
    if not isinstance(goal, dict):
        _fail(where, f"{name}: expected a goal object, got {type(goal).__name__}")
    extra = sorted(set(goal) - set(GOAL_KEYS), key=str)
    if extra:
        _fail(where, f"{name}: unknown key(s) {', '.join(map(repr, extra))}; allowed: {', '.join(GOAL_KEYS)}")
    if "type" not in goal:
        _fail(where, f"{name}: missing key 'type'")
    for key in GOAL_KEYS:
        if key in goal and (not isinstance(goal[key], str) or not goal[key]):
            _fail(where, f"{name}.{key}: expected a non-empty string, got {goal[key]!r}")
    if goal["type"] not in GOAL_KINDS:
        _fail(where, f"{name}.type: unknown goal type {goal['type']!r}; a goal is one of {', '.join(GOAL_KINDS)}")
    label = f"{name} (type {goal['type']!r})"
    for key in ("entity", "target"):
        if key in goal and goal[key] not in scene.entity_names:
            _fail(where, f"{label}: {key}: unknown entity {goal[key]!r}; the scene has "
                         f"{', '.join(scene.entity_names)}")
    if "landmark" in goal and goal["landmark"] not in scene.landmark_names:
        names = ", ".join(scene.landmark_names) or "no landmarks"
        _fail(where, f"{label}: landmark: unknown landmark {goal['landmark']!r}; the scene has {names}")


def validate_ground_truth(ground_truth, scene: SceneSpec, *, where: str = "stimulus") -> None:
    """Check a ground-truth dict (or None) against ``scene``; raise StimulusError naming the field."""
    if ground_truth is None:
        return
    if not isinstance(ground_truth, dict):
        _fail(where, f"ground_truth: expected an object or null, got {type(ground_truth).__name__}")
    missing = [k for k in GROUND_TRUTH_REQUIRED if k not in ground_truth]
    if missing:
        _fail(where, f"ground_truth: missing field(s) {', '.join(missing)}")
    extra = sorted(set(ground_truth) - set(GROUND_TRUTH_REQUIRED) - set(GROUND_TRUTH_OPTIONAL), key=str)
    if extra:
        _fail(where, f"ground_truth: unknown field(s) {', '.join(map(str, extra))}")
    m = len(scene.agent_indices)
    _check_number_list(where, "ground_truth.strengths", ground_truth["strengths"], m, positive=True)
    goals = ground_truth["goals"]
    if not isinstance(goals, list) or len(goals) != m:
        got = f"a list of {len(goals)}" if isinstance(goals, list) else type(goals).__name__
        _fail(where, f"ground_truth.goals: expected a list of {m} goals (one per agent), got {got}")
    for k, goal in enumerate(goals):
        _check_goal(where, k, goal, scene)
    alpha = ground_truth["alpha"]
    if not isinstance(alpha, list) or len(alpha) != m:
        _fail(where, f"ground_truth.alpha: expected a {m} x {m} list of numbers")
    for k, row in enumerate(alpha):
        if not isinstance(row, list) or len(row) != m:
            _fail(where, f"ground_truth.alpha: expected a {m} x {m} list of numbers; row {k} is {row!r}")
        _check_number_list(where, f"ground_truth.alpha[{k}]", row, m)
    seed = ground_truth["seed"]
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int)):
        _fail(where, f"ground_truth.seed: expected an integer or null, got {seed!r}")
    if "relationship" in ground_truth and not isinstance(ground_truth["relationship"], str):
        _fail(where, f"ground_truth.relationship: expected a string, got {ground_truth['relationship']!r}")
    for key in ("generator", "outcomes"):
        if key in ground_truth and not isinstance(ground_truth[key], dict):
            _fail(where, f"ground_truth.{key}: expected an object, got {type(ground_truth[key]).__name__}")
    _json_lossless(where, "ground_truth", ground_truth)


def _check_finite(where: str, name: str, arr: np.ndarray, scene: SceneSpec) -> None:
    bad = ~np.isfinite(arr)
    if bad.any():
        frame, i = (int(v) for v in np.argwhere(bad)[0])
        _fail(where, f"{name}: frame {frame}: entity {scene.entities[i].name!r} has a non-finite value {arr[frame, i]}")


def validate_stimulus(stim: Stimulus, *, where: str = "stimulus") -> Stimulus:
    """Check every in-memory field of ``stim``; return it unchanged or raise StimulusError.

    This is what :func:`save_stimulus` runs before writing and :func:`load_stimulus` after reading, so a
    stimulus that passes is exactly one that can be written and read back unchanged.
    """
    if not isinstance(stim, Stimulus):
        _fail(where, f"expected a Stimulus, got {type(stim).__name__}")
    scene, params = stim.scene, stim.params
    if not isinstance(scene, SceneSpec):
        _fail(where, f"scene: expected a SceneSpec, got {type(scene).__name__}")
    if not isinstance(params, PhysicsParams):
        _fail(where, f"params: expected a PhysicsParams, got {type(params).__name__}")
    try:
        same = scene_from_dict(json.loads(json.dumps(scene_to_dict(scene), allow_nan=False))) == scene
    except (SceneError, TypeError, ValueError) as exc:
        raise StimulusError(f"{where}: {exc}") from None
    if not same:
        _fail(where, "scene: does not survive the file format's round trip (use tuples of floats)")
    try:
        same = PhysicsParams.from_dict(json.loads(json.dumps(params.to_dict(), allow_nan=False))) == params
    except (TypeError, ValueError) as exc:
        raise StimulusError(f"{where}: params: {exc}") from None
    if not same:
        _fail(where, "params: does not survive the file format's round trip")

    frames = stim.frames
    if not isinstance(frames, Frames):
        _fail(where, f"frames: expected a physics.world.Frames, got {type(frames).__name__}")
    pos = frames.positions
    if not isinstance(pos, np.ndarray) or pos.ndim != 3:
        _fail(where, f"positions: expected a (frames, entities, 2) array, got "
                     f"{getattr(pos, 'shape', type(pos).__name__)}")
    n_frames, n, m = pos.shape[0], len(scene.entities), len(scene.agent_indices)
    fpd = params.frames_per_decision
    if n_frames <= 0 or n_frames % fpd:
        _fail(where, f"n_frames: {n_frames} is not a positive multiple of frames_per_decision ({fpd})")
    shapes = {"positions": (n_frames, n, 2), "velocities": (n_frames, n, 2), "angles": (n_frames, n),
              "angular_velocities": (n_frames, n), "attached": (n_frames, m)}
    for name in FRAME_ENTRIES:
        dtype = np.int64 if name == "attached" else np.float64
        _check_array(where, name, getattr(frames, name), dtype, shapes[name])
    check_motion(where, scene, pos, frames.velocities, frames.attached, StimulusError)
    for name in ("angles", "angular_velocities"):
        _check_finite(where, name, getattr(frames, name), scene)

    if stim.actions is not None:
        acts = stim.actions
        n_dec = n_frames // fpd
        _check_array(where, "actions", acts, np.int64, (n_dec, m), " (n_decisions x n_agents)")
        bad = (acts < 0) | (acts >= N_ACTIONS)
        if bad.any():
            d, k = (int(v) for v in np.argwhere(bad)[0])
            _fail(where, f"actions: value {int(acts[d, k])} at decision {d} (agent "
                         f"{scene.entities[scene.agent_indices[k]].name!r}) is outside 0..{N_ACTIONS - 1}")

    validate_ground_truth(stim.ground_truth, scene, where=where)
    if not isinstance(stim.metadata, dict):
        _fail(where, f"metadata: expected an object, got {type(stim.metadata).__name__}")
    _json_lossless(where, "metadata", stim.metadata)
    return stim


# -- writing ------------------------------------------------------------------------------------------------

def _meta(stim: Stimulus) -> dict:
    return {
        "format": FORMAT_NAME,
        "version": FORMAT_VERSION,
        "scene": scene_to_dict(stim.scene),
        "physics": stim.params.to_dict(),
        "fps": float(stim.fps),
        "n_frames": stim.n_frames,
        "n_entities": stim.n_entities,
        "n_agents": stim.n_agents,
        "has_actions": stim.actions is not None,
        "ground_truth": stim.ground_truth,
        "metadata": stim.metadata,
    }


def save_stimulus(path: str | os.PathLike, stim: Stimulus) -> Path:
    """Validate ``stim`` and write it to ``path`` (which must end in ``.npz``) atomically; return the path.

    The data go to a temporary file in the same directory which is then renamed over ``path``, so an
    interrupted or refused write never leaves a partial file there and never touches an existing one.
    """
    path = Path(path)
    if path.suffix != ".npz":
        _fail(str(path), "a stimulus file name must end with .npz")
    validate_stimulus(stim, where=str(path))
    entries = {"meta": np.array(json.dumps(_meta(stim), allow_nan=False))}
    entries.update({name: np.ascontiguousarray(arr) for name, arr in zip(FRAME_ENTRIES, stim.frames)})
    if stim.actions is not None:
        entries["actions"] = np.ascontiguousarray(stim.actions)
    with atomic_open(path, "wb") as fh:  # a file object: numpy appends no suffix
        np.savez_compressed(fh, **entries)
    return path


# -- reading ------------------------------------------------------------------------------------------------

def _parse_meta(where: str, raw) -> dict:
    if raw.shape != () or raw.dtype.kind != "U":
        _fail(where, f"meta: expected a 0-d unicode string holding JSON, got dtype {raw.dtype} shape {raw.shape}")
    meta = parse_json(str(raw[()]), where, StimulusError, "meta")
    if not isinstance(meta, dict):
        _fail(where, f"meta: expected a JSON object, got {type(meta).__name__}")
    if meta.get("format") != FORMAT_NAME:
        got = f"is {meta['format']!r}" if "format" in meta else "is missing"
        _fail(where, f"not a Flatland stimulus file (meta.format {got}, expected {FORMAT_NAME!r})")
    if "version" not in meta:
        _fail(where, f"version: missing; this loader reads version {', '.join(map(str, SUPPORTED_VERSIONS))}")
    version = meta["version"]
    if isinstance(version, bool) or not isinstance(version, int) or version not in SUPPORTED_VERSIONS:
        supported = ", ".join(map(str, SUPPORTED_VERSIONS))
        _fail(where, f"version: unsupported format version {version!r}; this loader reads version {supported}")
    missing = [k for k in META_FIELDS if k not in meta]
    if missing:
        _fail(where, f"meta: missing field(s) {', '.join(missing)}")
    extra = sorted(set(meta) - set(META_FIELDS))
    if extra:
        _fail(where, f"meta: unknown field(s) {', '.join(extra)}")
    for key in ("n_frames", "n_entities", "n_agents"):
        if isinstance(meta[key], bool) or not isinstance(meta[key], int):
            _fail(where, f"{key}: expected an integer, got {meta[key]!r}")
    for key, cap in (("n_frames", MAX_FRAMES), ("n_entities", MAX_ENTITIES), ("n_agents", MAX_ENTITIES)):
        if not 0 <= meta[key] <= cap:
            _fail(where, f"{key}: {meta[key]} is outside 0..{cap} (the loader's limit)")
    if not is_number(meta["fps"]) or not math.isfinite(meta["fps"]):
        _fail(where, f"fps: expected a finite number, got {meta['fps']!r}"[:200])
    if not isinstance(meta["has_actions"], bool):
        _fail(where, f"has_actions: expected true or false, got {meta['has_actions']!r}")
    if not isinstance(meta["metadata"], dict):
        _fail(where, f"metadata: expected an object, got {type(meta['metadata']).__name__}")
    return meta


def _parse_params(where: str, data) -> PhysicsParams:
    if not isinstance(data, dict):
        _fail(where, f"physics: expected an object, got {type(data).__name__}")
    for key, value in data.items():
        if not is_number(value):
            _fail(where, f"physics.{key}: expected a number, got {value!r}")
    try:
        return PhysicsParams.from_dict(data)
    except (TypeError, ValueError) as exc:
        msg = str(exc)
        raise StimulusError(f"{where}: {msg if msg.startswith('physics') else 'physics: ' + msg}") from None


def load_stimulus(path: str | os.PathLike) -> Stimulus:
    """Read and fully validate a stimulus file; every problem raises StimulusError naming file and field.

    Limits (``MAX_FRAMES``, ``MAX_ENTITIES``, JSON nesting ``MAX_JSON_DEPTH``, ``MAX_META_BYTES``) and every
    array's shape and dtype (from its header) are checked before an array is read."""
    try:
        return _load_stimulus(path)
    except StimulusError:
        raise
    except _UNEXPECTED as exc:  # the checks above should leave nothing for this net; it keeps the promise
        raise StimulusError(f"{path}: cannot be read ({type(exc).__name__}: {str(exc)[:200]})") from None


def _load_stimulus(path: str | os.PathLike) -> Stimulus:
    where = str(path)
    path = Path(path)
    if not path.exists():
        _fail(where, "file does not exist")
    if not path.is_file():
        _fail(where, "not a file")
    if path.stat().st_size == 0:
        _fail(where, "not a Flatland stimulus file (the file is empty)")
    with open(path, "rb") as fh:
        head = fh.read(16)
    if head.startswith(b"\x93NUMPY"):
        _fail(where, "not a Flatland stimulus file (a single .npy array, not an .npz archive)")
    if not head.startswith(b"PK"):
        _fail(where, f"not a Flatland stimulus file (not an .npz archive; it starts with {head!r})")
    try:
        archive = np.load(path, allow_pickle=False)
    except (zipfile.BadZipFile, EOFError, OSError, ValueError) as exc:
        _fail(where, f"truncated or corrupt .npz archive ({exc})")
    if not isinstance(archive, np.lib.npyio.NpzFile):
        _fail(where, "not a Flatland stimulus file (a single .npy array, not an .npz archive)")
    with archive:
        names = set(archive.files)

        def read(name: str) -> np.ndarray:
            try:
                return archive[name]
            except _READ_ERRORS as exc:
                if isinstance(exc, ValueError) and "pickle" in str(exc):
                    _fail(where, f"{name}: holds pickled Python objects; stimulus files hold plain arrays only")
                _fail(where, f"{name}: cannot be read; the file is truncated or corrupt ({exc})")

        if "meta" not in names:
            _fail(where, "meta: missing entry (not a Flatland stimulus file)")
        meta_shape, meta_dtype = _array_header(where, archive, "meta")
        if meta_shape != () or meta_dtype.kind != "U" or meta_dtype.itemsize > MAX_META_BYTES:
            _fail(where, f"meta: expected a 0-d unicode string of at most {MAX_META_BYTES} bytes, got dtype "
                         f"{meta_dtype} shape {meta_shape}")
        meta = _parse_meta(where, read("meta"))
        expected = {"meta", *FRAME_ENTRIES} | ({"actions"} if meta["has_actions"] else set())
        missing = [k for k in ("meta", *FRAME_ENTRIES, "actions") if k in expected - names]
        if missing:
            hint = " (meta.has_actions is true)" if missing == ["actions"] else ""
            _fail(where, f"missing entr{'y' if len(missing) == 1 else 'ies'} {', '.join(missing)}{hint}")
        extra = sorted(names - expected)
        if extra:
            hint = " (meta.has_actions is false)" if extra == ["actions"] else ""
            _fail(where, f"unknown entr{'y' if len(extra) == 1 else 'ies'} {', '.join(extra)}{hint}")
        for name in (*FRAME_ENTRIES, "actions"):  # nothing larger than a stimulus can be is read
            if name not in expected:
                continue
            shape, dtype = _array_header(where, archive, name)
            if dtype.hasobject:
                continue  # read() names it: pickled objects
            size = int(np.prod(shape, dtype=object)) * dtype.itemsize
            if size > MAX_ARRAY_BYTES:
                _fail(where, f"{name}: the array header declares shape {shape} of {dtype} ({size:,} bytes), more "
                             f"than a stimulus of {MAX_FRAMES} frames and {MAX_ENTITIES} entities holds")
        arrays = {name: read(name) for name in (*FRAME_ENTRIES, "actions") if name in expected}

    try:
        scene = scene_from_dict(meta["scene"], "scene")
    except SceneError as exc:
        raise StimulusError(f"{where}: {exc}") from None
    params = _parse_params(where, meta["physics"])
    if not math.isclose(meta["fps"], params.fps, rel_tol=1e-9):
        _fail(where, f"fps: meta says {meta['fps']:g} but the physics parameters give {params.fps:g} "
                     f"(1 / (dt * steps_per_frame))")
    n_frames, fpd = meta["n_frames"], params.frames_per_decision
    if n_frames <= 0 or n_frames % fpd:
        _fail(where, f"n_frames: {n_frames} is not a positive multiple of frames_per_decision ({fpd})")
    n, m = len(scene.entities), len(scene.agent_indices)
    if meta["n_entities"] != n:
        _fail(where, f"n_entities: meta says {meta['n_entities']} but the scene has {n} entities")
    if meta["n_agents"] != m:
        _fail(where, f"n_agents: meta says {meta['n_agents']} but the scene has {m} agents")
    shapes = {"positions": (n_frames, n, 2), "velocities": (n_frames, n, 2), "angles": (n_frames, n),
              "angular_velocities": (n_frames, n), "attached": (n_frames, m), "actions": (n_frames // fpd, m)}
    for name, arr in arrays.items():
        dtype = np.float64 if name in _FLOAT_ENTRIES else np.int64
        what = " (n_decisions x n_agents)" if name == "actions" else ""
        _check_array(where, name, arr, dtype, shapes[name], what)
    stim = Stimulus(scene=scene, params=params, frames=Frames(*(arrays[name] for name in FRAME_ENTRIES)),
                    actions=arrays.get("actions"), ground_truth=meta["ground_truth"], metadata=meta["metadata"])
    return validate_stimulus(stim, where=where)


__all__ = [
    "FORMAT_NAME", "FORMAT_VERSION", "SUPPORTED_VERSIONS", "POSITION_TOLERANCE", "StimulusError", "Stimulus",
    "MAX_ARRAY_BYTES", "MAX_HOLD_GAP", "MAX_JUMP", "MAX_SPEED", "MAX_ENTITIES", "MAX_FRAMES", "MAX_JSON_DEPTH", "MAX_META_BYTES",
    "validate_stimulus", "validate_ground_truth", "save_stimulus", "load_stimulus",
]
