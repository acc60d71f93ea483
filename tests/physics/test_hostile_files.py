"""Hostile stimulus files (issue #15): huge numbers, arrays declared larger than memory, deep nesting and
corrupt headers get a one-line StimulusError naming the file, before anything is allocated."""

from __future__ import annotations

import io
import json
import zipfile

import numpy as np
import pytest

from flatland_ppl.physics import DEFAULT_PARAMS, default_scene, rollout
from flatland_ppl.physics.stimulus import (
    MAX_ENTITIES,
    MAX_FRAMES,
    Stimulus,
    StimulusError,
    load_stimulus,
    save_stimulus,
)


@pytest.fixture
def good(tmp_path):
    scene = default_scene()
    frames = rollout(scene, np.zeros((2, 2), dtype=np.int64), [20.0, 20.0])
    return save_stimulus(tmp_path / "good.npz", Stimulus(scene=scene, params=DEFAULT_PARAMS, frames=frames))


def members(path):
    with zipfile.ZipFile(path) as z:
        return {name: z.read(name) for name in z.namelist()}


def write(path, entries):
    with zipfile.ZipFile(path, "w") as z:
        for name, data in entries.items():
            z.writestr(name, data)
    return path


def meta_of(entries):
    return json.loads(str(np.load(io.BytesIO(entries["meta.npy"]))[()]))


def with_meta(entries, meta_text: str):
    buf = io.BytesIO()
    np.save(buf, np.array(meta_text))
    return {**entries, "meta.npy": buf.getvalue()}


def refused(path, words):
    with pytest.raises(StimulusError) as err:
        load_stimulus(path)
    message = str(err.value)
    assert str(path) in message and words in message and "\n" not in message
    return message


def test_a_huge_integer_in_the_metadata(good, tmp_path):
    entries = members(good)
    meta = meta_of(entries)
    for digits, words in ((400, "fps"), (5000, "meta: cannot be read")):
        text = json.dumps(meta).replace(f'"fps": {json.dumps(meta["fps"])}', f'"fps": {"9" * digits}')
        assert str("9" * digits) in text
        refused(write(tmp_path / f"big{digits}.npz", with_meta(entries, text)), words)


def test_a_huge_integer_in_the_scene(good, tmp_path):
    entries = members(good)
    meta = meta_of(entries)
    meta["scene"]["entities"][0]["radius"] = 10 ** 400
    refused(write(tmp_path / "radius.npz", with_meta(entries, json.dumps(meta))), "")


def test_an_array_declared_larger_than_memory_is_refused_from_its_header(good, tmp_path):
    entries = members(good)
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "<f8", "fortran_order": False,
                                                  "shape": (1_000_000, 1_000_000, 2)})
    refused(write(tmp_path / "huge.npz", {**entries, "positions.npy": header.getvalue()}),
            "positions: the array header declares shape (1000000, 1000000, 2)")
    header = io.BytesIO()
    np.lib.format.write_array_header_1_0(header, {"descr": "|V1000000000", "fortran_order": False, "shape": ()})
    refused(write(tmp_path / "void.npz", {**entries, "meta.npy": header.getvalue()}), "meta: expected a 0-d unicode")


def test_limits_on_frames_and_entities(good, tmp_path):
    entries = members(good)
    for key, value, cap in (("n_frames", MAX_FRAMES + 3, MAX_FRAMES), ("n_entities", MAX_ENTITIES + 1, MAX_ENTITIES)):
        meta = meta_of(entries)
        meta[key] = value
        refused(write(tmp_path / f"{key}.npz", with_meta(entries, json.dumps(meta))), f"{key}: {value} is outside 0..{cap}")


def test_deeply_nested_metadata(good, tmp_path):
    entries = members(good)
    meta = meta_of(entries)
    text = json.dumps(meta)[:-1] + ', "deep": ' + "[" * 5000 + "]" * 5000 + "}"
    refused(write(tmp_path / "deep.npz", with_meta(entries, text)), "nested deeper than")


@pytest.mark.parametrize("offset", range(8, 60, 3))
def test_a_flipped_byte_in_an_array_header(good, tmp_path, offset):
    entries = members(good)
    data = bytearray(entries["positions.npy"])
    data[offset] ^= 0xFF
    path = write(tmp_path / f"flip{offset}.npz", {**entries, "positions.npy": bytes(data)})
    try:
        load_stimulus(path)  # a flip inside padding can leave a valid file
    except StimulusError as err:
        assert str(path) in str(err) and "\n" not in str(err)


def test_the_good_file_still_loads(good):
    assert load_stimulus(good).n_frames == 6


def _with_frames(good, tmp_path, name, edit):
    from flatland_ppl.physics.stimulus import save_stimulus as _save  # noqa: F401 (the loader's own writer)

    with np.load(good, allow_pickle=False) as z:
        entries = {k: z[k] for k in z.files}
    edit(entries)
    buf = io.BytesIO()
    np.savez(buf, **entries)
    path = tmp_path / name
    path.write_bytes(buf.getvalue())
    return path


@pytest.mark.parametrize("name, edit, words", [
    ("fast.npz", lambda e: e["velocities"].__setitem__((1, 0, 0), 1e308), "moves at 1e+308 room units per second"),
    ("jump.npz", lambda e: e["positions"].__setitem__((3, 0, 0), e["positions"][3, 0, 0] + 8.0),
     "jumps"),
    ("overlap.npz", lambda e: e["positions"].__setitem__((2, 1), e["positions"][2, 0]), "overlap"),
    ("far_hold.npz", lambda e: e["attached"].__setitem__((4, 0), 2), "holds 'ball'"),
])
def test_impossible_motion_is_refused_with_frame_entity_and_reason(good, tmp_path, name, edit, words):
    refused(_with_frames(good, tmp_path, name, edit), words)


@pytest.mark.parametrize("edit, words", [
    (lambda m: m["scene"]["landmarks"][0].__setitem__("upper", [1e300, 20.0]), "is not inside the 20x20 room"),
    (lambda m: m["scene"]["landmarks"][0].__setitem__("lower", [True, 0.0]), "must be a pair of numbers"),
    (lambda m: m["scene"]["entities"][0].__setitem__("colour", "notacolour"), "'notacolour' is not a colour"),
    (lambda m: m["scene"]["entities"][1].__setitem__("colour", "#12"), "'#12' is not a colour"),
    (lambda m: m["scene"].__setitem__("wall_radius", -0.2), "wall_radius must be a positive number"),
    (lambda m: m["scene"].__setitem__("wall_radius", 0), "wall_radius must be a positive number"),
    (lambda m: m["scene"].__setitem__("entities", m["scene"]["entities"] * 7000), "more than 64"),
])
def test_scenes_the_renderer_could_not_draw_are_refused(good, tmp_path, edit, words):
    import time

    entries = members(good)
    meta = meta_of(entries)
    edit(meta)
    started = time.perf_counter()
    refused(write(tmp_path / "scene.npz", with_meta(entries, json.dumps(meta))), words)
    assert time.perf_counter() - started < 5  # 21,000 entities: no quadratic check before the limit
