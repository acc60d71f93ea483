"""Flatland-PPL: perceiving social interactions under physical dynamics, as a probabilistic program.

What a notebook needs, by name (each is imported on first use, so ``import flatland_ppl`` is quick and
changes no global state: JAX's 64-bit mode and matplotlib's backend stay as you set them)::

    import flatland_ppl as fl
    stimulus = fl.load_stimulus("demo_output/stimulus.npz")
    run = fl.run_exact(stimulus, fl.load_model_file(), budget=fl.SearchBudget(simulations=12, depth=2))
    summary = fl.summarise(run)
    tree = fl.to_datatree(run, summary, draws=1000, seed=0)

- stimuli: ``load_stimulus``, ``save_stimulus``, ``Stimulus``, ``generate``, ``generate_one``,
  ``demo_stimulus``, ``GeneratorConfig``, ``simulate_stimulus``;
- model files and settings: ``load_model_file`` (a model file is Python that runs with your rights),
  ``ModelFile``, ``Observer``, ``SearchBudget``, ``Execution``, ``SMCSettings``, ``prepare``;
- inference: ``run_exact`` (exact enumeration), ``run_online`` (online SMC over frames as they arrive,
  ``stimulus_frames``), ``run_continuous`` (importance sampling or SMC over continuous strengths);
- results: ``summarise``, ``summarise_continuous``, ``plain_language``, ``to_datatree``, ``open_results``, ``step_loo``, ``compare_runs``;
- errors: ``FlatlandError`` (the base of every input error) and its family in ``flatland_ppl.errors``.
"""

from __future__ import annotations

import importlib

_EXPORTS = {
    # stimuli
    "Stimulus": "flatland_ppl.physics.stimulus",
    "load_stimulus": "flatland_ppl.physics.stimulus",
    "save_stimulus": "flatland_ppl.physics.stimulus",
    "GeneratorConfig": "flatland_ppl.agents.generator",
    "generate": "flatland_ppl.agents.generator",
    "generate_one": "flatland_ppl.agents.generator",
    "demo_stimulus": "flatland_ppl.agents.generator",
    "simulate_stimulus": "flatland_ppl.agents.scripted",
    # model files and settings
    "ModelFile": "flatland_ppl.gspi.model_file",
    "load_model_file": "flatland_ppl.gspi.model_file",
    "Observer": "flatland_ppl.settings",
    "SearchBudget": "flatland_ppl.settings",
    "Execution": "flatland_ppl.settings",
    "SMCSettings": "flatland_ppl.gspi.online",
    "prepare": "flatland_ppl.gspi.prepare",
    # inference
    "run_exact": "flatland_ppl.gspi.run",
    "run_online": "flatland_ppl.gspi.online",
    "stimulus_frames": "flatland_ppl.gspi.online",
    "run_continuous": "flatland_ppl.gspi.continuous",
    # results
    "summarise": "flatland_ppl.results.summary",
    "plain_language": "flatland_ppl.results.summary",
    "summarise_continuous": "flatland_ppl.results.particles",
    "to_datatree": "flatland_ppl.results.datatree",
    "open_results": "flatland_ppl.results.outputs",
    "step_loo": "flatland_ppl.results.compare",
    "compare_runs": "flatland_ppl.results.compare",
    # errors
    "FlatlandError": "flatland_ppl.errors",
}

__all__ = sorted(_EXPORTS) + ["__version__"]


def __getattr__(name: str):
    if name == "__version__":
        from importlib.metadata import PackageNotFoundError, version

        try:
            return version("flatland-ppl")
        except PackageNotFoundError:
            return "unknown"
    if name not in _EXPORTS:
        raise AttributeError(f"module 'flatland_ppl' has no attribute {name!r}")
    value = getattr(importlib.import_module(_EXPORTS[name]), name)
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    return sorted(set(globals()) | set(__all__))
