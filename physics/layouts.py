"""Named wall layouts and the standard corner landmarks (PHASE-style rooms).

Inner walls are "arms" that radiate from the room's centre to the middle of one outer wall (N, E, S or W).
An arm is ``solid``, or has a door gap at its ``outer`` end (by the outer wall) or ``inner`` end (by the
centre). Arms split the room into up to 4 rooms; doors connect them.
"""

from __future__ import annotations

from types import MappingProxyType

from .scene import Landmark, SceneError, Wall

ARM_NAMES = ("N", "E", "S", "W")
ARM_STATES = ("solid", "outer", "inner")
DOOR_WIDTH = 4.0
LANDMARK_SIZE = 5.0

#: name -> {arm: state}. Arms not named are absent.
LAYOUTS = MappingProxyType({
    "empty": {},
    "split-v-door-top": {"N": "outer", "S": "solid"},
    "split-v-door-middle": {"N": "inner", "S": "solid"},
    "split-v-door-bottom": {"N": "solid", "S": "outer"},
    "split-h-door-right": {"E": "outer", "W": "solid"},
    "split-h-door-middle": {"E": "inner", "W": "solid"},
    "split-h-door-left": {"E": "solid", "W": "outer"},
    "split-v-two-doors": {"N": "outer", "S": "outer"},
    "split-h-two-doors": {"E": "outer", "W": "outer"},
    "corner-ne": {"N": "solid", "E": "inner"},
    "corner-nw": {"N": "solid", "W": "inner"},
    "corner-se": {"S": "solid", "E": "inner"},
    "corner-sw": {"S": "solid", "W": "inner"},
    "tee-open-south": {"N": "outer", "E": "outer", "W": "outer"},
    "tee-open-north": {"S": "outer", "E": "outer", "W": "outer"},
    "tee-open-east": {"N": "outer", "S": "outer", "W": "outer"},
    "tee-open-west": {"N": "outer", "S": "outer", "E": "outer"},
    "cross-doors-outer": {"N": "outer", "E": "outer", "S": "outer", "W": "outer"},
    "cross-doors-inner": {"N": "inner", "E": "inner", "S": "inner", "W": "inner"},
    "cross-doors-mixed": {"N": "outer", "E": "inner", "S": "outer", "W": "inner"},
    "stub-north": {"N": "solid"},
    "stub-east": {"E": "solid"},
    "split-v-closed": {"N": "solid", "S": "solid"},
    "split-h-closed": {"E": "solid", "W": "solid"},
})


def _arm_segment(arm: str, width: float, height: float) -> tuple[tuple[float, float], tuple[float, float]]:
    cx, cy = width / 2, height / 2
    outer = {"N": (cx, height), "E": (width, cy), "S": (cx, 0.0), "W": (0.0, cy)}[arm]
    return (cx, cy), outer


def arm_walls(arms: dict[str, str], width: float = 20.0, height: float = 20.0) -> tuple[Wall, ...]:
    """Wall segments for a dict of arm states."""
    walls = []
    for arm in ARM_NAMES:
        if arm not in arms:
            continue
        state = arms[arm]
        if state not in ARM_STATES:
            raise SceneError(f"layout arm {arm}: unknown state {state!r}; expected one of {', '.join(ARM_STATES)}")
        (x0, y0), (x1, y1) = _arm_segment(arm, width, height)
        length = abs(x1 - x0) + abs(y1 - y0)
        if state == "solid":
            walls.append(Wall((x0, y0), (x1, y1)))
            continue
        frac = DOOR_WIDTH / length
        if state == "outer":  # wall from centre, gap by the outer wall
            walls.append(Wall((x0, y0), (x0 + (x1 - x0) * (1 - frac), y0 + (y1 - y0) * (1 - frac))))
        else:  # gap by the centre
            walls.append(Wall((x0 + (x1 - x0) * frac, y0 + (y1 - y0) * frac), (x1, y1)))
    return tuple(walls)


def layout_walls(name: str, width: float = 20.0, height: float = 20.0) -> tuple[Wall, ...]:
    """Inner walls of a named layout."""
    if name not in LAYOUTS:
        raise SceneError(f"unknown layout {name!r}; known layouts: {', '.join(LAYOUTS)}")
    return arm_walls(dict(LAYOUTS[name]), width, height)


#: (name, colour, corner) of the four standard landmarks.
LANDMARK_COLOURS = (("red", "#e8756f", "NW"), ("green", "#76c48a", "NE"), ("blue", "#6fa3e8", "SW"),
                    ("yellow", "#ebcc5a", "SE"))


def corner_landmarks(width: float = 20.0, height: float = 20.0, size: float = LANDMARK_SIZE) -> tuple[Landmark, ...]:
    """Four square landmarks in the room's corners, named by colour."""
    out = []
    for name, colour, corner in LANDMARK_COLOURS:
        x0 = 0.0 if corner.endswith("W") else width - size
        y0 = 0.0 if corner.startswith("S") else height - size
        out.append(Landmark(name, colour, (x0, y0), (x0 + size, y0 + size)))
    return tuple(out)
