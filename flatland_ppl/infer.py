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

METHODS = ("enum", "smc", "is")


def site_names(agent_names) -> list[str]:
    return [f"{kind}_{name}" for name in agent_names for kind in ("goal", "strength", "alpha")]


def enumerate_checked(mf: ModelFile, lik, names, personal):
    """Exact enumeration of the model file with ``lik``, checking its sites against the GSPI contract;
    returns (EnumerationResult, log joint with axes (g_i, f_i, alpha_i, g_j, f_j, alpha_j))."""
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
    return result, np.transpose(result.log_joint, [result.sites.index(s) for s in expected])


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
    result, joint = enumerate_checked(mf, lik, names, personal)
    step_ll = np.asarray(step_log_likelihoods(lik.tables(), mf.alphas, **lik.policy))
    steps = lik.host_tables().steps
    times = (steps + 1) * stim.params.decision_seconds
    labels = [goal_labels(scene, a) for a in agents]
    summary = summarise(joint, step_ll, strengths=mf.strengths, alphas=mf.alphas, agent_names=names,
                        goal_labels=labels, times=times)
    return summary, result, mf


def physical_draws(indices: dict, mf: ModelFile) -> dict:
    """{site: (1, draws)} in physical units: grid indices of strength and alpha sites become forces and
    alpha values; goal sites stay indices."""
    units = {"strength": np.asarray(mf.strengths), "alpha": np.asarray(mf.alphas)}
    return {site: (units[site.split("_")[0]][ix] if site.split("_")[0] in units else np.asarray(ix))[None, :]
            for site, ix in indices.items()}


def to_datatree(summary: GSPISummary, result, mf, *, draws: int, seed: int):
    """ArviZ DataTree: exact-posterior draws in ``posterior`` (values in physical units) + an ``exact`` group."""
    import arviz as az
    import xarray as xr

    rng = np.random.default_rng(seed)
    flat = rng.choice(result.posterior.size, size=draws, p=result.posterior.ravel())
    idx = np.unravel_index(flat, result.posterior.shape)
    dt = az.from_dict({"posterior": physical_draws({site: support[ix] for site, support, ix
                                                    in zip(result.sites, result.supports, idx)}, mf)})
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


def write_summary(out: Path, payload: dict) -> None:
    """summary.json, written atomically."""
    from physics.files import atomic_open

    with atomic_open(out / "summary.json", "w", encoding="utf-8") as fh:
        json.dump(payload, fh, indent=1)


def plot_judgement(summary: GSPISummary, scene, frames, out: Path, *, truth, fps: float, duration: float,
                   timeline=None, **timeline_kw) -> None:
    """posterior.png and timeline.png (the goal posterior over time under key frames of the video);
    ``timeline`` draws the latter instead of ``plots.plot_timeline`` (e.g. ``plot_online_timeline``)."""
    from physics.render import default_keyframe_indices, render_frames

    from .plots import plot_posterior, plot_timeline

    colours = [scene.entities[a].colour for a in scene.agent_indices]
    plot_posterior(summary, out / "posterior.png", truth=truth, colours=colours)
    indices = default_keyframe_indices(len(frames.positions), count=6)
    images = render_frames(scene, frames, fps=fps, size=160, trails=1.0, time_bar=False, frame_indices=indices,
                           labels=False)
    draw = timeline or plot_timeline
    draw(summary, out / "timeline.png", keyframes=images, keyframe_times=[(i + 1) / fps for i in indices],
         duration=duration, **timeline_kw)


def write_outputs(stim: Stimulus, summary: GSPISummary, dt, out: Path, *, stimulus_path=None) -> list[str]:
    """Write every output file; returns their names."""
    import arviz as az
    import arviz_plots as azp



    out.mkdir(parents=True, exist_ok=True)
    dt.to_netcdf(out / "posterior.nc")
    payload = to_json(summary)
    payload["stimulus"] = str(stimulus_path) if stimulus_path else None
    payload["ground_truth"] = stim.ground_truth
    write_summary(out, payload)
    plot_judgement(summary, stim.scene, stim.frames, out, truth=stim.ground_truth, fps=stim.fps, duration=stim.duration)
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
    parser.add_argument("stimulus", type=Path, help="stimulus file (.npz), or with --method smc a stream file (.jsonl) "
                        "that may still be being written")
    parser.add_argument("--model", type=Path, default=None, help="NumPyro model file (default models/gspi.py)")
    parser.add_argument("--method", choices=METHODS, default="enum",
                        help="enum: exact enumeration (default); smc: online sequential Monte Carlo, step by step")
    parser.add_argument("--beta", type=_positive(float), default=20.0, help="sharpness of the physics kernel")
    parser.add_argument("--out", type=Path, default=Path("gspi_output"), help="output folder")
    parser.add_argument("--stride", type=_positive(int), default=1, help="use every n-th decision step")
    parser.add_argument("--simulations", type=_positive(int), default=48, help="MCTS simulations per query")
    parser.add_argument("--depth", type=_positive(int), default=4, help="MCTS depth (decision steps)")
    parser.add_argument("--workers", type=_positive(int), default=None, help="processes (default: every core)")
    parser.add_argument("--draws", type=_positive(int), default=2000, help="posterior draws for ArviZ")
    parser.add_argument("--seed", type=int, default=0, help="seed of the planner queries, the SMC and the draws")
    smc_opts = parser.add_argument_group("SMC (--method smc) and importance sampling (--method is)")
    smc_opts.add_argument("--particles", type=_positive(int), default=None,
                          help="number of particles (default 1000; 256 for SMC over continuous strengths)")
    smc_opts.add_argument("--ess-threshold", type=_fraction, default=0.5,
                          help="resample when ESS < this fraction of the particles (default 0.5)")
    smc_opts.add_argument("--resampler", choices=("systematic", "stratified", "multinomial", "residual"),
                          default="systematic", help="resampling scheme (default systematic)")
    smc_opts.add_argument("--sweeps", type=_positive(int), default=None,
                          help="rejuvenation after each resampling: Gibbs sweeps over the grid's sites (default 1), "
                               "or random-walk Metropolis-Hastings moves on continuous strengths (default 2)")
    smc_opts.add_argument("--proposal", choices=("prior", "adaptive"), default="adaptive",
                          help="importance sampling proposal: the prior, or a Gaussian fitted to a prior pilot run "
                               "(default adaptive)")
    smc_opts.add_argument("--lattice-levels", type=_positive(int), default=7,
                          help="continuous strengths: levels of the strength lattice the planner tables are "
                               "computed on and interpolated between (default 7)")
    smc_opts.add_argument("--timeout", type=_positive(float), default=30.0,
                          help="seconds to wait for a new frame of a stream file (.jsonl) being written")
    smc_opts.add_argument("--prune-margin", type=_margin, default=30.0,
                          help="online SMC: drop hypotheses more than this many nats below the best and stop "
                               "computing the planner queries only they read (default 30; 'none': never prune)")
    smc_opts.add_argument("--no-offline", action="store_true",
                          help="skip the exact answer drawn beside the online one (and computing the planner "
                               "queries that pruning skipped, which it needs)")
    return parser


def _margin(text: str) -> float | None:
    if text.strip().lower() == "none":
        return None
    try:
        value = float(text)
    except ValueError:
        value = float("nan")
    if not value > 0:
        raise argparse.ArgumentTypeError(f"expected a number of nats > 0 or 'none', got {text!r}")
    return value


def _fraction(text: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number in [0, 1], got {text!r}") from None
    if not 0.0 <= value <= 1.0:
        raise argparse.ArgumentTypeError(f"must be in [0, 1], got {text}")
    return value


def cmd_infer_continuous(args, mf: ModelFile) -> int:
    """``flatland infer --method is|smc`` with a continuous-strength model file (STRENGTH_RANGE)."""
    import arviz as az


    from .cli import CLIError
    from .continuous import run_continuous
    from .particle_posterior import plain_language_continuous, plot_strength_posterior, to_datatree as particle_tree
    from .particle_posterior import to_json_continuous
    from .plots import plot_smc_diagnostics

    if args.stimulus.suffix == ".jsonl":
        raise CLIError(f"{args.stimulus}: streams are read by grid models (--method smc with STRENGTHS); continuous "
                       "strengths need the whole stimulus file (.npz)")
    stim = load_stimulus(args.stimulus)
    n = args.particles or (256 if args.method == "smc" else 1000)
    options = {"ess_threshold": args.ess_threshold, "n_moves": args.sweeps or 2} if args.method == "smc" else None
    summary, particles, mf = run_continuous(stim, mf, method=args.method, n_particles=n, proposal=args.proposal,
                                            lattice_levels=args.lattice_levels, beta=args.beta, stride=args.stride,
                                            simulations=args.simulations, depth=args.depth, workers=args.workers,
                                            seed=args.seed, cache_dir=args.out / "cache", smc_options=options)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    dt = particle_tree(summary, particles, mf, draws=args.draws, seed=args.seed)
    dt.to_netcdf(out / "posterior.nc")
    payload = to_json_continuous(summary)
    payload["method"] = args.method
    if particles.smc is not None:
        r = particles.smc
        payload["smc"] = {"n_particles": n, "ess": r.ess.tolist(), "resampled_steps": int(r.resampled.sum()),
                          "log_evidence": r.log_evidence.tolist(),
                          "acceptance": [None if np.isnan(a) else float(a) for a in r.acceptance],
                          "strength_mean": r.strength_mean.tolist()}
    payload["stimulus"] = str(args.stimulus)
    payload["ground_truth"] = stim.ground_truth
    write_summary(out, payload)
    plot_judgement(summary, stim.scene, stim.frames, out, truth=stim.ground_truth, fps=stim.fps, duration=stim.duration)
    colours = [stim.scene.entities[a].colour for a in stim.scene.agent_indices]
    plot_strength_posterior(particles, out / "strength.png", truth=stim.ground_truth, colours=colours)
    names = ["posterior.nc", "summary.json", "posterior.png", "strength.png", "timeline.png"]
    if particles.smc is not None:
        r = particles.smc
        plot_smc_diagnostics(summary.timeline_times, r.ess, r.resampled, r.log_evidence, out / "smc_diagnostics.png",
                             n_particles=n)
        names.append("smc_diagnostics.png")
    import matplotlib.pyplot as plt

    plt.close("all")
    print(az.summary(dt, kind="stats"))
    print("\n".join(plain_language_continuous(summary)))
    for note in summary.weight_warnings:
        print(f"warning: {args.method}: {note}", file=sys.stderr)
    print(f"wrote {', '.join(str(out / name) for name in names)}")
    return 0


def smc_datatree(result, mf, offline: GSPISummary | None, exact_log_evidence):
    """ArviZ DataTree of an SMC run: the final particles as posterior draws (physical units), the online
    timeline and diagnostics per step in ``smc``, and the offline exact answer in ``exact`` when computed."""
    import arviz as az
    import xarray as xr

    scene = result.stimulus.scene
    names = [scene.entities[a].name for a in scene.agent_indices]
    final = result.run.final
    keep = np.asarray(smc_resample(final))
    particles = np.asarray(final.particles)[keep]
    dt = az.from_dict({"posterior": physical_draws({site: particles[:, s]
                                                    for s, site in enumerate(site_names(names))}, mf)})
    summary = result.summary
    run = result.run
    data = {
        "timeline_goal_label_prob": (("time", "agent", "goal_label"), summary.timeline_probs),
        "ess": (("time",), np.asarray(run.ess)),
        "resampled": (("time",), np.asarray(run.resampled)),
        "move_rate": (("time",), np.asarray(run.move_rate)),
        "log_evidence": (("time",), np.asarray(run.log_evidence)),
        "step_seconds": (("time",), result.step_seconds),
    }
    if exact_log_evidence is not None:
        data["exact_log_evidence"] = (("time",), np.asarray(exact_log_evidence))
    coords = {"agent": names, "goal_label": list(GENERIC_LABELS), "time": summary.timeline_times}
    dt["smc"] = xr.DataTree(xr.Dataset(data, coords=coords, attrs={"n_particles": int(final.particles.shape[0]),
                                                                   "model_file": str(mf.path)}))
    if offline is not None:
        dt["exact"] = xr.DataTree(xr.Dataset(
            {"goal_label_prob": (("agent", "goal_label"), offline.goal_label_probs),
             "relationship_prob": (("relation",), offline.relationship_probs),
             "strength_comparison_prob": (("comparison",), offline.strength_comparison_probs),
             "timeline_goal_label_prob": (("time", "agent", "goal_label"), offline.timeline_probs)},
            coords={**coords, "relation": list(RELATIONS), "comparison": ["stronger", "same", "weaker"]},
            attrs={"log_evidence": offline.log_evidence}))
    return dt


def smc_resample(state) -> np.ndarray:
    """Indices of N equally weighted draws from the weighted particles (systematic resampling)."""
    import jax
    from blackjax.smc.resampling import systematic

    n = state.particles.shape[0]
    return np.asarray(systematic(jax.random.PRNGKey(0), np.exp(np.asarray(state.log_weights)), n))


def cmd_infer_smc(args, mf: ModelFile) -> int:
    """``flatland infer --method smc``: online SMC over a stimulus file or a stream file being written."""
    import jax

    from physics.stream import read_stream

    from .online import complete_tables, offline_summary, run_online, stimulus_frames
    from .plots import plot_online_timeline, plot_smc_diagnostics

    args.particles = args.particles or 1000
    args.sweeps = args.sweeps or 1
    if args.stimulus.suffix == ".jsonl":
        header, frames = read_stream(args.stimulus, follow=True, timeout=args.timeout)
        scene, params, truth = header.scene, header.params, None
    else:
        stim = load_stimulus(args.stimulus)
        scene, params, frames, truth = stim.scene, stim.params, stimulus_frames(stim), stim.ground_truth
    from tqdm import tqdm

    bar = tqdm(desc="SMC", unit="step")

    def on_step(t, seconds, probs, info):
        bar.update()
        bar.set_postfix_str(f"t={seconds:.1f}s ESS={float(info.ess):.0f}")

    try:
        result = run_online(scene, params, frames, model=mf, rng_key=jax.random.PRNGKey(args.seed),
                            n_particles=args.particles, ess_threshold=args.ess_threshold, resampler=args.resampler,
                            n_sweeps=args.sweeps, beta=args.beta, stride=args.stride, simulations=args.simulations,
                            depth=args.depth, workers=args.workers, seed=args.seed, cache_dir=args.out / "cache",
                            prune_margin=args.prune_margin, on_step=on_step, ground_truth=truth)
    finally:
        bar.close()
    stim = result.stimulus
    online_fractions = result.query_fraction  # before completing the tables
    online_queries = float(online_fractions.mean())
    if not args.no_offline:
        result = complete_tables(result, workers=args.workers, cache_dir=args.out / "cache", progress=True)
    offline, exact_ev = (None, None) if args.no_offline else offline_summary(result, mf, beta=args.beta)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    dt = smc_datatree(result, mf, offline, exact_ev)
    dt.to_netcdf(out / "posterior.nc")
    payload = to_json(result.summary)
    run = result.run
    payload["method"] = "smc"
    payload["smc"] = {"n_particles": args.particles, "ess_threshold": args.ess_threshold, "resampler": args.resampler,
                      "sweeps": args.sweeps, "ess": np.asarray(run.ess).tolist(),
                      "resampled_steps": int(np.asarray(run.resampled).sum()),
                      "log_evidence": np.asarray(run.log_evidence).tolist(),
                      "step_seconds": result.step_seconds.tolist(), "wall_seconds": result.wall_seconds,
                      "warmup_seconds": result.warmup_seconds,
                      "prune_margin": args.prune_margin, "online_query_fraction": online_queries,
                      "alive_fraction": result.alive_fraction.tolist()}
    if offline is not None:
        payload["offline"] = {"log_evidence": offline.log_evidence,
                              "goal_probs": {n: offline.goal_label_probs[k].tolist()
                                             for k, n in enumerate(offline.agent_names)},
                              "relationship": dict(zip(RELATIONS, offline.relationship_probs.tolist()))}
    payload["stimulus"] = str(args.stimulus)
    payload["ground_truth"] = truth
    write_summary(out, payload)
    plot_judgement(result.summary, scene, stim.frames, out, truth=truth, fps=stim.fps, duration=stim.duration,
                   timeline=lambda s, path, **kw: plot_online_timeline(s, offline, path, **kw), ess=np.asarray(run.ess),
                   n_particles=args.particles)
    plot_smc_diagnostics(result.summary.timeline_times, np.asarray(run.ess), np.asarray(run.resampled),
                         np.asarray(run.log_evidence), out / "smc_diagnostics.png", n_particles=args.particles,
                         exact_log_evidence=exact_ev,
                         query_fraction=online_fractions if args.prune_margin is not None else None,
                         alive_fraction=result.alive_fraction if args.prune_margin is not None else None)
    print("\n".join(plain_language(result.summary)))
    steps = len(result.step_seconds)
    print(f"SMC: {steps} steps in {result.wall_seconds:.1f} s after {result.warmup_seconds:.1f} s of warm-up "
          f"({steps / result.wall_seconds:.1f} steps/s; the video "
          f"plays {1 / params.decision_seconds:.0f}); {int(np.asarray(run.resampled).sum())} resampling steps; "
          f"final ESS {float(run.ess[-1]):.0f} of {args.particles}; {100 * online_queries:.0f} % of the planner "
          f"queries computed online")
    if offline is not None:
        print(f"log evidence: SMC {float(run.log_evidence[-1]):.2f}, exact {offline.log_evidence:.2f}")
    names = ["posterior.nc", "summary.json", "posterior.png", "timeline.png", "smc_diagnostics.png"]
    print(f"wrote {', '.join(str(out / n) for n in names)}")
    return 0


def cmd_infer(args) -> int:
    from .cli import CLIError

    mf = load_model_file(args.model)  # fail early, before any planning
    if mf.continuous:
        if args.method == "enum":
            raise CLIError(f"{mf.path}: the strengths are continuous (STRENGTH_RANGE), which exact enumeration "
                           "cannot sum over: use --method is or --method smc")
        return cmd_infer_continuous(args, mf)
    if args.method == "is":
        raise CLIError(f"{mf.path}: --method is samples continuous strengths, but this model file has a strength "
                       "grid (STRENGTHS): use --method enum or --method smc, or a model file with STRENGTH_RANGE")
    if args.method == "smc":
        return cmd_infer_smc(args, mf)
    if args.stimulus.suffix == ".jsonl":
        raise CLIError(f"{args.stimulus}: a stream file is read by --method smc (online); enumeration needs the "
                       "whole stimulus file (.npz)")
    stim = load_stimulus(args.stimulus)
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
