"""Scene specifications: the room, its walls and landmarks, and the entities in it.

A :class:`SceneSpec` is frozen and hashable, so simulators can be cached per scene. ``validate_scene``
checks the geometry (entities inside the room, clear of walls and of each other) and raises
:class:`SceneError` with a message that names the offending field.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field, replace

import numpy as np

from flatland_ppl.errors import SceneError

from .validation import MAX_ENTITIES, check_position

ENTITY_KINDS = ("agent", "object")


@dataclass(frozen=True)
class Wall:
    """A static wall segment from ``start`` to ``end`` (room units)."""

    start: tuple[float, float]
    end: tuple[float, float]


@dataclass(frozen=True)
class Landmark:
    """An axis-aligned coloured square on the floor; entities can stand on it."""

    name: str
    colour: str
    lower: tuple[float, float]
    upper: tuple[float, float]

    @property
    def centre(self) -> tuple[float, float]:
        return ((self.lower[0] + self.upper[0]) / 2, (self.lower[1] + self.upper[1]) / 2)

    def contains(self, point) -> bool:
        x, y = point
        return self.lower[0] <= x <= self.upper[0] and self.lower[1] <= y <= self.upper[1]


@dataclass(frozen=True)
class EntitySpec:
    """A circle: an agent (which acts) or an object (which is pushed). Mass = density x area."""

    name: str
    kind: str
    radius: float
    colour: str
    position: tuple[float, float]
    velocity: tuple[float, float] = (0.0, 0.0)
    density: float = 1.0

    @property
    def mass(self) -> float:
        return self.density * math.pi * self.radius**2


@dataclass(frozen=True)
class SceneSpec:
    """Everything static about a stimulus plus the entities' initial state."""

    width: float
    height: float
    walls: tuple[Wall, ...]
    landmarks: tuple[Landmark, ...]
    entities: tuple[EntitySpec, ...]
    layout: str = "custom"
    wall_radius: float = field(default=0.2)

    @property
    def agent_indices(self) -> tuple[int, ...]:
        return tuple(i for i, e in enumerate(self.entities) if e.kind == "agent")

    @property
    def object_indices(self) -> tuple[int, ...]:
        return tuple(i for i, e in enumerate(self.entities) if e.kind == "object")

    @property
    def entity_names(self) -> tuple[str, ...]:
        return tuple(e.name for e in self.entities)

    @property
    def landmark_names(self) -> tuple[str, ...]:
        return tuple(lm.name for lm in self.landmarks)

    def entity_index(self, name: str) -> int:
        try:
            return self.entity_names.index(name)
        except ValueError:
            raise SceneError(f"unknown entity {name!r}; the scene has {', '.join(self.entity_names)}") from None

    def landmark_index(self, name: str) -> int:
        try:
            return self.landmark_names.index(name)
        except ValueError:
            raise SceneError(f"unknown landmark {name!r}; the scene has {', '.join(self.landmark_names)}") from None

    def all_walls(self) -> tuple[Wall, ...]:
        """The four outer walls followed by the inner walls."""
        w, h = self.width, self.height
        outer = (Wall((0.0, 0.0), (w, 0.0)), Wall((w, 0.0), (w, h)), Wall((w, h), (0.0, h)), Wall((0.0, h), (0.0, 0.0)))
        return outer + tuple(self.walls)

    def with_positions(self, positions, velocities=None) -> "SceneSpec":
        """The same scene with new initial positions (and velocities) of its entities."""
        velocities = np.zeros((len(self.entities), 2)) if velocities is None else velocities
        ents = tuple(
            replace(e, position=(float(p[0]), float(p[1])), velocity=(float(v[0]), float(v[1])))
            for e, p, v in zip(self.entities, positions, velocities)
        )
        return replace(self, entities=ents)


MAX_SCENE_ENTITIES = MAX_ENTITIES  # the overlap check is quadratic; 64 is far more than any Flatland scene has


def _is_colour(value) -> bool:
    """A colour the renderer can draw: #rgb, #rrggbb (#rrggbbaa) or a CSS colour name."""
    from PIL import ImageColor

    if not isinstance(value, str) or len(value) > 64:
        return False
    try:
        ImageColor.getrgb(value)
    except ValueError:
        return False
    return True


def validate_scene(scene: SceneSpec) -> SceneSpec:
    """Check a scene's fields and geometry; return it unchanged or raise SceneError."""
    if not (math.isfinite(scene.width) and math.isfinite(scene.height) and scene.width > 0 and scene.height > 0):
        raise SceneError(f"scene.width/height must be positive finite numbers, got {scene.width}x{scene.height}")
    if not scene.entities:
        raise SceneError("scene.entities: a scene needs at least one entity")
    if len(scene.entities) > MAX_SCENE_ENTITIES:
        raise SceneError(f"scene.entities: {len(scene.entities)} entities, more than {MAX_SCENE_ENTITIES}")
    if not (math.isfinite(scene.wall_radius) and scene.wall_radius > 0):
        raise SceneError(f"scene.wall_radius must be a positive number, got {scene.wall_radius}")
    for what, items in (("landmarks", scene.landmarks), ("entities", scene.entities)):
        for k, item in enumerate(items):
            if not _is_colour(item.colour):
                raise SceneError(f"scene.{what}[{k}].colour: {item.colour!r} is not a colour (#rgb, #rrggbb or a "
                                 "CSS colour name)")
    names = scene.entity_names
    if len(set(names)) != len(names):
        raise SceneError(f"scene.entities: entity names must be unique, got {list(names)}")
    lm_names = scene.landmark_names
    if len(set(lm_names)) != len(lm_names):
        raise SceneError(f"scene.landmarks: landmark names must be unique, got {list(lm_names)}")
    for lm in scene.landmarks:
        vals = (*lm.lower, *lm.upper)
        if not all(math.isfinite(v) for v in vals) or lm.lower[0] >= lm.upper[0] or lm.lower[1] >= lm.upper[1]:
            raise SceneError(f"scene.landmarks: landmark {lm.name!r} has an empty or invalid box {lm.lower}-{lm.upper}")
        if not (0 <= lm.lower[0] and lm.upper[0] <= scene.width and 0 <= lm.lower[1] and lm.upper[1] <= scene.height):
            raise SceneError(f"scene.landmarks: landmark {lm.name!r} ({lm.lower}-{lm.upper}) is not inside the "
                             f"{scene.width:g}x{scene.height:g} room")
    for k, wall in enumerate(scene.walls):
        if not all(math.isfinite(v) for v in (*wall.start, *wall.end)):
            raise SceneError(f"scene.walls[{k}]: non-finite coordinates")
    for i, ent in enumerate(scene.entities):
        if ent.kind not in ENTITY_KINDS:
            raise SceneError(f"scene.entities[{i}].kind: unknown kind {ent.kind!r}; expected agent or object")
        if not (math.isfinite(ent.radius) and ent.radius > 0):
            raise SceneError(f"scene.entities[{i}].radius must be positive, got {ent.radius}")
        if not (math.isfinite(ent.density) and ent.density > 0):
            raise SceneError(f"scene.entities[{i}].density must be positive, got {ent.density}")
        if not all(math.isfinite(v) for v in ent.velocity):
            raise SceneError(f"scene.entities[{i}].velocity is not finite: {ent.velocity}")
        check_position(scene, i, ent.position, where=f"scene.entities[{i}].position")
    for i in range(len(scene.entities)):
        for j in range(i + 1, len(scene.entities)):
            a, b = scene.entities[i], scene.entities[j]
            gap = math.dist(a.position, b.position) - a.radius - b.radius
            if gap < -1e-6:
                raise SceneError(f"scene.entities: {a.name!r} and {b.name!r} overlap by {-gap:.3f}")
    return scene


# -- plain-dict (JSON) form -------------------------------------------------------------------------------------

_ENTITY_KEYS = ("name", "kind", "radius", "colour", "position", "velocity", "density")
_LANDMARK_KEYS = ("name", "colour", "lower", "upper")
_SCENE_KEYS = ("width", "height", "walls", "landmarks", "entities", "layout", "wall_radius")


def _pair(value, where: str) -> tuple[float, float]:
    if not (isinstance(value, (list, tuple)) and len(value) == 2):
        raise SceneError(f"{where} must be a pair of numbers, got {value!r}")
    if any(isinstance(v, bool) for v in value):
        raise SceneError(f"{where} must be a pair of numbers, got {value!r}")
    try:
        out = (float(value[0]), float(value[1]))
    except (TypeError, ValueError):
        raise SceneError(f"{where} must be a pair of numbers, got {_short(value)}") from None
    except OverflowError:
        raise SceneError(f"{where} has a number too large for a float") from None
    if not all(math.isfinite(v) for v in out):
        raise SceneError(f"{where} has a non-finite value {value!r}")
    return out


def _number(value, where: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise SceneError(f"{where} must be a number, got {_short(value)}")
    try:
        out = float(value)
    except OverflowError:
        raise SceneError(f"{where} has a number too large for a float") from None
    if not math.isfinite(out):
        raise SceneError(f"{where} has a non-finite value {value!r}")
    return out


def _short(value, limit: int = 80) -> str:
    """``repr(value)``, cut to ``limit`` characters (a hostile file's values can be huge)."""
    text = repr(value) if not isinstance(value, int) or value.bit_length() < 256 else f"<an integer of {value.bit_length()} bits>"
    return text if len(text) <= limit else text[:limit] + "…"


def _keys(data, expected: tuple[str, ...], where: str) -> None:
    if not isinstance(data, dict):
        raise SceneError(f"{where} must be an object, got {type(data).__name__}")
    missing = [k for k in expected if k not in data]
    if missing:
        raise SceneError(f"{where}: missing field(s) {', '.join(missing)}")
    extra = sorted(set(data) - set(expected))
    if extra:
        raise SceneError(f"{where}: unknown field(s) {', '.join(extra)}")


def _string(value, where: str) -> str:
    if not isinstance(value, str) or not value:
        raise SceneError(f"{where} must be a non-empty string, got {value!r}")
    return value


def scene_to_dict(scene: SceneSpec) -> dict:
    return {
        "width": scene.width,
        "height": scene.height,
        "walls": [[list(w.start), list(w.end)] for w in scene.walls],
        "landmarks": [
            {"name": lm.name, "colour": lm.colour, "lower": list(lm.lower), "upper": list(lm.upper)}
            for lm in scene.landmarks
        ],
        "entities": [
            {
                "name": e.name,
                "kind": e.kind,
                "radius": e.radius,
                "colour": e.colour,
                "position": list(e.position),
                "velocity": list(e.velocity),
                "density": e.density,
            }
            for e in scene.entities
        ],
        "layout": scene.layout,
        "wall_radius": scene.wall_radius,
    }


def scene_from_dict(data, where: str = "scene") -> SceneSpec:
    """Parse and validate a scene from its dict form; every problem names its field."""
    _keys(data, _SCENE_KEYS, where)
    walls = data["walls"]
    if not isinstance(walls, list):
        raise SceneError(f"{where}.walls must be a list")
    parsed_walls = []
    for k, w in enumerate(walls):
        if not (isinstance(w, list) and len(w) == 2):
            raise SceneError(f"{where}.walls[{k}] must be [[x0, y0], [x1, y1]]")
        parsed_walls.append(Wall(_pair(w[0], f"{where}.walls[{k}][0]"), _pair(w[1], f"{where}.walls[{k}][1]")))
    if not isinstance(data["landmarks"], list):
        raise SceneError(f"{where}.landmarks must be a list")
    landmarks = []
    for k, lm in enumerate(data["landmarks"]):
        w = f"{where}.landmarks[{k}]"
        _keys(lm, _LANDMARK_KEYS, w)
        landmarks.append(
            Landmark(_string(lm["name"], f"{w}.name"), _string(lm["colour"], f"{w}.colour"),
                     _pair(lm["lower"], f"{w}.lower"), _pair(lm["upper"], f"{w}.upper"))
        )
    if not isinstance(data["entities"], list):
        raise SceneError(f"{where}.entities must be a list")
    entities = []
    for k, e in enumerate(data["entities"]):
        w = f"{where}.entities[{k}]"
        _keys(e, _ENTITY_KEYS, w)
        entities.append(
            EntitySpec(
                name=_string(e["name"], f"{w}.name"),
                kind=_string(e["kind"], f"{w}.kind"),
                radius=_number(e["radius"], f"{w}.radius"),
                colour=_string(e["colour"], f"{w}.colour"),
                position=_pair(e["position"], f"{w}.position"),
                velocity=_pair(e["velocity"], f"{w}.velocity"),
                density=_number(e["density"], f"{w}.density"),
            )
        )
    scene = SceneSpec(
        width=_number(data["width"], f"{where}.width"),
        height=_number(data["height"], f"{where}.height"),
        walls=tuple(parsed_walls),
        landmarks=tuple(landmarks),
        entities=tuple(entities),
        layout=_string(data["layout"], f"{where}.layout"),
        wall_radius=_number(data["wall_radius"], f"{where}.wall_radius"),
    )
    return validate_scene(scene)
