"""Which of issue #12's targets any observer can meet: the default model file against observers told the truth,
on several seeds.

``benchmarks/robustness.py`` judges one seed. Its observers told the truth of a condition's departure (the agents'
noise, the world's physics, or both; ``robustness.IDEAL``) show what the motion itself allows. This benchmark runs
the same conditions on every seed of ``--seeds`` (each a seed that chose no setting), with the default model file
and the told observers, and scores the issue's targets twice per seed:

- for the default model file (``robustness.checks``);
- for the best observer there is per condition: the told one where a condition has one. The matched stimuli and
  the position noise have none, and there the default itself is scored. The reference "matched" accuracy is the
  default's on the matched stimuli in both scorings.

A target that the told observer misses on a seed is one that no observer reaches there. Its motion does not
show enough, whatever the observer infers. Each seed's work is ``robustness.py``'s own (the same folders, so a
seed ``robustness.py`` has judged is not judged again). Each result is written as it finishes, and a rerun
resumes. Writes ``benchmarks/results/robustness_seeds.json`` and ``docs/results/robustness_seeds.png``.

Usage:  .venv/bin/python benchmarks/robustness_seeds.py --n 30 --seeds 2027 5151 6262 --workers 2
"""

from __future__ import annotations

import argparse
import os
import platform
from pathlib import Path

import numpy as np
import robustness
from results_io import EVALUATION, save_result

HERE = Path(__file__).parent
ROOT = HERE.parent


def told_checks(result: dict) -> list[dict]:
    """The issue's targets for the best observer per condition (told the truth where ``robustness.IDEAL`` has one,
    else the default), against the default's accuracy on the matched stimuli; the checks of
    ``robustness.checks``, in its order, each with ``"observer"``: the one scored."""
    best, observers = {}, {}
    for condition, by_model in result["conditions"].items():
        told = result.get("ideal", {}).get(condition, {})
        name = next(iter(told), None)
        best[condition] = {"default": told[name] if name else by_model["default"]}
        observers[condition] = name or "default"
    checks = robustness.checks(best)
    for check in checks:
        check["observer"] = observers[check["check"].split(":")[0]]
    return checks


def run_seed(seed: int, args) -> dict:
    """``robustness.main`` on one seed with the default model file only (no report); that seed's measures and the
    two scorings of the targets."""
    seed_args = argparse.Namespace(n=args.n, seed=seed, workers=args.workers, results_dir=args.results_dir,
                                   model=None, report=False)
    result = robustness.main(seed_args, {"default": robustness.MODELS["default"]})
    return {"conditions": {c: m["default"] for c, m in result["conditions"].items()},
            "told": {c: {"observer": name, **m} for c, by_name in result.get("ideal", {}).items()
                     for name, m in by_name.items()},
            "checks": result["checks"], "checks_told": told_checks(result)}


def summarise_targets(seeds: dict) -> list[dict]:
    """Per target: on how many seeds the default meets it, and the best observer."""
    first = next(iter(seeds.values()))
    out = []
    for k, check in enumerate(first["checks"]):
        out.append({"check": check["check"], "observer": first["checks_told"][k]["observer"],
                    "default_met": sum(s["checks"][k]["met"] for s in seeds.values()),
                    "told_met": sum(s["checks_told"][k]["met"] for s in seeds.values()),
                    "default_values": [s["checks"][k]["value"] for s in seeds.values()],
                    "told_values": [s["checks_told"][k]["value"] for s in seeds.values()]})
    return out


def bar(seed_result: dict, condition: str, key: str) -> float:
    """Issue #12's bar for a condition's goal or relation accuracy on one seed: matched .85 (goals) and .90
    (relation); otherwise the seed's matched goal accuracy - .10, and relation .75."""
    targets = robustness.TARGETS
    if condition == "matched":
        return targets["matched goal accuracy" if key == "goal_accuracy" else "matched relation accuracy"]
    if key == "goal_accuracy":
        return seed_result["conditions"]["matched"][key] - targets["goal accuracy below matched"]
    return targets["relation accuracy"]


def plot(result: dict, path: Path) -> Path:
    """Goal and relation accuracy per condition and seed: the default (filled) against the told observer (open),
    with the issue's bar for each condition (``bar``)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    seeds = result["seeds"]
    conditions = list(next(iter(seeds.values()))["conditions"])
    fig, axes = plt.subplots(1, 2, figsize=(10, 3.9))
    offsets = np.linspace(-0.25, 0.25, len(seeds)) if len(seeds) > 1 else np.zeros(1)
    for ax, key, title in ((axes[0], "goal_accuracy", "goal accuracy"),
                           (axes[1], "relation_accuracy", "relation accuracy")):
        for (seed, s), dx, colour in zip(seeds.items(), offsets, (f"C{k}" for k in range(len(seeds)))):
            for c, condition in enumerate(conditions):
                default = s["conditions"][condition][key]
                ax.plot(c + dx, default, "o", color=colour, label=f"seed {seed}: default" if c == 0 else None)
                if condition in s["told"]:
                    ax.plot(c + dx, s["told"][condition][key], "o", mfc="none", color=colour, ms=8,
                            label=f"seed {seed}: told the truth" if condition == "noisy agents" else None)
                    ax.vlines(c + dx, min(default, s["told"][condition][key]),
                              max(default, s["told"][condition][key]), color=colour, lw=0.8)
                ax.hlines(bar(s, condition, key), c + dx - 0.08, c + dx + 0.08, color=colour, lw=2)
        ax.set_xticks(range(len(conditions)), conditions, rotation=25, ha="right", fontsize=8)
        lowest = min(min(s["conditions"][c][key] for c in conditions) for s in seeds.values())
        lowest = min([lowest, *(t[key] for s in seeds.values() for t in s["told"].values())])
        ax.set_ylim(min(0.4, lowest - 0.05), 1.02)
        ax.set_title(f"{title} (dash: the issue's bar)", fontsize=10)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8, frameon=False)
    fig.suptitle(f"Issue #12's targets: the default against observers told the truth ({result['n']} stimuli per "
                 "condition and seed)", fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.8, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(args) -> dict:
    seeds = {str(seed): run_seed(seed, args) for seed in args.seeds}
    result = {"seeds": seeds, "targets": summarise_targets(seeds), "n": args.n, "seed_list": list(args.seeds),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
              "command": f"benchmarks/robustness_seeds.py --n {args.n} --seeds {' '.join(map(str, args.seeds))} "
                         f"--workers {args.workers}"}
    for t in result["targets"]:
        print(f"{t['check']}: default {t['default_met']} of {len(seeds)} seeds, "
              f"{t['observer']} {t['told_met']} of {len(seeds)}", flush=True)
    if args.report:
        save_result("robustness_seeds", result,
                    measures=[*EVALUATION, "benchmarks/models/**", "benchmarks/robustness.py"])
        plot(result, ROOT / "docs" / "results" / "robustness_seeds.png")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=30, help="stimuli per condition and seed")
    parser.add_argument("--seeds", type=int, nargs="+", default=[2027, 5151, 6262],
                        help="generator seeds (each one that chose no setting)")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--results-dir", default=str(HERE / "work" / "robustness"))
    parser.add_argument("--no-report", dest="report", action="store_false",
                        help="do not write benchmarks/results/robustness_seeds.json and the figure")
    main(parser.parse_args())
