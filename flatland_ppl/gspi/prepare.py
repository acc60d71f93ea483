"""The prologue every GSPI method shares: a scene and a model file, checked once and named.

``prepare(scene, model, observer=..., budget=...)`` loads the model file (if given by path), checks that the
scene has the two agents GSPI reads, names the agents and their goal labels, settles the observer (the
model file's, with explicit overrides) and the strengths the host tables are computed at (the model file's
grid, or a lattice over its range for continuous strengths). Exact enumeration (``flatland_ppl.gspi.run``),
online SMC (``flatland_ppl.gspi.online``), continuous strengths (``flatland_ppl.gspi.continuous``) and
simulation-based calibration all start from the :class:`Prepared` it returns.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path

from flatland_ppl.agents.goals import generic_goal_labels, goal_labels, personal_goals
from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.contraction import NOISE_SITES, GSPILikelihood
from flatland_ppl.gspi.model_file import ModelFile, load_model_file
from flatland_ppl.gspi.tables import DEFAULT_LATTICE_LEVELS, TableSettings, strength_lattice
from flatland_ppl.physics import SceneSpec
from flatland_ppl.settings import Observer, SearchBudget

SITE_KINDS = ("goal", "strength", "alpha")


def site_names(agent_names, noise_sites=()) -> list[str]:
    """The latent sites GSPI expects of a model file, in the order of the hypothesis grid's axes: each agent's
    goal, strength and alpha, then the observer's latent noise levels (``beta``, ``action_temperature``,
    ``lapse``, those the model file declares)."""
    return [f"{kind}_{name}" for name in agent_names for kind in SITE_KINDS] + list(noise_sites)


@dataclass(frozen=True)
class Prepared:
    """A scene and a model file, ready for inference (m = 2 agents, G personal goals each)."""

    scene: SceneSpec
    model: ModelFile
    observer: Observer  # the model file's, with any explicit overrides
    budget: SearchBudget
    tables: TableSettings  # what the host tables are computed with (strengths: the grid or the lattice)
    agent_names: tuple[str, ...]  # (m,)
    personal_labels: tuple[tuple[str, ...], ...]  # (m, G) each agent's personal goals, ``personal_goals`` order
    goal_labels: tuple[tuple[str, ...], ...]  # (m, G + 2) the goal labels: personal goals, help, hinder
    generic_labels: tuple[str, ...] = ()  # (G + 2,) the same from either agent's viewpoint ("self → red", ...)

    @property
    def goal_types(self) -> tuple[str, ...]:
        """The goal types of the hypothesis space (the model file's ``GOAL_TYPES``)."""
        return self.model.goal_types

    @property
    def n_goals(self) -> int:
        return len(self.personal_labels[0])

    @property
    def site_names(self) -> list[str]:
        """The latent sites GSPI expects of the model file, in the order of the hypothesis grid's axes."""
        return site_names(self.agent_names, self.noise_grids)

    @property
    def noise_grids(self) -> dict[str, tuple[float, ...]]:
        """{site: levels} of the observer's latent noise levels, in the grid's axis order (after the six)."""
        return {n: self.model.noise[n] for n in NOISE_SITES if n in self.model.noise}

    @property
    def state_dims(self) -> int:
        """The dimensions of the observed state the physics kernel is a density over (positions, velocities)."""
        return 4 * len(self.scene.entities)

    def likelihood(self, tables_fn=None) -> GSPILikelihood:
        """The grid likelihood a model file calls; ``tables_fn() -> Tables`` computes the host tables (None: a
        likelihood whose tables are never asked for, e.g. under ``NullLikelihood`` to read the prior)."""
        return GSPILikelihood(tables_fn, n_goals=self.n_goals, strengths=self.model.strengths,
                              alphas=self.model.alphas, agent_names=self.agent_names,
                              goal_labels=self.personal_labels, observer=self.observer,
                              noise_grids=self.noise_grids, state_dims=self.state_dims,
                              velocity_weight=self.tables.velocity_weight, mass_shifts=self.model.mass_shifts,
                              mass_prior=self.model.mass_prior)


def needs_predictions(model: ModelFile, observer: Observer) -> bool:
    """Whether the contraction needs the predicted next states, not only their distances: a force scale other
    than 1, or a latent one."""
    return "force_scale" in model.noise or observer.force_scale != 1.0


def settle_observer(model: ModelFile, observer: Observer | Mapping | None) -> Observer:
    """The observer of a run: the model file's (None), another (an ``Observer``), or the model file's with the
    fields of a mapping replaced (``{"beta": 5.0}``; None values keep the model file's: unset flags)."""
    if observer is None:
        return model.observer
    if isinstance(observer, Observer):
        return observer
    if isinstance(observer, Mapping):
        latent = sorted(k for k, v in observer.items() if v is not None and k in model.noise)
        if latent:
            raise ModelError(f"{model.path}: {', '.join(latent)} is a latent site of this model file (its levels are "
                             f"{', '.join(f'{k} {model.noise[k]}' for k in latent)}), so it cannot be fixed: use a "
                             "model file without those levels (e.g. models/gspi.py)")
        return model.observer.replace(**observer)
    raise ModelError(f"observer must be an Observer, a mapping of its fields or None, got {type(observer).__name__}")


def prepare(scene: SceneSpec, model: ModelFile | str | Path | None = None, *,
            observer: Observer | Mapping | None = None, budget: SearchBudget = SearchBudget(),
            lattice_levels: int = DEFAULT_LATTICE_LEVELS) -> Prepared:
    """Check ``scene`` and ``model`` (a ModelFile, a path, or None for ``models/gspi.py``) for GSPI.

    ``lattice_levels`` is used by continuous-strength model files only: the tables are computed on that many
    forces, geometric over ``STRENGTH_RANGE``.
    """
    mf = model if isinstance(model, ModelFile) else load_model_file(model)
    settled = settle_observer(mf, observer)
    agents = scene.agent_indices
    if len(agents) != 2:
        raise ModelError(f"GSPI needs exactly 2 agents; the scene has {len(agents)}")
    strengths = strength_lattice(mf.strength_range, lattice_levels) if mf.continuous else mf.strengths
    return Prepared(
        scene=scene, model=mf, observer=settled, budget=budget,
        tables=TableSettings(strengths=strengths, budget=budget,
                             keep_predictions=mf.continuous or needs_predictions(mf, settled),
                             goal_types=mf.goal_types),
        agent_names=tuple(scene.entities[a].name for a in agents),
        personal_labels=tuple(tuple(g.label(scene, a) for g in personal_goals(scene, a, mf.goal_types))
                              for a in agents),
        goal_labels=tuple(goal_labels(scene, a, mf.goal_types) for a in agents),
        generic_labels=generic_goal_labels(scene, agents[0], mf.goal_types))


__all__ = ["Prepared", "SITE_KINDS", "prepare", "settle_observer", "site_names"]
