"""Simulation-based calibration of GSPI (issue #6 item 5): are its posteriors calibrated on its own prior?

For each index: a stimulus simulated from the model file's prior with the observer's planner
(``flatland_ppl.evaluation.calibration.simulate_from_prior``, seed ``--seed``, never used elsewhere), GSPI on it
(``run_exact``, one process each), and the randomised PIT of the truth under the posterior of every site,
goal label, the relationship and the strength comparison, written to ``RESULTS_DIR/stim_XXXXX.json``
(PITs, posterior probabilities, truth, seconds) as each finishes; a rerun skips the finished ones. Then the
uniformity tests (KS, chi-square on 10 bins, ArviZ pot_c) go to ``benchmarks/results/calibration.json`` and
the ECDF-PIT figure to ``docs/results/calibration_ecdf_pit.png``. See flatland_ppl/calibration.py.
Usage:  .venv/bin/python benchmarks/calibration.py --n 100 --workers 2
"""

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from results_io import EVALUATION, current_work, save_result

from flatland_ppl.evaluation.calibration import (
    pit_values,
    plot_ecdf_pit,
    simulate_from_prior,
    streams,
    uniformity_tests,
)
from flatland_ppl.gspi.model_file import DEFAULT_MODEL, load_model_file
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.parallel import imap_progress
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution, SearchBudget

HERE = Path(__file__).parent
ROOT = HERE.parent
_MODEL_FILES = {}  # per process: model path -> ModelFile (a loaded model file does not pickle)


def settings_of(args) -> dict:
    """What a stimulus's result depends on (a results folder holds one setting only)."""
    return {"seed": args.seed, "duration": args.duration, "simulations": args.simulations, "depth": args.depth,
            "stride": args.stride, "beta": args.beta, "model": str(Path(args.model).resolve()),
            **({"objects": args.objects} if args.objects != 1 else {})}  # left out at 1: folders from before resume


def run_one(job) -> tuple[int, float]:
    """Simulate, infer and rank stimulus ``index``; writes its JSON atomically."""
    index, settings, out = job
    mf = _MODEL_FILES.get(settings["model"])
    if mf is None:
        mf = _MODEL_FILES[settings["model"]] = load_model_file(settings["model"])
    started = time.perf_counter()
    stim = simulate_from_prior(mf, index, settings["seed"], duration=settings["duration"],
                               simulations=settings["simulations"], depth=settings["depth"],
                               objects=settings.get("objects", 1))
    simulated = time.perf_counter()
    rngs = streams(settings["seed"], index)
    run = run_exact(stim, mf, observer={"beta": settings["beta"]} if settings["beta"] is not None else None,
                    budget=SearchBudget(simulations=settings["simulations"], depth=settings["depth"],
                                        stride=settings["stride"], seed=rngs["inference"]),
                    execution=Execution(workers=1, progress=False))
    summary, result = summarise(run), run.enumeration
    inferred = time.perf_counter()
    ranked = pit_values(result, summary, stim.ground_truth, rngs["pit"], with_probs=True)
    payload = {"index": index, "pit": {k: v["pit"] for k, v in ranked.items()},
               "probs": {k: v["probs"] for k, v in ranked.items()},
               "true_index": {k: v["true_index"] for k, v in ranked.items()},
               "ground_truth": stim.ground_truth,
               "seconds": {"simulate": simulated - started, "infer": inferred - simulated,
                           "total": time.perf_counter() - started}}
    path = Path(out) / f"stim_{index:05d}.json"
    tmp = path.with_suffix(".json.tmp")
    tmp.write_text(json.dumps(payload))
    os.replace(tmp, path)
    return index, payload["seconds"]["total"]


def main(args):

    out = current_work(Path(args.results_dir), also=("benchmarks/calibration.py",))
    settings = settings_of(args)
    recorded = out / "settings.json"
    if recorded.exists():
        if json.loads(recorded.read_text()) != settings:
            raise SystemExit(f"{out} holds results with other settings ({recorded}); use another --results-dir")
    else:
        recorded.write_text(json.dumps(settings, indent=1))
    todo = [i for i in range(args.n) if not (out / f"stim_{i:05d}.json").exists()]
    jobs = [(i, settings, str(out)) for i in todo]
    for _ in imap_progress(run_one, jobs, workers=args.workers, desc="calibration", unit="stim", total=args.n,
                           initial=args.n - len(todo)):
        pass

    rows = [json.loads((out / f"stim_{i:05d}.json").read_text()) for i in range(args.n)]
    names = list(rows[0]["pit"])
    pits = {name: np.array([r["pit"][name] for r in rows]) for name in names}
    tests = uniformity_tests(pits)
    n_tests = 3 * len(names)  # KS, chi-square and pot_c per quantity
    threshold = 0.05 / n_tests
    smallest = {name: min(t["ks_p"], t["chi2_p"], t["pot_c_p"]) for name, t in tests.items()}
    figure = Path(args.figure)
    plot_ecdf_pit(pits, figure)
    seconds = {k: float(np.mean([r["seconds"][k] for r in rows])) for k in ("simulate", "infer", "total")}
    result = {
        "n_stimuli": args.n,
        "quantities": names,
        "tests": tests,
        "bonferroni_threshold": threshold,
        "rejected_at_bonferroni_0.05": sorted(name for name, p in smallest.items() if p < threshold),
        "smallest_p": smallest,
        "truth_frequencies": {
            "relationship": _counts(r["ground_truth"]["relationship"] for r in rows),
            "goal_labels": _counts(label for r in rows for label in r["ground_truth"]["outcomes"]["goal_labels"]),
        },
        "seconds_per_stimulus_mean": seconds["total"],
        "seconds_simulate_mean": seconds["simulate"],
        "seconds_infer_mean": seconds["infer"],
        "figure": _relative(figure),
        "settings": {**settings, "model": _relative(Path(settings["model"]))},
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "command": f"benchmarks/calibration.py --n {args.n} --seed {args.seed} --duration {args.duration} "
                   f"--simulations {args.simulations} --depth {args.depth} --stride {args.stride} "
                   f"--workers {args.workers} --model {_relative(Path(args.model))}"
                   + (f" --beta {args.beta}" if args.beta is not None else ""),
    }
    if args.issue:
        result["issue"] = args.issue
    save_result(args.result_name or result_name(args.model), result, measures=EVALUATION)
    for name in names:
        t = tests[name]
        print(f"{name:24s} KS p = {t['ks_p']:.3f}  chi2 p = {t['chi2_p']:.3f}  pot_c p = {t['pot_c_p']:.3f}")
    print(f"Bonferroni threshold {threshold:.4f}; rejected: {result['rejected_at_bonferroni_0.05'] or 'none'}; "
          f"{seconds['total']:.1f} s per stimulus; figure {figure}")


def result_name(model) -> str:
    """benchmarks/results/<name>.json of a model file: calibration.json for the paper's models/gspi.py,
    calibration_robust.json for models/gspi_robust.py, and so on."""
    stem = Path(model).stem
    return "calibration" if stem == "gspi" else f"calibration_{stem.removeprefix('gspi_')}"


def _counts(values) -> dict:
    out = {}
    for v in values:
        out[v] = out.get(v, 0) + 1
    return dict(sorted(out.items()))


def _relative(path: Path) -> str:
    path = Path(path).resolve()
    return str(path.relative_to(ROOT)) if path.is_relative_to(ROOT) else str(path)


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=100, help="stimuli simulated from the prior")
    parser.add_argument("--seed", type=int, default=300)
    parser.add_argument("--duration", type=float, default=3.0, help="seconds of each stimulus")
    parser.add_argument("--simulations", type=int, default=16, help="MCTS simulations (agents and observer)")
    parser.add_argument("--depth", type=int, default=3, help="MCTS depth (agents and observer)")
    parser.add_argument("--stride", type=int, default=1)
    parser.add_argument("--objects", type=int, default=1, help="objects per scene (1-4)")
    parser.add_argument("--beta", type=float, default=None, help="fix beta (default: the model file's)")
    parser.add_argument("--model", default=str(DEFAULT_MODEL), help="model file (default: the default model file)")
    parser.add_argument("--result-name", default=None,
                        help="benchmarks/results/<name>.json (default: calibration for models/gspi.py, "
                             "calibration_<x> for models/gspi_<x>.py)")
    parser.add_argument("--issue", default=None, help="the issue the run answers, for the report's heading")
    parser.add_argument("--workers", type=int, default=os.cpu_count(), help="stimuli in parallel")
    parser.add_argument("--results-dir", default=str(HERE / "work" / "calibration"))
    parser.add_argument("--figure", default=str(ROOT / "docs" / "results" / "calibration_ecdf_pit.png"))
    main(parser.parse_args())
