"""The cue-based baselines: exact cues on a hand-made stimulus, separable signals learnt, valid judgements,
lossless save/load, the train-cues command end to end and every bad input as a one-line error."""

import json
import shutil
from dataclasses import replace

import jax
import numpy as np
import pytest

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.agents.scripted import simulate_stimulus
from flatland_ppl.cli import main
from flatland_ppl.evaluation.cues import (
    TOUCH_TOLERANCE,
    LogisticCueModel,
    LSTMConfig,
    LSTMCueModel,
    chunk_statistics,
    cue_features,
    feature_names,
    fit_logistic,
    load_cue_models,
    logistic_probs,
    train_cue_models,
)
from flatland_ppl.evaluation.cues.base import target_arrays
from flatland_ppl.evaluation.cues.logistic import PROB_FLOOR
from flatland_ppl.evaluation.cues.train import load_training_set, new_cue_models
from flatland_ppl.evaluation.targets import Judgement, Targets, true_targets
from flatland_ppl.physics import DEFAULT_PARAMS, make_scene
from flatland_ppl.physics.stimulus import Stimulus, load_stimulus, save_stimulus
from flatland_ppl.physics.world import Frames

TINY = GeneratorConfig(duration=1.0, simulations=8, depth=2)


@pytest.fixture(scope="module")
def tiny_dir(tmp_path_factory):
    out = tmp_path_factory.mktemp("cue_train")
    generate(out, n=6, seed=5, config=TINY, workers=1, progress=False)
    return out


@pytest.fixture(scope="module")
def tiny_set(tiny_dir):
    files, features, targets = load_training_set(tiny_dir)
    return [load_stimulus(f) for f in files], features, targets


@pytest.fixture(scope="module")
def fitted(tiny_set):
    stimuli, _, targets = tiny_set
    models = new_cue_models(epochs=2)
    for model in models.values():
        model.fit(stimuli, targets, seed=0)
    return models


# -- features --------------------------------------------------------------------------------------------------

def _hand_stimulus(order=(0, 1, 2)) -> Stimulus:
    """3 frames in the empty room: orange at (5, 10), purple approaching it, the ball far; orange grabs it last.

    ``order`` permutes the entities (agents first) to check that the cues do not depend on it.
    """
    names = (("orange", "agent", "#f28e2b"), ("purple", "agent", "#8e5fc2"), ("ball", "object", "#6b6b6b"))
    radii = (1.0, 1.0, 1.2)
    pos = np.array([[[5.0, 10.0], [7.05, 10.0], [15.0, 5.0]],
                    [[5.1, 10.0], [7.6, 10.0], [15.0, 5.0]],
                    [[5.2, 10.0], [8.2, 10.0], [15.0, 5.0]]])
    vel = np.array([[[1.0, 0.0], [-1.0, 0.0], [0.0, 0.0]],
                    [[1.0, 0.5], [2.0, 0.0], [0.0, 0.0]],
                    [[0.0, 0.0], [2.0, 0.0], [0.0, 0.0]]])
    attached = np.array([[-1, -1], [-1, -1], [2, -1]])  # orange holds the ball in the last frame
    o = list(order)
    scene = make_scene("empty", positions=[tuple(pos[0, i]) for i in o], radii=[radii[i] for i in o],
                       entities=[names[i] for i in o])
    agents_order = [i for i in o if i < 2]
    att = attached[:, agents_order]
    att = np.where(att >= 0, o.index(2), -1)
    frames = Frames(pos[:, o].copy(), vel[:, o].copy(), np.zeros((3, 3)), np.zeros((3, 3)), att.astype(np.int64))
    return Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames)


def test_feature_names_and_shapes(tiny_set):
    names = feature_names()
    assert len(names) == len(set(names)) == 28
    assert names[:6] == ["x", "y", "vx", "vy", "ax", "ay"] and "object.touch" in names and "yellow.distance" in names
    stimuli, features, _ = tiny_set
    for stim, f in zip(stimuli, features):
        assert f.shape == (2, stim.n_frames, 28) and np.isfinite(f).all()


def test_cue_values_by_hand():
    f = cue_features(_hand_stimulus())
    col = {n: i for i, n in enumerate(feature_names())}
    me, other = f[0], f[1]
    np.testing.assert_allclose(me[:, [col["x"], col["y"]]], [[5.0, 10.0], [5.1, 10.0], [5.2, 10.0]])
    np.testing.assert_allclose(me[:, col["vy"]], [0.0, 0.5, 0.0])
    fps = DEFAULT_PARAMS.fps  # the scene starts at rest: a_0 = v_0 * fps
    np.testing.assert_allclose(me[:, col["ax"]], [fps, 0.0, -fps])
    np.testing.assert_allclose(other[:, col["ax"]], [-fps, 3 * fps, 0.0])
    np.testing.assert_allclose(me[:, col["other.distance"]], [2.05, 2.5, 3.0])
    np.testing.assert_allclose(me[:, col["other.dx"]], [2.05, 2.5, 3.0])
    np.testing.assert_allclose(other[:, col["other.dx"]], [-2.05, -2.5, -3.0])
    # closing speed (v_self - v_other) · unit(p_other - p_self): +2 when both approach, -1 when purple runs away
    np.testing.assert_allclose(me[:, col["other.approach_speed"]], [2.0, -1.0, -2.0])
    np.testing.assert_allclose(other[:, col["other.approach_speed"]], [2.0, -1.0, -2.0])
    np.testing.assert_allclose(me[:, col["other.dvy"]], [0.0, 0.5, 0.0])
    assert 2.05 <= 1.0 + 1.0 + TOUCH_TOLERANCE < 2.5
    np.testing.assert_array_equal(me[:, col["other.touch"]], [1, 0, 0])
    np.testing.assert_array_equal(other[:, col["other.touch"]], [1, 0, 0])
    np.testing.assert_array_equal(me[:, col["object.touch"]], [0, 0, 1])  # held, though 10 units away
    np.testing.assert_array_equal(other[:, col["object.touch"]], [0, 0, 0])
    np.testing.assert_allclose(me[:, col["object.distance"]], np.hypot(15.0 - me[:, col["x"]], 5.0))
    # red is the north-west landmark, centre (2.5, 17.5); blue the south-west one, centre (2.5, 2.5)
    d = np.hypot(2.5 - 5.0, 7.5)
    assert me[0, col["red.distance"]] == pytest.approx(d)
    assert me[0, col["red.approach_speed"]] == pytest.approx(-2.5 / d)
    assert me[1, col["blue.approach_speed"]] == pytest.approx((1.0 * -2.6 + 0.5 * -7.5) / np.hypot(2.6, 7.5))
    assert me[2, col["yellow.approach_speed"]] == 0.0


def test_cues_do_not_depend_on_entity_order():
    base = cue_features(_hand_stimulus((0, 1, 2)))
    np.testing.assert_allclose(cue_features(_hand_stimulus((1, 0, 2))), base[::-1])


def test_cues_reject_other_entity_counts():
    scene = make_scene("empty", positions=((5.0, 5.0), (15.0, 15.0)), radii=(1.0, 1.0),
                       entities=(("a", "agent", "#000000"), ("b", "agent", "#111111")))
    frames = Frames(np.zeros((3, 2, 2)), np.zeros((3, 2, 2)), np.zeros((3, 2)), np.zeros((3, 2)),
                    -np.ones((3, 2), dtype=np.int64))
    with pytest.raises(ValueError, match="need 2 agents, at least 1 object .* has 2 agents, 0 objects"):
        cue_features(Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames))


def test_chunk_statistics_exact():
    f = np.arange(4.0).reshape(1, 4, 1)
    np.testing.assert_allclose(chunk_statistics(f, 1), [[1.5, 0.0, 3.0, np.std([0, 1, 2, 3])]])
    np.testing.assert_allclose(chunk_statistics(f, 2), [[0.5, 0.0, 1.0, 0.5, 2.5, 2.0, 3.0, 0.5]])
    with pytest.raises(ValueError, match="frames >= 5"):
        chunk_statistics(f, 5)


# -- fitting -----------------------------------------------------------------------------------------------------

def test_fit_logistic_learns_a_separable_signal_and_covers_unseen_classes():
    rng = np.random.default_rng(0)
    x = rng.normal(size=(400, 6))
    y = np.digitize(x[:, 2], [-0.5, 0.5]) * 4  # classes 0, 4, 8 of 12; the label is set by feature 2
    head = fit_logistic(x[:300], y[:300], n_classes=12, seed=0)
    p = logistic_probs(head, x[300:])
    assert p.shape == (100, 12) and np.allclose(p.sum(1), 1.0) and (p > 0).all()
    assert (p.argmax(1) == y[300:]).mean() > 0.9
    np.testing.assert_allclose(p[:, 1], PROB_FLOOR / 12)  # never seen in training: only the floor
    two = logistic_probs(fit_logistic(x, (x[:, 0] > 0).astype(int), n_classes=3), x)
    assert ((two.argmax(1) == 1) == (x[:, 0] > 0)).mean() > 0.95 and np.allclose(two.sum(1), 1.0)
    one = logistic_probs(fit_logistic(x, np.full(400, 2), n_classes=3), x[:2])
    np.testing.assert_allclose(one, [[PROB_FLOOR / 3, PROB_FLOOR / 3, 1 - 2 * PROB_FLOOR / 3]] * 2)


def _synthetic(rng, n: int):
    """Cues (2, 12, 4) where agent k's goal is set by the sign of its cue 0, the relationship by cue 1 of agent 0
    and the comparison by cue 2 of agent 1; the rest is noise."""
    features, targets = [], []
    for _ in range(n):
        f = rng.normal(size=(2, 12, 4))
        goal = tuple(int(rng.integers(2)) * 9 for _ in range(2))  # "self → red" or "approach ball"
        rel, cmp_ = int(rng.integers(3)), int(rng.integers(3))
        f[0, :, 0] += 3.0 * (2 * (goal[0] > 0) - 1)
        f[1, :, 0] += 3.0 * (2 * (goal[1] > 0) - 1)
        f[0, :, 1] += 3.0 * (rel - 1)
        f[1, :, 2] += 3.0 * (cmp_ - 1)
        features.append(f)
        targets.append(Targets(goal, rel, cmp_, 0.0))
    return features, targets


SYNTHETIC_LSTM = LSTMConfig(hidden_size=16, stride=2, epochs=2, batch_size=16, learning_rate=1e-2)


def _accuracy(judged, targets):
    t = target_arrays(targets)
    return ((np.array([j.goal_probs.argmax(-1) for j in judged]) == t.goal).mean(),
            (np.array([j.relationship_probs.argmax() for j in judged]) == t.relationship).mean(),
            (np.array([j.comparison_probs.argmax() for j in judged]) == t.comparison).mean())


@pytest.mark.parametrize("n_chunks", [1, 5])
def test_logistic_cue_model_learns_separable_cues(n_chunks):
    rng = np.random.default_rng(1)
    train, test = _synthetic(rng, 150), _synthetic(rng, 60)
    model = LogisticCueModel(n_chunks=n_chunks).fit_features(*train, seed=0)
    assert min(_accuracy(model.judge_features(test[0]), test[1])) > 0.9


def test_lstm_learns_separable_cues_deterministically():
    rng = np.random.default_rng(2)
    (f_train, t_train), (f_test, t_test) = _synthetic(rng, 96), _synthetic(rng, 48)
    config = replace(SYNTHETIC_LSTM, epochs=25)
    model = LSTMCueModel(config).fit_features(f_train, t_train, seed=0, progress=False)
    assert min(_accuracy(model.judge_features(f_test), t_test)) > 0.9
    assert model.losses[-1] < 0.3 * model.losses[0]
    with jax.enable_x64(True):  # as after importing flatland_ppl.gspi.contraction: the LSTM trains in 32 bits regardless
        again = LSTMCueModel(config).fit_features(f_train, t_train, seed=0, progress=False)
    other = LSTMCueModel(config).fit_features(f_train, t_train, seed=1, progress=False)
    np.testing.assert_array_equal(again.losses, model.losses)
    assert not np.array_equal(other.losses, model.losses)


def test_train_network_handles_sequences_of_different_lengths():
    """Padding never changes the answer: a short sequence judged alone or with a longer one."""
    rng = np.random.default_rng(3)
    features, targets = _synthetic(rng, 16)  # one batch of 16, as above: no new compilation
    features[0] = features[0][:, :6]
    model = LSTMCueModel(SYNTHETIC_LSTM).fit_features(features, targets, seed=0, progress=False)
    alone, together = model.judge_features(features[:1])[0], model.judge_features(features[:2])[0]
    np.testing.assert_allclose(alone.goal_probs, together.goal_probs, rtol=1e-5)


# -- the three models on generated stimuli -------------------------------------------------------------------

def _check_judgement(j):
    assert isinstance(j, Judgement)
    assert j.goal_probs.shape == (2, 12) and j.relationship_probs.shape == (3,) and j.comparison_probs.shape == (3,)
    for p in j:
        assert (p > 0).all() and np.allclose(p.sum(-1), 1.0, atol=1e-12)


def test_models_fit_generated_stimuli_and_round_trip(fitted, tiny_set, tmp_path):
    stimuli, _, _ = tiny_set
    for name, model in fitted.items():
        judged = [model.predict(s) for s in stimuli]
        for j in judged:
            _check_judgement(j)
        loaded = type(model).load(model.save(tmp_path / name))
        for s, j in zip(stimuli, judged):
            for a, b in zip(loaded.predict(s), j):
                np.testing.assert_array_equal(a, b)
    assert not list(tmp_path.rglob("*.pkl"))


# -- training folder and CLI ---------------------------------------------------------------------------------

def test_train_cues_cli_end_to_end(tiny_dir, tiny_set, tmp_path, capsys):
    out = tmp_path / "cues"
    assert main(["train-cues", "--train", str(tiny_dir), "--out", str(out), "--epochs", "2", "--seed", "1"]) == 0
    printed = capsys.readouterr().out
    assert "trained cue1, cue2, cue3 on 6 stimuli" in printed and "relationship" in printed
    assert all(line.split()[0] in ("model", "cue1", "cue2", "cue3") for line in printed.splitlines()[-4:])
    summary = json.loads((out / "cues.json").read_text())
    assert summary["stimuli"] == [f"stim_{i:05d}.npz" for i in range(6)] and summary["seed"] == 1
    assert summary["models"]["cue3"]["settings"]["epochs"] == 2 and summary["models"]["cue2"]["settings"]["n_chunks"] == 5
    assert set(summary["train_accuracy"]["cue1"]) == {"goal", "relationship", "comparison"}
    models = load_cue_models(out)
    assert sorted(models) == ["cue1", "cue2", "cue3"]
    stim = tiny_set[0][0]
    for model in models.values():
        _check_judgement(model.predict(stim))
    assert true_targets(stim).goal[0] in range(12)


def test_train_cue_models_returns_its_summary(tiny_dir, tmp_path):
    summary = train_cue_models(tiny_dir, tmp_path / "m", seed=0, epochs=1, progress=False)
    assert summary == json.loads((tmp_path / "m" / "cues.json").read_text())
    assert summary["n_stimuli"] == 6 and summary["feature_names"] == feature_names()


def _cli_error(capsys, argv) -> str:
    assert main(argv) == 2
    lines = capsys.readouterr().err.strip().splitlines()  # progress bars may come first
    assert [line for line in lines if "error" in line] == lines[-1:]
    assert lines[-1].startswith("flatland train-cues: error: ")
    return lines[-1]


def test_train_cues_bad_inputs(tmp_path, capsys, tiny_dir):
    out = ["--out", str(tmp_path / "out")]
    assert "no such folder" in _cli_error(capsys, ["train-cues", "--train", str(tmp_path / "nope"), *out])
    (tmp_path / "empty").mkdir()
    assert "no training stimuli" in _cli_error(capsys, ["train-cues", "--train", str(tmp_path / "empty"), *out])
    bare = tmp_path / "bare"
    bare.mkdir()
    shutil.copy(tiny_dir / "stim_00000.npz", bare / "stim_00000.npz")
    save_stimulus(bare / "stim_00001.npz", simulate_stimulus(policy="random", duration=0.3))
    err = _cli_error(capsys, ["train-cues", "--train", str(bare), *out])
    assert "stim_00001.npz" in err and "no generator ground truth" in err
    (bare / "stim_00001.npz").write_bytes(b"PK\x03\x04 truncated")
    err = _cli_error(capsys, ["train-cues", "--train", str(bare), *out])
    assert "stim_00001.npz" in err and "corrupt" in err
    with pytest.raises(SystemExit) as exc:
        main(["train-cues", "--train", str(bare), *out, "--epochs", "0"])
    assert exc.value.code == 2
    assert not (tmp_path / "out" / "cues.json").exists()


def test_load_cue_models_bad_folders(tiny_dir, tmp_path):
    with pytest.raises(ValueError, match="no such folder of cue models"):
        load_cue_models(tmp_path / "nope")
    with pytest.raises(ValueError, match="missing cues.json|no cues.json"):
        load_cue_models(tmp_path)
    good = tmp_path / "good"
    train_cue_models(tiny_dir, good, epochs=1, progress=False)

    def broken(edit):
        bad = tmp_path / f"bad{len(list(tmp_path.iterdir()))}"
        shutil.copytree(good, bad)
        edit(bad)
        with pytest.raises(ValueError) as exc:
            load_cue_models(bad)
        assert "\n" not in str(exc.value) and str(bad) in str(exc.value)
        return str(exc.value)

    assert "corrupt cue-model index" in broken(lambda d: (d / "cues.json").write_text("{"))
    assert "not a cue-model index" in broken(lambda d: (d / "cues.json").write_text("[]"))
    assert "heads.npz: corrupt cue model" in broken(lambda d: (d / "cue1" / "heads.npz").write_bytes(b"junk"))
    assert "cue3: corrupt cue model" in broken(lambda d: (d / "cue3" / "weights.eqx").write_bytes(b"junk"))
    assert "missing model.json" in broken(lambda d: (d / "cue2" / "model.json").unlink())
    assert "kind 'logistic'" in broken(lambda d: shutil.copy(d / "cue1" / "model.json", d / "cue3" / "model.json"))
    assert "not a folder" in broken(lambda d: shutil.rmtree(d / "cue2"))
