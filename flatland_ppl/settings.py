"""The settings that travel through the package, as frozen dataclasses with one name each.

- :class:`Observer`: what GSPI assumes about the agents and the physics it watches (Eq. 3 and the physics
  kernel of Eq. 5). A model file declares it (``OBSERVER = Observer(...)``, or the older module constants);
  command-line flags override single fields; ``summary.json`` and the DataTree record the one used.
- :class:`SearchBudget`: how hard the motion planner searches when GSPI computes its tables (MCTS
  simulations and depth, which decision steps are used, the seed of the searches).
- :class:`Execution`: where and how the work runs (processes, the table cache, progress bars).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path

from flatland_ppl.errors import SettingsError

OBSERVER_RANGES = {  # field: (whether a value is allowed, the allowed range in words)
    "beta": (lambda v: v > 0, "> 0"),
    "action_temperature": (lambda v: v > 0, "> 0"),
    "lapse": (lambda v: 0 <= v < 1, "in [0, 1)"),
    "objective_temperature": (lambda v: v > 0, "> 0"),
    "own_weight_when_social": (lambda v: v >= 0, ">= 0"),
    "outlier": (lambda v: 0 < v < 1, "in (0, 1)"),
    "broad_beta": (lambda v: v > 0, "> 0"),
    "force_scale": (lambda v: v > 0, "> 0"),
}
KERNELS = ("exponential", "laplace", "mixture")


@dataclass(frozen=True)
class Observer:
    """The observer's model of the agents' noise and of the physics (defaults: the paper's set-up here).

    - ``beta``: sharpness of the physics kernel (Eq. 5), per unit of state distance d;
    - ``kernel``: its shape. ``"exponential"`` is the paper's K = exp(-beta d). ``"laplace"`` is the same
      kernel as a density over the observed state, K = beta^D exp(-beta d) with D the state's dimensions, so
      that beta itself can be inferred (a latent ``beta`` site needs a normalised kernel). ``"mixture"``
      adds a broad component for transitions the physics cannot explain, K = (1 - outlier) beta^D
      exp(-beta d) + outlier broad_beta^D exp(-broad_beta d): heavier tails (``outlier``, ``broad_beta``);
    - ``action_temperature``, ``lapse``: pi^a(a | o) = (1 - lapse) softmax(Q / action_temperature) + lapse / 12;
    - ``objective_temperature``: the softmax over plan values that picks an objective (pi^o, Eq. 3);
    - ``own_weight_when_social``: the weight of a social agent's own goal in Eq. 1 (0: it only helps or
      hinders);
    - ``force_scale``: how much harder the world pushes than the strength levels say (the observer's physics
      engine and the motion's may measure force differently): the predicted effect of every push is scaled
      by it, linearly, which is exact for free bodies under linear drag (``gspi.contraction``).
    """

    beta: float = 20.0
    action_temperature: float = 0.05
    lapse: float = 0.05
    objective_temperature: float = 0.05
    own_weight_when_social: float = 0.0
    kernel: str = "exponential"
    outlier: float = 0.05
    broad_beta: float = 2.0
    force_scale: float = 1.0

    def __post_init__(self):
        if self.kernel not in KERNELS:
            raise SettingsError(f"observer: kernel must be one of {', '.join(KERNELS)}, got {self.kernel!r}")
        for name, (ok, allowed) in OBSERVER_RANGES.items():
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Real):
                raise SettingsError(f"observer: {name} must be a number, got {value!r}")
            if not (math.isfinite(value) and ok(float(value))):
                raise SettingsError(f"observer: {name} = {value!r} must be {allowed}")
            object.__setattr__(self, name, float(value))

    def replace(self, **changes) -> "Observer":
        """A copy with the given fields changed (``None`` values are ignored: "keep the model file's")."""
        unknown = sorted(set(changes) - {f.name for f in fields(self)})
        if unknown:
            raise SettingsError(f"observer: unknown setting(s) {', '.join(unknown)}")
        return replace(self, **{k: v for k, v in changes.items() if v is not None})

    @property
    def normalised(self) -> bool:
        """Whether the kernel is a density over the observed state (so that beta can be a latent site)."""
        return self.kernel != "exponential"

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class SearchBudget:
    """The motion planner's budget when GSPI computes its likelihood tables.

    ``simulations`` MCTS simulations of at most ``depth`` decision steps per planner query; every
    ``stride``-th decision step of the stimulus is used; ``seed`` seeds every query (each query has its own
    stream, so a table entry does not depend on which others are computed).
    """

    simulations: int = 48
    depth: int = 4
    stride: int = 1
    seed: int = 0

    def __post_init__(self):
        for name in ("simulations", "depth", "stride"):
            value = getattr(self, name)
            if isinstance(value, bool) or not isinstance(value, numbers.Integral) or value < 1:
                raise SettingsError(f"search budget: {name} must be an integer >= 1, got {value!r}")
            object.__setattr__(self, name, int(value))
        if isinstance(self.seed, bool) or not isinstance(self.seed, numbers.Integral):
            raise SettingsError(f"search budget: seed must be an integer, got {self.seed!r}")

    def to_dict(self) -> dict:
        return asdict(self)


@dataclass(frozen=True)
class Execution:
    """Where the work runs: ``workers`` processes (None: every core), the table cache folder (None: no cache),
    and whether long work shows progress bars."""

    workers: int | None = None
    cache_dir: Path | None = None
    progress: bool = True

    def __post_init__(self):
        if self.workers is not None and (isinstance(self.workers, bool) or not isinstance(self.workers, numbers.Integral)
                                         or self.workers < 1):
            raise SettingsError(f"execution: workers must be an integer >= 1 (or None: every core), got "
                                f"{self.workers!r}")
        if self.cache_dir is not None:
            object.__setattr__(self, "cache_dir", Path(self.cache_dir))


__all__ = ["Execution", "KERNELS", "OBSERVER_RANGES", "Observer", "SearchBudget"]
