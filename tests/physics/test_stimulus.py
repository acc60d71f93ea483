"""Stimulus files: lossless round trip, decision states, and a clear error for every kind of bad input."""

import json
import os
import re
import zipfile

import numpy as np
import pytest

import flatland_ppl.physics.stimulus as stimulus_module
import flatland_ppl.physics.validation as validation_module
from flatland_ppl.physics import DEFAULT_PARAMS, PhysicsParams, default_scene, reset, rollout, step
from flatland_ppl.physics.scene import SceneError
from flatland_ppl.physics.stimulus import (
    FORMAT_NAME,
    FORMAT_VERSION,
    META_FIELDS,
    Stimulus,
    StimulusError,
    load_stimulus,
    save_stimulus,
    validate_stimulus,
)

STRENGTHS = [20.0, 20.0]
N_DECISIONS = 20


def _ground_truth():
    return {
        "strengths": list(STRENGTHS),
        "goals": [{"type": "on", "entity": "ball", "landmark": "red"},
                  {"type": "touch", "entity": "purple", "target": "orange"}],
        "alpha": [[1.0, 0.5], [-0.5, 1.0]],
        "seed": 0,
        "relationship": "helping",
        "generator": {"name": "random-actions", "n_decisions": N_DECISIONS, "nested": {"a": [1, 2.5, None]}},
        "outcomes": {"delivered": False, "final_landmark": None},
    }


def _make(params=DEFAULT_PARAMS, *, with_actions=True, with_truth=True, metadata=None):
    scene = default_scene()
    actions = np.random.default_rng(0).integers(0, 12, size=(N_DECISIONS, 2)).astype(np.int64)
    frames = rollout(scene, actions, STRENGTHS, params=params)
    return Stimulus(scene=scene, params=params, frames=frames, actions=actions if with_actions else None,
                    ground_truth=_ground_truth() if with_truth else None,
                    metadata={"name": "test", "created_by": "pytest"} if metadata is None else metadata)


@pytest.fixture(scope="module")
def stim():
    return _make()


@pytest.fixture
def good_file(tmp_path, stim):
    return save_stimulus(tmp_path / "good.npz", stim)


def _entries(path):
    """The raw entries of a stimulus file, with ``meta`` parsed into a dict."""
    with np.load(path, allow_pickle=False) as z:
        out = {k: z[k] for k in z.files}
    out["meta"] = json.loads(str(out["meta"][()]))
    return out


def _write(path, entries):
    """Write entries by hand with np.savez (meta: a dict is JSON-encoded; anything else is written as is)."""
    entries = dict(entries)
    if isinstance(entries.get("meta"), dict):
        entries["meta"] = np.array(json.dumps(entries["meta"]))  # allow_nan: hand-written files may hold NaN
    with open(path, "wb") as fh:
        np.savez(fh, **entries)
    return path


def _frames_equal(a, b):
    return all(x.dtype == y.dtype and np.array_equal(x, y) for x, y in zip(a, b))


# -- round trip -------------------------------------------------------------------------------------------

def _assert_same(loaded, stim):
    assert loaded == stim
    for name, x, y in zip(stim.frames._fields, loaded.frames, stim.frames):
        assert x.dtype == y.dtype and x.shape == y.shape, name
        assert x.tobytes() == y.tobytes(), name  # bit for bit
    if stim.actions is None:
        assert loaded.actions is None
    else:
        assert loaded.actions.dtype == np.int64 and loaded.actions.tobytes() == stim.actions.tobytes()
    assert loaded.scene == stim.scene and loaded.params == stim.params
    assert loaded.ground_truth == stim.ground_truth and loaded.metadata == stim.metadata


@pytest.mark.parametrize("with_actions", [True, False])
@pytest.mark.parametrize("with_truth", [True, False])
def test_round_trip_is_lossless(tmp_path, with_actions, with_truth):
    stim = _make(with_actions=with_actions, with_truth=with_truth)
    path = save_stimulus(tmp_path / "s.npz", stim)
    _assert_same(load_stimulus(path), stim)


def test_round_trip_with_empty_metadata_and_other_params(tmp_path):
    params = PhysicsParams(dt=1 / 50, steps_per_frame=1, frames_per_decision=2, damping=0.3)
    stim = _make(params, with_actions=True, with_truth=False, metadata={})
    loaded = load_stimulus(save_stimulus(str(tmp_path / "p.npz"), stim))
    _assert_same(loaded, stim)
    assert loaded.fps == pytest.approx(50.0) and loaded.n_frames == 40 and loaded.n_decisions == 20


def test_properties(stim):
    assert stim.n_frames == 60 and stim.n_agents == 2 and stim.n_entities == 3
    assert stim.n_decisions == N_DECISIONS and stim.fps == pytest.approx(30.0)
    assert stim.duration == pytest.approx(2.0)


def test_file_layout_matches_the_documentation(good_file, stim):
    with np.load(good_file, allow_pickle=False) as z:
        assert sorted(z.files) == sorted(["meta", "positions", "velocities", "angles", "angular_velocities",
                                          "attached", "actions"])
        assert z["meta"].shape == () and z["meta"].dtype.kind == "U"
        assert z["attached"].dtype == np.int64 and z["positions"].dtype == np.float64
    meta = _entries(good_file)["meta"]
    assert tuple(meta) == META_FIELDS
    assert meta["format"] == FORMAT_NAME == "flatland-stimulus" and meta["version"] == FORMAT_VERSION == 1
    assert meta["n_frames"] == 60 and meta["n_entities"] == 3 and meta["n_agents"] == 2
    assert meta["has_actions"] is True and meta["fps"] == stim.fps
    doc = stimulus_module.__doc__
    for name in (*META_FIELDS, "positions", "velocities", "angles", "angular_velocities", "attached", "actions"):
        assert f"``{name}``" in doc, name
    assert zipfile.is_zipfile(good_file)


def test_save_lands_exactly_at_the_path_and_overwrites(tmp_path, stim):
    path = tmp_path / "exact.npz"
    assert save_stimulus(str(path), stim) == path
    save_stimulus(path, _make(with_actions=False))  # overwrite
    assert sorted(os.listdir(tmp_path)) == ["exact.npz"]
    assert load_stimulus(path).actions is None
    plain = tmp_path / "plain"
    plain.write_bytes(b"")
    assert (path.stat().st_mode & 0o777) == (plain.stat().st_mode & 0o777)  # usual umask, not mkstemp's 0600


def test_equality_compares_arrays(stim):
    other = Stimulus(stim.scene, stim.params, stim.frames._replace(angles=stim.frames.angles + 1e-12),
                     stim.actions, stim.ground_truth, stim.metadata)
    assert stim == _make() and stim != other
    assert stim != Stimulus(stim.scene, stim.params, stim.frames, None, stim.ground_truth, stim.metadata)


# -- decision states --------------------------------------------------------------------------------------

def test_decision_state_reproduces_every_decision(tmp_path, stim):
    loaded = load_stimulus(save_stimulus(tmp_path / "d.npz", stim))
    fpd = stim.params.frames_per_decision
    assert _frames_equal(stim.decision_state(0), reset(stim.scene, stim.params))
    for s in (stim, loaded):
        for d in range(s.n_decisions):
            state, frames = step(s.scene, s.decision_state(d), s.actions[d], STRENGTHS, params=s.params)
            window = [f[d * fpd:(d + 1) * fpd] for f in s.frames]
            assert _frames_equal(frames, window), d
            assert _frames_equal(state, s.decision_state(d + 1)), d
    assert _frames_equal(stim.decision_state(N_DECISIONS), stim.frames.state(59))


@pytest.mark.parametrize("d", [-1, N_DECISIONS + 1, 1.5, True, "0"])
def test_decision_state_out_of_range(stim, d):
    with pytest.raises(ValueError, match=re.escape(f"outside 0..{N_DECISIONS}")):
        stim.decision_state(d)


# -- files that are not stimulus files --------------------------------------------------------------------

def test_missing_file(tmp_path):
    with pytest.raises(StimulusError, match=r"nope\.npz: file does not exist"):
        load_stimulus(tmp_path / "nope.npz")


def test_directory(tmp_path):
    (tmp_path / "dir.npz").mkdir()
    with pytest.raises(StimulusError, match=r"dir\.npz: not a file"):
        load_stimulus(tmp_path / "dir.npz")


def test_text_file(tmp_path):
    path = tmp_path / "text.npz"
    path.write_text("positions,velocities\n1,2\n")
    with pytest.raises(StimulusError, match=r"text\.npz: not a Flatland stimulus file \(not an \.npz archive; it "
                                            r"starts with b'positions"):
        load_stimulus(path)


def test_empty_file(tmp_path):
    path = tmp_path / "empty.npz"
    path.write_bytes(b"")
    with pytest.raises(StimulusError, match=r"empty\.npz: not a Flatland stimulus file \(the file is empty\)"):
        load_stimulus(path)


def test_truncated_file(good_file):
    data = good_file.read_bytes()
    good_file.write_bytes(data[: len(data) // 2])
    with pytest.raises(StimulusError, match=r"good\.npz: truncated or corrupt \.npz archive \("):
        load_stimulus(good_file)


@pytest.mark.parametrize("keep", [0.05, 0.3, 0.7, 0.95, -1])
def test_any_truncation_is_refused(good_file, keep):
    data = good_file.read_bytes()
    good_file.write_bytes(data[: int(len(data) * keep)] if keep > 0 else data[:keep])
    with pytest.raises(StimulusError, match=r"good\.npz: .*(truncated or corrupt|not a Flatland stimulus file)"):
        load_stimulus(good_file)


def test_corrupt_bytes(good_file):
    data = bytearray(good_file.read_bytes())
    mid = len(data) // 2
    data[mid:mid + 64] = bytes(64)
    good_file.write_bytes(bytes(data))
    with pytest.raises(StimulusError, match=r"good\.npz: .*truncated or corrupt"):
        load_stimulus(good_file)


def test_npy_file_with_npz_suffix(tmp_path):
    path = tmp_path / "array.npz"
    with open(path, "wb") as fh:
        np.save(fh, np.zeros(3))
    with pytest.raises(StimulusError, match=r"array\.npz: not a Flatland stimulus file \(a single \.npy array"):
        load_stimulus(path)


def test_zip_without_meta(tmp_path):
    path = tmp_path / "other.npz"
    with zipfile.ZipFile(path, "w") as zf:
        zf.writestr("readme.txt", "hello")
    with pytest.raises(StimulusError, match=r"other\.npz: meta: missing entry \(not a Flatland stimulus file\)"):
        load_stimulus(path)


# -- bad files crafted by hand ------------------------------------------------------------------------------

def _set(*keys_and_value):
    """A mutation setting entries["meta"][k1][k2]... = value."""
    *keys, value = keys_and_value

    def mutate(e):
        target = e["meta"]
        for k in keys[:-1]:
            target = target[k]
        target[keys[-1]] = value
    return mutate


def _delete(*keys):
    def mutate(e):
        target = e
        for k in keys[:-1]:
            target = target[k]
        del target[keys[-1]]
    return mutate


def _array(name, fn):
    def mutate(e):
        e[name] = fn(e[name].copy())
    return mutate


def _put(name, index, value):
    def fn(a):
        a[index] = value
        return a
    return _array(name, fn)


def _goal(k, **changes):
    def mutate(e):
        goal = e["meta"]["ground_truth"]["goals"][k]
        for key, value in changes.items():
            if value is _DROP:
                del goal[key]
            else:
                goal[key] = value
    return mutate


_DROP = object()

BAD_FILES = [
    # meta entry
    ("meta-missing", _delete("meta"), r"meta: missing entry"),
    ("meta-not-json", lambda e: e.update(meta=np.array("{not json")), r"meta: not valid JSON \("),
    ("meta-not-string", lambda e: e.update(meta=np.array(3)), r"meta: expected a 0-d unicode string"),
    ("meta-string-array", lambda e: e.update(meta=np.array(["{}", "{}"])), r"meta: expected a 0-d unicode string"),
    ("meta-not-object", lambda e: e.update(meta=np.array("[1, 2]")), r"meta: expected a JSON object, got list"),
    ("format-wrong", _set("format", "flatland-scene"),
     r"not a Flatland stimulus file \(meta\.format is 'flatland-scene', expected 'flatland-stimulus'\)"),
    ("format-missing", _delete("meta", "format"), r"not a Flatland stimulus file \(meta\.format is missing"),
    ("version-2", _set("version", 2), r"version: unsupported format version 2; this loader reads version 1"),
    ("version-string", _set("version", "1"), r"unsupported format version '1'; this loader reads version 1"),
    ("version-missing", _delete("meta", "version"), r"version: missing; this loader reads version 1"),
    ("meta-field-missing", _delete("meta", "fps"), r"meta: missing field\(s\) fps"),
    ("meta-fields-missing", lambda e: [e["meta"].pop(k) for k in ("n_agents", "metadata")],
     r"meta: missing field\(s\) n_agents, metadata"),
    ("meta-field-extra", _set("colour", "red"), r"meta: unknown field\(s\) colour"),
    ("fps-not-number", _set("fps", "30"), r"fps: expected a finite number, got '30'"),
    ("fps-inconsistent", _set("fps", 25.0), r"fps: meta says 25 but the physics parameters give 30"),
    ("n-frames-float", _set("n_frames", 60.0), r"n_frames: expected an integer, got 60\.0"),
    ("n-frames-bool", _set("n_frames", True), r"n_frames: expected an integer, got True"),
    ("n-frames-not-multiple", _set("n_frames", 59), r"n_frames: 59 is not a positive multiple of frames_per_decision "
                                                   r"\(3\)"),
    ("n-frames-zero", _set("n_frames", 0), r"n_frames: 0 is not a positive multiple"),
    ("n-frames-vs-arrays", _set("n_frames", 57), r"positions: expected shape \(57, 3, 2\), got \(60, 3, 2\)"),
    ("n-entities", _set("n_entities", 2), r"n_entities: meta says 2 but the scene has 3 entities"),
    ("n-agents", _set("n_agents", 3), r"n_agents: meta says 3 but the scene has 2 agents"),
    ("has-actions-not-bool", _set("has_actions", 1), r"has_actions: expected true or false, got 1"),
    ("metadata-not-object", _set("metadata", ["a"]), r"metadata: expected an object, got list"),
    ("metadata-nan", _set("metadata", "x", float("nan")), r"metadata: not JSON-serialisable"),
    # entries
    ("actions-missing", _delete("actions"), r"missing entry actions \(meta\.has_actions is true\)"),
    ("actions-unexpected", _set("has_actions", False), r"unknown entry actions \(meta\.has_actions is false\)"),
    ("entry-missing", _delete("velocities"), r"missing entry velocities"),
    ("entries-missing", lambda e: [e.pop(k) for k in ("angles", "attached")], r"missing entries angles, attached"),
    ("entry-extra", lambda e: e.update(forces=np.zeros(3)), r"unknown entry forces"),
    ("object-array", lambda e: e.update(angles=np.array([None, 1], dtype=object)),
     r"angles: holds pickled Python objects; stimulus files hold plain arrays only"),
    # dtypes
    ("attached-float", _array("attached", lambda a: a.astype(np.float64)),
     r"attached: expected dtype int64 \(an integer array\), got float64"),
    ("attached-int32", _array("attached", lambda a: a.astype(np.int32)),
     r"attached: expected dtype int64 \(an integer array\), got int32"),
    ("positions-float32", _array("positions", lambda a: a.astype(np.float32)),
     r"positions: expected dtype float64 \(a float array\), got float32"),
    ("velocities-int", _array("velocities", lambda a: a.astype(np.int64)),
     r"velocities: expected dtype float64 \(a float array\), got int64"),
    ("angles-string", _array("angles", lambda a: a.astype(str)), r"angles: expected dtype float64 \(a float array\)"),
    ("actions-float", _array("actions", lambda a: a.astype(np.float64)),
     r"actions: expected dtype int64 \(an integer array\), got float64"),
    ("actions-bool", _array("actions", lambda a: a > 5), r"actions: expected dtype int64 \(an integer array\), got bool"),
    # shapes
    ("positions-entities", _array("positions", lambda a: a[:, :2]),
     r"positions: expected shape \(60, 3, 2\), got \(60, 2, 2\)"),
    ("positions-3d-coords", _array("positions", lambda a: np.zeros((60, 3, 3))),
     r"positions: expected shape \(60, 3, 2\), got \(60, 3, 3\)"),
    ("velocities-frames", _array("velocities", lambda a: a[:-3]),
     r"velocities: expected shape \(60, 3, 2\), got \(57, 3, 2\)"),
    ("angles-frames", _array("angles", lambda a: a[:-1]), r"angles: expected shape \(60, 3\), got \(59, 3\)"),
    ("angular-velocities-ndim", _array("angular_velocities", lambda a: a.ravel()),
     r"angular_velocities: expected shape \(60, 3\), got \(180,\)"),
    ("attached-agents", _array("attached", lambda a: a[:, :1]), r"attached: expected shape \(60, 2\), got \(60, 1\)"),
    ("actions-rows", _array("actions", lambda a: a[:-1]),
     r"actions: expected shape \(20, 2\) \(n_decisions x n_agents\), got \(19, 2\)"),
    ("actions-agents", _array("actions", lambda a: a[:, :1]),
     r"actions: expected shape \(20, 2\) \(n_decisions x n_agents\), got \(20, 1\)"),
    # values
    ("velocities-nan", _put("velocities", (7, 2, 1), np.nan),
     r"velocities: frame 7: entity 'ball' has a non-finite value nan"),
    ("positions-inf", _put("positions", (3, 0, 0), np.inf), r"positions: frame 3: entity 'orange' has a "
                                                             r"non-finite value inf"),
    ("angles-nan", _put("angles", (50, 1), np.nan), r"angles: frame 50: entity 'purple' has a non-finite value nan"),
    ("angular-velocities-inf", _put("angular_velocities", (0, 2), -np.inf),
     r"angular_velocities: frame 0: entity 'ball' has a non-finite value -inf"),
    ("outside-room", _put("positions", (10, 2), (25.0, 3.0)),
     r"positions: frame 10: entity 'ball' at \(25\.000, 3\.000\) is outside the 20x20 room"),
    ("outside-room-a-bit", _put("positions", (59, 0), (0.8, 12.0)),
     r"positions: frame 59: entity 'orange' at \(0\.800, 12\.000\) is outside the 20x20 room"),
    ("inside-wall", _put("positions", (5, 0), (10.0, 5.0)),
     r"positions: frame 5: entity 'orange' at \(10\.000, 5\.000\) is inside wall 1"),
    ("attached-out-of-range", _put("attached", (4, 1), 3),
     r"attached: frame 4: agent 'purple' holds entity index 3, outside -1\.\.2"),
    ("attached-negative", _put("attached", (9, 0), -2),
     r"attached: frame 9: agent 'orange' holds entity index -2, outside -1\.\.2"),
    ("attached-to-self", _put("attached", (6, 0), 0), r"attached: frame 6: agent 'orange' is attached to itself"),
    ("actions-too-big", _put("actions", (3, 1), 12), r"actions: value 12 at decision 3 \(agent 'purple'\) is outside "
                                                     r"0\.\.11"),
    ("actions-negative", _put("actions", (0, 0), -1), r"actions: value -1 at decision 0 \(agent 'orange'\)"),
    # scene
    ("scene-radius", _set("scene", "entities", 2, "radius", -1.0), r"scene\.entities\[2\]\.radius must be positive"),
    ("scene-extra-field", _set("scene", "gravity", 9.8), r"scene: unknown field\(s\) gravity"),
    ("scene-missing-field", _delete("meta", "scene", "walls"), r"scene: missing field\(s\) walls"),
    ("scene-not-object", _set("scene", "room"), r"scene must be an object, got str"),
    ("scene-bad-pair", _set("scene", "entities", 0, "position", [1.0]), r"scene\.entities\[0\]\.position must be a "
                                                                        r"pair of numbers"),
    ("scene-overlap", _set("scene", "entities", 1, "position", [4.5, 12.0]),
     r"scene\.entities: 'orange' and 'purple' overlap"),
    ("scene-entity-outside", _set("scene", "entities", 2, "position", [30.0, 3.0]),
     r"scene\.entities\[2\]\.position: entity 'ball' at \(30\.000, 3\.000\) is outside"),
    # physics
    ("physics-invalid", _set("physics", "damping", 2.0), r"physics parameter 'damping' has an invalid value 2\.0"),
    ("physics-unknown", _set("physics", "gravity", 9.8), r"physics: unknown parameter\(s\) gravity"),
    ("physics-missing", _delete("meta", "physics", "elasticity"), r"physics: missing parameter\(s\) elasticity"),
    ("physics-not-number", _set("physics", "dt", "fast"), r"physics\.dt: expected a number, got 'fast'"),
    ("physics-bool", _set("physics", "steps_per_frame", True), r"physics\.steps_per_frame: expected a number"),
    ("physics-float-int", _set("physics", "frames_per_decision", 3.0),
     r"physics parameter 'frames_per_decision' has an invalid value 3\.0"),
    ("physics-not-object", _set("physics", [1, 2]), r"physics: expected an object, got list"),
    # ground truth
    ("gt-not-object", _set("ground_truth", [1]), r"ground_truth: expected an object or null, got list"),
    ("gt-missing", _delete("meta", "ground_truth", "alpha"), r"ground_truth: missing field\(s\) alpha"),
    ("gt-extra", _set("ground_truth", "mood", "happy"), r"ground_truth: unknown field\(s\) mood"),
    ("gt-strengths-length", _set("ground_truth", "strengths", [20.0]),
     r"ground_truth\.strengths: expected a list of 2 numbers \(one per agent\), got a list of 1"),
    ("gt-strengths-type", _set("ground_truth", "strengths", 20.0),
     r"ground_truth\.strengths: expected a list of 2 numbers \(one per agent\), got float"),
    ("gt-strength-negative", _set("ground_truth", "strengths", 1, -5),
     r"ground_truth\.strengths\[1\]: expected a positive number, got -5"),
    ("gt-strength-zero", _set("ground_truth", "strengths", 0, 0.0), r"ground_truth\.strengths\[0\]: expected a "
                                                                     r"positive number"),
    ("gt-strength-nan", _set("ground_truth", "strengths", 0, float("nan")),
     r"ground_truth\.strengths\[0\]: expected a finite number, got nan"),
    ("gt-strength-string", _set("ground_truth", "strengths", 0, "strong"),
     r"ground_truth\.strengths\[0\]: expected a finite number, got 'strong'"),
    ("gt-strength-bool", _set("ground_truth", "strengths", 0, True), r"ground_truth\.strengths\[0\]: expected a "
                                                                      r"finite number, got True"),
    ("gt-goals-length", _set("ground_truth", "goals", [{"type": "on"}]),
     r"ground_truth\.goals: expected a list of 2 goals \(one per agent\), got a list of 1"),
    ("gt-goal-not-object", _set("ground_truth", "goals", 1, "chase"),
     r"ground_truth\.goals\[1\]: expected a goal object, got str"),
    ("gt-goal-no-type", _goal(1, type=_DROP), r"ground_truth\.goals\[1\]: missing key 'type'"),
    ("gt-goal-unknown-type", _goal(1, type="teleport"), r"ground_truth\.goals\[1\]\.type: unknown goal type "
                                                        r"'teleport'; a goal is one of on, touch, avoid"),
    ("gt-goal-type-not-string", _goal(0, type=3), r"ground_truth\.goals\[0\]\.type: expected a non-empty string, "
                                                  r"got 3"),
    ("gt-goal-unknown-key", _goal(0, colour="red"), r"ground_truth\.goals\[0\]: unknown key\(s\) 'colour'"),
    ("gt-goal-unknown-entity", _goal(0, entity="bal"),
     r"ground_truth\.goals\[0\] \(type 'on'\): entity: unknown entity 'bal'; the scene has orange, purple, ball"),
    ("gt-goal-unknown-target", _goal(1, target="green"),
     r"ground_truth\.goals\[1\] \(type 'touch'\): target: unknown entity 'green'"),
    ("gt-goal-unknown-landmark", _goal(0, landmark="ball"),
     r"ground_truth\.goals\[0\] \(type 'on'\): landmark: unknown landmark 'ball'; the scene has red, green"),
    ("gt-goal-entity-not-string", _goal(1, entity=2), r"ground_truth\.goals\[1\]\.entity: expected a non-empty "
                                                      r"string, got 2"),
    ("gt-alpha-rows", _set("ground_truth", "alpha", [[1.0, 0.0]]), r"ground_truth\.alpha: expected a 2 x 2 list"),
    ("gt-alpha-row-length", _set("ground_truth", "alpha", 1, [1.0]),
     r"ground_truth\.alpha: expected a 2 x 2 list of numbers; row 1 is \[1\.0\]"),
    ("gt-alpha-inf", _set("ground_truth", "alpha", 0, 1, float("inf")),
     r"ground_truth\.alpha\[0\]\[1\]: expected a finite number, got inf"),
    ("gt-alpha-not-list", _set("ground_truth", "alpha", 1.0), r"ground_truth\.alpha: expected a 2 x 2 list"),
    ("gt-seed-float", _set("ground_truth", "seed", 1.5), r"ground_truth\.seed: expected an integer or null, got 1\.5"),
    ("gt-seed-missing", _delete("meta", "ground_truth", "seed"), r"ground_truth: missing field\(s\) seed"),
    ("gt-relationship", _set("ground_truth", "relationship", 7), r"ground_truth\.relationship: expected a string"),
    ("gt-generator", _set("ground_truth", "generator", "random"),
     r"ground_truth\.generator: expected an object, got str"),
    ("gt-outcomes", _set("ground_truth", "outcomes", [True]), r"ground_truth\.outcomes: expected an object, got list"),
    ("gt-outcomes-nan", _set("ground_truth", "outcomes", "score", float("nan")),
     r"ground_truth: not JSON-serialisable"),
]


@pytest.mark.parametrize("mutate, message", [pytest.param(m, msg, id=i) for i, m, msg in BAD_FILES])
def test_bad_file(tmp_path, good_file, mutate, message):
    entries = _entries(good_file)
    mutate(entries)
    path = _write(tmp_path / "bad.npz", entries)
    with pytest.raises(StimulusError, match=message) as info:
        load_stimulus(path)
    assert str(info.value).startswith(f"{path}: ")
    assert isinstance(info.value, SceneError) and isinstance(info.value, ValueError)


def test_hand_written_good_file_loads(tmp_path, good_file, stim):
    """Control for the crafted files: rewriting the raw entries unchanged with np.savez gives the same stimulus."""
    assert load_stimulus(_write(tmp_path / "same.npz", _entries(good_file))) == stim


@pytest.mark.parametrize("penetration, ok", [(0.1, True), (0.2, False)])
def test_positions_tolerate_slight_penetration(tmp_path, good_file, penetration, ok, monkeypatch):
    monkeypatch.setattr(validation_module, "MAX_JUMP", 100.0)  # the entities are placed by hand, not moved there
    entries = _entries(good_file)
    entries["positions"][20, 0] = (1.0 - penetration, 12.0)  # orange, radius 1, against the west wall
    entries["positions"][21, 2] = (10.0 + 0.2 + 1.2 - 0.05 - penetration, 4.0)  # ball against the inner wall
    path = _write(tmp_path / "touch.npz", entries)
    if ok:
        load_stimulus(path)
    else:
        with pytest.raises(StimulusError, match=r"positions: frame 20: entity 'orange' .* is outside the 20x20 room"):
            load_stimulus(path)
        entries["positions"][20, 0] = (4.0, 12.0)
        with pytest.raises(StimulusError, match=r"positions: frame 21: entity 'ball' .* is inside wall 1"):
            load_stimulus(_write(tmp_path / "touch.npz", entries))


def test_null_ground_truth_and_goals_without_names_load(tmp_path, good_file):
    entries = _entries(good_file)
    entries["meta"]["ground_truth"]["goals"] = [{"type": "on"}, {"type": "touch", "target": "orange"}]
    entries["meta"]["ground_truth"]["seed"] = None
    for key in ("relationship", "generator", "outcomes"):
        del entries["meta"]["ground_truth"][key]
    assert load_stimulus(_write(tmp_path / "a.npz", entries)).ground_truth["seed"] is None
    entries["meta"]["ground_truth"] = None
    assert load_stimulus(_write(tmp_path / "b.npz", entries)).ground_truth is None


# -- saving -------------------------------------------------------------------------------------------------

@pytest.mark.parametrize("name", ["stim.npy", "stim", "stim.npz.tmp", "stim.NPZ"])
def test_save_requires_npz_suffix(tmp_path, stim, name):
    with pytest.raises(StimulusError, match=r"must end with \.npz"):
        save_stimulus(tmp_path / name, stim)
    assert os.listdir(tmp_path) == []


def _with(stim, **changes):
    fields = dict(scene=stim.scene, params=stim.params, frames=stim.frames, actions=stim.actions,
                  ground_truth=stim.ground_truth, metadata=stim.metadata)
    fields.update(changes)
    return Stimulus(**fields)


def _frames_with(stim, name, fn):
    return stim.frames._replace(**{name: fn(getattr(stim.frames, name).copy())})


def _nan_at(index):
    def fn(a):
        a[index] = np.nan
        return a
    return fn


def _gt(**changes):
    gt = _ground_truth()
    gt.update(changes)
    return gt


BAD_STIMULI = [
    ("nan-positions", lambda s: _with(s, frames=_frames_with(s, "positions", _nan_at((5, 1, 0)))),
     r"positions: frame 5: entity 'purple' has a non-finite value nan"),
    ("float32", lambda s: _with(s, frames=_frames_with(s, "velocities", lambda a: a.astype(np.float32))),
     r"velocities: expected dtype float64"),
    ("frames-not-multiple", lambda s: _with(s, frames=s.frames._replace(**{k: v[:59] for k, v in
                                                                           zip(s.frames._fields, s.frames)})),
     r"n_frames: 59 is not a positive multiple of frames_per_decision \(3\)"),
    ("no-frames", lambda s: _with(s, frames=s.frames._replace(**{k: v[:0] for k, v in zip(s.frames._fields,
                                                                                         s.frames)})),
     r"n_frames: 0 is not a positive multiple"),
    ("frames-tuple", lambda s: _with(s, frames=tuple(s.frames)), r"frames: expected a physics\.world\.Frames"),
    ("actions-list", lambda s: _with(s, actions=s.actions.tolist()), r"actions: expected a numpy array \(int64\), "
                                                                     r"got list"),
    ("actions-int32", lambda s: _with(s, actions=s.actions.astype(np.int32)), r"actions: expected dtype int64"),
    ("actions-rows", lambda s: _with(s, actions=s.actions[:10]), r"actions: expected shape \(20, 2\)"),
    ("actions-range", lambda s: _with(s, actions=s.actions + 1), r"actions: value 12 at decision"),
    ("metadata-tuple", lambda s: _with(s, metadata={"size": (1, 2)}),
     r"metadata: does not survive a JSON round trip unchanged"),
    ("metadata-int-key", lambda s: _with(s, metadata={1: "a"}), r"metadata: does not survive a JSON round trip"),
    ("metadata-object", lambda s: _with(s, metadata={"f": object()}), r"metadata: not JSON-serialisable"),
    ("metadata-not-dict", lambda s: _with(s, metadata=[1]), r"metadata: expected an object, got list"),
    ("gt-numpy-seed", lambda s: _with(s, ground_truth=_gt(seed=np.int64(3))),
     r"ground_truth\.seed: expected an integer or null"),
    ("gt-tuple-strengths", lambda s: _with(s, ground_truth=_gt(strengths=(20.0, 20.0))),
     r"ground_truth\.strengths: expected a list of 2 numbers"),
    ("gt-generator-tuple", lambda s: _with(s, ground_truth=_gt(generator={"sizes": (1, 2)})),
     r"ground_truth: does not survive a JSON round trip"),
    ("scene-type", lambda s: _with(s, scene=s.scene.entities), r"scene: expected a SceneSpec"),
    ("params-type", lambda s: _with(s, params=s.params.to_dict()), r"params: expected a PhysicsParams"),
    ("scene-empty-name", lambda s: _with(s, scene=s.scene.__class__(**{**s.scene.__dict__, "layout": ""})),
     r"scene\.layout must be a non-empty string"),
]


@pytest.mark.parametrize("make_bad, message", [pytest.param(m, msg, id=i) for i, m, msg in BAD_STIMULI])
def test_invalid_stimulus_is_refused_and_existing_file_untouched(tmp_path, stim, make_bad, message):
    bad = make_bad(stim)
    with pytest.raises(StimulusError, match=r"^stimulus: " + message):
        validate_stimulus(bad)
    path = save_stimulus(tmp_path / "keep.npz", stim)
    before, mtime = path.read_bytes(), path.stat().st_mtime_ns
    with pytest.raises(StimulusError, match=re.escape(f"{path}: ") + message):
        save_stimulus(path, bad)
    assert path.read_bytes() == before and path.stat().st_mtime_ns == mtime
    assert os.listdir(tmp_path) == ["keep.npz"]
    assert load_stimulus(path) == stim


def test_validate_rejects_non_stimulus():
    with pytest.raises(StimulusError, match=r"stimulus: expected a Stimulus, got dict"):
        validate_stimulus({})


@pytest.mark.parametrize("exc", [OSError("disk full"), KeyboardInterrupt()])
def test_interrupted_write_leaves_old_file(tmp_path, stim, monkeypatch, exc):
    path = save_stimulus(tmp_path / "s.npz", stim)
    before = path.read_bytes()

    def broken(fh, **entries):
        fh.write(before[: len(before) // 3])  # half a file, then the failure
        raise exc

    monkeypatch.setattr(stimulus_module.np, "savez_compressed", broken)
    with pytest.raises(type(exc)):
        save_stimulus(path, _make(with_actions=False))
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["s.npz"]  # no temporary file left behind
    with pytest.raises(type(exc)):
        save_stimulus(tmp_path / "new.npz", stim)
    assert os.listdir(tmp_path) == ["s.npz"]  # nothing at all under the new name
