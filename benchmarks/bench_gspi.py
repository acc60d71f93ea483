"""Speed of GSPI on one 10 s stimulus over the default grid (issue #4): 10 goals x 3 strengths x 3 alpha per
agent, both agents = 8,100 hypotheses, with the time broken down into planner tables, physics predictions and
the contraction + enumeration.

Usage:  .venv/bin/python benchmarks/bench_gspi.py --workers 2 [--simulations 48 --depth 4]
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
from flatland_ppl.gspi.contraction import log_likelihood_grid
from flatland_ppl.gspi.prepare import prepare
from flatland_ppl.gspi.tables import compute_tables
from flatland_ppl.inference import enumerate_model
from flatland_ppl.settings import Execution, SearchBudget

ROOT = Path(__file__).resolve().parent.parent


def main(args):
    stim = demo_stimulus()
    prepared = prepare(stim.scene, ROOT / args.model, budget=SearchBudget(simulations=args.simulations,
                                                                          depth=args.depth, stride=args.stride))
    mf = prepared.model
    t0 = time.perf_counter()
    tables = compute_tables(stim, prepared.tables, Execution(workers=args.workers, progress=False))
    tables_wall = time.perf_counter() - t0
    physics_cpu, planner_cpu = tables.seconds.sum(axis=0)
    host = {k: np.asarray(v) for k, v in tables._asdict().items()}
    grid = jax.jit(lambda tb: log_likelihood_grid(tb, mf.alphas))
    grid(host).block_until_ready()  # compile once
    t1 = time.perf_counter()
    for _ in range(args.repeat):
        grid(host).block_until_ready()
    contraction = (time.perf_counter() - t1) / args.repeat
    lik = prepared.likelihood(lambda: tables)
    t2 = time.perf_counter()
    result = enumerate_model(mf.model, lik)
    enumeration = time.perf_counter() - t2
    total = tables_wall + enumeration
    out = {
        "hypotheses": int(result.posterior.size),
        "decision_steps": int(len(tables.steps)),
        "total_seconds": total,
        "tables_wall_seconds": tables_wall,
        "physics_predictions_cpu_seconds": float(physics_cpu),
        "planner_queries_cpu_seconds": float(planner_cpu),
        "contraction_seconds_jit": contraction,
        "enumeration_seconds_including_trace": enumeration,
        "video_seconds": stim.duration,
        "settings": {"simulations": args.simulations, "depth": args.depth, "stride": args.stride,
                     "workers": args.workers, "strengths": mf.strengths, "alphas": mf.alphas},
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "model": args.model,
        "command": f"benchmarks/bench_gspi.py --workers {args.workers} --simulations {args.simulations} "
                   f"--depth {args.depth} --stride {args.stride} --model {args.model}",
    }
    save_result("gspi_speed", out, measures=GSPI)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    jax.config.update("jax_enable_x64", True)  # this script is an entry point: it chooses JAX's precision
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--simulations", type=int, default=48)
    parser.add_argument("--depth", type=int, default=4)
    parser.add_argument("--stride", type=int, default=1)
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--model", default="models/gspi.py",
                        help="model file, relative to the repository (default: the paper's, whose fixed observer "
                             "the contraction timed here assumes)")
    main(parser.parse_args())
