"""Speed of online SMC (issue #5) on the 10 s demo stimulus with the default 1000 particles: does it process
decision steps at least as fast as the video plays them (10 per second)?

Runs (each from cold worker processes):
- "as fast as consumed": frames arrive as fast as the filter takes them (a stimulus file), for the default
  planner with the default pruning margin (30 nats), without pruning, and for cheaper planners; decision
  steps per second of wall time from the first frame read to the last posterior (``run_online`` starts its
  workers and compiles the filter before it reads a frame), and the latency from a step's last frame to its
  posterior;
- "at video speed": frames arrive at the video's frame rate (a live source); the lag of the online
  posterior behind the video, per step and after the last frame.
For every run: the filter alone (the contraction of a step's tables and the SMC step), the fraction of the
planner queries computed online, the seconds ``complete_tables`` then needs for the exact offline answer,
and the agreement of the online posterior with that exact one.
``--model``: the model file (default: the default one, ``models/gspi_robust.py``); ``--name``: the result's name.
Usage:  .venv/bin/python benchmarks/bench_smc.py --workers 2 [--model models/gspi.py --name smc_speed_paper]
"""

import argparse
import json
import os
import platform
import time
from pathlib import Path

import jax
import numpy as np
from results_io import GSPI, save_result

from flatland_ppl.agents.generator import demo_stimulus
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.online import SMCSettings, complete_tables, offline_exact, run_online, stimulus_frames
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution, SearchBudget

ROOT = Path(__file__).resolve().parent.parent


def paced(stim):
    """The stimulus's frames, each released at its time in the video (frame k at (k + 1) / fps)."""
    start = time.perf_counter()
    for k, frame in enumerate(stimulus_frames(stim)):
        wait = start + (k + 1) / stim.fps - time.perf_counter()
        if wait > 0:
            time.sleep(wait)
        yield frame


def one(stim, mf, *, simulations, depth, workers, particles, margin, video_speed=False):
    frames = paced(stim) if video_speed else stimulus_frames(stim)
    execution = Execution(workers=workers, progress=False)
    r = run_online(stim.scene, stim.params, frames, mf, rng_key=jax.random.PRNGKey(0),
                   budget=SearchBudget(simulations=simulations, depth=depth), execution=execution,
                   settings=SMCSettings(particles=particles, prune_margin=margin))
    started = time.perf_counter()
    completed = complete_tables(r, execution)
    completion = time.perf_counter() - started
    exact, exact_ev = offline_exact(completed, execution)
    offline, online = summarise(exact), summarise(r)
    steps = len(r.step_seconds)
    steady = r.wall_seconds - r.step_seconds[0]  # after the first step: workers started, filter compiled
    return {
        "simulations": simulations, "depth": depth, "prune_margin": margin, "video_speed": video_speed,
        "decision_steps": steps, "wall_seconds": r.wall_seconds, "warmup_seconds": r.warmup_seconds, "video_seconds": steps * stim.params.decision_seconds,
        "steps_per_second": steps / r.wall_seconds,  # all steps, from the first frame read to the last posterior
        "steady_steps_per_second": (steps - 1) / steady,
        "first_step_seconds": float(r.step_seconds[0]),
        "median_latency_seconds": float(np.median(r.step_seconds[1:])),
        "max_latency_seconds": float(np.max(r.step_seconds[1:])),
        "final_latency_seconds": float(r.step_seconds[-1]),
        "filter_ms_per_step_median": float(np.median(r.filter_seconds[1:]) * 1e3),
        "filter_steps_per_second": float(1.0 / np.median(r.filter_seconds[1:])),
        "online_query_fraction": float(r.query_fraction.mean()),
        "final_alive_fraction": float(r.alive_fraction[-1]),
        "planner_cpu_seconds_per_step": float(r.tables.seconds[:, 1].mean()),
        "physics_cpu_seconds_per_step": float(r.tables.seconds[:, 0].mean()),
        "completion_seconds": completion,
        "max_abs_timeline_error": float(np.abs(online.timeline_probs - offline.timeline_probs).max()),
        "final_log_evidence_smc": float(r.smc.log_evidence[-1]), "final_log_evidence_exact": float(exact_ev[-1]),
        "resampling_steps": int(np.asarray(r.smc.resampled).sum()),
        "final_map_goals": online.map_hypothesis["goal_labels"],
    }


def main(args):
    stim = demo_stimulus()
    mf = load_model_file(args.model)
    kw = dict(workers=args.workers, particles=args.particles)
    rows = [one(stim, mf, simulations=48, depth=4, margin=30.0, **kw),
            one(stim, mf, simulations=48, depth=4, margin=30.0, video_speed=True, **kw),
            one(stim, mf, simulations=48, depth=4, margin=None, **kw),
            one(stim, mf, simulations=12, depth=3, margin=30.0, **kw),
            one(stim, mf, simulations=4, depth=2, margin=30.0, **kw)]
    out = {
        "video_steps_per_second": 1.0 / stim.params.decision_seconds, "particles": args.particles,
        "truth": stim.ground_truth["outcomes"]["goal_labels"], "runs": rows, "workers": args.workers,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "model": str(mf.path.relative_to(ROOT)) if mf.path.is_relative_to(ROOT) else str(mf.path),
        "command": f"benchmarks/bench_smc.py --workers {args.workers} --particles {args.particles}"
                   + (f" --model {args.model} --name {args.name}" if args.model else ""),
    }
    save_result(args.name, out, measures=GSPI)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)  # this script is an entry point: it chooses JAX's precision
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--particles", type=int, default=1000)
    parser.add_argument("--model", default=None, help="model file (default: the default model file)")
    parser.add_argument("--name", default="smc_speed", help="result name under benchmarks/results/")
    main(parser.parse_args())
