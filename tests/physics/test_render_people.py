"""Rendering for people: name labels that do not overlap when entities touch, and the colour-blind palette
(its colours on screen, told apart under simulated colour-vision deficiencies, and the command line's --palette)."""

from __future__ import annotations

import itertools
from dataclasses import replace

import numpy as np
import pytest
from PIL import Image, ImageColor

from flatland_ppl.cli import main
from flatland_ppl.physics import DEFAULT_PARAMS, Frames, default_scene, make_scene
from flatland_ppl.physics.render import (
    PALETTES,
    frame_layout,
    label_boxes,
    palette_colours,
    people_palette,
    pixel_coordinates,
    render_frames,
)
from flatland_ppl.vocabulary import LANDMARK_ORDER

FPS = DEFAULT_PARAMS.fps
SIZE = 240


def still(scene, positions, n_frames: int = 2) -> Frames:
    n, m = len(scene.entities), len(scene.agent_indices)
    pos = np.repeat(np.asarray(positions, dtype=float)[None], n_frames, axis=0)
    return Frames(pos, np.zeros_like(pos), np.zeros((n_frames, n)), np.zeros((n_frames, n)), np.full((n_frames, m), -1))


def intersect(a, b) -> bool:
    """Whether two (x0, y0, x1, y1) boxes share area."""
    return min(a[2], b[2]) > max(a[0], b[0]) and min(a[3], b[3]) > max(a[1], b[1])


def room_box(scene, size=SIZE):
    """The floor inside the walls, in output pixels."""
    (x0, y1), (x1, y0) = pixel_coordinates(scene, np.array([[0.0, 0.0], [scene.width, scene.height]]), size=size)
    inset = scene.wall_radius * frame_layout(scene, size).scale
    return x0 + inset, y0 + inset, x1 - inset, y1 - inset


# -- labels ------------------------------------------------------------------------------------------------------

# Two agents touching side by side (radius 1, centres 2 apart) and the ball resting on top of them: each label
# centred below its entity would overlap its neighbour's (asserted below, so the case tests something).
TOUCHING = [(9.0, 8.0), (11.0, 8.0), (10.0, 9.96)]  # ball radius 1.2: 2.2 from each agent


@pytest.fixture(scope="module")
def scene():
    return make_scene("empty", positions=TOUCHING)


def test_touching_entities_get_labels_that_do_not_overlap(scene):
    boxes = label_boxes(scene, TOUCHING, size=SIZE)
    assert len(boxes) == 3
    centres = pixel_coordinates(scene, np.array(TOUCHING), size=SIZE)
    radius_px = [e.radius * frame_layout(scene, SIZE).scale for e in scene.entities]
    naive = [(cx - (b[2] - b[0]) / 2, cy + r, cx + (b[2] - b[0]) / 2, cy + r + (b[3] - b[1]))
             for (cx, cy), r, b in zip(centres, radius_px, boxes)]
    assert intersect(naive[0], naive[1])  # the old placement: both labels right below, side by side, overlap
    for a, b in itertools.combinations(boxes, 2):
        assert not intersect(a, b), (a, b)
    rx0, ry0, rx1, ry1 = room_box(scene)
    for b in boxes:
        assert rx0 - 1 <= b[0] and b[2] <= rx1 + 1 and ry0 - 1 <= b[1] and b[3] <= ry1 + 1, b  # in the room


def test_a_lone_entity_keeps_its_label_below_it(scene):
    positions = [(4.0, 10.0), (16.0, 10.0), (10.0, 16.0)]  # far apart
    for (cx, cy), r, box in zip(pixel_coordinates(scene, np.array(positions), size=SIZE),
                                [e.radius * frame_layout(scene, SIZE).scale for e in scene.entities],
                                label_boxes(scene, positions, size=SIZE)):
        assert box[1] >= cy + r - 1  # below the body
        assert abs((box[0] + box[2]) / 2 - cx) <= 1  # and centred under it


def test_labels_avoid_the_room_edge_and_stay_deterministic(scene):
    positions = [(1.2, 1.2), (3.2, 1.2), (18.6, 18.6)]  # in two corners: below would leave the room
    boxes = label_boxes(scene, positions, size=SIZE)
    assert boxes == label_boxes(scene, positions, size=SIZE)
    rx0, ry0, rx1, ry1 = room_box(scene)
    for b in boxes:
        assert rx0 - 1 <= b[0] and b[2] <= rx1 + 1 and ry0 - 1 <= b[1] and b[3] <= ry1 + 1, b
    for a, b in itertools.combinations(boxes, 2):
        assert not intersect(a, b)


def test_labels_keep_off_the_landmarks_names(scene):
    blue = next(lm for lm in scene.landmarks if lm.name == "blue")
    (cx, cy) = blue.centre
    positions = [(cx, cy + 1.6), (16.0, 10.0), (10.0, 16.0)]  # orange just above the name "blue"
    col, row = pixel_coordinates(scene, np.array(blue.centre), size=SIZE)  # where the name is written
    x0, y0, x1, y1 = label_boxes(scene, positions, size=SIZE)[0]
    ox, oy = pixel_coordinates(scene, np.array(positions[0]), size=SIZE)
    assert not (x0 <= col <= x1 and y0 <= row <= y1)
    assert y1 <= oy  # not below orange (where the name is) but above it
    below = label_boxes(scene, [(cx, cy + 6.0), (16.0, 10.0), (10.0, 16.0)], size=SIZE)[0]
    assert below[1] > pixel_coordinates(scene, np.array((cx, cy + 6.0)), size=SIZE)[1]  # far from it: below


def test_labels_are_drawn_where_label_boxes_says(scene):
    frames = still(scene, TOUCHING)
    with_labels = render_frames(scene, frames, fps=FPS, size=SIZE, frame_indices=[0])[0].astype(int)
    without = render_frames(scene, frames, fps=FPS, size=SIZE, frame_indices=[0], labels=False)[0].astype(int)
    changed = np.abs(with_labels - without).max(axis=-1) > 0
    inside = np.zeros_like(changed)
    for x0, y0, x1, y1 in label_boxes(scene, TOUCHING, size=SIZE):
        box = (slice(int(y0) - 1, int(np.ceil(y1)) + 1), slice(int(x0) - 1, int(np.ceil(x1)) + 1))
        assert with_labels[box].min() < 80  # dark ink of the name in every box
        inside[box] = True
    for lm in scene.landmarks:  # the landmarks' names are labels too (in the background)
        (x0, y1), (x1, y0) = pixel_coordinates(scene, np.array([lm.lower, lm.upper], dtype=float), size=SIZE)
        inside[int(y0):int(np.ceil(y1)) + 1, int(x0):int(np.ceil(x1)) + 1] = True
    assert changed.any() and not (changed & ~inside).any()  # and nothing drawn outside the boxes


def test_moving_labels_are_repainted_cleanly(scene):
    """Labels jump when entities come together; every frame of a clip equals that frame rendered alone (the
    label boxes are restored from the background like everything else drawn)."""
    start = np.array([(4.0, 8.0), (16.0, 8.0), (10.0, 14.0)])
    n = 12
    t = np.linspace(0, 1, n)[:, None, None]
    pos = (1 - t) * start[None] + t * np.array(TOUCHING)[None]
    frames = Frames(pos, np.zeros_like(pos), np.zeros((n, 3)), np.zeros((n, 3)), np.full((n, 2), -1))
    clip = render_frames(scene, frames, fps=FPS, size=SIZE, trails=0.2)
    for f in (n // 2, n - 1):
        alone = render_frames(scene, frames, fps=FPS, size=SIZE, trails=0.2, frame_indices=[f])[0]
        assert np.array_equal(alone, clip[f]), f


# -- the colour-blind palette ------------------------------------------------------------------------------------

def test_people_palette_names_every_landmark_and_two_agents():
    p = people_palette()
    assert tuple(p.landmarks) == LANDMARK_ORDER  # the goal labels' names, kept
    assert p.landmarks == {"red": "#D55E00", "green": "#009E73", "blue": "#0072B2", "yellow": "#F0E442"}
    assert [name for _, name in p.agents] == ["pink", "light blue"]
    colours = [*p.landmarks.values(), *(c for c, _ in p.agents), p.object]
    assert len(set(colours)) == len(colours)
    assert PALETTES == ("scene", "colour-blind")


def test_colour_blind_palette_is_what_is_drawn():
    scene = default_scene()
    positions = [e.position for e in scene.entities]
    image = render_frames(scene, still(scene, positions), fps=FPS, size=SIZE, frame_indices=[0], labels=False,
                          palette="colour-blind")[0]
    p = people_palette()
    expected = [p.agents[0][0], p.agents[1][0], p.object]  # orange, purple: agents 0 and 1; the ball an object
    for (col, row), colour in zip(np.floor(pixel_coordinates(scene, np.array(positions), size=SIZE)).astype(int),
                                  expected):
        assert tuple(image[row, col]) == ImageColor.getrgb(colour)
    for lm in scene.landmarks:
        corner = np.array(lm.lower) + 0.25 * (np.array(lm.upper) - np.array(lm.lower))
        col, row = np.floor(pixel_coordinates(scene, corner, size=SIZE)).astype(int)
        tint = 0.45 * np.array(ImageColor.getrgb(p.landmarks[lm.name])) + 0.55 * 255
        assert np.abs(image[row, col] - tint).max() <= 1, lm.name  # the pastel of the palette's colour
    scene_image = render_frames(scene, still(scene, positions), fps=FPS, size=SIZE, frame_indices=[0], labels=False)[0]
    col, row = np.floor(pixel_coordinates(scene, np.array(positions[0]), size=SIZE)).astype(int)
    assert tuple(scene_image[row, col]) == ImageColor.getrgb(scene.entities[0].colour)


# Machado, Oliveira & Fernandes (2009): the simulation of full protanopia, deuteranopia and tritanopia, applied to
# linear RGB. Colours count as told apart when CIE76 Delta E >= 15 under each.
CVD = {
    "normal": np.eye(3),
    "protanopia": np.array([[0.152286, 1.052583, -0.204868], [0.114503, 0.786281, 0.099216],
                            [-0.003882, -0.048116, 1.051998]]),
    "deuteranopia": np.array([[0.367322, 0.860646, -0.227968], [0.280085, 0.672501, 0.047413],
                              [-0.011820, 0.042940, 0.968881]]),
    "tritanopia": np.array([[1.255528, -0.076749, -0.178779], [-0.078411, 0.930809, 0.147602],
                            [0.004733, 0.691367, 0.303900]]),
}


def lab(hex_colour: str, vision: np.ndarray) -> np.ndarray:
    c = np.array(ImageColor.getrgb(hex_colour)[:3]) / 255.0
    linear = np.clip(vision @ np.where(c <= 0.04045, c / 12.92, ((c + 0.055) / 1.055) ** 2.4), 0, 1)
    xyz = np.array([[0.4124, 0.3576, 0.1805], [0.2126, 0.7152, 0.0722], [0.0193, 0.1192, 0.9505]]) @ linear
    xyz = xyz / np.array([0.95047, 1.0, 1.08883])
    f = np.where(xyz > (6 / 29) ** 3, np.cbrt(xyz), xyz / (3 * (6 / 29) ** 2) + 4 / 29)
    return np.array([116 * f[1] - 16, 500 * (f[0] - f[1]), 200 * (f[1] - f[2])])


def closest_pair(scene, palette: str) -> tuple[float, str]:
    """The smallest Delta E, over the visions, between an agent and anything else, or the object and a landmark."""
    landmarks, entities = palette_colours(scene, palette)
    agents = [entities[i] for i in scene.agent_indices]
    obj = entities[scene.object_indices[0]]
    pairs = [(a, b) for a, b in itertools.combinations(agents, 2)]
    pairs += [(a, b) for a in agents for b in [*landmarks, obj]] + [(obj, b) for b in landmarks]
    return min((float(np.linalg.norm(lab(a, m) - lab(b, m))), f"{a}-{b} ({name})")
               for name, m in CVD.items() for a, b in pairs)


def test_colour_blind_palette_is_told_apart_under_colour_vision_deficiencies():
    scene = default_scene()
    assert closest_pair(scene, "colour-blind")[0] >= 15, closest_pair(scene, "colour-blind")
    distance, which = closest_pair(scene, "scene")  # the scene's own colours are not: orange and red, tritanopia
    assert distance < 15, which


def test_colour_blind_palette_refuses_scenes_it_cannot_colour():
    scene = default_scene()
    odd = replace(scene, landmarks=(replace(scene.landmarks[0], name="purple"), *scene.landmarks[1:]))
    with pytest.raises(ValueError, match="palette 'colour-blind' colours the landmarks red, green, blue, yellow; "
                                         "this scene has a landmark 'purple'"):
        palette_colours(odd, "colour-blind")
    assert palette_colours(odd, "scene")[0][0] == scene.landmarks[0].colour
    three = make_scene("empty", positions=[(4, 4), (8, 8), (12, 12), (16, 16)], radii=[1, 1, 1, 1],
                       entities=[("a", "agent", "red"), ("b", "agent", "blue"), ("c", "agent", "green"),
                                 ("ball", "object", "grey")])
    with pytest.raises(ValueError, match="has colours for 2 agents; this scene has 3"):
        render_frames(three, still(three, [(4, 4), (8, 8), (12, 12), (16, 16)]), fps=FPS, palette="colour-blind")
    with pytest.raises(ValueError, match="unknown palette 'viridis'; choose one of: scene, colour-blind"):
        render_frames(scene, still(scene, [e.position for e in scene.entities]), fps=FPS, palette="viridis")


def test_render_command_palette_and_no_labels(tmp_path, capsys):
    assert main(["simulate", "--out", str(tmp_path), "--duration", "0.2", "--policy", "random"]) == 0
    stim = tmp_path / "stimulus.npz"
    png = tmp_path / "people.png"
    assert main(["render", str(stim), "--png", str(png), "--frames", "0", "--palette", "colour-blind",
                 "--no-labels"]) == 0
    with Image.open(png) as sheet:
        image = np.asarray(sheet.convert("RGB"))
    colours = {tuple(c) for c in image.reshape(-1, 3)}
    p = people_palette()
    for colour in (p.agents[0][0], p.agents[1][0], p.object):
        assert ImageColor.getrgb(colour) in colours
    assert ImageColor.getrgb(default_scene().entities[0].colour) not in colours  # no scene orange left
    with pytest.raises(SystemExit) as exit_info:
        main(["render", str(stim), "--png", str(png), "--palette", "viridis"])
    assert exit_info.value.code == 2
    assert "invalid choice: 'viridis'" in capsys.readouterr().err
