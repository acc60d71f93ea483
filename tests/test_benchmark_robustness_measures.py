"""benchmarks/robustness.py's measures on hand-built judgements: accuracy counts what the truth got, the expected
accuracy is the probability the model gives its own answer, and a confident error is P(truth) < 0.01."""

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).parents[1] / "benchmarks"))
robustness = pytest.importorskip("robustness")


def goal_probs(*peaks):
    """(2, 12) goal probabilities: agent k puts p on label l for each (l, p) of peaks[k], the rest spread evenly."""
    out = np.zeros((2, 12))
    for k, peak in enumerate(peaks):
        rest = 1 - sum(p for _, p in peak)
        out[k] = rest / (12 - len(peak))
        for label, p in peak:
            out[k, label] = p
    return out


def row(goals, relationship, comparison, truth):
    return {"goal_probs": goals.tolist(), "relationship_probs": list(relationship),
            "comparison_probs": list(comparison),
            "truth": {"goal": list(truth[0]), "relationship": truth[1], "comparison": truth[2]}}


def test_measures_by_hand():
    rows = [row(goal_probs([(0, 0.7)], [(1, 0.4), (2, 0.3)]), (0.2, 0.5, 0.3), (0.9, 0.05, 0.05), ((0, 2), 1, 0)),
            row(goal_probs([(3, 0.995)], [(4, 0.6)]), (0.1, 0.1, 0.8), (0.3, 0.6, 0.1), ((5, 4), 2, 0))]
    m = robustness.measures(rows)
    assert m["goal_accuracy"] == pytest.approx(2 / 4)  # agent 0 of row 1, agent 1 of row 2
    assert m["relation_accuracy"] == pytest.approx(1.0)
    assert m["strength_accuracy"] == pytest.approx(1 / 2)
    assert m["goal_expected_accuracy"] == pytest.approx(np.mean([0.7, 0.4, 0.995, 0.6]))
    assert m["relation_expected_accuracy"] == pytest.approx(np.mean([0.5, 0.8]))
    assert m["strength_expected_accuracy"] == pytest.approx(np.mean([0.9, 0.6]))
    p_truth_goal = [0.7, 0.3, (1 - 0.995) / 11, 0.6]
    assert m["goal_mean_p_truth"] == pytest.approx(np.mean(p_truth_goal))
    assert m["goal_confident_errors"] == pytest.approx(1 / 4)  # agent 0 of row 2: P(truth) 0.00045
    assert m["confident_errors"] == pytest.approx(1 / 8)


def test_the_observer_told_the_physics_sees_the_world_its_agents_lived_in(tmp_path):
    """world_stimulus's copy replays the recorded actions, pushed as hard as the world pushed them, into the recorded
    motion bit for bit (the nominal file does not); the told observers' model files scale the default's strengths by the
    condition's force scale and declare no force scale or masses."""
    from flatland_ppl.agents.generator import GeneratorConfig, generate_one
    from flatland_ppl.gspi.model_file import load_model_file
    from flatland_ppl.physics.stimulus import load_stimulus, save_stimulus
    from flatland_ppl.physics.world import rollout

    mismatch = robustness.CONDITIONS["physics"]
    stim = generate_one(4, 21, GeneratorConfig(duration=1.0, simulations=8, depth=2, mismatch=mismatch))
    save_stimulus(tmp_path / "stim_00004.npz", stim)
    copy = load_stimulus(robustness.world_stimulus(tmp_path / "stim_00004.npz", tmp_path / "world"))
    pushed = [mismatch.force_scale * f for f in stim.ground_truth["strengths"]]
    replayed = rollout(copy.scene, stim.actions, pushed, params=copy.params)
    np.testing.assert_array_equal(replayed.positions, stim.frames.positions)
    nominal = rollout(stim.scene, stim.actions, pushed, params=stim.params)
    assert not np.allclose(nominal.positions, stim.frames.positions)
    np.testing.assert_array_equal(copy.frames.positions, stim.frames.positions)
    assert copy.ground_truth == stim.ground_truth and copy.actions.tolist() == stim.actions.tolist()
    world = stim.ground_truth["generator"]["world"]
    assert [e.density for e in copy.scene.entities] == pytest.approx(world["mass_scales"])  # nominal density 1
    assert copy.params.damping == pytest.approx(stim.params.damping ** mismatch.drag_scale)
    default = load_model_file(robustness.MODELS["default"])
    for condition in robustness.WORLD_TOLD:
        (path,) = robustness.IDEAL[condition].values()
        ideal = load_model_file(path)
        assert ideal.strengths == tuple(robustness.CONDITIONS[condition].force_scale * f for f in default.strengths)
        assert "force_scale" not in ideal.noise and not ideal.mass_shifts
