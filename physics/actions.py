"""The 12 agent actions: a push in one of 8 directions, stop, no-op, grab and release."""

from __future__ import annotations

import enum
import math

import numpy as np

from flatland_ppl.errors import SettingsError


class Action(enum.IntEnum):
    """Agent actions. Directions are compass points with y pointing up (north)."""

    E = 0
    NE = 1
    N = 2
    NW = 3
    W = 4
    SW = 5
    S = 6
    SE = 7
    STOP = 8
    NOOP = 9
    GRAB = 10
    RELEASE = 11


N_ACTIONS = len(Action)
MOVE_ACTIONS = tuple(Action(i) for i in range(8))
ACTION_NAMES = tuple(a.name.lower() for a in Action)

#: Unit push direction of each action (zero for the non-moving ones), shape (12, 2).
DIRECTIONS = np.zeros((N_ACTIONS, 2))
for _a in MOVE_ACTIONS:
    DIRECTIONS[_a] = (math.cos(_a * math.pi / 4), math.sin(_a * math.pi / 4))
DIRECTIONS.setflags(write=False)


def parse_action(name: str | int) -> Action:
    """An action from its name (``"ne"``, ``"grab"``) or index; raises ValueError naming the bad value."""
    if isinstance(name, (int, np.integer)):
        if 0 <= int(name) < N_ACTIONS:
            return Action(int(name))
        raise SettingsError(f"action index {name} is outside 0..{N_ACTIONS - 1}")
    key = str(name).strip().lower()
    if key in ACTION_NAMES:
        return Action(ACTION_NAMES.index(key))
    raise SettingsError(f"unknown action {name!r}; expected one of {', '.join(ACTION_NAMES)}")
