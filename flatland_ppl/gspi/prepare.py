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

from flatland_ppl.agents.goals import goal_labels, personal_goals
from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.contraction import GSPILikelihood
from flatland_ppl.gspi.model_file import ModelFile, load_model_file
from flatland_ppl.gspi.tables import DEFAULT_LATTICE_LEVELS, TableSettings, strength_lattice
from flatland_ppl.physics import SceneSpec
from flatland_ppl.settings import Observer, SearchBudget

SITE_KINDS = ("goal", "strength", "alpha")


def site_names(agent_names) -> list[str]:
    """The latent sites GSPI expects of a model file, in the order of the hypothesis grid's axes."""
    return [f"{kind}_{name}" for name in agent_names for kind in SITE_KINDS]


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
    goal_labels: tuple[tuple[str, ...], ...]  # (m, G + 2) the 12-way labels: personal goals, help, hinder

    @property
    def n_goals(self) -> int:
        return len(self.personal_labels[0])

    @property
    def site_names(self) -> list[str]:
        """The latent sites GSPI expects of the model file, in the order of the hypothesis grid's axes."""
        return site_names(self.agent_names)

    def likelihood(self, tables_fn=None) -> GSPILikelihood:
        """The grid likelihood a model file calls; ``tables_fn() -> Tables`` computes the host tables (None: a
        likelihood whose tables are never asked for, e.g. under ``NullLikelihood`` to read the prior)."""
        return GSPILikelihood(tables_fn, n_goals=self.n_goals, strengths=self.model.strengths,
                              alphas=self.model.alphas, agent_names=self.agent_names,
                              goal_labels=self.personal_labels, observer=self.observer)


def settle_observer(model: ModelFile, observer: Observer | Mapping | None) -> Observer:
    """The observer of a run: the model file's (None), another (an ``Observer``), or the model file's with the
    fields of a mapping replaced (``{"beta": 5.0}``; None values keep the model file's: unset flags)."""
    if observer is None:
        return model.observer
    if isinstance(observer, Observer):
        return observer
    if isinstance(observer, Mapping):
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
    agents = scene.agent_indices
    if len(agents) != 2:
        raise ModelError(f"GSPI needs exactly 2 agents; the scene has {len(agents)}")
    strengths = strength_lattice(mf.strength_range, lattice_levels) if mf.continuous else mf.strengths
    return Prepared(
        scene=scene, model=mf, observer=settle_observer(mf, observer), budget=budget,
        tables=TableSettings(strengths=strengths, budget=budget, keep_predictions=mf.continuous),
        agent_names=tuple(scene.entities[a].name for a in agents),
        personal_labels=tuple(tuple(g.label(scene, a) for g in personal_goals(scene, a)) for a in agents),
        goal_labels=tuple(goal_labels(scene, a) for a in agents))


__all__ = ["Prepared", "SITE_KINDS", "prepare", "settle_observer", "site_names"]
