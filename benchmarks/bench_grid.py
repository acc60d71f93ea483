"""What the enlarged hypothesis grid of the default model file costs (issue #12): exact enumeration of the
demo stimulus with the paper's model file (8,100 hypotheses) and with the default one (the same grid times
the observer's latent noise levels), as a user runs it.

Each model file is run ``--repeat`` times as ``flatland infer docs/demo/stimulus.npz --model M --quiet``, in
rounds that run every model file once in turn (the ratio is the median over rounds of a round's ratio), each
time into a fresh folder (so the likelihood tables are computed afresh: the same work for both model files),
and timed as a whole process; then, in this process and on tables computed once, the part that differs is
timed on its own: enumeration with the model file (the contraction over every noise level included) and the
summary (the filtered posterior after every step). Target: the default costs at most 1.2 x the paper's wall
time. The CPU time of each run (the command and its processes) is recorded and compared the same way: the wall
time of a 10 s run moves by a fifth from one round to the next on a shared machine, its CPU time much less.
``--model NAME=PATH`` adds a candidate model file (for example ``benchmarks/models/gspi_robust_known_mass.py``),
timed the same way and reported with its own ratio to the paper's.

Usage:  .venv/bin/python benchmarks/bench_grid.py --workers 2 --repeat 5
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from model_specs import model_files
from results_io import PACKAGE, save_result

HERE = Path(__file__).parent
ROOT = HERE.parent
STIMULUS = ROOT / "docs" / "demo" / "stimulus.npz"
MODELS = {"paper": ROOT / "models" / "gspi.py", "default": ROOT / "models" / "gspi_robust.py"}
FLATLAND = Path(sys.executable).with_name("flatland")


def whole_run(model: Path, workers: int) -> tuple[float, float]:
    """(wall seconds, CPU seconds: user and system of the command and of every process it started and waited for)."""
    with tempfile.TemporaryDirectory() as folder:
        used = resource.getrusage(resource.RUSAGE_CHILDREN)
        started = time.perf_counter()
        subprocess.run([str(FLATLAND), "infer", str(STIMULUS), "--model", str(model), "--out", folder,
                        "--workers", str(workers), "--quiet"], check=True)
        seconds = time.perf_counter() - started
        now = resource.getrusage(resource.RUSAGE_CHILDREN)
        return seconds, (now.ru_utime - used.ru_utime) + (now.ru_stime - used.ru_stime)


def whole_runs(models: dict[str, Path], repeat: int, workers: int) -> tuple[dict[str, list[float]], dict]:
    """``repeat`` rounds, each running every model file once in turn: a slow spell of the machine falls on one
    round of all of them, not on one model file's runs. (wall seconds, CPU seconds) by model file."""
    runs, cpu = {name: [] for name in models}, {name: [] for name in models}
    for _ in range(repeat):
        for name, model in models.items():
            seconds, used = whole_run(model, workers)
            runs[name].append(seconds)
            cpu[name].append(used)
    return runs, cpu


def parts(models: dict, workers: int) -> dict:
    """In one process: the tables once, then each model file's enumeration and summary on them."""
    import jax

    jax.config.update("jax_enable_x64", True)
    from flatland_ppl.gspi.run import run_exact
    from flatland_ppl.physics.stimulus import load_stimulus
    from flatland_ppl.results.summary import summarise
    from flatland_ppl.settings import Execution

    stim = load_stimulus(STIMULUS)
    out = {}
    with tempfile.TemporaryDirectory() as cache:
        execution = Execution(workers=workers, cache_dir=Path(cache), progress=False)
        started = time.perf_counter()
        run_exact(stim, MODELS["default"], execution=execution)  # computes and caches the tables (and predictions)
        out["tables_and_first_run_seconds"] = time.perf_counter() - started
        for name, model in models.items():
            started = time.perf_counter()
            run = run_exact(stim, model, execution=execution)
            enumerated = time.perf_counter()
            summarise(run)
            out[name] = {"hypotheses": int(run.log_joint.size), "enumeration_seconds": enumerated - started,
                         "summary_seconds": time.perf_counter() - enumerated,
                         "grid_shape": list(run.log_joint.shape)}
    return out


def main(args, models: dict[str, Path]):
    runs, cpu = whole_runs(models, args.repeat, args.workers)
    medians = {name: statistics.median(v) for name, v in runs.items()}
    paired = {name: [a / b for a, b in zip(v, runs["paper"])] for name, v in runs.items() if name != "paper"}
    ratios = {name: statistics.median(v) for name, v in paired.items()}  # the median over rounds of a round's ratio
    # the CPU time the same way: less sensitive than the wall time to what else the machine runs
    paired_cpu = {name: [a / b for a, b in zip(v, cpu["paper"])] for name, v in cpu.items() if name != "paper"}
    result = {
        "stimulus": str(STIMULUS.relative_to(ROOT)), "models": {k: str(v.relative_to(ROOT)) for k, v in models.items()},
        "whole_run_seconds": runs, "median_seconds": medians, "paired_ratios": paired, "ratio": ratios["default"],
        "whole_run_cpu_seconds": cpu, "median_cpu_seconds": {name: statistics.median(v) for name, v in cpu.items()},
        "paired_cpu_ratios": paired_cpu, "cpu_ratios": {name: statistics.median(v) for name, v in paired_cpu.items()},
        "candidate_ratios": {k: ratios[k] for k in models if k not in MODELS},
        "target_ratio": 1.2, "parts": parts(models, args.workers), "workers": args.workers, "repeat": args.repeat,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "command": f"benchmarks/bench_grid.py --workers {args.workers} --repeat {args.repeat}"
                   + "".join(f" --model {m}" for m in args.model or []),
    }
    save_result("grid_speed", result, measures=[*PACKAGE, "benchmarks/models/**"] if args.model else PACKAGE)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--repeat", type=int, default=3)
    parser.add_argument("--model", action="append", help="a candidate model file to time beside them, NAME=PATH")
    args = parser.parse_args()
    main(args, model_files(args.model, MODELS, parser))
