"""Cost of continuous strengths (issue #5) on the 10 s demo stimulus: the planner tables on the strength
lattice against the 3-level grid's, and the samplers on top of them (adaptive importance sampling and
Rao-Blackwellised SMC), with the forces they recover (truth: 20 and 45).

Usage:  .venv/bin/python benchmarks/bench_continuous.py --workers 2
"""

import argparse
import json
import os
import platform
import shutil
import time
from pathlib import Path

from results_io import GSPI, save_result

from flatland_ppl.agents.generator import demo_stimulus
from flatland_ppl.gspi.continuous import continuous_likelihood, run_continuous
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.prepare import prepare
from flatland_ppl.gspi.tables import TableSettings, compute_tables
from flatland_ppl.results.particles import summarise_continuous
from flatland_ppl.settings import Execution

WORK = Path(__file__).parent / "work" / "continuous"
MODEL = Path(__file__).resolve().parents[1] / "models" / "gspi_continuous.py"


def timed(fn):
    started = time.perf_counter()
    out = fn()
    return out, time.perf_counter() - started


def main(args):
    stim = demo_stimulus()
    shutil.rmtree(WORK, ignore_errors=True)  # every table from scratch
    execution = Execution(workers=args.workers, cache_dir=WORK, progress=False)
    grid, grid_wall = timed(lambda: compute_tables(stim, TableSettings(), Execution(workers=args.workers,
                                                                                  progress=False)))
    mf = load_model_file(MODEL)
    lik = continuous_likelihood(stim, prepare(stim.scene, mf, lattice_levels=args.levels), execution)
    lattice, lattice_wall = timed(lik.host_tables)
    samplers = {}
    for method, particles in (("is", 1000), ("smc", 256)):
        run, seconds = timed(lambda: run_continuous(stim, mf, method=method, particles=particles, proposal="adaptive",
                                                    lattice_levels=args.levels, execution=execution))
        summary, weighted = summarise_continuous(run), run.particles
        samplers[method] = {"particles": particles, "seconds_with_cached_tables": seconds,
                            "force_means": summary.strength_mean.tolist(), "force_sds": summary.strength_sd.tolist(),
                            "ess": float(weighted.ess), "pareto_k": float(weighted.pareto_k)}
    out = {
        "stimulus_seconds": stim.duration, "decision_steps": int(stim.n_decisions), "lattice_levels": args.levels,
        "lattice": [float(f) for f in lik.lattice],
        "grid": {"levels": 3, "wall_seconds": grid_wall, "planner_cpu_seconds": float(grid.seconds[:, 1].sum()),
                 "physics_cpu_seconds": float(grid.seconds[:, 0].sum())},
        "lattice_tables": {"wall_seconds": lattice_wall,
                           "planner_cpu_seconds": float(lattice.tables.seconds[:, 1].sum()),
                           "physics_cpu_seconds": float(lattice.tables.seconds[:, 0].sum())},
        "samplers": samplers, "true_forces": [float(f) for f in stim.ground_truth["strengths"]],
        "workers": args.workers,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "command": f"benchmarks/bench_continuous.py --workers {args.workers} --levels {args.levels}",
    }
    save_result("continuous_speed", out, measures=GSPI)
    print(json.dumps(out, indent=1))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--levels", type=int, default=7, help="strength lattice levels (default 7)")
    main(parser.parse_args())
