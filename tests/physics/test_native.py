"""The compiled transition against the Python reference (issue #16): the same states, frames and grab targets bit
for bit on random action sequences (grabs, releases and brakes included), and CPython's math.hypot reproduced."""

from __future__ import annotations

import math

import numpy as np
import pytest

from flatland_ppl.physics import DEFAULT_PARAMS, LAYOUTS, N_ACTIONS, default_scene, make_scene, native, reset
from flatland_ppl.physics.world import ReferenceSimulator, Simulator

pytestmark = pytest.mark.skipif(not native.AVAILABLE, reason="the compiled extension is not built")


def same_state(a, b) -> bool:
    return all(x.dtype == y.dtype and np.array_equal(x, y) for x, y in zip(a, b))


def scenes():
    yield default_scene()
    for layout in sorted(LAYOUTS)[:4]:  # walls of several layouts, entities close enough to grab and collide
        yield make_scene(layout, [(3.0, 3.0), (5.3, 3.0), (3.0, 5.4)], [1.0, 1.0, 1.2])


@pytest.mark.parametrize("scene", list(scenes()), ids=lambda s: s.layout)
def test_random_action_sequences_are_bit_identical(scene):
    rng = np.random.default_rng(16)
    ref, fast = ReferenceSimulator(scene, DEFAULT_PARAMS), Simulator(scene, DEFAULT_PARAMS)
    state = reset(scene, DEFAULT_PARAMS)
    held_steps = 0
    grab_heavy = np.array([1, 1, 1, 1, 1, 1, 1, 1, 3, 1, 6, 3], dtype=float)
    for step in range(60):
        actions = [int(a) for a in rng.choice(N_ACTIONS, size=2, p=grab_heavy / grab_heavy.sum())]
        strengths = [float(f) for f in rng.choice([20.0, 30.0, 45.0, 7.5], size=2)]
        record = step % 3 == 0
        for sim in (ref, fast):
            sim.restore(state)
        assert ref.grab_target(0) == fast.grab_target(0) and ref.grab_target(1) == fast.grab_target(1)
        frames_ref = ref.advance(actions, strengths, record=record)
        frames_fast = fast.advance(actions, strengths, record=record)
        if record:
            assert same_state(frames_ref, frames_fast)
        a, b = ref.snapshot(), fast.snapshot()
        assert same_state(a, b), f"step {step}: actions {actions}, strengths {strengths}"
        assert np.array_equal(ref.positions(), fast.positions()) and np.array_equal(ref.attached, fast.attached)
        # continue from the compiled state most of the time, and sometimes advance twice without a restore
        if step % 5 == 4:
            for sim in (ref, fast):
                sim.advance([9, 9], [20.0, 20.0])
            a, b = ref.snapshot(), fast.snapshot()
            assert same_state(a, b)
        state = b
        held_steps += int((state.attached != -1).any())
    if scene.layout != "split-v-door-top":  # the demo scene's entities start apart; the others within reach
        assert held_steps > 5  # the sequences do exercise grab joints


def test_math_hypot_is_reproduced():
    rng = np.random.default_rng(0)
    x = rng.normal(size=200_000) * 10.0 ** rng.integers(-6, 6, size=200_000)
    y = rng.normal(size=200_000) * 10.0 ** rng.integers(-6, 6, size=200_000)
    special = [0.0, -0.0, 5e-324, 1e-310, 1e308, math.inf, -math.inf, math.nan]
    pairs = list(zip(x.tolist(), y.tolist())) + [(a, b) for a in special for b in special]
    hypot = native.lib.fl_hypot
    bad = [(a, b) for a, b in pairs if not (math.hypot(a, b) == hypot(a, b)
                                            or (math.isnan(math.hypot(a, b)) and math.isnan(hypot(a, b))))]
    assert not bad, bad[:5]


def test_bad_actions_are_refused_as_before():
    from flatland_ppl.errors import SettingsError

    sim = Simulator(default_scene())
    sim.restore(reset(default_scene()))
    with pytest.raises(SettingsError, match="action 12 of agent 1 is outside 0..11"):
        sim.advance([0, 12], [20.0, 20.0])
    with pytest.raises(SettingsError, match="expected 2 actions and 2 strengths"):
        sim.advance([0], [20.0, 20.0])


def test_without_the_extension_the_reference_runs_with_a_warning(monkeypatch):
    from flatland_ppl.agents.planner import compiled

    monkeypatch.setattr(native, "AVAILABLE", False)
    monkeypatch.setattr(native, "_WARNED", False)
    with pytest.warns(RuntimeWarning, match="compiled transition is not built"):
        slow = Simulator(default_scene())
    assert slow._world is None and not compiled.usable(slow, None, None)
    state = reset(default_scene())
    ref = ReferenceSimulator(default_scene())
    for sim in (slow, ref):
        sim.restore(state)
        sim.advance([0, 4], [20.0, 30.0])
    assert same_state(slow.snapshot(), ref.snapshot())



def test_batched_predictions_are_the_reference_transitions():
    scene = make_scene(sorted(LAYOUTS)[1], [(3.0, 3.0), (5.3, 3.0), (3.0, 5.4)], [1.0, 1.0, 1.2])
    state = reset(scene)
    actions = [(a, b) for a in range(N_ACTIONS) for b in (0, 8, 10, 11)]
    strengths = [(20.0 + a, 45.0 - b) for a, b in actions]
    fast = Simulator(scene).predict(state, actions, strengths)
    ref = ReferenceSimulator(scene).predict(state, actions, strengths)
    assert same_state(fast, ref) and fast.positions.shape == (len(actions), 3, 2)
    from flatland_ppl.errors import SettingsError

    with pytest.raises(SettingsError, match="actions must be in 0..11"):
        Simulator(scene).predict(state, [(0, 12)], [(20.0, 20.0)])
