"""Stimuli unlike the observer: how a generated world, its agents and its recording depart from what GSPI assumes.

A :class:`Mismatch` changes three things, and the stimulus file keeps the *nominal* scene and physics (what an
observer believes), so GSPI meets motion it did not generate:

- the agents: they plan with another action temperature and lapse (``PlannerConfig``) than the generator's;
- the world's physics: each entity's mass scaled by a factor drawn from U(1 - ``mass_spread``, 1 +
  ``mass_spread``), the linear drag *rate* scaled by ``drag_scale`` (a free body keeps ``damping **
  drag_scale`` of its velocity per second), contact friction by ``friction_scale`` and every push by
  ``force_scale`` (the ground truth keeps the nominal strengths: the levels an observer should report);
  the agents plan in the world they live in;
- the recording: each frame taken at a time jittered by up to ``timing_jitter`` frames (positions and
  velocities interpolated linearly between the neighbouring frames), then Gaussian noise of standard
  deviation ``position_noise`` added to every recorded position (left out where it would put an entity into a
  wall or out of the room, which no stimulus file may hold).

Every draw comes from its own stream (``streams``), so the same seed and index give the same scene, minds and,
when the agents and the physics are unchanged, the same episode with or without a recording mismatch.

A world that pushes harder or is heavier than the nominal one can drive a body deeper into a wall than a
recording of the nominal scene may show (``physics.validation``: 0.15 room units); such an episode is drawn
again, the same scene, minds and masses with new choices of the agents and a new recording, and the ground
truth records how many draws were refused (``episode_redraws``, only when there were any).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass, replace

import numpy as np

from flatland_ppl.errors import SceneError, SettingsError
from flatland_ppl.physics import Frames, PhysicsParams, SceneSpec
from flatland_ppl.physics.stimulus import POSITION_TOLERANCE
from flatland_ppl.physics.validation import check_position


@dataclass(frozen=True)
class Mismatch:
    """How a stimulus departs from the observer's model (the defaults: not at all)."""

    action_temperature: float | None = None  # the agents' pi^a temperature (None: the generator's planner)
    lapse: float | None = None  # the agents' lapse rate (None: the generator's planner)
    mass_spread: float = 0.0  # each entity's mass x U(1 - s, 1 + s)
    drag_scale: float = 1.0  # linear drag rate x this
    friction_scale: float = 1.0  # contact friction x this
    force_scale: float = 1.0  # every push x this
    position_noise: float = 0.0  # sd of the noise on recorded positions (room units)
    timing_jitter: float = 0.0  # largest offset of a frame's time, in frames

    def __post_init__(self):
        checks = {
            "action_temperature": self.action_temperature is None or self.action_temperature > 0,
            "lapse": self.lapse is None or 0 <= self.lapse < 1,
            "mass_spread": 0 <= self.mass_spread < 1,
            "drag_scale": self.drag_scale > 0,
            "friction_scale": self.friction_scale >= 0,
            "force_scale": self.force_scale > 0,
            "position_noise": self.position_noise >= 0,
            "timing_jitter": 0 <= self.timing_jitter <= 1,
        }
        for name, ok in checks.items():
            value = getattr(self, name)
            if value is not None and not (isinstance(value, (int, float)) and math.isfinite(value)):
                raise SettingsError(f"mismatch: {name} must be a finite number, got {value!r}")
            if not ok:
                raise SettingsError(f"mismatch: {name} = {value!r} is out of range")

    @property
    def world_changed(self) -> bool:
        """Whether the agents or the physics differ (else only the recording does)."""
        return (self.action_temperature is not None or self.lapse is not None or self.mass_spread > 0
                or self.drag_scale != 1 or self.friction_scale != 1 or self.force_scale != 1)

    @property
    def any(self) -> bool:
        return self.world_changed or self.position_noise > 0 or self.timing_jitter > 0

    def planner_temperatures(self, action_temperature: float, lapse: float) -> tuple[float, float]:
        """The agents' (action temperature, lapse), given the generator's."""
        return (action_temperature if self.action_temperature is None else self.action_temperature,
                lapse if self.lapse is None else self.lapse)

    def world(self, scene: SceneSpec, params: PhysicsParams, rng: np.random.Generator
              ) -> tuple[SceneSpec, PhysicsParams, np.ndarray]:
        """The scene and physics the agents live in, and each entity's mass factor."""
        scales = rng.uniform(1 - self.mass_spread, 1 + self.mass_spread, size=len(scene.entities))
        if self.mass_spread == 0:
            scales = np.ones(len(scene.entities))
        entities = tuple(replace(e, density=e.density * float(s)) for e, s in zip(scene.entities, scales))
        world_params = replace(params, damping=params.damping ** self.drag_scale,
                               friction=params.friction * self.friction_scale)
        return replace(scene, entities=entities), world_params, scales

    def record(self, frames: Frames, scene: SceneSpec, start: Frames, rng: np.random.Generator) -> Frames:
        """What the recording shows of ``frames`` (``start``: the state at time 0, one frame): jittered in
        time, then noisy in position."""
        out = frames
        if self.timing_jitter > 0:
            out = _jittered(frames, start, rng.uniform(-self.timing_jitter, self.timing_jitter,
                                                       size=len(frames.positions)))
        if self.position_noise > 0:
            out = out._replace(positions=_noisy(out.positions, scene, self.position_noise, rng))
        return out

    def to_dict(self) -> dict:
        return asdict(self)


def _jittered(frames: Frames, start: Frames, offsets: np.ndarray) -> Frames:
    """Frame k as seen at time k + offsets[k] (in frames): linear between frames for positions and velocities,
    the nearest frame for angles and attachments."""
    full = Frames.concatenate([start, frames])  # index 0: time 0; index k + 1: frame k
    n = len(frames.positions)
    t = np.clip(np.arange(1, n + 1) + offsets, 0, n)
    lo = np.minimum(np.floor(t).astype(int), n - 1)
    w = (t - lo)[:, None, None]
    nearest = np.rint(t).astype(int)

    def lerp(arr):
        return (1 - w) * arr[lo] + w * arr[lo + 1]

    return Frames(positions=lerp(full.positions), velocities=lerp(full.velocities),
                  angles=full.angles[nearest], angular_velocities=full.angular_velocities[nearest],
                  attached=full.attached[nearest])


def _noisy(positions: np.ndarray, scene: SceneSpec, sd: float, rng: np.random.Generator) -> np.ndarray:
    noise = rng.normal(scale=sd, size=positions.shape)
    out = positions + noise
    for frame in range(out.shape[0]):
        for i in range(out.shape[1]):
            try:
                check_position(scene, i, out[frame, i], where="noise", tolerance=POSITION_TOLERANCE / 2)
            except SceneError:
                out[frame, i] = positions[frame, i]  # no noise where it would leave the room or enter a wall
    return out


def streams(seed: int, index: int, redraw: int = 0) -> dict[str, np.random.Generator]:
    """The mismatch's own random streams for stimulus ``index`` of the run ``seed`` (apart from the generator's).

    ``redraw`` k > 0: the streams of the k-th new draw of an episode whose recording the nominal scene does not
    allow (``generator.make_stimulus``): the same ``world`` stream (the same masses), a new ``recording`` and a
    new ``episode`` stream (the agents' choices; the first draw uses the generator's own)."""
    world, recording = np.random.SeedSequence([seed, index, 0x6D69]).spawn(2)
    out = {"world": np.random.default_rng(world), "recording": np.random.default_rng(recording)}
    if redraw:
        recording, episode = np.random.SeedSequence([seed, index, 0x6D69, int(redraw)]).spawn(2)
        out.update(recording=np.random.default_rng(recording), episode=np.random.default_rng(episode))
    return out


__all__ = ["Mismatch", "streams"]
