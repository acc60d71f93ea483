"""The .jsonl stream reader checks what the file loader checks (issue #15): positions, attachments, magnitudes,
nesting and encoding, each refused with the file, the line and the reason."""

from __future__ import annotations

import json

import numpy as np
import pytest

from flatland_ppl.errors import StreamError
from flatland_ppl.physics import DEFAULT_PARAMS, default_scene, rollout
from flatland_ppl.physics.stimulus import Stimulus
from flatland_ppl.physics.stream import read_stream, write_stream


@pytest.fixture
def stream(tmp_path):
    scene = default_scene()
    frames = rollout(scene, np.zeros((2, 2), dtype=np.int64), [20.0, 20.0])
    return write_stream(tmp_path / "good.jsonl", Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames))


def edited(stream, tmp_path, edit, name="bad.jsonl"):
    lines = stream.read_text().splitlines()
    frame = json.loads(lines[2])
    out = edit(frame)
    lines[2] = out if isinstance(out, str) else json.dumps(frame)
    path = tmp_path / name
    path.write_text("\n".join(lines) + "\n")
    return path


def consume(path):
    _, frames = read_stream(path, follow=False)
    return list(frames)


@pytest.mark.parametrize("edit, words", [
    (lambda f: f["positions"].__setitem__(0, [10.0, 10.0]) if False else f["positions"].__setitem__(0, [-5.0, 3.0]),
     "outside the 20x20 room"),
    (lambda f: f["positions"].__setitem__(0, [1e308, 3.0]), "outside"),
    (lambda f: f["velocities"].__setitem__(0, [1e308, 0.0]), "moves at"),
    (lambda f: f.__setitem__("attached", [99, -1]), "attached: frame 1: agent 'orange' holds entity index 99, outside -1..2"),
    (lambda f: f.__setitem__("attached", [-7, -1]), "holds entity index -7"),
    (lambda f: f.__setitem__("attached", [0, -1]), "is attached to itself"),
    (lambda f: f.__setitem__("attached", [1.5, -1]), "'attached' must be 2 integers"),
    (lambda f: "[" * 5000 + "]" * 5000, "nested deeper than 64"),
    (lambda f: '{"frame": 1' + "9" * 5000 + "}", "cannot be read"),
    # the shared invariants of recorded motion (physics.validation), as a stimulus file's frames have them
    (lambda f: f["positions"].__setitem__(0, [f["positions"][0][0], f["positions"][0][1] + 3.5]),
     "positions: frame 1: entity 'orange' jumps"),
    (lambda f: f.__setitem__("attached", [2, -1]), "'orange' holds 'ball'"),
])
def test_bad_frames_are_refused_with_line_and_reason(stream, tmp_path, edit, words):
    path = edited(stream, tmp_path, edit)
    with pytest.raises(StreamError) as err:
        consume(path)
    assert f"{path}:3" in str(err.value) and words in str(err.value)


def test_a_position_inside_a_wall(tmp_path):
    from flatland_ppl.physics import make_scene

    scene = make_scene("split-v-closed", [(5.0, 10.0), (15.0, 10.0), (5.0, 4.0)], [1.0, 1.0, 1.0])
    frames = rollout(scene, np.zeros((1, 2), dtype=np.int64), [20.0, 20.0])
    path = write_stream(tmp_path / "w.jsonl", Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames))
    lines = path.read_text().splitlines()
    frame = json.loads(lines[1])
    frame["positions"][0] = [10.0, 10.0]  # on the central wall
    lines[1] = json.dumps(frame)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(StreamError, match=r"w.jsonl:2: positions: frame 0: .*inside wall"):
        consume(path)


def test_bytes_that_are_not_utf8(stream, tmp_path):
    path = tmp_path / "latin.jsonl"
    path.write_bytes(stream.read_bytes().replace(b'"frame": 1', b'"fr\xe9me": 1', 1))
    with pytest.raises(StreamError, match="not UTF-8 text"):
        consume(path)


def test_the_good_stream_reads(stream):
    assert len(consume(stream)) == 6


def test_overlapping_entities_in_a_frame(tmp_path):
    from flatland_ppl.physics import make_scene

    scene = make_scene("split-v-door-top", [(4.0, 12.0), (15.0, 8.0), (6.5, 12.0)])  # ball 2.5 from orange
    frames = rollout(scene, np.zeros((1, 2), dtype=np.int64), [20.0, 20.0])
    path = write_stream(tmp_path / "o.jsonl", Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames))
    lines = path.read_text().splitlines()
    frame = json.loads(lines[1])
    frame["positions"][2] = [5.0, 12.0]  # 1.5 closer (no jump), centres 1.0 apart: radii 1 and 1.2
    lines[1] = json.dumps(frame)
    path.write_text("\n".join(lines) + "\n")
    with pytest.raises(StreamError, match=r"o.jsonl:2: positions: frame 0: entities 'orange' and 'ball' overlap"):
        consume(path)
