"""Scripted and random action sequences: stand-ins for planning agents (the demo, tests, stimulus sanity).

``greedy_move`` is a proportional-derivative controller on the 8 push directions; ``fetch_script`` and
``goto_script`` chain it into simple purposeful behaviour; ``random_actions`` holds random actions for a
few decision steps each so that the motion is not jitter; ``simulate_stimulus`` packages either as a stimulus
(``flatland simulate``).
"""

from __future__ import annotations

from typing import Callable

import numpy as np

from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import DIRECTIONS, Action, Frames, SceneSpec, Simulator, WorldState, reset

Script = Callable[[SceneSpec, WorldState, int], int]


def greedy_move(position, velocity, target, *, gain: float = 1.5, arrive: float = 0.25) -> int:
    """The push (or STOP) whose direction best matches the PD-desired change of velocity toward ``target``."""
    offset = np.asarray(target, float) - np.asarray(position, float)
    if np.linalg.norm(offset) < arrive:
        return int(Action.STOP)
    desired = gain * offset - np.asarray(velocity, float)
    return int(np.argmax(DIRECTIONS[:8] @ desired))


def goto_script(agent: int, target) -> Script:
    """Go to ``target`` and stay there."""

    def act(scene: SceneSpec, state: WorldState, slot: int) -> int:
        return greedy_move(state.positions[agent], state.velocities[agent], target)

    return act


def fetch_script(agent: int, item: int, landmark: str) -> Script:
    """Reach ``item``, grab it, drag it onto ``landmark``, release it."""

    def act(scene: SceneSpec, state: WorldState, slot: int) -> int:
        lm = scene.landmarks[scene.landmark_index(landmark)]
        pos, vel = state.positions, state.velocities
        held = state.attached[slot] == item
        if lm.contains(pos[item]):
            return int(Action.RELEASE if held else Action.STOP)
        if held:
            return greedy_move(pos[agent], vel[agent], lm.centre, gain=1.0)
        gap = np.linalg.norm(pos[item] - pos[agent]) - scene.entities[item].radius - scene.entities[agent].radius
        if gap < 0.25:
            return int(Action.GRAB)
        return greedy_move(pos[agent], vel[agent], pos[item], gain=1.0, arrive=0.0)

    return act


def run_scripts(scene: SceneSpec, scripts: list[Script], strengths, n_decisions: int):
    """Simulate ``scripts`` (one per agent) closed-loop; return (frames, actions of shape (D, m))."""
    sim = Simulator(scene)
    sim.restore(reset(scene))
    frames, actions = [], []
    for _ in range(n_decisions):
        state = sim.snapshot()
        acts = [script(scene, state, k) for k, script in enumerate(scripts)]
        frames.append(sim.advance(acts, strengths, record=True))
        actions.append(acts)
    return Frames.concatenate(frames), np.array(actions, dtype=np.int64)


def random_actions(rng_key: np.random.Generator, n_decisions: int, n_agents: int, *, hold: int = 5) -> np.ndarray:
    """Random actions, each held for ``hold`` decision steps; shape (n_decisions, n_agents)."""
    n_blocks = -(-n_decisions // hold)
    blocks = rng_key.integers(0, len(Action), size=(n_blocks, n_agents))
    return np.repeat(blocks, hold, axis=0)[:n_decisions]


def demo_scripts(scene: SceneSpec) -> list[Script]:
    """The demo's behaviour: the first agent brings the object to the blue landmark, the second goes to green."""
    a, b = scene.agent_indices[:2]
    item = scene.object_indices[0]
    green = scene.landmarks[scene.landmark_index("green")].centre
    return [fetch_script(a, item, "blue"), goto_script(b, green)]


def simulate_stimulus(*, layout=None, positions=None, policy="scripted", strengths=(20.0, 20.0), duration=10.0,
                      seed=0):
    """A stimulus from a scene and a stand-in policy: ``"scripted"`` (agent 1 fetches the object to blue,
    agent 2 goes to green) or ``"random"`` (held random actions, from ``seed``)."""
    from flatland_ppl.physics import DEFAULT_PARAMS, default_scene, make_scene, rollout
    from flatland_ppl.physics.stimulus import Stimulus

    if layout is None and positions is None:
        scene = default_scene()
    else:
        base = default_scene()
        scene = make_scene(layout or "empty", positions or [e.position for e in base.entities])
    n_agents = len(scene.agent_indices)
    if len(strengths) != n_agents:
        raise SettingsError(f"--strengths: the scene has {n_agents} agents, got {len(strengths)} strengths")
    if any(not f > 0 for f in strengths):
        raise SettingsError(f"--strengths must be positive, got {strengths}")
    if policy not in ("scripted", "random"):
        raise SettingsError(f"policy must be 'scripted' or 'random', got {policy!r}")
    n_decisions = max(1, round(duration / DEFAULT_PARAMS.decision_seconds))
    if policy == "scripted":
        frames, actions = run_scripts(scene, demo_scripts(scene), strengths, n_decisions)
    else:
        actions = random_actions(np.random.default_rng(seed), n_decisions, n_agents)
        frames = rollout(scene, actions, strengths)
    return Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames, actions=actions, ground_truth=None,
                    metadata={"created_by": f"flatland simulate --policy {policy}", "seed": seed,
                              "strengths": list(map(float, strengths))})
