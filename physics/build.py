"""Building scenes: the standard room with a named layout, corner landmarks and entities."""

from __future__ import annotations

from typing import Sequence

from flatland_ppl.errors import SettingsError

from .layouts import corner_landmarks, layout_walls
from .params import DEFAULT_PARAMS
from .scene import EntitySpec, SceneSpec, validate_scene

#: (name, kind, colour) of the entities in the paper's set-up: two agents and one object.
DEFAULT_ENTITIES = (("orange", "agent", "#f28e2b"), ("purple", "agent", "#8e5fc2"), ("ball", "object", "#6b6b6b"))


def make_scene(
    layout: str = "empty",
    positions: Sequence[tuple[float, float]] = ((6.0, 10.0), (14.0, 10.0), (10.0, 4.0)),
    radii: Sequence[float] = (1.0, 1.0, 1.2),
    *,
    entities: Sequence[tuple[str, str, str]] = DEFAULT_ENTITIES,
    width: float = 20.0,
    height: float = 20.0,
    density: float = 1.0,
) -> SceneSpec:
    """A validated scene in the standard room; ``entities`` gives (name, kind, colour) per entity."""
    if not (len(positions) == len(radii) == len(entities)):
        raise SettingsError(f"need one position and radius per entity: {len(entities)} entities, "
                         f"{len(positions)} positions, {len(radii)} radii")
    ents = tuple(
        EntitySpec(name=n, kind=k, radius=float(r), colour=c, position=(float(p[0]), float(p[1])), density=density)
        for (n, k, c), p, r in zip(entities, positions, radii)
    )
    scene = SceneSpec(width=width, height=height, walls=layout_walls(layout, width, height),
                      landmarks=corner_landmarks(width, height), entities=ents, layout=layout,
                      wall_radius=DEFAULT_PARAMS.wall_radius)
    return validate_scene(scene)


def default_scene() -> SceneSpec:
    """The embedded default: two agents and a ball in a room split by a wall with a door."""
    return make_scene("split-v-door-top", positions=((4.0, 12.0), (15.0, 8.0), (7.0, 6.0)))
