"""``flatland infer`` / ``python -m flatland_ppl.infer``: GSPI on one stimulus with a NumPyro model file.

Writes into ``--out``: ``posterior.nc`` (an ArviZ DataTree: draws from the exact posterior in ``posterior``,
the exact probabilities in ``exact``), ``summary.json`` (schema ``flatland-gspi-summary/1``, see
``flatland_ppl.posterior.to_json``), ``posterior.png`` (goal labels, relationship, strength),
``timeline.png`` (goal posterior over time under the video's key frames), ``arviz_posterior.png``
(``arviz_plots.plot_dist`` of the draws) and ``cache/`` (the likelihood tables, reused on a second run).
"""

from __future__ import annotations

import argparse
import json
import os
import sys
from pathlib import Path

import numpy as np

from physics.stimulus import Stimulus, load_stimulus

from .goals import goal_labels, personal_goals
from .gspi import GSPILikelihood, step_log_likelihoods
from .inference.enumerate import ModelError, enumerate_model
from .likelihood import TableSettings, compute_tables
from .model_file import ModelFile, load_model_file
from .posterior import GENERIC_LABELS, RELATIONS, GSPISummary, plain_language, summarise, to_json

METHODS = ("enum", "smc")


def site_names(agent_names) -> list[str]:
    return [f"{kind}_{name}" for name in agent_names for kind in ("goal", "strength", "alpha")]


def run_gspi(stim: Stimulus, *, model=None, beta: float = 20.0, stride: int = 1, simulations: int = 48,
             depth: int = 4, workers: int | None = None, seed: int = 0, cache_dir: Path | None = None,
             progress: bool = True):
    """(summary, enumeration result, model file) of one stimulus; ``model`` is a ModelFile or a path."""
    mf = model if isinstance(model, ModelFile) else load_model_file(model)
    scene = stim.scene
    agents = scene.agent_indices
    if len(agents) != 2:
        raise ModelError(f"GSPI needs exactly 2 agents; the stimulus has {len(agents)}")
    names = [scene.entities[a].name for a in agents]
    personal = [[g.label(scene, a) for g in personal_goals(scene, a)] for a in agents]
    settings = TableSettings(strengths=mf.strengths, stride=stride, n_simulations=simulations, max_depth=depth,
                             seed=seed)
    lik = GSPILikelihood(lambda: compute_tables(stim, settings, workers=workers, cache_dir=cache_dir,
                                                progress=progress),
                         n_goals=len(personal[0]), strengths=mf.strengths, alphas=mf.alphas, agent_names=names,
                         goal_labels=personal, beta=beta, **mf.policy)
    try:
        result = enumerate_model(mf.model, lik)
    except ModelError as err:
        raise ModelError(f"{mf.path}: {err}") from None
    expected = site_names(names)
    if sorted(result.sites) != sorted(expected):
        raise ModelError(f"{mf.path}: the model's latent sites are {list(result.sites)}; GSPI expects exactly "
                         f"{expected}")
    sizes = dict(zip(result.sites, map(len, result.supports)))
    want = {"goal": len(personal[0]), "strength": len(mf.strengths), "alpha": len(mf.alphas)}
    for site, k in sizes.items():
        if k != want[site.split("_")[0]]:
            raise ModelError(f"{mf.path}: site {site!r} has {k} values; it indexes a grid of {want[site.split('_')[0]]}")
    joint = np.transpose(result.log_joint, [result.sites.index(s) for s in expected])
    step_ll = np.asarray(step_log_likelihoods(lik.tables(), mf.alphas, **lik.policy))
    steps = lik.host_tables().steps
    times = (steps + 1) * stim.params.decision_seconds
    labels = [goal_labels(scene, a) for a in agents]
    summary = summarise(joint, step_ll, strengths=mf.strengths, alphas=mf.alphas, agent_names=names,
                        goal_labels=labels, times=times)
    return summary, result, mf


def to_datatree(summary: GSPISummary, result, mf, *, draws: int, seed: int):
    """ArviZ DataTree: exact-posterior draws in ``posterior`` (values in physical units) + an ``exact`` group."""
    import arviz as az
    import xarray as xr

    rng = np.random.default_rng(seed)
    flat = rng.choice(result.posterior.size, size=draws, p=result.posterior.ravel())
    idx = np.unravel_index(flat, result.posterior.shape)
    posterior = {}
    for site, support, ix in zip(result.sites, result.supports, idx):
        kind = site.split("_")[0]
        values = support[ix]
        if kind == "strength":
            values = np.asarray(mf.strengths)[values]
        elif kind == "alpha":
            values = np.asarray(mf.alphas)[values]
        posterior[site] = values[None, :]
    dt = az.from_dict({"posterior": posterior})
    exact = xr.Dataset(
        {
            "goal_label_prob": (("agent", "goal_label"), summary.goal_label_probs),
            "goal_entropy_bits": (("agent",), summary.goal_entropy_bits),
            "strength_prob": (("agent", "strength"), summary.strength_probs),
            "relationship_prob": (("relation",), summary.relationship_probs),
            "strength_comparison_prob": (("comparison",), summary.strength_comparison_probs),
            "timeline_goal_label_prob": (("time", "agent", "goal_label"), summary.timeline_probs),
        },
        coords={"agent": list(summary.agent_names), "goal_label": list(GENERIC_LABELS),
                "strength": list(mf.strengths), "relation": list(RELATIONS),
                "comparison": ["stronger", "same", "weaker"], "time": summary.timeline_times},
        attrs={"log_evidence": summary.log_evidence, "strength_difference_mean": summary.strength_difference_mean,
               "model_file": str(mf.path)},
    )
    dt["exact"] = xr.DataTree(exact)
    return dt


def write_outputs(stim: Stimulus, summary: GSPISummary, dt, out: Path, *, stimulus_path=None) -> list[str]:
    """Write every output file; returns their names."""
    import arviz as az
    import arviz_plots as azp

    from physics.render import default_keyframe_indices, render_frames

    from .plots import plot_posterior, plot_timeline

    out.mkdir(parents=True, exist_ok=True)
    dt.to_netcdf(out / "posterior.nc")
    payload = to_json(summary)
    payload["stimulus"] = str(stimulus_path) if stimulus_path else None
    payload["ground_truth"] = stim.ground_truth
    tmp = out / "summary.json.tmp"
    tmp.write_text(json.dumps(payload, indent=1))
    os.replace(tmp, out / "summary.json")
    colours = [stim.scene.entities[a].colour for a in stim.scene.agent_indices]
    plot_posterior(summary, out / "posterior.png", truth=stim.ground_truth, colours=colours)
    indices = default_keyframe_indices(stim.n_frames, count=6)
    images = render_frames(stim.scene, stim.frames, fps=stim.fps, size=160, trails=1.0, time_bar=False,
                           frame_indices=indices, labels=False)
    plot_timeline(summary, out / "timeline.png", keyframes=images, keyframe_times=[(i + 1) / stim.fps for i in indices],
                  duration=stim.duration)
    varying = [v for v in dt["posterior"].data_vars if np.unique(dt["posterior"][v].values).size > 1]
    written = ["posterior.nc", "summary.json", "posterior.png", "timeline.png"]
    if varying:  # arviz-plots cannot draw a variable whose draws are all one value
        pc = azp.plot_dist(dt, var_names=varying, kind="hist", backend="matplotlib")
        pc.savefig(out / "arviz_posterior.png")
        written.append("arviz_posterior.png")
    import matplotlib.pyplot as plt

    plt.close("all")
    print(az.summary(dt, kind="stats"))
    return written


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    from .cli import _positive

    parser = parser or argparse.ArgumentParser(prog="python -m flatland_ppl.infer", description=__doc__.splitlines()[0])
    parser.add_argument("stimulus", type=Path, help="stimulus file (.npz)")
    parser.add_argument("--model", type=Path, default=None, help="NumPyro model file (default models/gspi.py)")
    parser.add_argument("--method", choices=METHODS, default="enum", help="enum: exact enumeration (default)")
    parser.add_argument("--beta", type=_positive(float), default=20.0, help="sharpness of the physics kernel")
    parser.add_argument("--out", type=Path, default=Path("gspi_output"), help="output folder")
    parser.add_argument("--stride", type=_positive(int), default=1, help="use every n-th decision step")
    parser.add_argument("--simulations", type=_positive(int), default=48, help="MCTS simulations per query")
    parser.add_argument("--depth", type=_positive(int), default=4, help="MCTS depth (decision steps)")
    parser.add_argument("--workers", type=_positive(int), default=None, help="processes (default: every core)")
    parser.add_argument("--draws", type=_positive(int), default=2000, help="posterior draws for ArviZ")
    parser.add_argument("--seed", type=int, default=0, help="seed of the planner queries and the draws")
    return parser


def cmd_infer(args) -> int:
    from .cli import CLIError

    if args.method == "smc":
        raise CLIError("--method smc is not available yet (it arrives with the SMC issue); use --method enum")
    stim = load_stimulus(args.stimulus)
    mf = load_model_file(args.model)  # fail early, before any planning
    summary, result, mf = run_gspi(stim, model=mf, beta=args.beta, stride=args.stride,
                                   simulations=args.simulations, depth=args.depth, workers=args.workers,
                                   seed=args.seed, cache_dir=args.out / "cache")
    dt = to_datatree(summary, result, mf, draws=args.draws, seed=args.seed)
    written = write_outputs(stim, summary, dt, args.out, stimulus_path=args.stimulus)
    print("\n".join(plain_language(summary)))
    print(f"wrote {', '.join(str(args.out / name) for name in written)}")
    return 0


def main(argv=None) -> int:
    from .cli import run_command

    args = build_parser().parse_args(argv)
    args.command = "infer"
    return run_command(args, cmd_infer)


if __name__ == "__main__":
    sys.exit(main())
