"""GSPI accuracy against ground truth (issue #4) on held-out generated stimuli in the paper's set-up
(2 agents, 1 object, 4 landmarks, 10 s, relationships mixed).

Generates N stimuli (seed 200, never used elsewhere, nor for choosing settings) with ``flatland_ppl.agents.generator``, runs GSPI on each with
the model file (``--model``, default ``models/gspi.py``; each result written to
``RESULTS_DIR/gspi/<settings>/stim_XXXXX.json`` as it finishes, one folder per model file and planner budget, so a
rerun with the same settings resumes and one with others starts its own), then reports:
- goal: Pearson r between the posterior over the 12 goal labels and the one-hot true label (all stimuli x
  agents x labels), and the accuracy of the MAP label;
- relation: accuracy of the MAP relationship and r between P(neutral/friendly/adversarial) and the one-hot truth;
- strength: r between E[f_0 - f_1] and the true difference, and the accuracy of the MAP comparison.
Usage:  .venv/bin/python benchmarks/accuracy.py --n 30 --workers 2
"""

import argparse
import hashlib
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from results_io import GSPI, current_work, paper_figure, save_result

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.results.summary import RELATIONS, summarise, to_json
from flatland_ppl.settings import Execution, SearchBudget
from flatland_ppl.vocabulary import choice_credit

HERE = Path(__file__).parent
DEFAULTS = {"model": "models/gspi.py", "beta": None, "simulations": 48, "depth": 4, "stride": 1,
            "result_name": "accuracy"}


def settings_key(settings: dict) -> str:
    """A folder name for one setting of the judgements ("model-gspi-<its content's hash>_sims-48_depth-4_stride-1
    [_beta-20]"): the model file by content too, since one outside the checkout is in no code hash."""
    digest = hashlib.sha256(Path(settings["model"]).read_bytes()).hexdigest()[:10]
    parts = [f"model-{Path(settings['model']).stem}-{digest}", f"sims-{settings['simulations']}",
             f"depth-{settings['depth']}", f"stride-{settings['stride']}"]
    if settings["beta"] is not None:
        parts.append(f"beta-{settings['beta']:g}")
    return "_".join(parts)


def command(args) -> str:
    """The command line of this run: every setting that differs from the defaults (so that it reruns the same)."""
    words = [f"benchmarks/accuracy.py --n {args.n} --workers {args.workers}"]
    for flag in ("model", "beta", "simulations", "depth", "stride", "result_name"):
        value = getattr(args, flag)
        if value != DEFAULTS[flag]:
            words.append(f"--{flag.replace('_', '-')} {value}")
    return " ".join(words)


def main(args):
    root = current_work(Path(args.results_dir))  # stimuli and tables, shared with pruning.py and paper_comparison.py
    stim_dir = root / "stimuli"
    generate(stim_dir, n=args.n, seed=200, config=GeneratorConfig(), workers=args.workers)
    settings = {"model": args.model, "beta": args.beta, "simulations": args.simulations, "depth": args.depth,
                "stride": args.stride}
    # this script's own rows, one folder per setting: a row judged with another model file or budget is never reused
    out_dir = current_work(root / "gspi" / settings_key(settings), also=("benchmarks/accuracy.py",))
    for i in range(args.n):
        path = out_dir / f"stim_{i:05d}.json"
        if path.exists():
            continue
        stim = load_stimulus(stim_dir / f"stim_{i:05d}.npz")
        t = time.perf_counter()
        summary = summarise(run_exact(stim, args.model, observer={"beta": args.beta} if args.beta is not None else None,
                                      budget=SearchBudget(simulations=args.simulations, depth=args.depth,
                                                          stride=args.stride),
                                      execution=Execution(workers=args.workers, cache_dir=root / "cache",
                                                          progress=False)))
        payload = to_json(summary)
        payload["seconds"] = time.perf_counter() - t
        payload["ground_truth"] = stim.ground_truth
        tmp = path.with_suffix(".tmp")
        tmp.write_text(json.dumps(payload))
        os.replace(tmp, path)
        print(f"stimulus {i}: {payload['seconds']:.1f} s; MAP {[a['map_goal'] for a in payload['agents'].values()]} "
              f"truth {stim.ground_truth['outcomes']['goal_labels']}", flush=True)
    rows = [json.loads((out_dir / f"stim_{i:05d}.json").read_text()) for i in range(args.n)]
    goal_p, goal_t, goal_hit = [], [], []
    rel_p, rel_t, rel_hit = [], [], []
    diff_e, diff_t, cmp_hit = [], [], []
    for r in rows:
        truth = r["ground_truth"]
        for k, (name, agent) in enumerate(r["agents"].items()):
            labels = list(agent["goal_probs"])
            p = np.array(list(agent["goal_probs"].values()))
            true = truth["outcomes"]["goal_labels"][k]
            goal_p += list(p)
            goal_t += [float(label == true) for label in labels]
            goal_hit.append(choice_credit(p, labels.index(true)))  # a tie of k labels counts 1/k
        p = np.array([r["relationship"][c] for c in RELATIONS])
        rel_p += list(p)
        rel_t += [float(c == truth["relationship"]) for c in RELATIONS]
        rel_hit.append(choice_credit(p, RELATIONS.index(truth["relationship"])))
        d = truth["strengths"][0] - truth["strengths"][1]
        diff_e.append(r["strength"]["expected_difference"])
        diff_t.append(d)
        probs = [r["strength"]["p_stronger"], r["strength"]["p_same"], r["strength"]["p_weaker"]]
        cmp_hit.append(choice_credit(probs, 0 if d > 0 else 1 if d == 0 else 2))
    result = {
        "n_stimuli": args.n,
        "goal_correlation": float(np.corrcoef(goal_p, goal_t)[0, 1]),
        "goal_map_accuracy": float(np.mean(goal_hit)),
        "relation_accuracy": float(np.mean(rel_hit)),
        "relation_correlation": float(np.corrcoef(rel_p, rel_t)[0, 1]),
        "strength_correlation": float(np.corrcoef(diff_e, diff_t)[0, 1]),
        "strength_comparison_accuracy": float(np.mean(cmp_hit)),
        "paper_humans_vs_ground_truth": paper_figure("table1_humans_vs_truth"),  # benchmarks/data/paper_figures.json
        "seconds_per_stimulus_mean": float(np.mean([r["seconds"] for r in rows])),
        "settings": settings,
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "command": command(args),
    }
    save_result(args.result_name, result, measures=GSPI)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=30)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--beta", type=float, default=DEFAULTS["beta"], help="fix beta (default: the model file's)")
    parser.add_argument("--model", default=DEFAULTS["model"], help="model file (default: the paper's)")
    parser.add_argument("--simulations", type=int, default=DEFAULTS["simulations"])
    parser.add_argument("--depth", type=int, default=DEFAULTS["depth"])
    parser.add_argument("--stride", type=int, default=DEFAULTS["stride"])
    parser.add_argument("--result-name", default=DEFAULTS["result_name"],
                        help="the results file, benchmarks/results/NAME.json (default: accuracy, the one RESULTS.md "
                             "reports; give another for a run with other settings)")
    parser.add_argument("--results-dir", default=str(HERE / "work" / "accuracy"))
    main(parser.parse_args())
