"""Stimuli unlike the observer: what a mismatch changes, what the file keeps, determinism, and bad values."""

import csv
import json

import numpy as np
import pytest

from flatland_ppl.agents.generator import GeneratorConfig, generate, generate_one
from flatland_ppl.agents.mismatch import Mismatch, _jittered
from flatland_ppl.cli import main
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import DEFAULT_PARAMS, Frames
from flatland_ppl.physics.stimulus import load_stimulus, save_stimulus

TINY = dict(duration=1.0, simulations=8, depth=2)


def test_a_recording_mismatch_leaves_the_episode_and_the_file_nominal(tmp_path):
    plain = generate_one(4, 21, GeneratorConfig(**TINY))
    noisy = generate_one(4, 21, GeneratorConfig(**TINY, mismatch=Mismatch(position_noise=0.05)))
    np.testing.assert_array_equal(noisy.actions, plain.actions)  # the same agents, the same episode
    np.testing.assert_array_equal(noisy.frames.velocities, plain.frames.velocities)
    diff = noisy.frames.positions - plain.frames.positions
    moved = diff[np.abs(diff).sum(axis=-1) > 0]
    assert moved.size and 0.03 < np.abs(moved).mean() < 0.06  # |N(0, 0.05)| has mean 0.04
    assert noisy.scene == plain.scene and noisy.params == DEFAULT_PARAMS
    world = noisy.ground_truth["generator"]["world"]
    assert world["position_noise"] == 0.05 and world["mass_scales"] == [1.0, 1.0, 1.0]
    save_stimulus(tmp_path / "s.npz", noisy)
    assert load_stimulus(tmp_path / "s.npz") == noisy


def test_a_physics_mismatch_changes_the_world_not_the_file():
    plain = generate_one(4, 21, GeneratorConfig(**TINY))
    mismatch = Mismatch(mass_spread=0.3, drag_scale=2.0, friction_scale=0.5, force_scale=3.0,
                        action_temperature=0.3, lapse=0.1)
    other = generate_one(4, 21, GeneratorConfig(**TINY, mismatch=mismatch))
    assert other.scene == plain.scene and other.params == DEFAULT_PARAMS  # the observer's nominal physics
    assert other.ground_truth["strengths"] == plain.ground_truth["strengths"]  # the nominal levels
    world = other.ground_truth["generator"]["world"]
    assert world["world_damping"] == pytest.approx(DEFAULT_PARAMS.damping ** 2)
    assert world["world_friction"] == pytest.approx(DEFAULT_PARAMS.friction * 0.5)
    assert all(0.7 <= s <= 1.3 for s in world["mass_scales"]) and len(set(world["mass_scales"])) == 3
    assert (world["agents_action_temperature"], world["agents_lapse"]) == (0.3, 0.1)
    assert not np.allclose(other.frames.positions, plain.frames.positions)
    again = generate_one(4, 21, GeneratorConfig(**TINY, mismatch=mismatch))
    np.testing.assert_array_equal(again.frames.positions, other.frames.positions)  # deterministic


def test_stronger_pushes_move_the_agents_further():
    """force x 3 with the agents' actions held fixed would triple the speed gained per step; with planning the
    agents still cover more ground."""
    plain = generate_one(1, 5, GeneratorConfig(**TINY))
    strong = generate_one(1, 5, GeneratorConfig(**TINY, mismatch=Mismatch(force_scale=3.0)))
    path = [np.abs(np.diff(s.frames.positions[:, :2], axis=0)).sum() for s in (plain, strong)]
    assert path[1] > 1.5 * path[0]


def test_timing_jitter_interpolates_between_frames():
    n = 6
    ramp = np.arange(1, n + 1, dtype=float)[:, None, None] * np.ones((n, 1, 2))
    frames = Frames(ramp, np.zeros((n, 1, 2)), np.zeros((n, 1)), np.zeros((n, 1)), np.zeros((n, 0), np.int64))
    start = Frames(np.zeros((1, 1, 2)), np.zeros((1, 1, 2)), np.zeros((1, 1)), np.zeros((1, 1)),
                   np.zeros((1, 0), np.int64))
    offsets = np.array([0.5, -0.25, 0.0, 0.3, -1.0, 0.9])
    out = _jittered(frames, start, offsets)
    expected = np.clip(np.arange(1, n + 1) + offsets, 0, n)  # frame k shows the ramp at time k + offset
    np.testing.assert_allclose(out.positions[:, 0, 0], expected, atol=1e-12)


@pytest.mark.parametrize("field, value", [("mass_spread", 1.0), ("lapse", 1.0), ("force_scale", 0.0),
                                          ("timing_jitter", 2.0), ("action_temperature", -1.0),
                                          ("position_noise", float("nan"))])
def test_bad_mismatches_are_refused(field, value):
    with pytest.raises(SettingsError, match=f"mismatch: {field}"):
        Mismatch(**{field: value})


def test_generate_cli_records_the_mismatch_in_the_manifest(tmp_path):
    assert main(["generate", "--n", "2", "--seed", "3", "--out", str(tmp_path), "--duration", "0.5",
                 "--simulations", "4", "--depth", "2", "--workers", "1", "--quiet", "--action-temperature", "0.3",
                 "--lapse", "0.1", "--force-scale", "2", "--position-noise", "0.02"]) == 0
    rows = list(csv.DictReader(open(tmp_path / "manifest.csv")))
    assert len(rows) == 2
    for row in rows:
        assert (row["agents_action_temperature"], row["agents_lapse"], row["force_scale"],
                row["position_noise"]) == ("0.3", "0.1", "2.0", "0.02")
    settings = json.loads((tmp_path / "generator.json").read_text())
    assert settings["config"]["mismatch"]["force_scale"] == 2.0


def test_a_folder_generated_before_mismatches_existed_resumes(tmp_path):
    config = GeneratorConfig(duration=0.3, simulations=4, depth=2)
    generate(tmp_path, n=1, seed=3, config=config, workers=1, progress=False)
    settings = json.loads((tmp_path / "generator.json").read_text())
    old = dict(settings["config"])
    del old["mismatch"]
    old["n_simulations"], old["max_depth"] = old.pop("simulations"), old.pop("depth")
    (tmp_path / "generator.json").write_text(json.dumps({**settings, "config": old}))
    generate(tmp_path, n=2, seed=3, config=config, workers=1, progress=False)  # not refused
    assert (tmp_path / "stim_00001.npz").exists()


def test_an_episode_the_nominal_scene_does_not_allow_is_drawn_again(monkeypatch):
    """A refused recording (here: the first two, by a stand-in check) is drawn again with the same scene, minds and
    masses; the count is recorded; a world that never gives an allowed recording is refused in one line."""
    import flatland_ppl.agents.generator as generator
    from flatland_ppl.physics.stimulus import StimulusError
    from flatland_ppl.physics.validation import check_motion

    mismatch = Mismatch(mass_spread=0.3, force_scale=3.0)
    config = GeneratorConfig(**TINY, mismatch=mismatch)
    first = generate_one(4, 21, config)
    assert "episode_redraws" not in first.ground_truth["generator"]["world"]  # as files written before redraws
    calls = []

    def refuse_twice(where, scene, positions, *args):
        calls.append(positions.copy())
        if len(calls) <= 2:
            raise StimulusError(f"{where}: positions: frame 3: entity 'orange' is inside wall 0 by 0.2")
        check_motion(where, scene, positions, *args)

    monkeypatch.setattr(generator, "check_motion", refuse_twice)
    again = generate_one(4, 21, config)
    world = again.ground_truth["generator"]["world"]
    assert world["episode_redraws"] == 2 and len(calls) == 3
    np.testing.assert_array_equal(calls[0], first.frames.positions)  # the first draw is the one kept before
    assert not np.array_equal(calls[1], calls[0]) and not np.array_equal(calls[2], calls[1])  # new choices each time
    np.testing.assert_array_equal(again.frames.positions, calls[2])
    assert again.scene == first.scene and again.ground_truth["goals"] == first.ground_truth["goals"]
    assert world["mass_scales"] == first.ground_truth["generator"]["world"]["mass_scales"]  # the same world
    calls.clear()
    assert generate_one(4, 21, config) == again  # deterministic

    def refuse(where, *args):
        raise StimulusError(f"{where}: positions: frame 3: entity 'orange' is inside wall 0 by 0.2")

    monkeypatch.setattr(generator, "check_motion", refuse)
    with pytest.raises(SettingsError, match=r"^stimulus 4 of seed 21: none of 20 episodes in this mismatched world "
                                            r"is a recording the nominal scene allows \(the last: stimulus 4: "
                                            r"positions: frame 3: .*\); use a smaller force scale or mass spread$"):
        generate_one(4, 21, config)


def test_a_body_pushed_three_times_harder_into_a_wall_no_longer_stops_the_run(tmp_path):
    """Seed 777's stimulus 17 under the robustness benchmark's perturbed physics: its first episode drives a body
    0.156 into a wall (a recording may show 0.15), which stopped `generate` with a traceback; now it is drawn
    again and the file saves and loads."""
    from flatland_ppl.physics.stimulus import StimulusError
    from flatland_ppl.physics.validation import check_motion

    config = GeneratorConfig(mismatch=Mismatch(mass_spread=0.3, drag_scale=2.0, force_scale=3.0))
    stim = generate_one(17, 777, config)
    assert stim.ground_truth["generator"]["world"]["episode_redraws"] >= 1
    check_motion("kept", stim.scene, stim.frames.positions, stim.frames.velocities, stim.frames.attached,
                 StimulusError)
    save_stimulus(tmp_path / "s.npz", stim)
    assert load_stimulus(tmp_path / "s.npz") == stim


def test_generate_cli_names_a_world_that_gives_no_allowed_recording_in_one_line(tmp_path, monkeypatch, capsys):
    """Exit status 2 and one line naming the stimulus and the remedy; the stimuli written before it stay."""
    import flatland_ppl.agents.generator as generator
    from flatland_ppl.physics.stimulus import StimulusError

    real = generator.check_motion

    def refuse_stimulus_1(where, *args):
        if where == "stimulus 1":
            raise StimulusError(f"{where}: positions: frame 3: entity 'orange' is inside wall 0 by 0.2")
        real(where, *args)

    monkeypatch.setattr(generator, "check_motion", refuse_stimulus_1)
    args = ["generate", "--n", "2", "--seed", "3", "--out", str(tmp_path), "--duration", "0.3", "--simulations", "4",
            "--depth", "2", "--workers", "1", "--quiet", "--force-scale", "3"]
    assert main(args) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "Traceback" not in err
    assert "stimulus 1 of seed 3: none of 20 episodes in this mismatched world" in err
    assert err.endswith("use a smaller force scale or mass spread")
    assert (tmp_path / "stim_00000.npz").exists() and not (tmp_path / "stim_00001.npz").exists()
    load_stimulus(tmp_path / "stim_00000.npz")
