"""Rendering Flatland stimuli: RGB frames, videos a person can watch (.mp4, .gif) and key-frame PNG montages.

:func:`render_frames` turns a scene and its recorded :class:`~physics.world.Frames` into uint8 RGB images of
shape (F, H, W, 3). The picture, drawn with Pillow at ``supersample`` x the output resolution and box-filtered
down (antialiasing):

* a white floor with the four landmarks as pastel squares (their colour blended 45 % into the floor), named;
* outer and inner walls as dark grey capsules of thickness ``2 * scene.wall_radius``, the physics' shape;
* entities as filled circles in their colour with a dark outline and a heading tick along their angle;
  agents have a thicker outline and a white eye on the heading, objects a thin outline and no eye;
* a dark bar joining each agent to the entity it holds (``frames.attached``), drawn over both bodies;
* optional fading motion trails (``trails`` seconds of history), name labels and a time bar along the bottom.

Name labels go below their entity, or, when that spot would overlap a label already placed or a landmark's name,
leave the room or cover a body or an inner wall, in the first free spot of: above, right, left and the four
diagonals (entities in scene order; when no spot is free, the one sharing the least area with other labels, then
covering the fewest bodies and walls). So the labels of touching entities do not overlap (:func:`label_boxes`
says where they go).

Palettes (``palette``): ``"scene"`` draws the colours the scene names; ``"colour-blind"`` those of
:func:`people_palette`, for videos shown to people: Okabe & Ito's (2008) colours, told apart under the common
colour-vision deficiencies. The landmarks keep their names (red, green, blue, yellow: the goal labels name them),
drawn vermillion, bluish green, blue and yellow; the two agents are reddish purple ("pink") and sky blue ("light
blue"), unlike the landmarks and each other; objects are a darker-than-mid grey. Whatever the palette, agents
differ from objects by their thick outline and eye. Render for people with ``labels=False``: the labels show the
scene's entity names, which the default scene takes from its own colours ("orange", "purple").

Geometry: the image has the room's aspect ratio with its longer side ``size`` pixels (an odd size is
rounded down, the shorter side to the nearest even number, for H.264), so a square room gives
``size x size``. The room (plus a margin for the wall thickness) is fitted above the time bar and
centred; y points up in the world and down in the image. :func:`pixel_coordinates` maps world points to
image pixels with the same layout.

Time: frame ``f`` is shown at time ``(f + 1) / fps`` seconds, as :func:`physics.world.rollout` records its
first frame one frame period after the start; the time bar fills in proportion ``(f + 1) / F``.

:func:`write_video` writes H.264/yuv420p ``.mp4`` files (imageio + imageio-ffmpeg) or ``.gif`` files
(Pillow; subsampled to at most 15 fps), atomically. :func:`save_keyframes` writes a PNG montage of chosen
frames, each captioned with its time.

Speed: the static background is drawn once; per frame only the regions drawn into are restored and
re-downsampled. A 300-frame 480 x 480 clip with trails renders in ~0.4 s (1.3 ms/frame) and encodes to
.mp4 in ~0.7 s on a 2-CPU x86-64 VM (``benchmarks/bench_render.py``); ``supersample=1`` is a faster path.
"""

from __future__ import annotations

import math
import os
import secrets
from functools import lru_cache
from pathlib import Path
from types import MappingProxyType
from typing import Mapping, NamedTuple, Sequence

import numpy as np
from PIL import Image, ImageColor, ImageDraw, ImageFont

from flatland_ppl.errors import SettingsError

from .scene import SceneSpec
from .world import Frames

__all__ = [
    "GIF_MAX_FPS", "PALETTES", "Layout", "PeoplePalette", "default_keyframe_indices", "frame_layout", "frame_time",
    "label_boxes", "landmark_tint", "palette_colours", "people_palette", "pixel_coordinates", "render_frames", "save_keyframes",
    "write_video",
]

#: GIFs are subsampled to at most this frame rate (every k-th frame, k = ceil(fps / GIF_MAX_FPS)).
GIF_MAX_FPS = 15.0

_FLOOR = (255, 255, 255)
_MARGIN = (238, 238, 238)
_WALL = (64, 64, 64)
_OUTLINE = (38, 38, 38)
_LINK = (40, 40, 40)
_TEXT = (30, 30, 30)
_EYE = (255, 255, 255)
_BAR_TRACK = (214, 214, 214)
_BAR_FILL = (66, 110, 190)
_LANDMARK_ALPHA = 0.45  # share of a landmark's colour in its pastel tint
_TRAIL_ALPHA = (0.12, 0.8)  # share of an entity's colour at the oldest and newest end of its trail
_TRAIL_LEVELS = 8  # fade levels of a trail (one polyline per level)


#: The palettes of :func:`render_frames`: the scene's own colours, or :func:`people_palette`'s.
PALETTES = ("scene", "colour-blind")


class PeoplePalette(NamedTuple):
    """The colour-blind-safe colours of videos shown to people (``palette="colour-blind"``), as ``#rrggbb``."""

    landmarks: Mapping[str, str]  # landmark name (red, green, blue, yellow) -> its colour
    agents: tuple[tuple[str, str], ...]  # per agent slot (the scene's first, second agent): (colour, plain name)
    object: str  # the colour of every object


_PEOPLE = PeoplePalette(
    landmarks=MappingProxyType({"red": "#D55E00", "green": "#009E73", "blue": "#0072B2", "yellow": "#F0E442"}),
    agents=(("#CC79A7", "pink"), ("#56B4E9", "light blue")),
    # mid grey (#808080) is hard to tell from the pink under deuteranopia (CIE76 Delta E 10 in Machado et al.'s
    # 2009 simulation); this darker grey is not (26), nor from anything else (tests/physics/test_render_people.py)
    object="#595959",
)


def people_palette() -> PeoplePalette:
    """The colours of ``palette="colour-blind"`` (Okabe & Ito 2008): landmark name -> colour (vermillion, bluish
    green, blue, yellow for red, green, blue, yellow), agent slot -> (colour, the plain-English name to call the
    agent by: "pink", "light blue"), and the objects' grey. For anything shown beside the videos (e.g. a
    response form's colour swatches)."""
    return _PEOPLE


def landmark_tint(colour: str) -> str:
    """The ``#rrggbb`` a landmark of ``colour`` is drawn in (its pastel tint on the floor), for swatches beside a
    video that match what the video shows."""
    return "#{:02x}{:02x}{:02x}".format(*_blend(_rgb(colour), _FLOOR, _LANDMARK_ALPHA))


def palette_colours(scene: SceneSpec, palette: str = "scene") -> tuple[tuple[str, ...], tuple[str, ...]]:
    """The colours ``palette`` gives the scene's landmarks and entities: (one per landmark, one per entity).

    ``"colour-blind"`` needs landmarks named red, green, blue or yellow and at most two agents (one-line
    ``SettingsError`` otherwise)."""
    if palette not in PALETTES:
        raise SettingsError(f"unknown palette {palette!r}; choose one of: {', '.join(PALETTES)}")
    if palette == "scene":
        return tuple(lm.colour for lm in scene.landmarks), tuple(e.colour for e in scene.entities)
    people = _PEOPLE
    for lm in scene.landmarks:
        if lm.name not in people.landmarks:
            raise SettingsError(f"palette 'colour-blind' colours the landmarks {', '.join(people.landmarks)}; this "
                                f"scene has a landmark {lm.name!r} (render it with the scene palette)")
    agents = scene.agent_indices
    if len(agents) > len(people.agents):
        raise SettingsError(f"palette 'colour-blind' has colours for {len(people.agents)} agents; this scene has "
                            f"{len(agents)} (render it with the scene palette)")
    slot = {index: k for k, index in enumerate(agents)}
    entities = tuple(people.agents[slot[i]][0] if i in slot else people.object for i in range(len(scene.entities)))
    return tuple(people.landmarks[lm.name] for lm in scene.landmarks), entities


def _rgb(colour: str) -> tuple[int, int, int]:
    return ImageColor.getrgb(colour)[:3]


def _blend(colour, base, alpha: float) -> tuple[int, int, int]:
    """``alpha`` of ``colour`` over ``base``."""
    return tuple(int(round(alpha * c + (1.0 - alpha) * b)) for c, b in zip(colour, base))


def _even(value: float) -> int:
    """The nearest even integer >= 2 (halves round up)."""
    return max(2, 2 * int(math.floor(value / 2.0 + 0.5)))


@lru_cache(maxsize=64)
def _font(size: int) -> ImageFont.FreeTypeFont | ImageFont.ImageFont:
    return ImageFont.load_default(size=max(6, int(size)))


class Layout(NamedTuple):
    """Where the room sits in an output image (output pixels, before supersampling)."""

    width: int  # image width W
    height: int  # image height H
    scale: float  # pixels per world unit
    left: float  # x pixel of world x = 0
    top: float  # y pixel of world y = scene.height
    bar_height: int  # height of the time-bar band at the bottom (0 without it)


def frame_layout(scene: SceneSpec, size: int = 480, *, time_bar: bool = True) -> Layout:
    """The image size and room placement used by :func:`render_frames` for ``scene``."""
    if isinstance(size, bool) or not isinstance(size, (int, np.integer)) or size < 32:
        raise SettingsError(f"size must be an integer >= 32 pixels, got {size!r}")
    pad = 1.5 * scene.wall_radius
    span_w, span_h = scene.width + 2 * pad, scene.height + 2 * pad
    long_side = int(size) - int(size) % 2
    if span_w >= span_h:
        width, height = long_side, _even(long_side * span_h / span_w)
    else:
        width, height = _even(long_side * span_w / span_h), long_side
    bar = _even(max(14.0, 0.05 * max(width, height))) if time_bar else 0
    if bar and height - bar < 16:  # very wide rooms: grow the image to fit the bar
        height = _even(height + bar)
    scale = min(width / span_w, (height - bar) / span_h)
    left = (width - scene.width * scale) / 2.0
    top = ((height - bar) - scene.height * scale) / 2.0
    return Layout(width, height, float(scale), float(left), float(top), bar)


def pixel_coordinates(scene: SceneSpec, points, *, size: int = 480, time_bar: bool = True) -> np.ndarray:
    """Image (column, row) coordinates of world points ``(..., 2)``; pixel index = floor of each value."""
    lay = frame_layout(scene, size, time_bar=time_bar)
    pts = np.asarray(points, dtype=float)
    out = np.empty_like(pts)
    out[..., 0] = lay.left + pts[..., 0] * lay.scale
    out[..., 1] = lay.top + (scene.height - pts[..., 1]) * lay.scale
    return out


def frame_time(frame: int, fps: float) -> float:
    """Seconds since the start at which recorded frame ``frame`` is shown: ``(frame + 1) / fps``."""
    return (frame + 1) / fps


def default_keyframe_indices(n_frames: int, count: int = 4) -> list[int]:
    """``count`` evenly spaced frame indices from the first to the last frame (fewer if the clip is short)."""
    if n_frames < 1:
        raise SettingsError(f"n_frames must be >= 1, got {n_frames}")
    if count < 1:
        raise SettingsError(f"count must be >= 1, got {count}")
    if count == 1:
        return [n_frames - 1]
    idx = np.round(np.linspace(0, n_frames - 1, min(count, n_frames))).astype(int)
    return sorted(set(idx.tolist()))


# -- validation ---------------------------------------------------------------------------------------------------

def _check_frames(scene: SceneSpec, frames: Frames) -> int:
    n, m = len(scene.entities), len(scene.agent_indices)
    pos = np.asarray(frames.positions)
    if pos.ndim != 3 or pos.shape[1:] != (n, 2) or pos.shape[0] < 1:
        raise SettingsError(f"frames.positions must have shape (F >= 1, {n}, 2) for this scene, got {pos.shape}")
    n_frames = pos.shape[0]
    ang = np.asarray(frames.angles)
    if ang.shape != (n_frames, n):
        raise SettingsError(f"frames.angles must have shape ({n_frames}, {n}), got {ang.shape}")
    att = np.asarray(frames.attached)
    if att.shape != (n_frames, m):
        raise SettingsError(f"frames.attached must have shape ({n_frames}, {m}), got {att.shape}")
    if not np.all(np.isfinite(pos)):
        raise SettingsError("frames.positions contains non-finite values")
    return n_frames


def _check_indices(frame_indices, n_frames: int) -> list[int]:
    if frame_indices is None:
        return list(range(n_frames))
    out = []
    for i in frame_indices:
        if isinstance(i, bool) or not isinstance(i, (int, np.integer)):
            raise SettingsError(f"frame index {i!r} is not an integer")
        if not 0 <= int(i) < n_frames:
            raise SettingsError(f"frame index {int(i)} is out of range; valid indices are 0..{n_frames - 1}")
        out.append(int(i))
    if not out:
        raise SettingsError("frame_indices is empty; give at least one frame index")
    return out


def _check_fps(fps: float) -> float:
    if isinstance(fps, bool) or not isinstance(fps, (int, float, np.integer, np.floating)) \
            or not math.isfinite(fps) or fps <= 0:
        raise SettingsError(f"fps must be a positive finite number, got {fps!r}")
    return float(fps)


def _check_images(images) -> np.ndarray:
    if not isinstance(images, np.ndarray):
        raise SettingsError(f"images must be a numpy array, got {type(images).__name__}")
    if images.dtype != np.uint8:
        raise SettingsError(f"images must have dtype uint8, got {images.dtype}")
    if images.ndim != 4 or images.shape[-1] != 3 or min(images.shape[:3]) < 1:
        raise SettingsError(f"images must have shape (F >= 1, H, W, 3), got {images.shape}")
    return images


# -- drawing ------------------------------------------------------------------------------------------------------

def _overlap_area(a, b) -> float:
    """The area two boxes (x0, y0, x1, y1) share (0 when they only touch)."""
    return max(0.0, min(a[2], b[2]) - max(a[0], b[0])) * max(0.0, min(a[3], b[3]) - max(a[1], b[1]))


def _point_box_distance(p, box) -> float:
    dx = max(box[0] - p[0], 0.0, p[0] - box[2])
    dy = max(box[1] - p[1], 0.0, p[1] - box[3])
    return math.hypot(dx, dy)


def _circle_meets_box(centre, radius: float, box) -> bool:
    return _point_box_distance(centre, box) < radius


def _point_segment_distance(c, p, q) -> float:
    vx, vy = q[0] - p[0], q[1] - p[1]
    length2 = vx * vx + vy * vy
    t = 0.0 if length2 == 0 else min(1.0, max(0.0, ((c[0] - p[0]) * vx + (c[1] - p[1]) * vy) / length2))
    return math.hypot(c[0] - p[0] - t * vx, c[1] - p[1] - t * vy)


def _segment_crosses_box(p, q, box) -> bool:
    """Whether segment pq meets the box (Liang-Barsky clipping)."""
    t0, t1 = 0.0, 1.0
    dx, dy = q[0] - p[0], q[1] - p[1]
    for step, gap in ((-dx, p[0] - box[0]), (dx, box[2] - p[0]), (-dy, p[1] - box[1]), (dy, box[3] - p[1])):
        if step == 0:
            if gap < 0:
                return False
            continue
        t = gap / step
        if step < 0:
            t0 = max(t0, t)
        else:
            t1 = min(t1, t)
        if t0 > t1:
            return False
    return True


def _capsule_meets_box(p, q, radius: float, box) -> bool:
    """Whether the capsule of ``radius`` around segment pq meets the box: the distance between two convex shapes
    that do not intersect is reached at a vertex of one of them."""
    if _segment_crosses_box(p, q, box):
        return True
    corners = ((box[0], box[1]), (box[2], box[1]), (box[0], box[3]), (box[2], box[3]))
    distance = min(min(_point_box_distance(p, box), _point_box_distance(q, box)),
                   min(_point_segment_distance(c, p, q) for c in corners))
    return distance < radius


class _Painter:
    """Static background and per-frame drawing for one scene at one size (coordinates at supersampled scale)."""

    def __init__(self, scene: SceneSpec, size: int, *, time_bar: bool, labels: bool, supersample: int,
                 palette: str = "scene"):
        self.scene = scene
        self.lay = lay = frame_layout(scene, size, time_bar=time_bar)
        self.ss = ss = supersample
        self.k = lay.scale * ss  # supersampled pixels per world unit
        self.labels = labels
        landmark_colours, entity_colours = palette_colours(scene, palette)
        self.landmark_colours = [_rgb(c) for c in landmark_colours]
        self.colours = [_rgb(c) for c in entity_colours]
        self.radii = [e.radius * self.k for e in scene.entities]
        self.is_agent = [e.kind == "agent" for e in scene.entities]
        self.thin = max(1.0, 0.07 * lay.scale) * ss
        self.thick = max(2.0, 0.15 * lay.scale) * ss
        self.label_font = _font(max(9.0, 0.6 * lay.scale) * ss)
        self._label_sprites = [self._sprite(e.name, self.label_font) for e in scene.entities] if labels else []
        self._bar = None
        self._time_sprites: dict[str, Image.Image] = {}
        if time_bar:
            W, H, bar = lay.width * ss, lay.height * ss, lay.bar_height * ss
            self.bar_font = _font(0.55 * bar)
            text_w = self.bar_font.getbbox("000.0 s")[2]
            pad = 0.4 * bar
            x0, x1 = pad, W - 2 * pad - text_w
            y_mid = H - bar / 2.0
            self._bar = (x0, y_mid - 0.18 * bar, x1, y_mid + 0.18 * bar, W - pad, y_mid)
        (x0, y1), (x1, y0) = self.to_px(np.array([[0.0, 0.0], [scene.width, scene.height]]))
        inset = scene.wall_radius * self.k
        self.room = (x0 + inset, y0 + inset, x1 - inset, y1 - inset)  # the floor inside the walls
        # inner walls as (start, end) in pixels, with the capsules' radius: labels avoid covering them
        self._inner_walls = [self.to_px(np.array([w.start, w.end], dtype=float)).tolist() for w in scene.walls]
        self._landmark_labels: list[tuple[float, float, float, float]] = []  # the landmarks' names (background)
        self.background = self._background()

    def to_px(self, points: np.ndarray) -> np.ndarray:
        lay, ss = self.lay, self.ss
        out = np.empty(points.shape, dtype=float)
        out[..., 0] = (lay.left + points[..., 0] * lay.scale) * ss
        out[..., 1] = (lay.top + (self.scene.height - points[..., 1]) * lay.scale) * ss
        return out

    def _sprite(self, text: str, font) -> Image.Image:
        """``text`` in dark ink with a white halo, as an RGBA image to paste."""
        stroke = max(1, self.ss)
        box = font.getbbox(text, stroke_width=stroke)
        img = Image.new("RGBA", (box[2] - box[0] + 2, box[3] - box[1] + 2), (255, 255, 255, 0))
        ImageDraw.Draw(img).text((1 - box[0], 1 - box[1]), text, font=font, fill=_TEXT + (255,),
                                 stroke_width=stroke, stroke_fill=(255, 255, 255, 255))
        return img

    def _background(self) -> Image.Image:
        scene, lay, ss, k = self.scene, self.lay, self.ss, self.k
        img = Image.new("RGB", (lay.width * ss, lay.height * ss), _MARGIN)
        draw = ImageDraw.Draw(img)
        (x0, y1), (x1, y0) = self.to_px(np.array([[0.0, 0.0], [scene.width, scene.height]]))
        draw.rectangle([x0, y0, x1, y1], fill=_FLOOR)
        name_font = _font(max(9.0, 0.75 * lay.scale) * ss)
        for lm, colour in zip(scene.landmarks, self.landmark_colours):
            (a0, b1), (a1, b0) = self.to_px(np.array([lm.lower, lm.upper], dtype=float))
            draw.rectangle([a0, b0, a1, b1], fill=_blend(colour, _FLOOR, _LANDMARK_ALPHA))
            if self.labels:
                ink = _blend(colour, (0, 0, 0), 0.55)
                at = ((a0 + a1) / 2, (b0 + b1) / 2)
                draw.text(at, lm.name, font=name_font, fill=ink, anchor="mm")
                self._landmark_labels.append(tuple(map(float, draw.textbbox(at, lm.name, font=name_font,
                                                                            anchor="mm"))))
        r = scene.wall_radius * k
        for wall in scene.all_walls():
            (p, q) = self.to_px(np.array([wall.start, wall.end], dtype=float)).tolist()
            length = math.dist(p, q)
            if length > 0:  # the capsule's body as a polygon (a wide line's pixels depend on its direction)
                nx, ny = -(q[1] - p[1]) / length * r, (q[0] - p[0]) / length * r
                draw.polygon([(p[0] + nx, p[1] + ny), (q[0] + nx, q[1] + ny), (q[0] - nx, q[1] - ny),
                              (p[0] - nx, p[1] - ny)], fill=_WALL)
            for c in (p, q):
                draw.ellipse([c[0] - r, c[1] - r, c[0] + r, c[1] + r], fill=_WALL)
        if self._bar is not None:
            bx0, by0, bx1, by1, _, _ = self._bar
            draw.rectangle([bx0, by0, bx1, by1], fill=_BAR_TRACK)
        return img

    def draw(self, img: Image.Image, f: int, px: list, angles: np.ndarray, attached: np.ndarray,
             trail_frames: int, n_frames: int, fps: float) -> list[tuple[float, float, float, float]]:
        """Draw frame ``f`` over the background in ``img``; return the boxes drawn into (x0, y0, x1, y1).

        ``px`` holds the supersampled positions of all frames (trails need the history).
        """
        draw = ImageDraw.Draw(img)
        scene = self.scene
        n = len(scene.entities)
        here = px[f]
        boxes = []
        # trails, oldest (palest) first, one polyline per fade level
        if trail_frames > 0 and f > 0:
            start = max(0, f - trail_frames)
            width = max(2, int(round(0.16 * self.k)))
            lo, hi = _TRAIL_ALPHA
            for i in range(n):
                pts = [px[j][i] for j in range(start, f + 1)]
                m = len(pts) - 1  # segments
                for level in range(_TRAIL_LEVELS):
                    a = m * level // _TRAIL_LEVELS
                    b = m * (level + 1) // _TRAIL_LEVELS
                    if b <= a:
                        continue
                    age = 1.0 - (f - (start + b)) / trail_frames  # 1 = newest
                    colour = _blend(self.colours[i], _FLOOR, lo + (hi - lo) * age)
                    draw.line(pts[a:b + 1], fill=colour, width=width, joint="curve")
                xs, ys = [q[0] for q in pts], [q[1] for q in pts]
                boxes.append((min(xs) - width, min(ys) - width, max(xs) + width, max(ys) + width))
        # bodies
        for i in range(n):
            x, y = here[i]
            r = self.radii[i]
            agent = self.is_agent[i]
            outline = self.thick if agent else self.thin
            draw.ellipse([x - r, y - r, x + r, y + r], fill=self.colours[i], outline=_OUTLINE,
                         width=max(1, int(round(outline))))
            c, s = math.cos(angles[i]), -math.sin(angles[i])
            draw.line([(x + 0.3 * r * c, y + 0.3 * r * s), (x + 0.92 * r * c, y + 0.92 * r * s)],
                      fill=_OUTLINE, width=max(1, int(round(1.3 * self.thin))))
            if agent:
                ex, ey, er = x + 0.58 * r * c, y + 0.58 * r * s, 0.2 * r
                draw.ellipse([ex - er, ey - er, ex + er, ey + er], fill=_EYE, outline=_OUTLINE,
                             width=max(1, int(round(self.thin))))
                qx, qy, qr = x + 0.64 * r * c, y + 0.64 * r * s, 0.09 * r
                draw.ellipse([qx - qr, qy - qr, qx + qr, qy + qr], fill=_OUTLINE)
            boxes.append((x - r, y - r, x + r, y + r))
        # attachments: a bar from inside the agent to inside the held entity
        link_w = max(3, int(round(0.28 * self.k)))
        for slot, target in enumerate(attached.tolist()):
            i = scene.agent_indices[slot]
            if target < 0 or target == i or target >= n:
                continue
            (ax, ay), (bx, by) = here[i], here[target]
            dx, dy = bx - ax, by - ay
            d = math.hypot(dx, dy)
            if d < 1e-9:
                continue
            ux, uy = dx / d, dy / d
            p = (ax + 0.45 * self.radii[i] * ux, ay + 0.45 * self.radii[i] * uy)
            q = (bx - 0.45 * self.radii[target] * ux, by - 0.45 * self.radii[target] * uy)
            draw.line([p, q], fill=_LINK, width=link_w)
            nub = 0.75 * link_w
            for cx, cy in (p, q):
                draw.ellipse([cx - nub, cy - nub, cx + nub, cy + nub], fill=_LINK)
            boxes.append((min(p[0], q[0]) - link_w, min(p[1], q[1]) - link_w,
                          max(p[0], q[0]) + link_w, max(p[1], q[1]) + link_w))
        # labels: below each entity, or the first spot that covers no other label (see label_positions)
        if self.labels:
            for i, (left, top) in enumerate(self.label_positions(here)):
                sprite = self._label_sprites[i]
                img.paste(sprite, (left, top), sprite)
                boxes.append((left, top, left + sprite.width, top + sprite.height))
        # time bar
        if self._bar is not None:
            bx0, by0, bx1, by1, tx, ty = self._bar
            progress = (f + 1) / n_frames
            draw.rectangle([bx0, by0, bx0 + progress * (bx1 - bx0), by1], fill=_BAR_FILL)
            text = f"{frame_time(f, fps):.1f} s"
            sprite = self._time_sprites.get(text)
            if sprite is None:
                sprite = self._time_sprites[text] = self._sprite(text, self.bar_font)
            img.paste(sprite, (int(round(tx - sprite.width)), int(round(ty - sprite.height / 2))), sprite)
            boxes.append((0, img.height - self.lay.bar_height * self.ss, img.width, img.height))
        return boxes

    def label_positions(self, here) -> list[tuple[int, int]]:
        """The top-left pixel of each entity's label at positions ``here`` (supersampled pixels).

        Entities in scene order; for each, the candidate spots below, above, right, left and on the four
        diagonals (each shifted into the room) are scored by (area shared with the labels already placed and
        the landmarks' names, number of bodies and inner walls it covers, candidate order), and the best taken:
        the first spot that is free of both, or else the least bad. Deterministic, and a few dozen rectangle
        tests a frame.
        """
        rx0, ry0, rx1, ry1 = self.room
        wall_r = self.scene.wall_radius * self.k
        placed = list(self._landmark_labels)
        out = []
        for i, (x, y) in enumerate(here):
            sprite = self._label_sprites[i]
            w, h = sprite.width, sprite.height
            g = self.radii[i] + 0.1 * self.k
            d = 0.72 * g  # the diagonals touch the same circle of radius g at 45 degrees (cos 45 = 0.71)
            candidates = ((x - w / 2, y + g), (x - w / 2, y - g - h), (x + g, y - h / 2), (x - g - w, y - h / 2),
                          (x + d, y + d), (x - d - w, y + d), (x + d, y - d - h), (x - d - w, y - d - h))
            best, best_key = None, None
            for order, (left, top) in enumerate(candidates):
                left = int(round(min(max(left, rx0), rx1 - w)))
                top = int(round(min(max(top, ry0), ry1 - h)))
                box = (left, top, left + w, top + h)
                shared = sum(_overlap_area(box, other) for other in placed)
                covered = sum(_circle_meets_box(c, r, box) for c, r in zip(here, self.radii))
                covered += sum(_capsule_meets_box(p, q, wall_r, box) for p, q in self._inner_walls)
                key = (shared, covered, order)
                if best_key is None or key < best_key:
                    best, best_key = box, key
                if key[:2] == (0, 0):
                    break
            placed.append(best)
            out.append(best[:2])
        return out

    def boxes_to_grid(self, boxes) -> list[tuple[int, int, int, int]]:
        """Integer boxes, grown by a safety margin, aligned to the supersampling grid and clipped."""
        ss, W, H = self.ss, self.lay.width * self.ss, self.lay.height * self.ss
        m = 2 * ss + 2
        out = []
        for x0, y0, x1, y1 in boxes:
            a = max(0, int(math.floor((x0 - m) / ss)) * ss)
            b = max(0, int(math.floor((y0 - m) / ss)) * ss)
            c = min(W, int(math.ceil((x1 + m) / ss)) * ss)
            d = min(H, int(math.ceil((y1 + m) / ss)) * ss)
            if c > a and d > b:
                out.append((a, b, c, d))
        return out


def render_frames(scene: SceneSpec, frames: Frames, *, fps: float, size: int = 480, trails: float = 0.0,
                  time_bar: bool = True, frame_indices: Sequence[int] | None = None, labels: bool = True,
                  supersample: int = 2, palette: str = "scene") -> np.ndarray:
    """Images of ``frames`` (all, or ``frame_indices``), uint8 RGB of shape (len, H, W, 3).

    ``trails`` is the seconds of history drawn behind each entity (0 = none); ``supersample`` is the
    antialiasing factor (1 = fastest, no antialiasing); ``palette`` is one of ``PALETTES`` ("colour-blind":
    :func:`people_palette`). See the module docstring for the picture.
    """
    fps = _check_fps(fps)
    n_frames = _check_frames(scene, frames)
    indices = _check_indices(frame_indices, n_frames)
    if not (math.isfinite(trails) and trails >= 0):
        raise SettingsError(f"trails must be a non-negative number of seconds, got {trails!r}")
    if supersample not in (1, 2, 3, 4):
        raise SettingsError(f"supersample must be 1, 2, 3 or 4, got {supersample!r}")
    painter = _Painter(scene, size, time_bar=time_bar, labels=labels, supersample=supersample, palette=palette)
    px = painter.to_px(np.asarray(frames.positions, dtype=float)).tolist()
    angles = np.asarray(frames.angles, dtype=float)
    attached = np.asarray(frames.attached)
    trail_frames = int(round(trails * fps))
    lay, ss = painter.lay, supersample
    out = np.empty((len(indices), lay.height, lay.width, 3), dtype=np.uint8)
    # Only the regions drawn into change between frames: restore last frame's regions from the background
    # and re-downsample this frame's, instead of copying and downsampling the whole image every frame.
    background = painter.background
    small_background = background.reduce(ss) if ss > 1 else background
    big = background.copy()
    small = small_background.copy() if ss > 1 else big
    dirty: list[tuple[int, int, int, int]] = []
    for k, f in enumerate(indices):
        for box in dirty:
            big.paste(background.crop(box), box[:2])
            if ss > 1:
                sbox = tuple(v // ss for v in box)
                small.paste(small_background.crop(sbox), sbox[:2])
        dirty = painter.boxes_to_grid(painter.draw(big, f, px, angles[f], attached[f], trail_frames, n_frames, fps))
        if ss > 1:
            for box in dirty:
                small.paste(big.crop(box).reduce(ss), (box[0] // ss, box[1] // ss))
        out[k] = np.asarray(small)
    return out


def label_boxes(scene: SceneSpec, positions, *, size: int = 480, time_bar: bool = True,
                supersample: int = 2) -> list[tuple[float, float, float, float]]:
    """Where :func:`render_frames` puts the entities' name labels with the entities at ``positions`` (N, 2):
    one (x0, y0, x1, y1) box per entity, in output pixels (the rows and columns of the image)."""
    if supersample not in (1, 2, 3, 4):
        raise SettingsError(f"supersample must be 1, 2, 3 or 4, got {supersample!r}")
    pos = np.asarray(positions, dtype=float)
    if pos.shape != (len(scene.entities), 2) or not np.all(np.isfinite(pos)):
        raise SettingsError(f"positions must be {len(scene.entities)} finite (x, y) pairs for this scene, got shape "
                            f"{pos.shape}")
    painter = _Painter(scene, size, time_bar=time_bar, labels=True, supersample=supersample)
    out = []
    for (left, top), sprite in zip(painter.label_positions(painter.to_px(pos).tolist()), painter._label_sprites):
        out.append((left / supersample, top / supersample, (left + sprite.width) / supersample,
                    (top + sprite.height) / supersample))
    return out


# -- files --------------------------------------------------------------------------------------------------------

def _temp_path(path: Path) -> Path:
    """An unused hidden name next to ``path`` with the same suffix (ffmpeg picks the container by suffix).

    The file is not created here, so the writer creates it with the usual permissions (not mkstemp's 0600).
    """
    if not path.parent.is_dir():
        raise FileNotFoundError(f"cannot write {path}: directory {path.parent} does not exist")
    while True:
        tmp = path.with_name(f".{path.stem}.{os.getpid()}-{secrets.token_hex(4)}.part{path.suffix}")
        if not tmp.exists():
            return tmp


def _atomic(path: Path, write) -> None:
    """Run ``write(tmp)`` on a temp file next to ``path``, then move it into place; clean up on failure."""
    tmp = _temp_path(path)
    try:
        write(tmp)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise


def _write_mp4(path: Path, images: np.ndarray, fps: float) -> None:
    import imageio.v2 as iio

    writer = iio.get_writer(
        str(path), format="FFMPEG", mode="I", fps=fps, codec="libx264", pixelformat="yuv420p",
        macro_block_size=2, quality=None, ffmpeg_log_level="error",
        output_params=["-preset", "veryfast", "-crf", "22", "-movflags", "+faststart"],
    )
    with writer:
        for image in images:
            writer.append_data(image)


def _write_gif(path: Path, images: np.ndarray, fps: float) -> None:
    step = max(1, math.ceil(fps / GIF_MAX_FPS - 1e-9))
    chosen = images[::step]
    sample = np.concatenate([chosen[0], chosen[len(chosen) // 2], chosen[-1]], axis=0)
    palette = Image.fromarray(sample).quantize(colors=256, method=Image.Quantize.MEDIANCUT)
    pics = [Image.fromarray(im).quantize(palette=palette, dither=Image.Dither.NONE) for im in chosen]
    pics[0].save(path, format="GIF", save_all=True, append_images=pics[1:], duration=1000.0 * step / fps,
                 loop=0, optimize=False)


def write_video(path: str | os.PathLike, images: np.ndarray, *, fps: float) -> None:
    """Write ``images`` (uint8, (F, H, W, 3)) as a video; the format follows the suffix.

    ``.mp4``: H.264 (libx264, yuv420p, preset veryfast, CRF 22) at ``fps``; H and W must be even (as
    :func:`render_frames` makes them) and are kept. ``.gif``: every k-th frame with k = ceil(fps / 15), so
    the GIF runs at fps / k <= 15 frames per second (30 fps -> 15 fps, half the frames) with the same
    duration; one palette for all frames; Pillow merges consecutive identical frames into one longer frame.
    The file is written to a temp file in the same directory and moved into place, so a failed or
    interrupted write never leaves a broken file under ``path`` (an existing file stays untouched).
    """
    path = Path(path)
    suffix = path.suffix.lower()
    if suffix not in (".mp4", ".gif"):
        raise SettingsError(f"unsupported video format '{path.suffix}'; use .mp4 or .gif")
    fps = _check_fps(fps)
    images = _check_images(images)
    if suffix == ".mp4":
        h, w = images.shape[1:3]
        if h % 2 or w % 2:
            raise SettingsError(f"H.264 needs an even width and height, got {w}x{h}")
        _atomic(path, lambda tmp: _write_mp4(tmp, np.ascontiguousarray(images), fps))
    else:
        _atomic(path, lambda tmp: _write_gif(tmp, images, fps))


def save_keyframes(path: str | os.PathLike, scene: SceneSpec, frames: Frames, *, fps: float,
                   frame_indices: Sequence[int], size: int = 320, trails: float = 1.0,
                   columns: int | None = None, labels: bool = True, palette: str = "scene") -> None:
    """Write a PNG montage of the chosen frames, left to right in rows of ``columns`` (default: up to 4),
    each captioned with its time ("t = 2.0 s"), in ``palette`` (as :func:`render_frames`). Written atomically
    like :func:`write_video`."""
    path = Path(path)
    if path.suffix.lower() != ".png":
        raise SettingsError(f"unsupported key-frame format '{path.suffix}'; use .png")
    n_frames = _check_frames(scene, frames)
    indices = _check_indices(frame_indices, n_frames)
    if columns is None:
        columns = min(len(indices), 4)
    if isinstance(columns, bool) or not isinstance(columns, (int, np.integer)) or columns < 1:
        raise SettingsError(f"columns must be a positive integer, got {columns!r}")
    columns = min(int(columns), len(indices))
    tiles = render_frames(scene, frames, fps=fps, size=size, trails=trails, time_bar=False,
                          frame_indices=indices, labels=labels, palette=palette)
    _, th, tw, _ = tiles.shape
    rows = math.ceil(len(indices) / columns)
    gap = max(4, size // 40)
    caption = max(14, int(round(0.08 * th)))
    font = _font(int(round(0.7 * caption)))
    sheet = Image.new("RGB", (gap + columns * (tw + gap), gap + rows * (th + caption + gap)), _FLOOR)
    draw = ImageDraw.Draw(sheet)
    for k, (f, tile) in enumerate(zip(indices, tiles)):
        r, c = divmod(k, columns)
        x, y = gap + c * (tw + gap), gap + r * (th + caption + gap)
        sheet.paste(Image.fromarray(tile), (x, y))
        draw.text((x + tw / 2, y + th + caption / 2), f"t = {frame_time(f, fps):.1f} s", font=font, fill=_TEXT,
                  anchor="mm")
    _atomic(path, lambda tmp: sheet.save(tmp, format="PNG"))
