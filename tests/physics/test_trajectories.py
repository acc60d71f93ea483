"""Trajectories made elsewhere: the round trip (export, import: equal within the resampling error), the
conversion rules against hand-built cases, contacts within the tolerance accepted, and every refusal naming its
frame, entity and reason; `flatland import` on the shipped example."""

import copy
import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatland_ppl.errors import StimulusError
from flatland_ppl.physics.trajectories import load_trajectories, stimulus_to_trajectories, trajectories_to_stimulus

EXAMPLE = Path(__file__).resolve().parents[2] / "examples" / "data" / "chase_trajectories.json"


def test_a_stimulus_exported_and_imported_back_is_the_same(tiny_stimulus):
    data = json.loads(json.dumps(stimulus_to_trajectories(tiny_stimulus)))
    back = trajectories_to_stimulus(data)
    for field in ("positions", "velocities"):
        np.testing.assert_allclose(getattr(back.frames, field), getattr(tiny_stimulus.frames, field), atol=1e-9)
    assert np.array_equal(back.frames.attached, tiny_stimulus.frames.attached)
    a, b = tiny_stimulus.scene, back.scene
    assert (a.width, a.height, a.walls, a.landmarks, a.entities, a.wall_radius) == \
        (b.width, b.height, b.walls, b.landmarks, b.entities, b.wall_radius)


def test_at_half_the_frame_rate_without_velocities_the_error_is_the_resampling_error(tiny_stimulus):
    data = stimulus_to_trajectories(tiny_stimulus)
    data["frames"] = [{k: v for k, v in f.items() if k != "velocities"} for f in data["frames"][::2]]
    back = trajectories_to_stimulus(data)
    n = back.n_frames
    assert n == tiny_stimulus.n_frames  # 18 frames at 30 fps, the last recorded frame at 0.6 s
    speed = np.abs(tiny_stimulus.frames.velocities).max()
    # linear interpolation over 1/15 s: at most the distance moved in that time, far less for smooth motion
    assert np.abs(back.frames.positions - tiny_stimulus.frames.positions[:n]).max() < speed / 15
    assert any("finite differences" in note.get("rule", "") for note in back.metadata["import"])


def recording(**entity_shape):
    """A hand-built 2-frame recording in an empty 10 x 10 room with one wall (0.2 thick) at x = 5."""
    shape = entity_shape or {"circle": {"radius": 1.0}}
    return {"format": "flatland-trajectories", "version": 1, "room": {"width": 10, "height": 10},
            "walls": [{"start": [5, 0], "end": [5, 4], "thickness": 0.2}],
            "landmarks": [{"name": "red", "colour": "#f00", "position": [1, 9], "size": [2, 2]}],
            "entities": [{"name": "a", "kind": "agent", "shape": shape, "mass": 2 * math.pi},
                         {"name": "b", "kind": "agent", "shape": {"circle": {"radius": 0.5}}},
                         {"name": "o", "kind": "object", "shape": {"circle": {"radius": 0.5}}}],
            "frames": [{"t": 0.0, "positions": {"a": [2, 2], "b": [8, 8], "o": [8, 7]}},
                       {"t": 0.1, "positions": {"a": [2.3, 2], "b": [8, 8], "o": [8, 7]},
                        "attached": {"b": "o"}},
                       {"t": 0.2, "positions": {"a": [2.6, 2], "b": [8, 8], "o": [8, 7]}}]}


def test_conversion_rules_on_a_hand_built_recording():
    stim = trajectories_to_stimulus(recording())
    a = stim.scene.entities[0]
    assert a.radius == 1.0 and a.mass == pytest.approx(2 * math.pi) and stim.scene.wall_radius == pytest.approx(0.1)
    assert stim.scene.landmarks[0].lower == (0.0, 8.0) and stim.scene.landmarks[0].upper == (2.0, 10.0)
    assert stim.n_frames == 6  # 0.2 s at 30 fps
    np.testing.assert_allclose(stim.frames.positions[:, 0, 0], 2 + 3 * np.arange(1, 7) / 30, atol=1e-12)
    np.testing.assert_allclose(stim.frames.velocities[:, 0, 0], 3.0, atol=1e-9)  # 0.3 per 0.1 s
    # b holds o from the recorded frame at 0.1 s until the one at 0.2 s, which records nothing held
    assert stim.frames.attached[:, 1].tolist() == [-1, -1, 2, 2, 2, -1]


def test_a_polygon_becomes_the_circle_of_equal_area_at_its_centroid():
    # a right triangle with legs 3 and 2: area 3, centroid (1, 2/3) from the recorded point
    stim = trajectories_to_stimulus(recording(polygon=[[0, 0], [3, 0], [0, 2]]))
    a = stim.scene.entities[0]
    assert a.radius == pytest.approx(math.sqrt(3 / math.pi))
    np.testing.assert_allclose(a.position, (3.0, 2 + 2 / 3), atol=1e-12)
    note = next(n for n in stim.metadata["import"] if n.get("entity") == "a")
    assert note["area"] == pytest.approx(3.0) and note["centroid_offset"] == pytest.approx([1.0, 2 / 3])


def test_contacts_within_the_tolerance_are_accepted_and_the_start_is_moved_out_of_them():
    data = recording()
    for frame in data["frames"]:  # a touches the wall at x = 5 and reaches 0.1 into it (wall half-width 0.1)
        frame["positions"]["a"] = [5 - 1.0 - 0.1 + 0.05 + 0.1, 2]
    stim = trajectories_to_stimulus(data)
    moved = next(n for n in stim.metadata["import"] if n.get("rule") == "initial state moved out of contact")
    assert 0 < moved["moved"]["a"] <= 0.1 + 1e-6
    with pytest.raises(StimulusError, match=r"frame 0 \(t = 0 s\): entity 'a' .* inside wall 0"):
        trajectories_to_stimulus(data, tolerance=0.05)


def broken(change):
    data = copy.deepcopy(recording())
    change(data)
    return data


@pytest.mark.parametrize("change, message", [
    (lambda d: d["frames"][2]["positions"].update(a=[5.0, 2.0]),
     r"frame 2 \(t = 0.2 s\): entity 'a' at \(5.000, 2.000\) is inside wall 0 by 1.0\d*"),
    (lambda d: d["frames"][1]["positions"].update(b=[9.9, 8.0]),
     r"frame 1 \(t = 0.1 s\): entity 'b' at \(9.900, 8.000\) is outside the 10x10 room by 0.400"),
    (lambda d: d["frames"][2]["positions"].update(b=[8.0, 6.8]),
     r"frame 2 \(t = 0.2 s\): entities 'b' and 'o' overlap by 0.800"),
    (lambda d: d["frames"][2].update(t=0.1), r"frames\[2\].t: times must increase, got 0.1 after 0.1"),
    (lambda d: d["frames"][0].update(t=0.05), r"frames\[0\].t: the first frame is the initial state, at t = 0"),
    (lambda d: d["frames"][1]["positions"].pop("o"), r"frames\[1\].positions: missing field\(s\) o"),
    (lambda d: d["frames"][1].update(attached={"b": "b"}), r"frames\[1\].attached.b: 'b' is not another entity"),
    (lambda d: d["frames"][1].update(velocities={"a": [0, 0], "b": [0, 0], "o": [0, 0]}),
     r"frames\[1\]: give velocities in every frame or in none"),
    (lambda d: d["walls"].append({"start": [0, 5], "end": [2, 5], "thickness": 0.4}),
     r"walls\[1\].thickness: 0.4 differs from the other walls' 0.2"),
    (lambda d: d["entities"][0].update(shape={"polygon": [[0, 0], [1, 1], [2, 2]]}),
     r"entities\[0\].shape.polygon: the polygon has no area"),
    (lambda d: d["entities"][0].update(shape={"square": 1}), r"entities\[0\].shape: unknown field\(s\) square"),
    (lambda d: d.update(format="other"), r"format: expected 'flatland-trajectories', got 'other'"),
    (lambda d: d.update(version=2), r"version: this Flatland reads version 1, got 2"),
    (lambda d: d.update(frames=d["frames"][:2][:1] + [{"t": 0.02, "positions": d["frames"][1]["positions"]}]),
     r"the recording lasts 0.02 s; a stimulus needs at least one decision step"),
])
def test_every_refusal_names_its_field_or_its_frame_entity_and_reason(change, message):
    with pytest.raises(StimulusError, match=message):
        trajectories_to_stimulus(broken(change), where="chase.json")


def test_the_shipped_example_is_the_scripts_output_and_flatland_import_reads_it(tmp_path):
    script = EXAMPLE.parents[1] / "import_chase.py"
    done = subprocess.run([sys.executable, str(script), "--out", str(tmp_path / "made")], capture_output=True,
                          text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((tmp_path / "made" / "chase_trajectories.json").read_text()) == json.loads(EXAMPLE.read_text())
    done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "import", str(EXAMPLE), "--out",
                           str(tmp_path / "cli"), "--name", "chase"], capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr
    from flatland_ppl.physics.stimulus import load_stimulus

    stim = load_stimulus(tmp_path / "cli" / "chase.npz")
    assert stim == load_trajectories(EXAMPLE, name="chase")
    assert stim.scene.entity_names == ("orange", "purple", "ball") and stim.metadata["created_by"] == "flatland import"


def test_flatland_import_refuses_a_bad_file_on_one_line(tmp_path):
    bad = tmp_path / "bad.json"
    bad.write_text(json.dumps(broken(lambda d: d["frames"][2]["positions"].update(a=[5.0, 2.0]))))
    done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "import", str(bad), "--out", str(tmp_path)],
                          capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and len(done.stderr.strip().splitlines()) == 1
    assert "frame 2 (t = 0.2 s): entity 'a'" in done.stderr and "inside wall 0" in done.stderr
    (tmp_path / "nojson.json").write_text("{")
    done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "import", str(tmp_path / "nojson.json"),
                           "--out", str(tmp_path)], capture_output=True, text=True, timeout=300)
    assert done.returncode == 2 and "not valid JSON" in done.stderr
    assert not list(tmp_path.glob("*.npz"))
