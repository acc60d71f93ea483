"""Frozen physical parameters of a Flatland world."""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields

from flatland_ppl.errors import SettingsError


@dataclass(frozen=True)
class PhysicsParams:
    """Settings of the simulator; one instance is shared by every scene of a study.

    Time: physics runs at ``1 / dt`` Hz, a frame is recorded every ``steps_per_frame`` physics steps
    (30 fps by default) and an action is held for ``frames_per_decision`` frames (a decision step, 0.1 s).
    Ground friction is linear drag: a free body keeps ``damping`` of its velocity per second.
    """

    dt: float = 1.0 / 60.0
    steps_per_frame: int = 2
    frames_per_decision: int = 3
    damping: float = 0.25
    elasticity: float = 0.5
    friction: float = 0.4
    grab_reach: float = 0.3
    grab_gap: float = 0.02
    wall_radius: float = 0.2

    def __post_init__(self) -> None:
        checks = {
            "dt": self.dt > 0,
            "steps_per_frame": isinstance(self.steps_per_frame, int) and self.steps_per_frame >= 1,
            "frames_per_decision": isinstance(self.frames_per_decision, int) and self.frames_per_decision >= 1,
            "damping": 0 < self.damping <= 1,
            "elasticity": 0 <= self.elasticity <= 1,
            "friction": self.friction >= 0,
            "grab_reach": self.grab_reach >= 0,
            "grab_gap": self.grab_gap >= 0,
            "wall_radius": self.wall_radius > 0,
        }
        for name, ok in checks.items():
            if not ok:
                raise SettingsError(f"physics parameter {name!r} has an invalid value {getattr(self, name)!r}")

    @property
    def fps(self) -> float:
        """Frames per second of the recording."""
        return 1.0 / (self.dt * self.steps_per_frame)

    @property
    def decision_seconds(self) -> float:
        """Duration of one decision step in seconds."""
        return self.dt * self.steps_per_frame * self.frames_per_decision

    def to_dict(self) -> dict:
        return asdict(self)

    @classmethod
    def from_dict(cls, data: dict) -> "PhysicsParams":
        known = {f.name for f in fields(cls)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise SettingsError(f"physics: unknown parameter(s) {', '.join(unknown)}")
        missing = sorted(known - set(data))
        if missing:
            raise SettingsError(f"physics: missing parameter(s) {', '.join(missing)}")
        return cls(**data)


DEFAULT_PARAMS = PhysicsParams()
