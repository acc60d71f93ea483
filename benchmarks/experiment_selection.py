"""Choosing the experiment's stimuli (issue #17): ``flatland experiment select`` on 200 generated stimuli.

1. generates the pool, ``--pool-size`` stimuli with seed 7100 (a seed that chose no setting), into
   ``benchmarks/work/selection/pool`` (resumable);
2. takes the cue models of ``benchmarks/work/selection/cues`` if this benchmark trained them before, else those
   of ``benchmarks/work/cues`` (``benchmarks/paper_comparison.py``) if present, else trains them on
   ``--train`` other stimuli (seed 7000) into ``benchmarks/work/selection/cues``;
3. runs ``flatland evaluate`` on the pool (GSPI with the default model file and the cue models; every result
   written as it finishes, so a rerun resumes) into ``benchmarks/work/selection/evaluation``;
4. runs ``flatland experiment select --n 30 --separate 1`` on the pool with those judgements (and, for the
   record, the same choice by variety alone and by variety and ambiguity), copies ``report.md``,
   ``selection.json`` and ``selection.png`` to ``docs/experiment/selection/`` and writes
   ``benchmarks/results/experiment_selection.json``.

Paths are given relative to the repository, so the shipped files name no machine paths.

Usage:  .venv/bin/python benchmarks/experiment_selection.py --workers 2      (about 2 h from scratch on 2 cores)
"""

import argparse
import json
import os
import platform
import shutil
import subprocess
import sys
import time
from pathlib import Path

from results_io import current_work, save_result

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.evaluation.cues import train_cue_models
from flatland_ppl.evaluation.evaluate import evaluate
from flatland_ppl.experiment.select import select, summary
from flatland_ppl.settings import Execution, SearchBudget

HERE = Path(__file__).parent
ROOT = HERE.parent
POOL_SEED, TRAIN_SEED = 7100, 7000
SHIPPED = ("report.md", "selection.json", "selection.png")


def relative(path: Path) -> Path:
    return Path(os.path.relpath(Path(path).resolve(), ROOT))


def cue_models(work: Path, args) -> tuple[Path, str]:
    """(the cue-model folder, where it came from): this benchmark's, the paper comparison's, or trained now."""
    own, shared = work / "cues", current_work(HERE / "work" / "cues")
    if (own / "cues.json").exists():
        return own, "trained by this benchmark"
    if (shared / "cues.json").exists():
        return shared, "benchmarks/paper_comparison.py's"
    train = work / "train"
    generate(train, n=args.train, seed=TRAIN_SEED, config=GeneratorConfig(), workers=args.workers)
    train_cue_models(train, own, seed=0)
    return own, "trained by this benchmark"


def main(args):
    os.chdir(ROOT)
    work = relative(current_work(Path(args.results_dir), also=("benchmarks/experiment_selection.py",)))
    pool, out, evaluation = work / "pool", work / "selection", work / "evaluation"
    started = time.perf_counter()
    generate(pool, n=args.pool_size, seed=POOL_SEED, config=GeneratorConfig(), workers=args.workers)
    generated = time.perf_counter()
    cues, cue_source = cue_models(work, args)
    cues = relative(cues)
    trained = time.perf_counter()
    table = evaluate(pool, cues, evaluation, budget=SearchBudget(simulations=args.simulations, depth=args.depth),
                     execution=Execution(workers=args.workers, cache_dir=work / "cache"))
    evaluated = time.perf_counter()
    command = ["experiment", "select", "--pool", str(pool), "--n", str(args.n), "--judgements", str(evaluation),
               "--separate", "1", "--seed", "0", "--out", str(out)]
    subprocess.run([sys.executable, "-m", "flatland_ppl.cli", *command], check=True)
    docs = ROOT / "docs" / "experiment" / "selection"
    docs.mkdir(parents=True, exist_ok=True)
    for name in SHIPPED:
        shutil.copy(out / name, docs / name)

    chosen = json.loads((out / "selection.json").read_text())
    arms = {"variety": {}, "variety+ambiguity": {"judgements": evaluation},
            "variety+ambiguity+separation": {"judgements": evaluation, "separation_weight": 1.0}}
    full = select(pool, args.n, seed=0, judgements=evaluation, separation_weight=1.0)
    position = {s.stem: i for i, s in enumerate(full.pool)}
    compared = {}
    for name, kw in arms.items():  # every arm is scored by the same judgements, whether or not it used them
        sel = select(pool, args.n, seed=0, **kw)
        sm = summary(sel)
        idx = [position[s.stem] for s in sel.chosen]
        compared[name] = {"stimuli": [s.stem for s in sel.chosen], "strata_covered": sm["strata_covered"],
                          "coverage_value": sm["coverage_value"], "evenness": sm["evenness"],
                          "chosen_ambiguity_mean": float(full.ambiguity[idx].mean()),
                          "chosen_separation_mean": float(full.separation[idx].mean())}
    assert compared["variety+ambiguity+separation"]["stimuli"] == [c["stimulus"] for c in chosen["chosen"]]
    save_result("experiment_selection", {
        "n_pool": chosen["n_pool"], "n": chosen["n"], "pool_seed": POOL_SEED, "cue_models": chosen["cue_models"],
        "cue_models_from": cue_source, "summary": chosen["summary"], "arms": compared,
        "gspi_against_truth_on_pool": table["against_truth"]["gspi"], "gspi_settings": table["gspi_settings"],
        "seconds": {"generate": generated - started, "cue_models": trained - generated,
                    "evaluate": evaluated - trained, "total": time.perf_counter() - started},
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "command": "benchmarks/experiment_selection.py " + " ".join(sys.argv[1:]),
        "select_command": "flatland " + " ".join(command),
    })
    print((docs / "report.md").read_text())


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--pool-size", type=int, default=200, help="generated stimuli to choose from")
    parser.add_argument("--n", type=int, default=30, help="stimuli to choose (the paper's 30)")
    parser.add_argument("--train", type=int, default=200, help="training stimuli, if the cue models are trained here")
    parser.add_argument("--simulations", type=int, default=48, help="GSPI: MCTS simulations per query")
    parser.add_argument("--depth", type=int, default=4, help="GSPI: MCTS depth")
    parser.add_argument("--workers", type=int, default=None, help="processes (default: every core)")
    parser.add_argument("--results-dir", default=str(HERE / "work" / "selection"), help="where stimuli and results go")
    main(parser.parse_args())
