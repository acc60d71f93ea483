"""The generator: same seed, same stimulus; resume without redoing or corrupting; the CLI with tiny settings."""

import csv

import numpy as np
import pytest

from flatland_ppl.agents.generator import GeneratorConfig, generate, generate_one
from flatland_ppl.cli import main
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.vocabulary import pair_relationship

TINY = GeneratorConfig(duration=0.5, simulations=12, depth=2)


def test_same_seed_same_stimulus_and_ground_truth():
    a, b = generate_one(3, 7, TINY), generate_one(3, 7, TINY)
    assert a == b
    c = generate_one(4, 7, TINY)
    assert not np.array_equal(a.frames.positions, c.frames.positions)
    truth = a.ground_truth
    assert len(truth["goals"]) == 2 and len(truth["strengths"]) == 2 and truth["seed"] == 7
    assert truth["relationship"] == pair_relationship(truth["alpha"][0][1], truth["alpha"][1][0])
    assert np.array(truth["outcomes"]["chosen_objective"]).shape == (a.n_decisions, 2)


def test_generate_resumes_without_redoing(tmp_path):
    generate(tmp_path, n=2, seed=1, config=TINY, workers=1, progress=False)
    first = (tmp_path / "stim_00000.npz").stat().st_mtime_ns
    (tmp_path / "stim_00001.npz").write_bytes(b"truncated")  # an interrupted, corrupt file is redone
    manifest = generate(tmp_path, n=3, seed=1, config=TINY, workers=1, progress=False)
    assert (tmp_path / "stim_00000.npz").stat().st_mtime_ns == first
    assert load_stimulus(tmp_path / "stim_00001.npz") == generate_one(1, 1, TINY)
    rows = list(csv.DictReader(open(manifest)))
    assert [r["file"] for r in rows] == ["stim_00000.npz", "stim_00001.npz", "stim_00002.npz"]


def test_generate_refuses_other_settings_in_same_folder(tmp_path):
    generate(tmp_path, n=1, seed=1, config=TINY, workers=1, progress=False)
    with pytest.raises(ValueError, match="other settings"):
        generate(tmp_path, n=1, seed=2, config=TINY, workers=1, progress=False)


def test_cli_generate_tiny(tmp_path):
    out = tmp_path / "g"
    assert main(["generate", "--n", "2", "--seed", "0", "--out", str(out), "--workers", "2", "--duration", "0.3",
                 "--simulations", "8", "--layouts", "empty,cross-doors-outer"]) == 0
    stim = load_stimulus(out / "stim_00001.npz")
    assert stim.scene.layout in ("empty", "cross-doors-outer") and stim.ground_truth is not None
    assert main(["generate", "--n", "1", "--out", str(tmp_path / "h"), "--layouts", "nope"]) == 2


def test_closed_rooms_give_finite_rewards_and_a_stimulus():
    """A goal in a room with no door is unreachable: distances stay finite and the agent does not move."""
    from flatland_ppl.agents.generator import goal_reachable
    from flatland_ppl.agents.goals import Goal
    from flatland_ppl.agents.planner.potentials import Objective, Potential
    from flatland_ppl.physics import make_scene, reset

    scene = make_scene("split-v-closed", positions=((4.0, 10.0), (16.0, 10.0), (4.0, 15.0)))
    state = reset(scene)
    goal = Goal("on", 0, landmark=1)  # orange (west room) to green (north-east room)
    assert not goal_reachable(scene, 0, goal, state.positions)
    assert goal_reachable(scene, 0, Goal("on", 0, landmark=0), state.positions)
    phi = Potential(scene, 0, Objective(goal, 0), state.positions, state.attached)(state.positions, state.attached)
    assert np.isfinite(phi) and phi < -50
    stim = generate_one(6, 100, GeneratorConfig(duration=1.0, simulations=20, depth=3))
    assert stim.scene.layout == "split-v-closed" and np.isfinite(stim.frames.positions).all()


def test_a_stimulus_copied_over_another_is_generated_again_on_resume(tmp_path):
    """Issue #15: a valid stimulus copied over another (stim_00001 over stim_00003) is detected by its own index
    and seed, regenerated, and the manifest lists every index once."""
    config = GeneratorConfig(duration=0.3, simulations=4, depth=2)
    generate(tmp_path, n=4, seed=3, config=config, workers=1, progress=False)
    original = (tmp_path / "stim_00003.npz").read_bytes()
    (tmp_path / "stim_00003.npz").write_bytes((tmp_path / "stim_00001.npz").read_bytes())
    generate(tmp_path, n=4, seed=3, config=config, workers=1, progress=False)
    assert load_stimulus(tmp_path / "stim_00003.npz") == load_stimulus_from_bytes(original, tmp_path)
    with open(tmp_path / "manifest.csv") as fh:
        assert [int(r["index"]) for r in csv.DictReader(fh)] == [0, 1, 2, 3]


def load_stimulus_from_bytes(data, folder):
    path = folder / "original.npz"
    path.write_bytes(data)
    return load_stimulus(path)


def test_a_truncated_generator_json_is_named(tmp_path):
    config = GeneratorConfig(duration=0.3, simulations=4, depth=2)
    generate(tmp_path, n=1, seed=3, config=config, workers=1, progress=False)
    settings = tmp_path / "generator.json"
    settings.write_text(settings.read_text()[:40])
    with pytest.raises(SettingsError, match=r"generator.json: cannot be read \(.*\); delete it"):
        generate(tmp_path, n=1, seed=3, config=config, workers=1, progress=False)


def test_an_edited_stimulus_is_caught_by_its_content_hash_on_resume(tmp_path, capsys):
    """Issue #15: a stimulus edited after it was written, though valid and of the right index and seed, differs
    from the SHA-256 recorded as it was written, and is generated again; the manifest lists every file's hash."""
    import dataclasses

    from flatland_ppl.agents.generator import CHECKSUMS, read_checksums
    from flatland_ppl.physics.files import file_sha256
    from flatland_ppl.physics.stimulus import save_stimulus

    config = GeneratorConfig(duration=0.3, simulations=4, depth=2)
    generate(tmp_path, n=2, seed=3, config=config, workers=1, progress=False)
    original = load_stimulus(tmp_path / "stim_00001.npz")
    recorded = read_checksums(tmp_path)
    assert recorded == {f: file_sha256(tmp_path / f) for f in ("stim_00000.npz", "stim_00001.npz")}
    edited = dataclasses.replace(original, metadata={**original.metadata, "note": "edited by hand"})
    save_stimulus(tmp_path / "stim_00001.npz", edited)
    capsys.readouterr()
    generate(tmp_path, n=2, seed=3, config=config, workers=1, progress=False)
    assert "stim_00001.npz: its SHA-256 differs" in capsys.readouterr().err
    assert load_stimulus(tmp_path / "stim_00001.npz") == original
    with open(tmp_path / "manifest.csv") as fh:
        rows = list(csv.DictReader(fh))
    assert [r["sha256"] for r in rows] == [file_sha256(tmp_path / r["file"]) for r in rows]
    (tmp_path / CHECKSUMS).unlink()  # a folder written before the hashes: resumes, and records them
    generate(tmp_path, n=2, seed=3, config=config, workers=1, progress=False)
    assert read_checksums(tmp_path) == recorded
