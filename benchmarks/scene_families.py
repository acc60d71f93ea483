"""Beyond the paper's set-up (issue #13): scenes with more objects, and chases read with the avoid goal type.

1. **Objects.** For each number of objects N in ``--objects`` (default 1 and 2): ``--n-train`` training and
   ``--n-test`` test stimuli from ``flatland generate --objects N`` (seeds 5100 + N and 5200 + N, which chose
   no setting), the cue models trained on the first, and ``flatland evaluate`` (GSPI with the default model
   file and the three cue models) on the second: the same pipeline as the commands, scored against the
   truth. The goal labels of an N-object scene are 4 (N + 1) landmark goals, N + 1 approach goals, help and
   hinder (12 for N = 1, 17 for N = 2).
2. **Chases.** ``--chases`` stimuli of ``flatland generate --scenario chase`` (seed 5300): one agent, drawn
   uniformly, approaches the other, which avoids it (keeps a gap of 4), both neutral. GSPI with
   ``models/gspi_goal_types.py`` (every goal type: on, approach, touch, avoid; 15 goal labels); the score is
   whether the avoiding agent's most probable goal label is "avoid <chaser>" (a tie of k labels counts 1/k),
   and the same for the chaser's "approach <avoider>".

Every result is written as it finishes (the stimulus folders, ``evaluate``'s per-stimulus JSON, one JSON per
chase) under ``--results-dir``; a rerun resumes. Writes ``benchmarks/results/scene_families.json`` (read by
``report.py``).   Usage:  .venv/bin/python benchmarks/scene_families.py --workers 2
"""

import argparse
import json
import os
import platform
import sys
import time
from pathlib import Path

import numpy as np
from results_io import EVALUATION, current_work, save_result

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.evaluation.cues.train import train_cue_models
from flatland_ppl.evaluation.evaluate import evaluate
from flatland_ppl.evaluation.targets import judgement_from_summary
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution, SearchBudget
from flatland_ppl.vocabulary import choice_credit

HERE = Path(__file__).parent
ROOT = HERE.parent
CHASE_MODEL = ROOT / "models" / "gspi_goal_types.py"
JUDGES = ("gspi", "cue1", "cue2", "cue3")


def objects_arm(n_objects: int, args, root: Path) -> dict:
    """Generate, train the cue models, evaluate: the scores of every judge against the truth."""
    config = GeneratorConfig(objects=n_objects)
    train_dir, test_dir = root / f"objects_{n_objects}" / "train", root / f"objects_{n_objects}" / "test"
    generate(train_dir, n=args.n_train, seed=5100 + n_objects, config=config, workers=args.workers)
    generate(test_dir, n=args.n_test, seed=5200 + n_objects, config=config, workers=args.workers)
    cues_dir = root / f"objects_{n_objects}" / "cues"
    if not (cues_dir / "cues.json").exists():
        train_cue_models(train_dir, cues_dir, seed=0)
    started = time.perf_counter()
    table = evaluate(test_dir, cues_dir, root / f"objects_{n_objects}" / "evaluation",
                     budget=SearchBudget(simulations=args.simulations, depth=args.depth),
                     execution=Execution(workers=args.workers, cache_dir=root / "cache"))
    keys = ("goal_accuracy", "relation_accuracy", "strength_accuracy", "goal_r", "relation_r", "strength_r",
            "goal_entropy_bits")
    return {"n_objects": n_objects, "n_train": args.n_train, "n_test": args.n_test,
            "n_goal_labels": len(table["goal_labels"]), "seconds": time.perf_counter() - started,
            "gspi_seconds_mean": table["gspi_seconds_mean"],
            "judges": {j: {k: table["against_truth"][j][k] for k in keys} for j in JUDGES}}


def chase_one(path: Path, out: Path, args, root: Path) -> dict:
    stim = load_stimulus(path)
    started = time.perf_counter()
    run = run_exact(stim, CHASE_MODEL, budget=SearchBudget(simulations=args.simulations, depth=args.depth),
                    execution=Execution(workers=args.workers, cache_dir=root / "cache", progress=False))
    summary = summarise(run)
    judgement = judgement_from_summary(summary)
    truth = stim.ground_truth["outcomes"]["goal_labels"]
    roles = {}
    for k, label in enumerate(truth):
        role = "avoider" if label.startswith("avoid ") else "chaser"
        labels = list(summary.goal_labels[k])
        probs = np.asarray(judgement.goal_probs[k])
        roles[role] = {"agent": summary.agent_names[k], "truth": label,
                       "map": [labels[i] for i in np.flatnonzero(probs >= probs.max() - 1e-3)],
                       "p_truth": float(probs[labels.index(label)]),
                       "credit": choice_credit(probs, labels.index(label))}
    payload = {"stimulus": path.name, "roles": roles, "relationship_probs": judgement.relationship_probs.tolist(),
               "seconds": time.perf_counter() - started}
    tmp = out.with_suffix(".tmp")
    tmp.write_text(json.dumps(payload))
    os.replace(tmp, out)
    return payload


def chase_arm(args, root: Path) -> dict:
    config = GeneratorConfig(scenario="chase", goal_types=("on", "approach", "avoid"))
    stim_dir = root / "chase" / "stimuli"
    generate(stim_dir, n=args.chases, seed=5300, config=config, workers=args.workers)
    out_dir = root / "chase" / "gspi"
    out_dir.mkdir(parents=True, exist_ok=True)
    rows = []
    for i in range(args.chases):
        out = out_dir / f"stim_{i:05d}.json"
        row = json.loads(out.read_text()) if out.exists() else chase_one(stim_dir / f"stim_{i:05d}.npz", out, args,
                                                                        root)
        a, c = row["roles"]["avoider"], row["roles"]["chaser"]
        print(f"chase {i}: avoider {a['truth']!r} MAP {a['map']} (p {a['p_truth']:.2f}); chaser {c['truth']!r} "
              f"MAP {c['map']} ({row['seconds']:.0f} s)", flush=True)
        rows.append(row)
    return {"n": args.chases, "model": str(CHASE_MODEL.relative_to(ROOT)), "seed": 5300,
            "avoider_accuracy": float(np.mean([r["roles"]["avoider"]["credit"] for r in rows])),
            "chaser_accuracy": float(np.mean([r["roles"]["chaser"]["credit"] for r in rows])),
            "avoider_mean_p_truth": float(np.mean([r["roles"]["avoider"]["p_truth"] for r in rows])),
            "neutral_accuracy": float(np.mean([np.argmax(r["relationship_probs"]) == 0 for r in rows])),
            "seconds_mean": float(np.mean([r["seconds"] for r in rows])),
            "rows": [{"stimulus": r["stimulus"], "avoider_map": r["roles"]["avoider"]["map"],
                      "avoider_truth": r["roles"]["avoider"]["truth"], "chaser_map": r["roles"]["chaser"]["map"]}
                     for r in rows]}


def main(args):
    root = current_work(Path(args.results_dir), also=("benchmarks/scene_families.py",))
    started = time.perf_counter()
    result = {"command": "benchmarks/scene_families.py " + " ".join(sys.argv[1:]),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
              "simulations": args.simulations, "depth": args.depth, "objects": {}, "chase": None}
    for n in args.objects:
        result["objects"][str(n)] = objects_arm(n, args, root)
        save_result(args.result_name, result, measures=EVALUATION)
    if args.chases:
        result["chase"] = chase_arm(args, root)
    result["seconds"] = time.perf_counter() - started
    print(f"wrote {save_result(args.result_name, result, measures=EVALUATION)}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--objects", type=int, nargs="*", default=[1, 2], help="numbers of objects, one arm each")
    parser.add_argument("--n-train", type=int, default=60, help="training stimuli of the cue models per arm")
    parser.add_argument("--n-test", type=int, default=20, help="test stimuli per arm")
    parser.add_argument("--chases", type=int, default=20, help="chase stimuli (0: none)")
    parser.add_argument("--simulations", type=int, default=48, help="MCTS simulations per query of the tables")
    parser.add_argument("--depth", type=int, default=4, help="MCTS depth of the tables")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--results-dir", default=str(HERE / "work" / "scene_families"))
    parser.add_argument("--result-name", default="scene_families")
    main(parser.parse_args())
