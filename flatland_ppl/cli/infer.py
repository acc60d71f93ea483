"""``flatland infer`` / ``python -m flatland_ppl.infer``: GSPI on one stimulus with a NumPyro model file.

Writes into ``--out``: ``posterior.nc`` (an ArviZ DataTree), ``summary.json`` (schema
``flatland-gspi-summary/1``), ``posterior.png`` (goal labels, relationship, strength), ``timeline.png``
(goal posterior over time under the video's key frames), the method's own figures, ``view.html`` (the results
viewer, ``flatland_ppl.results.viewer``; not with ``--no-view``) and ``cache/`` (the likelihood tables, reused on
a second run); see ``flatland_ppl.results.outputs``.

A model file is Python that runs with your rights: use only model files you trust.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np

from flatland_ppl.cli.options import (
    HelpFormatter,
    add_budget_flags,
    add_model_timeout,
    add_observer_flags,
    add_quiet,
    add_workers,
    apply_model_timeout,
    budget,
    execution,
    fraction,
    margin,
    observer_overrides,
    positive,
)
from flatland_ppl.errors import UsageError
from flatland_ppl.parallel import WarmStart

METHODS = ("enum", "smc", "is")
DESCRIPTION = ("GSPI: infer each agent's goal, the relationship and the strengths from one stimulus, with a NumPyro "
               "model file (Python that runs with your rights: use only model files you trust).")


def build_parser(parser: argparse.ArgumentParser | None = None) -> argparse.ArgumentParser:
    """The options of ``flatland infer`` (on ``parser``, or a parser of its own for ``python -m``)."""
    parser = parser or argparse.ArgumentParser(prog="python -m flatland_ppl.infer", description=DESCRIPTION,
                                               formatter_class=HelpFormatter)
    parser.add_argument("stimulus", type=Path, help="stimulus file (.npz), or with --method smc a stream file (.jsonl) "
                        "that may still be being written")
    parser.add_argument("--model", type=Path, default=None,
                        help="NumPyro model file, Python that runs with your rights (default: models/gspi_robust.py)")
    add_model_timeout(parser)
    parser.add_argument("--method", choices=METHODS, default="enum",
                        help="enum: exact enumeration; smc: online sequential Monte Carlo, step by step (or SMC over "
                             "continuous strengths); is: importance sampling over continuous strengths")
    parser.add_argument("--out", type=Path, default=Path("gspi_output"), help="output folder")
    parser.add_argument("--draws", type=positive(int), default=2000, help="posterior draws for ArviZ (enumeration; SMC and importance sampling give as many as their "
                             "weights' effective sample size)")
    parser.add_argument("--seed", type=int, default=0, help="seed of the planner queries, the SMC and the draws")
    parser.add_argument("--no-view", action="store_true",
                        help="do not write view.html (the results viewer: one self-contained page with the video "
                             "and the goal posterior over time; 'flatland view' writes it later)")
    add_workers(parser)
    add_quiet(parser)
    add_observer_flags(parser)
    add_budget_flags(parser)
    smc_opts = parser.add_argument_group("SMC (--method smc) and importance sampling (--method is)")
    smc_opts.add_argument("--particles", type=positive(int), default=None,
                          help="number of particles (default: 1000; 256 for SMC over continuous strengths)")
    smc_opts.add_argument("--ess-threshold", type=fraction, default=0.5,
                          help="resample when ESS < this fraction of the particles")
    smc_opts.add_argument("--resampler", choices=("systematic", "stratified", "multinomial", "residual"),
                          default="systematic", help="resampling scheme")
    smc_opts.add_argument("--sweeps", type=positive(int), default=None,
                          help="rejuvenation after each resampling: Gibbs sweeps over the grid's sites (default: 1), "
                               "or random-walk Metropolis-Hastings moves on continuous strengths (default: 2)")
    smc_opts.add_argument("--proposal", choices=("prior", "adaptive"), default="adaptive",
                          help="importance sampling proposal: the prior, or a Gaussian fitted to a prior pilot run")
    smc_opts.add_argument("--lattice-levels", type=positive(int), default=7,
                          help="continuous strengths: levels of the strength lattice the planner tables are "
                               "computed on and interpolated between")
    smc_opts.add_argument("--timeout", type=positive(float), default=30.0,
                          help="seconds to wait for a new frame of a stream file (.jsonl) being written")
    smc_opts.add_argument("--prune-margin", type=margin, default=30.0,
                          help="online SMC: drop hypotheses more than this many nats below the best and stop "
                               "computing the planner queries only they read ('none': never prune)")
    smc_opts.add_argument("--no-offline", action="store_true",
                          help="skip the exact answer drawn beside the online one (and computing the planner "
                               "queries that pruning skipped, which it needs)")
    parser.set_defaults(warm_pool=warm_pool_modules)
    return parser


def warm_pool_modules(args) -> WarmStart | None:
    """What the worker processes of this run do when they are started ahead (``parallel.warm_pool``): import the
    likelihood tables' planner and build the stimulus's scene geometry (``tables.warm_worker``), for a whole
    stimulus file (exact enumeration, importance sampling). None for online SMC, which starts its own workers,
    and for stream files."""
    if args.method == "smc" or args.stimulus.suffix == ".jsonl":
        return None
    return WarmStart(("flatland_ppl.gspi.tables",), "flatland_ppl.gspi.tables:warm_worker", (str(args.stimulus),))


def _say_wrote(out: Path, names) -> None:
    print(f"wrote {', '.join(str(out / name) for name in names)}")


def _with_view(args, names, ahead=None) -> list:
    """``names``, and view.html (the results viewer) written from the files just written, unless --no-view
    (``ahead``: the :class:`OutputsAhead` that may have encoded its video)."""
    if args.no_view:
        return list(names)
    from flatland_ppl.results.viewer import VIEW_NAME, write_viewer

    write_viewer(args.out, stimulus=args.stimulus, video=ahead.video() if ahead is not None else None)
    return [*names, VIEW_NAME]


def cmd_infer_continuous(args, mf) -> int:
    """``flatland infer --method is|smc`` with a continuous-strength model file (STRENGTH_RANGE)."""

    from flatland_ppl.gspi.continuous import run_continuous
    from flatland_ppl.physics.stimulus import load_stimulus
    from flatland_ppl.results.outputs import readable_table, write_continuous_outputs
    from flatland_ppl.results.particles import plain_language_continuous, summarise_continuous

    if args.stimulus.suffix == ".jsonl":
        raise UsageError(f"{args.stimulus}: streams are read by grid models (--method smc with STRENGTHS); continuous "
                         "strengths need the whole stimulus file (.npz)")
    stim = load_stimulus(args.stimulus)
    n = args.particles or (256 if args.method == "smc" else 1000)
    options = {"ess_threshold": args.ess_threshold, "n_moves": args.sweeps or 2} if args.method == "smc" else None
    run = run_continuous(stim, mf, method=args.method, observer=observer_overrides(args), budget=budget(args),
                         execution=execution(args, args.out / "cache"), particles=n, proposal=args.proposal,
                         lattice_levels=args.lattice_levels, smc_options=options)
    summary = summarise_continuous(run)
    dt, names = write_continuous_outputs(stim, run, summary, args.out, method=args.method, draws=args.draws,
                                         seed=args.seed, stimulus_path=args.stimulus)
    print(readable_table(dt))
    print("\n".join(plain_language_continuous(summary)))
    for note in summary.weight_warnings:
        print(f"warning: {args.method}: {note}", file=sys.stderr)
    _say_wrote(args.out, _with_view(args, names))
    return 0


def cmd_infer_smc(args, mf) -> int:
    """``flatland infer --method smc``: online SMC over a stimulus file or a stream file being written."""
    import jax

    from flatland_ppl.gspi.online import SMCSettings, complete_tables, offline_exact, run_online, stimulus_frames
    from flatland_ppl.physics.stimulus import load_stimulus
    from flatland_ppl.physics.stream import read_stream
    from flatland_ppl.results.outputs import write_online_outputs
    from flatland_ppl.results.summary import plain_language, summarise

    settings = SMCSettings(particles=args.particles or 1000, ess_threshold=args.ess_threshold,
                           resampler=args.resampler, sweeps=args.sweeps or 1, prune_margin=args.prune_margin)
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

    run_execution = execution(args, args.out / "cache")
    try:
        result = run_online(scene, params, frames, mf, rng_key=jax.random.PRNGKey(args.seed),
                            observer=observer_overrides(args), budget=budget(args), execution=run_execution,
                            settings=settings, on_step=on_step, ground_truth=truth)
    finally:
        bar.close()
    online_fractions = result.query_fraction  # before completing the tables
    offline, exact_ev, exact = None, None, None
    if not args.no_offline:
        result = complete_tables(result, run_execution)
        exact, exact_ev = offline_exact(result, run_execution)
        offline = summarise(exact)
    summary = summarise(result)
    _, names = write_online_outputs(result, summary, args.out, offline=offline, exact_log_evidence=exact_ev,
                                    online_query_fraction=online_fractions, stimulus_path=args.stimulus,
                                    offline_run=exact, seed=args.seed)
    print("\n".join(plain_language(summary)))
    smc = result.smc
    steps = len(result.step_seconds)
    print(f"SMC: {steps} steps in {result.wall_seconds:.1f} s after {result.warmup_seconds:.1f} s of warm-up "
          f"({steps / result.wall_seconds:.1f} steps/s; the video "
          f"plays {1 / params.decision_seconds:.0f}); {int(np.asarray(smc.resampled).sum())} resampling steps; "
          f"final ESS {float(smc.ess[-1]):.0f} of {settings.particles}; {100 * float(online_fractions.mean()):.0f} % "
          f"of the planner queries computed online")
    if offline is not None:
        print(f"log evidence: SMC {float(smc.log_evidence[-1]):.2f}, exact {offline.log_evidence:.2f}")
    _say_wrote(args.out, _with_view(args, names))
    return 0


def cmd_infer(args) -> int:
    """``flatland infer``: exact enumeration (grid model files), online SMC, or continuous strengths."""

    from flatland_ppl.gspi.model_file import load_model_file
    from flatland_ppl.gspi.run import run_exact
    from flatland_ppl.physics.stimulus import load_stimulus
    from flatland_ppl.results.ahead import OutputsAhead

    apply_model_timeout(args)
    mf = load_model_file(args.model)  # fail early, before any planning
    if mf.continuous:
        if args.method == "enum":
            raise UsageError(f"{mf.path}: the strengths are continuous (STRENGTH_RANGE), which exact enumeration "
                             "cannot sum over: use --method is or --method smc")
        return cmd_infer_continuous(args, mf)
    if args.method == "is":
        raise UsageError(f"{mf.path}: --method is samples continuous strengths, but this model file has a strength "
                         "grid (STRENGTHS): use --method enum or --method smc, or a model file with STRENGTH_RANGE")
    if args.method == "smc":
        return cmd_infer_smc(args, mf)
    if args.stimulus.suffix == ".jsonl":
        raise UsageError(f"{args.stimulus}: a stream file is read by --method smc (online); enumeration needs the "
                         "whole stimulus file (.npz)")
    stim = load_stimulus(args.stimulus)
    ahead = OutputsAhead(args.stimulus, video=not args.no_view)  # warms the writers while the tables are computed
    run = run_exact(stim, mf, observer=observer_overrides(args), budget=budget(args),
                    execution=execution(args, args.out / "cache"))
    ahead.start_video()  # on the core the summary and the outputs leave idle
    from flatland_ppl.results.outputs import readable_table, write_exact_outputs  # imported by ahead's thread
    from flatland_ppl.results.summary import plain_language, summarise

    summary = summarise(run)
    ahead.ready()
    dt, written = write_exact_outputs(stim, run, summary, args.out, draws=args.draws, seed=args.seed,
                                      stimulus_path=args.stimulus)
    print(readable_table(dt))
    print("\n".join(plain_language(summary)))
    _say_wrote(args.out, _with_view(args, written, ahead))
    return 0


def add_infer(sub) -> None:
    p = sub.add_parser("infer", help="GSPI: infer goals, relationship and strengths from a stimulus",
                       formatter_class=HelpFormatter, description=DESCRIPTION)
    build_parser(p)
    p.set_defaults(run=cmd_infer)


def main(argv=None) -> int:
    """``python -m flatland_ppl.infer``: the same as ``flatland infer``."""
    from flatland_ppl.cli import run_command

    args = build_parser().parse_args(argv)
    args.command = "infer"
    return run_command(args, cmd_infer)


__all__ = ["METHODS", "add_infer", "build_parser", "cmd_infer", "main", "warm_pool_modules"]
