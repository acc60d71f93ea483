"""Tests of physics.render: frame images, pixels that matter, videos, key-frame montages and failure modes."""

from __future__ import annotations

import math
from pathlib import Path

import imageio.v2 as iio
import numpy as np
import pytest
from PIL import Image, ImageColor

from flatland_ppl.physics import DEFAULT_PARAMS, Frames, default_scene, make_scene, render, rollout
from flatland_ppl.physics.render import (
    default_keyframe_indices,
    frame_layout,
    pixel_coordinates,
    render_frames,
    save_keyframes,
    write_video,
)

FPS = DEFAULT_PARAMS.fps
SIZE = 240


def rgb(colour: str) -> np.ndarray:
    return np.array(ImageColor.getrgb(colour)[:3], dtype=float)


def pixel(scene, image: np.ndarray, point, *, size: int = SIZE, time_bar: bool = True) -> np.ndarray:
    """The RGB value of the output pixel under world ``point``."""
    col, row = np.floor(pixel_coordinates(scene, np.asarray(point, float), size=size, time_bar=time_bar)).astype(int)
    return image[row, col].astype(float)


def still(scene, positions=None, *, n_frames: int = 3, angles=None, attached=None) -> Frames:
    """Hand-built frames: entities resting at ``positions`` (default: the scene's), optional angles/holds."""
    n, m = len(scene.entities), len(scene.agent_indices)
    pos = np.array([e.position for e in scene.entities] if positions is None else positions, dtype=float)
    pos = np.repeat(pos[None], n_frames, axis=0)
    ang = np.zeros((n_frames, n)) if angles is None else np.repeat(np.asarray(angles, float)[None], n_frames, 0)
    att = np.full((n_frames, m), -1) if attached is None else np.repeat(np.asarray(attached)[None], n_frames, 0)
    return Frames(pos, np.zeros_like(pos), ang, np.zeros((n_frames, n)), att)


def moving(scene, n_frames: int = 24) -> Frames:
    """Hand-built frames: every entity glides 4 units east (the scene's layout is ignored)."""
    base = np.array([e.position for e in scene.entities], dtype=float)
    shift = np.linspace(0.0, 4.0, n_frames)[:, None, None] * np.array([1.0, 0.0])
    pos = base[None] + shift
    n, m = len(scene.entities), len(scene.agent_indices)
    angles = np.linspace(0, 3, n_frames)[:, None] * np.ones(n)
    return Frames(pos, np.zeros_like(pos), angles, np.zeros((n_frames, n)), np.full((n_frames, m), -1))


@pytest.fixture(scope="module")
def scene():
    return default_scene()


@pytest.fixture(scope="module")
def clip(scene):
    """A 30-frame (1 s) rollout."""
    actions = np.random.default_rng(3).integers(0, 12, size=(10, 2))
    return rollout(scene, actions, [20.0, 20.0])


@pytest.fixture(scope="module")
def clip_images(scene, clip):
    return render_frames(scene, clip, fps=FPS, size=SIZE)


# -- images ----------------------------------------------------------------------------------------------------

def test_images_shape_dtype(clip, clip_images):
    assert clip_images.dtype == np.uint8
    assert clip_images.shape == (len(clip.positions), SIZE, SIZE, 3)


@pytest.mark.parametrize("width,height", [(40.0, 20.0), (20.0, 30.0)])
def test_non_square_room_keeps_aspect_and_even_size(width, height):
    scene = make_scene("empty", positions=((6.0, 10.0), (14.0, 10.0), (10.0, 4.0)), width=width, height=height)
    images = render_frames(scene, still(scene), fps=FPS, size=301)
    _, h, w, _ = images.shape
    assert h % 2 == 0 and w % 2 == 0
    assert max(h, w) == 300  # the longer side is `size`, rounded down to even
    assert h / w == pytest.approx(height / width, rel=0.1)


def test_entity_centres_have_their_colour(scene, clip, clip_images):
    for f in (0, len(clip_images) - 1):
        for i, ent in enumerate(scene.entities):
            assert np.array_equal(pixel(scene, clip_images[f], clip.positions[f, i]), rgb(ent.colour)), ent.name


def test_landmarks_are_tinted_with_their_colour(scene):
    image = render_frames(scene, still(scene), fps=FPS, size=SIZE)[0]
    white = np.full(3, 255.0)
    for lm in scene.landmarks:
        corner = np.array(lm.lower) + 0.25 * (np.array(lm.upper) - np.array(lm.lower))
        value = pixel(scene, image, corner)
        direction = rgb(lm.colour) - white
        share = float((value - white) @ direction / (direction @ direction))
        assert 0.2 < share < 0.8, (lm.name, value)  # light: between white and the full colour
        assert np.abs(white + share * direction - value).max() <= 3, (lm.name, value)  # and of its hue


def test_walls_are_dark_and_floor_white(scene):
    image = render_frames(scene, still(scene), fps=FPS, size=SIZE, labels=False)[0]
    for point in [(10.0, 0.0), (0.0, 10.0), (20.0, 13.0), (10.0, 15.5), (10.0, 5.0), (10.0, 14.0)]:
        assert pixel(scene, image, point).max() < 100, point  # outer walls and both inner-wall pieces
    for point in [(10.0, 18.5), (12.0, 12.0)]:  # the door gap and open floor
        assert np.array_equal(pixel(scene, image, point), [255, 255, 255]), point


def bar_fill(image: np.ndarray, layout) -> int:
    row = image[layout.height - layout.bar_height // 2].astype(int)
    return int(np.sum((row[:, 2] - row[:, 0]) > 60))  # the fill is blue; the track grey


def test_time_bar_advances(scene, clip_images):
    layout = frame_layout(scene, SIZE)
    first, last = bar_fill(clip_images[0], layout), bar_fill(clip_images[-1], layout)
    assert first < last
    assert last > 0.7 * layout.width  # full at the end
    fills = [bar_fill(im, layout) for im in clip_images]
    assert fills == sorted(fills)


def test_no_time_bar_uses_the_whole_image(scene):
    with_bar, without = frame_layout(scene, SIZE), frame_layout(scene, SIZE, time_bar=False)
    assert without.bar_height == 0 and with_bar.bar_height > 0
    assert without.scale > with_bar.scale
    image = render_frames(scene, still(scene), fps=FPS, size=SIZE, time_bar=False)[0]
    assert bar_fill(image, with_bar) == 0


def test_attachment_line_is_drawn_when_attached(scene):
    agent, ball = 0, 2
    positions = [(6.0, 10.0), (15.0, 8.0), (9.5, 10.0)]  # a clear gap between orange and the ball
    held = render_frames(scene, still(scene, positions, attached=[ball, -1]), fps=FPS, size=SIZE)[0]
    free = render_frames(scene, still(scene, positions, attached=[-1, -1]), fps=FPS, size=SIZE)[0]
    r_a, r_b = scene.entities[agent].radius, scene.entities[ball].radius
    gap_mid = ((6.0 + r_a + 9.5 - r_b) / 2, 10.0)
    assert np.array_equal(pixel(scene, free, gap_mid), [255, 255, 255])
    assert pixel(scene, held, gap_mid).max() < 100
    # the bodies' centres keep their colour
    for i, p in ((agent, positions[0]), (ball, positions[2])):
        assert np.array_equal(pixel(scene, held, p), rgb(scene.entities[i].colour))


def test_heading_line_shows_rotation_and_agents_have_an_eye(scene):
    size, ball, orange = 480, 2, 0
    east = render_frames(scene, still(scene, angles=[0.0, 0.0, 0.0]), fps=FPS, size=size)[0]
    west = render_frames(scene, still(scene, angles=[math.pi, math.pi, math.pi]), fps=FPS, size=size)[0]
    bx, by = scene.entities[ball].position
    tip = (bx + 0.75 * scene.entities[ball].radius, by)
    assert pixel(scene, east, tip, size=size).max() < 100  # the heading tick points east
    assert np.array_equal(pixel(scene, west, tip, size=size), rgb(scene.entities[ball].colour))  # ... now west

    def brightest_on_heading(i):
        (x, y), r = scene.entities[i].position, scene.entities[i].radius
        return max(pixel(scene, east, (x + t * r, y), size=size).min() for t in np.linspace(0.3, 0.85, 23))

    assert brightest_on_heading(orange) > 220  # agents: a white eye on the heading
    assert brightest_on_heading(ball) < 150  # objects: none


def test_trails_fade_behind_moving_entities(scene):
    frames = moving(scene)
    last = len(frames.positions) - 1
    with_trails = render_frames(scene, frames, fps=FPS, size=SIZE, trails=1.0, frame_indices=[last])[0]
    without = render_frames(scene, frames, fps=FPS, size=SIZE, frame_indices=[last])[0]
    ox, oy = frames.positions[last, 0]
    behind = (ox - 2.0, oy)  # on orange's path, clear of its body
    assert np.array_equal(pixel(scene, without, behind), [255, 255, 255])
    value = pixel(scene, with_trails, behind)
    assert not np.array_equal(value, [255, 255, 255])
    assert value[0] > value[2]  # orange-ish, not a neutral grey


def test_frame_indices_and_incremental_drawing_match_fresh_renders(scene):
    frames = moving(scene)
    everything = render_frames(scene, frames, fps=FPS, size=SIZE, trails=0.5)
    for f in (0, 7, len(everything) - 1):
        alone = render_frames(scene, frames, fps=FPS, size=SIZE, trails=0.5, frame_indices=[f])[0]
        assert np.array_equal(alone, everything[f]), f
    subset = render_frames(scene, frames, fps=FPS, size=SIZE, trails=0.5, frame_indices=[3, 1])
    assert np.array_equal(subset, everything[[3, 1]])


def test_fast_path_without_supersampling(scene, clip):
    images = render_frames(scene, clip, fps=FPS, size=SIZE, supersample=1)
    assert images.shape == (len(clip.positions), SIZE, SIZE, 3)
    assert np.array_equal(pixel(scene, images[-1], clip.positions[-1, 2]), rgb(scene.entities[2].colour))


def test_bad_arguments_raise(scene, clip):
    with pytest.raises(ValueError, match=r"frame index 30 is out of range; valid indices are 0\.\.29"):
        render_frames(scene, clip, fps=FPS, frame_indices=[0, 30])
    with pytest.raises(ValueError, match=r"frame index -1 is out of range"):
        render_frames(scene, clip, fps=FPS, frame_indices=[-1])
    with pytest.raises(ValueError, match="fps"):
        render_frames(scene, clip, fps=0.0)
    with pytest.raises(ValueError, match="trails"):
        render_frames(scene, clip, fps=FPS, trails=-1.0)
    with pytest.raises(ValueError, match="positions"):
        render_frames(scene, clip._replace(positions=clip.positions[:, :2]), fps=FPS)


def test_default_keyframe_indices():
    assert default_keyframe_indices(300) == [0, 100, 199, 299]
    assert default_keyframe_indices(300, 2) == [0, 299]
    assert default_keyframe_indices(300, 1) == [299]
    assert default_keyframe_indices(2, 4) == [0, 1]
    assert default_keyframe_indices(1) == [0]


# -- files ---------------------------------------------------------------------------------------------------------

def read_mp4(path: Path) -> tuple[int, tuple[int, int], np.ndarray]:
    with iio.get_reader(str(path), format="FFMPEG") as reader:
        size = tuple(reader.get_meta_data()["size"])
        frames = [frame for frame in reader]
    return len(frames), size, frames[0]


def test_mp4_frame_count_size_and_content(tmp_path, clip_images):
    path = tmp_path / "clip.mp4"
    write_video(path, clip_images, fps=FPS)
    count, size, first = read_mp4(path)
    assert count == len(clip_images)
    assert size == (SIZE, SIZE)
    assert np.abs(first.astype(int) - clip_images[0].astype(int)).mean() < 4
    assert [p.name for p in tmp_path.iterdir()] == ["clip.mp4"]  # no temp file left behind


def test_mp4_keeps_sizes_that_are_not_multiples_of_16(tmp_path):
    images = np.full((5, 90, 122, 3), 200, dtype=np.uint8)
    path = tmp_path / "odd.mp4"
    write_video(path, images, fps=10.0)
    count, size, _ = read_mp4(path)
    assert (count, size) == (5, (122, 90))
    with pytest.raises(ValueError, match="even"):
        write_video(tmp_path / "x.mp4", np.zeros((2, 91, 122, 3), np.uint8), fps=10.0)


def test_full_length_video_300_frames(tmp_path, scene):
    """The one long test: 100 decisions = 300 frames = 10 s at 30 fps, rendered at 480 and encoded."""
    actions = np.random.default_rng(0).integers(0, 12, size=(100, 2))
    frames = rollout(scene, actions, [20.0, 20.0])
    images = render_frames(scene, frames, fps=FPS, size=480, trails=1.0)
    assert images.shape == (300, 480, 480, 3)
    path = tmp_path / "full.mp4"
    write_video(path, images, fps=FPS)
    count, size, _ = read_mp4(path)
    assert count == 300
    assert size == (480, 480)


def test_gif_is_subsampled_to_at_most_15_fps(tmp_path, clip_images):
    path = tmp_path / "clip.gif"
    write_video(path, clip_images, fps=FPS)  # 30 frames at 30 fps -> every 2nd frame at 15 fps
    with Image.open(path) as gif:
        assert gif.size == (SIZE, SIZE)
        assert gif.n_frames == math.ceil(len(clip_images) / 2)
        assert gif.info["duration"] == pytest.approx(1000 * 2 / FPS, abs=10)
    slow = tmp_path / "slow.gif"
    write_video(slow, clip_images[:10], fps=10.0)  # already <= 15 fps: every frame kept
    with Image.open(slow) as gif:
        assert gif.n_frames == 10


def test_unsupported_suffixes_raise(tmp_path, scene, clip, clip_images):
    with pytest.raises(ValueError, match=r"unsupported video format '\.avi'; use \.mp4 or \.gif"):
        write_video(tmp_path / "clip.avi", clip_images, fps=FPS)
    with pytest.raises(ValueError, match=r"unsupported video format ''; use \.mp4 or \.gif"):
        write_video(tmp_path / "clip", clip_images, fps=FPS)
    with pytest.raises(ValueError, match=r"\.jpg.*use \.png"):
        save_keyframes(tmp_path / "keys.jpg", scene, clip, fps=FPS, frame_indices=[0])
    assert list(tmp_path.iterdir()) == []


@pytest.mark.parametrize("suffix", [".mp4", ".gif"])
@pytest.mark.parametrize("bad", ["float", "gray", "empty", "list"])
def test_bad_images_leave_an_existing_file_untouched(tmp_path, suffix, bad):
    images = {
        "float": np.zeros((3, 32, 32, 3), dtype=np.float32),
        "gray": np.zeros((3, 32, 32), dtype=np.uint8),
        "empty": np.zeros((0, 32, 32, 3), dtype=np.uint8),
        "list": [np.zeros((32, 32, 3), dtype=np.uint8)],
    }[bad]
    path = tmp_path / f"old{suffix}"
    path.write_bytes(b"an earlier video")
    with pytest.raises(ValueError, match="images"):
        write_video(path, images, fps=FPS)
    assert path.read_bytes() == b"an earlier video"
    assert [p.name for p in tmp_path.iterdir()] == [path.name]


def test_failed_encode_leaves_an_existing_file_untouched(tmp_path, monkeypatch, clip_images):
    def broken(tmp, images, fps):
        Path(tmp).write_bytes(b"half a video")
        raise RuntimeError("encoder died")

    monkeypatch.setattr(render, "_write_mp4", broken)
    path = tmp_path / "old.mp4"
    path.write_bytes(b"an earlier video")
    with pytest.raises(RuntimeError, match="encoder died"):
        write_video(path, clip_images, fps=FPS)
    assert path.read_bytes() == b"an earlier video"
    assert [p.name for p in tmp_path.iterdir()] == ["old.mp4"]


def test_keyframe_montage(tmp_path, scene, clip):
    path = tmp_path / "keys.png"
    save_keyframes(path, scene, clip, fps=FPS, frame_indices=[0, 10, 20, 25, 29], size=160, columns=3)
    with Image.open(path) as sheet:
        w, h = sheet.size
        image = np.asarray(sheet.convert("RGB"))
    assert 3 * 160 < w < 3 * 160 + 60  # three tiles a row
    assert 2 * 160 < h < 2 * 160 + 100  # two rows, with captions
    tile = frame_layout(scene, 160, time_bar=False)
    caption = image[tile.height + 6: tile.height + 18, : tile.width]
    assert caption.min() < 100  # the first tile's caption ("t = 0.0 s") is written under it
    default = tmp_path / "default.png"
    save_keyframes(default, scene, clip, fps=FPS, frame_indices=default_keyframe_indices(len(clip.positions)))
    with Image.open(default) as sheet:
        assert sheet.size[0] > 4 * 320 > sheet.size[1]  # four in a row


def test_keyframe_indices_out_of_range(tmp_path, scene, clip):
    path = tmp_path / "keys.png"
    path.write_bytes(b"old")
    with pytest.raises(ValueError, match=r"frame index 30 is out of range; valid indices are 0\.\.29"):
        save_keyframes(path, scene, clip, fps=FPS, frame_indices=[0, 30])
    with pytest.raises(ValueError, match="empty"):
        save_keyframes(path, scene, clip, fps=FPS, frame_indices=[])
    assert path.read_bytes() == b"old"
