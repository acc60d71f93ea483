"""Scenes beyond the paper's: two objects and declared goal types through GSPI, the cue models and evaluation,
end to end with tiny settings, and the refusals when label sets do not match."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.agents.goals import generic_goal_labels
from flatland_ppl.errors import EvaluationError, ModelError, SettingsError
from flatland_ppl.evaluation.cues.features import cue_features, feature_names
from flatland_ppl.evaluation.cues.logistic import LogisticCueModel
from flatland_ppl.evaluation.cues.train import load_training_set, train_cue_models
from flatland_ppl.evaluation.evaluate import evaluate, load_test_set
from flatland_ppl.evaluation.metrics import score
from flatland_ppl.evaluation.targets import Judgement, true_targets
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.models import __file__ as models_init
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution, SearchBudget
from flatland_ppl.vocabulary import GENERIC_LABELS

TINY2 = GeneratorConfig(objects=2, duration=0.5, simulations=4, depth=2)
BUDGET = SearchBudget(simulations=4, depth=2)
ONE = Execution(workers=1, progress=False)
GOAL_TYPES_MODEL = Path(models_init).parent / "gspi_goal_types.py"


@pytest.fixture(scope="module")
def two_objects(tmp_path_factory):
    root = tmp_path_factory.mktemp("objects2")
    generate(root / "test", n=2, seed=31, config=TINY2, workers=1, progress=False)
    generate(root / "train", n=4, seed=32, config=TINY2, workers=1, progress=False)
    return root


def test_gspi_reads_a_two_object_scene_with_its_17_labels(two_objects):
    import arviz  # noqa: F401 (the DataTree needs it)

    from flatland_ppl.results.datatree import from_exact

    stim = load_stimulus(two_objects / "test" / "stim_00000.npz")
    run = run_exact(stim, None, budget=BUDGET, execution=ONE)
    summary = summarise(run)
    labels = generic_goal_labels(stim.scene, 0)
    assert summary.goal_label_probs.shape == (2, 17) and np.allclose(summary.goal_label_probs.sum(axis=1), 1)
    assert run.prepared.n_goals == 15 and run.prepared.generic_labels == labels
    assert summary.goal_labels[0][8] == "ball2 → red"
    tree = from_exact(run, summary, draws=20, seed=0)
    assert list(tree["probabilities"]["goal_label"].values) == list(labels)
    assert list(tree["posterior"]["goal_label"].values) == list(labels)
    truth = true_targets(stim)
    assert truth.goal_labels == labels and all(0 <= g < 17 for g in truth.goal)


def test_cue_features_and_models_for_two_objects(two_objects, tmp_path):
    files, features, targets = load_training_set(two_objects / "train")
    assert features[0].shape[-1] == len(feature_names(2)) == 35
    assert "object2.distance" in feature_names(2)
    model = LogisticCueModel().fit_features(features, targets, seed=0)
    assert model.goal_labels == targets[0].goal_labels and len(model.goal_labels) == 17
    judged = model.judge_features(features)
    assert judged[0].goal_probs.shape == (2, 17)
    back = LogisticCueModel.load(model.save(tmp_path / "cue1"))
    np.testing.assert_array_equal(back.judge_features(features)[0].goal_probs, judged[0].goal_probs)
    assert back.goal_labels == model.goal_labels


def test_a_cue_model_saved_before_label_sets_loads_with_the_papers_twelve(two_objects, tmp_path):
    stims = [load_stimulus(two_objects / "train" / f"stim_0000{i}.npz") for i in range(4)]
    one_object = GeneratorConfig(duration=0.5, simulations=4, depth=2)
    generate(tmp_path / "one", n=4, seed=33, config=one_object, workers=1, progress=False)
    files, features, targets = load_training_set(tmp_path / "one")
    saved = LogisticCueModel().fit_features(features, targets, seed=0).save(tmp_path / "old")
    meta = json.loads((saved / "model.json").read_text())
    del meta["goal_labels"]  # as written before 0.3
    (saved / "model.json").write_text(json.dumps(meta))
    assert LogisticCueModel.load(saved).goal_labels == GENERIC_LABELS
    assert cue_features(stims[0]).shape[-1] == 35


def test_generate_infer_evaluate_two_objects_end_to_end(two_objects, tmp_path):
    cues = tmp_path / "cues"
    summary = train_cue_models(two_objects / "train", cues, epochs=2, progress=False)
    assert len(summary["goal_labels"]) == 17
    table = evaluate(two_objects / "test", cues, tmp_path / "evaluation", budget=BUDGET, execution=ONE)
    assert table["n_stimuli"] == 2 and len(table["goal_labels"]) == 17
    gspi = [json.loads((tmp_path / "evaluation" / "gspi" / f"stim_0000{i}.json").read_text()) for i in range(2)]
    assert np.shape(gspi[0]["goal_probs"]) == (2, 17)
    targets = [true_targets(load_stimulus(two_objects / "test" / f"stim_0000{i}.npz")) for i in range(2)]
    expected = score([Judgement.from_json(g) for g in gspi], targets)
    assert table["against_truth"]["gspi"]["goal_accuracy"] == pytest.approx(expected["goal_accuracy"])
    assert (tmp_path / "evaluation" / "entropy.png").stat().st_size > 0


def test_a_test_set_mixing_scene_families_is_refused(two_objects, tmp_path):
    mixed = tmp_path / "mixed"
    generate(mixed, n=1, seed=34, config=GeneratorConfig(duration=0.5, simulations=4, depth=2), workers=1,
             progress=False)
    (mixed / "stim_00001.npz").write_bytes((two_objects / "test" / "stim_00000.npz").read_bytes())
    with pytest.raises(EvaluationError, match=r"stim_00001.npz: its goal labels \(17\) differ from those of "
                                              r"stim_00000.npz \(12\)"):
        load_test_set(mixed)


def test_cue_models_of_another_scene_family_are_refused_before_any_inference(two_objects, tmp_path):
    one = tmp_path / "one"
    generate(one, n=3, seed=35, config=GeneratorConfig(duration=0.5, simulations=4, depth=2), workers=1,
             progress=False)
    cues = tmp_path / "cues"
    train_cue_models(one, cues, epochs=1, progress=False)
    with pytest.raises(EvaluationError, match="the cue model answers 12 goal labels, the test stimuli have 17"):
        evaluate(two_objects / "test", cues, tmp_path / "evaluation", budget=BUDGET, execution=ONE)
    assert not (tmp_path / "evaluation" / "gspi").exists()


def test_a_truth_outside_the_model_files_goal_types_is_named(tmp_path):
    config = GeneratorConfig(scenario="chase", goal_types=("on", "approach", "avoid"), duration=0.5, simulations=4,
                             depth=2)
    generate(tmp_path / "chase", n=1, seed=36, config=config, workers=1, progress=False)
    stim = load_stimulus(tmp_path / "chase" / "stim_00000.npz")
    assert len(true_targets(stim).goal_labels) == 14  # on, approach, avoid: 8 + 2 + 2 + help, hinder
    with pytest.raises(SettingsError, match="is not among the goal types on, approach"):
        true_targets(stim, ("on", "approach"))


def test_model_files_declare_their_goal_types(tmp_path):
    assert load_model_file(GOAL_TYPES_MODEL).goal_types == ("on", "approach", "touch", "avoid")
    assert load_model_file(None).goal_types == ("on", "approach")
    bad = tmp_path / "bad.py"
    bad.write_text(Path(GOAL_TYPES_MODEL).read_text().replace('"touch", "avoid")', '"flee")'))
    with pytest.raises(ModelError, match=r"bad.py: GOAL_TYPES: unknown goal type 'flee'"):
        load_model_file(bad)


def test_gspi_recognises_an_avoiding_agent_in_a_generated_chase(tmp_path):
    """A 3 s chase: with the avoid goal type in its hypothesis space GSPI's most probable goal of the avoiding
    agent is "avoid <chaser>" (the benchmark measures it on 20 chases of 10 s)."""
    config = GeneratorConfig(scenario="chase", goal_types=("on", "approach", "avoid"), duration=3.0, simulations=30,
                             depth=4)
    generate(tmp_path / "chase", n=1, seed=37, config=config, workers=1, progress=False)
    stim = load_stimulus(tmp_path / "chase" / "stim_00000.npz")
    summary = summarise(run_exact(stim, GOAL_TYPES_MODEL, budget=SearchBudget(simulations=12, depth=3, stride=2),
                                  execution=ONE))
    truth = stim.ground_truth["outcomes"]["goal_labels"]
    avoider = next(k for k, label in enumerate(truth) if label.startswith("avoid "))
    probs = summary.goal_label_probs[avoider]
    assert summary.goal_labels[avoider][int(np.argmax(probs))] == truth[avoider]


def test_the_commands_generate_infer_evaluate_two_objects(tmp_path):
    from flatland_ppl.cli import main

    tiny = ["--duration", "0.5", "--simulations", "4", "--depth", "2", "--workers", "1", "-q"]
    assert main(["generate", "--n", "2", "--seed", "41", "--objects", "2", "--out", str(tmp_path / "test"), *tiny]) == 0
    assert main(["generate", "--n", "3", "--seed", "42", "--objects", "2", "--out", str(tmp_path / "train"), *tiny]) == 0
    assert main(["infer", str(tmp_path / "test" / "stim_00000.npz"), "--out", str(tmp_path / "gspi"), "--simulations",
                 "4", "--depth", "2", "--draws", "50", "--workers", "1", "-q"]) == 0
    summary = json.loads((tmp_path / "gspi" / "summary.json").read_text())
    assert len(next(iter(summary["agents"].values()))["goal_probs"]) == 17
    assert main(["train-cues", "--train", str(tmp_path / "train"), "--out", str(tmp_path / "cues"), "--epochs", "1",
                 "-q"]) == 0
    assert main(["evaluate", "--test", str(tmp_path / "test"), "--cues", str(tmp_path / "cues"), "--out",
                 str(tmp_path / "evaluation"), "--simulations", "4", "--depth", "2", "--workers", "1", "-q"]) == 0
    table = json.loads((tmp_path / "evaluation" / "table1.json").read_text())
    assert table["n_stimuli"] == 2 and len(table["goal_labels"]) == 17


def test_bad_generator_options_are_one_line_errors(tmp_path):
    import subprocess
    import sys

    for args, words in ((["--objects", "5"], "objects must be 1..4"),
                        (["--goal-types", "on,fly"], "unknown goal type 'fly'"),
                        (["--scenario", "chase", "--goal-types", "on"], "chase scenario needs")):
        done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "generate", "--n", "1", "--out",
                               str(tmp_path / "x"), *args], capture_output=True, text=True)
        assert done.returncode == 2 and words in done.stderr and "Traceback" not in done.stderr
        assert len(done.stderr.strip().splitlines()) == 1


def test_corrupt_cue_folders_are_named(two_objects, tmp_path):
    """Issue #15, found by benchmarks/fuzz.py: deep JSON, a non-integer LSTM stride and statistics of another
    size gave a RecursionError, a TypeError and a broadcasting ValueError; now one line naming the folder."""
    import shutil

    from flatland_ppl.errors import CueModelError
    from flatland_ppl.evaluation.cues.train import load_cue_models

    cues = tmp_path / "cues"
    train_cue_models(two_objects / "train", cues, epochs=1, progress=False)
    stim = load_stimulus(two_objects / "test" / "stim_00000.npz")

    def broken(name, edit):
        folder = tmp_path / name
        shutil.copytree(cues, folder)
        edit(folder)
        return folder

    deep = broken("deep", lambda f: (f / "cue1" / "model.json").write_text("[" * 5000 + "]" * 5000))
    with pytest.raises(CueModelError, match=r"deep/cue1/model.json: "):
        load_cue_models(deep)

    def stride(folder):
        meta = json.loads((folder / "cue3" / "model.json").read_text())
        meta["config"]["stride"] = 0.5
        (folder / "cue3" / "model.json").write_text(json.dumps(meta))

    with pytest.raises(CueModelError, match="stride must be an integer"):
        load_cue_models(broken("stride", stride))

    def chunks(folder):
        meta = json.loads((folder / "cue1" / "model.json").read_text())
        meta["n_chunks"] = 5
        (folder / "cue1" / "model.json").write_text(json.dumps(meta))

    model = load_cue_models(broken("chunks", chunks))["cue1"]
    with pytest.raises(CueModelError, match=r"chunks/cue1: the goal head was fitted on \d+ statistics"):
        model.predict(stim)
