"""GSPI on motion it did not generate (issue #12): accuracy, calibration of confidence and confident errors when
the agents, the physics or the recording depart from what the observer assumes.

Conditions (``flatland_ppl.agents.mismatch.Mismatch``; the stimulus files keep the nominal physics):
- ``matched``: the generator's defaults;
- ``noisy agents``: the agents act with action temperature 0.3 and lapse 0.1;
- ``physics``: every entity's mass x U(0.7, 1.3), the drag rate x 2, every push x 3;
- ``position noise``: Gaussian noise of sd 0.05 on every recorded position;
- ``all``: all of these together.
Each condition is ``--n`` stimuli generated with ``--seed`` (use a seed that chose no setting: the settings of
``models/gspi_robust.py`` were chosen on seed 777, the reported figures come from seed 2027), the same scenes
and minds in every condition. Every model file (``--model NAME=PATH``; default: the paper's ``models/gspi.py``
and the default ``models/gspi_robust.py``) judges every stimulus from the same likelihood tables.

Reported per condition and model file: the accuracy of the most probable goal label (per agent), relationship
and strength comparison, a tie of k answers within 0.001 counting 1/k; the Pearson r of Table 1 (goal labels,
relationships, P(stronger) - P(weaker) against the truth); the mean posterior probability of the truth; and
the rate of confident errors, judgements giving the truth a probability below 0.01 (over the two goals, the
relationship and the strength comparison of each stimulus). Each result is written as it finishes; a rerun
resumes. Writes ``benchmarks/results/robustness.json`` (with the issue's targets checked for the default model
file, and for every other ``--model`` beside it) and ``docs/results/robustness.png``.

Three conditions are also judged by an observer told the truth of the condition's departure instead of inferring
it (the default's hypotheses and priors): ``noisy agents`` by the ideal observer, told the agents' true noise
(``benchmarks/models/ideal_noisy_agents.py``), the ceiling of what that motion shows; ``physics`` by one told
the world's masses, drag, friction and force scale (``told_physics.py``, judging copies of the stimuli with the
world's scene and physics, ``world_stimulus``); ``all`` by one told both (``told_all.py``; the position noise
it is not told, its latent beta absorbs it). What the default loses against them is what its inference of that
departure costs.

Usage:  .venv/bin/python benchmarks/robustness.py --n 30 --seed 2027 --workers 2
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import time
from pathlib import Path

import numpy as np
from model_specs import model_files
from results_io import EVALUATION, current_work, save_result

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.agents.mismatch import Mismatch
from flatland_ppl.evaluation.metrics import score
from flatland_ppl.evaluation.targets import Judgement, judgement_from_summary, true_targets
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.results.summary import summarise
from flatland_ppl.settings import Execution

HERE = Path(__file__).parent
ROOT = HERE.parent
CONDITIONS = {
    "matched": Mismatch(),
    "noisy agents": Mismatch(action_temperature=0.3, lapse=0.1),
    "physics": Mismatch(mass_spread=0.3, drag_scale=2.0, force_scale=3.0),
    "position noise": Mismatch(position_noise=0.05),
    "all": Mismatch(action_temperature=0.3, lapse=0.1, mass_spread=0.3, drag_scale=2.0, force_scale=3.0,
                    position_noise=0.05),
}
MODELS = {"paper": ROOT / "models" / "gspi.py", "default": ROOT / "models" / "gspi_robust.py"}
# observers told the truth of one condition instead of inferring it (not compared with the targets); those of
# WORLD_TOLD judge each stimulus's copy with the scene and physics its agents lived in (world_stimulus)
IDEAL = {"noisy agents": {"ideal observer": HERE / "models" / "ideal_noisy_agents.py"},
         "physics": {"told the physics": HERE / "models" / "told_physics.py"},
         "all": {"told the physics and the agents' noise": HERE / "models" / "told_all.py"}}
WORLD_TOLD = {"physics", "all"}
CONFIDENT = 0.01  # a judgement giving the truth less than this probability is a confident error
TARGETS = {"matched goal accuracy": 0.85, "matched relation accuracy": 0.90, "goal accuracy below matched": 0.10,
           "relation accuracy": 0.75, "confident errors": 0.05}  # issue #12, for the default model file


def folder_name(condition: str) -> str:
    return condition.replace(" ", "_")


def world_stimulus(stim_path: Path, out: Path) -> Path:
    """A copy of the stimulus at ``stim_path``, written to the folder ``out``, with the scene and physics its agents
    lived in (its ground truth's world: each entity's density times its mass scale, the world's damping and
    friction; ``agents.mismatch.Mismatch.world``), for an ideal observer told the physics. The motion, the truth
    and the strengths (nominal: the ideal observer's model file scales the pushes) are the stimulus's own."""
    from dataclasses import replace

    from flatland_ppl.physics.stimulus import save_stimulus

    target = out / stim_path.name
    if not target.exists():
        stim = load_stimulus(stim_path)
        world = stim.ground_truth["generator"]["world"]
        entities = tuple(replace(e, density=e.density * float(k)) for e, k in zip(stim.scene.entities,
                                                                                  world["mass_scales"]))
        params = replace(stim.params, damping=float(world["world_damping"]), friction=float(world["world_friction"]))
        out.mkdir(parents=True, exist_ok=True)
        tmp = target.with_name(target.stem + ".tmp.npz")
        save_stimulus(tmp, replace(stim, scene=replace(stim.scene, entities=entities), params=params))
        os.replace(tmp, target)
    return target


def judge(stim_path: Path, model_path: Path, cache: Path, workers: int) -> dict:
    """One model file's judgement of one stimulus, with the truth, as a JSON-able dict."""
    stim = load_stimulus(stim_path)
    started = time.perf_counter()
    run = run_exact(stim, model_path, execution=Execution(workers=workers, cache_dir=cache, progress=False))
    summary = summarise(run)
    targets = true_targets(stim)
    return {"stimulus": stim_path.name, **judgement_from_summary(summary).to_json(),
            "truth": {"goal": list(targets.goal), "relationship": targets.relationship,
                      "comparison": targets.comparison},
            "observer_posterior": {site: dict(zip(map(str, levels), probs)) for site, levels, probs in summary.noise},
            "seconds": time.perf_counter() - started}


def measures(rows: list[dict]) -> dict:
    """Accuracy (ties 1/k), r, mean P(truth) and confident errors over the rows of one condition and model, and the
    accuracy the model expects of itself (the mean probability it gives its answer: for an observer whose model
    is the one that made the motion, an unbiased estimate of the best accuracy any observer can reach)."""
    from flatland_ppl.evaluation.targets import Targets

    judgements = [Judgement.from_json(r) for r in rows]
    targets = [Targets(tuple(r["truth"]["goal"]), r["truth"]["relationship"], r["truth"]["comparison"], 0.0)
               for r in rows]
    table = score(judgements, targets)
    p_truth = {"goal": [], "relation": [], "strength": []}
    p_answer = {"goal": [], "relation": [], "strength": []}  # the probability the model gives its own answer
    for j, r in zip(judgements, rows):
        p_answer["goal"] += [float(np.max(j.goal_probs[k])) for k in range(2)]
        p_answer["relation"].append(float(np.max(j.relationship_probs)))
        p_answer["strength"].append(float(np.max(j.comparison_probs)))
        t = r["truth"]
        p_truth["goal"] += [float(j.goal_probs[k, t["goal"][k]]) for k in range(2)]
        p_truth["relation"].append(float(j.relationship_probs[t["relationship"]]))
        p_truth["strength"].append(float(j.comparison_probs[t["comparison"]]))
    every = np.concatenate([np.asarray(v) for v in p_truth.values()])
    return {
        "n_stimuli": len(rows),
        **{f"{m}_accuracy": table[f"{m}_accuracy"] for m in ("goal", "relation", "strength")},
        **{f"{m}_r": table[f"{m}_r"] for m in ("goal", "relation", "strength")},
        **{f"{m}_mean_p_truth": float(np.mean(v)) for m, v in p_truth.items()},
        **{f"{m}_expected_accuracy": float(np.mean(v)) for m, v in p_answer.items()},
        **{f"{m}_confident_errors": float(np.mean(np.asarray(v) < CONFIDENT)) for m, v in p_truth.items()},
        "mean_p_truth": float(every.mean()), "confident_errors": float(np.mean(every < CONFIDENT)),
        "n_judgements": int(every.size),
    }


def checks(conditions: dict, model: str = "default") -> list[dict]:
    """The issue's targets for one model file, each with the measured value and whether it is met."""
    matched = conditions["matched"][model]
    out = [{"check": "matched: goal accuracy >= .85", "value": matched["goal_accuracy"],
            "met": matched["goal_accuracy"] >= TARGETS["matched goal accuracy"]},
           {"check": "matched: relation accuracy >= .90", "value": matched["relation_accuracy"],
            "met": matched["relation_accuracy"] >= TARGETS["matched relation accuracy"]}]
    for condition, by_model in conditions.items():
        m = by_model[model]
        if condition != "matched":
            out += [{"check": f"{condition}: goal accuracy within .10 of matched", "value": m["goal_accuracy"],
                     "met": m["goal_accuracy"] >= matched["goal_accuracy"] - TARGETS["goal accuracy below matched"]},
                    {"check": f"{condition}: relation accuracy >= .75", "value": m["relation_accuracy"],
                     "met": m["relation_accuracy"] >= TARGETS["relation accuracy"]}]
        out.append({"check": f"{condition}: confident errors <= 5 %", "value": m["confident_errors"],
                    "met": m["confident_errors"] <= TARGETS["confident errors"]})
    return out


def plot(result: dict, path: Path) -> Path:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    conditions, models = list(result["conditions"]), list(result["models"])
    panels = [("goal_accuracy", "goal accuracy"), ("relation_accuracy", "relation accuracy"),
              ("strength_accuracy", "strength accuracy"), ("confident_errors", "confident errors (P(truth) < .01)")]
    fig, axes = plt.subplots(1, len(panels), figsize=(4.2 * len(panels), 3.8), sharey=False)
    width = 0.8 / len(models)
    x = np.arange(len(conditions))
    for ax, (key, title) in zip(axes, panels):
        for k, model in enumerate(models):
            values = [result["conditions"][c][model][key] for c in conditions]
            ax.bar(x + (k - (len(models) - 1) / 2) * width, values, width, label=model, color=f"C{k}")
        labelled = set()
        for condition, ideal in result.get("ideal", {}).items():
            for name, m in ideal.items():
                c = conditions.index(condition)
                ax.hlines(m[key], c - 0.45, c + 0.45, color="k", ls=":", lw=1.5,
                          label="observer told the truth of the condition" if not labelled else None)
                labelled.add(name)
        ax.set_xticks(x, conditions, rotation=30, ha="right", fontsize=8)
        ax.set_ylim(0, 1 if key != "confident_errors" else max(0.3, ax.get_ylim()[1]))
        ax.set_title(title, fontsize=10)
        if key == "confident_errors":
            ax.axhline(0.05, color="0.4", ls="--", lw=0.8)
    handles, labels = axes[0].get_legend_handles_labels()
    fig.legend(handles, labels, loc="center right", fontsize=8, frameon=False)
    fig.suptitle(f"GSPI on stimuli unlike the observer ({result['n']} per condition, seed {result['seed']})",
                 fontsize=10)
    fig.tight_layout(rect=(0, 0, 0.9, 1))
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path, dpi=110)
    plt.close(fig)
    return path


def main(args, models: dict[str, Path]):
    work = current_work(Path(args.results_dir) / f"seed_{args.seed}",
                        also=("benchmarks/robustness.py", "benchmarks/models/**"))
    for name, path in models.items():
        load_model_file(path)  # fail early on a broken model file
    result = {"conditions": {}, "models": {k: str(Path(v).resolve().relative_to(ROOT)) if Path(v).resolve().is_relative_to(ROOT)
                                            else str(v) for k, v in models.items()}}
    for condition, mismatch in CONDITIONS.items():
        folder = work / folder_name(condition)
        generate(folder / "stimuli", n=args.n, seed=args.seed, config=GeneratorConfig(mismatch=mismatch),
                 workers=args.workers, progress=False)
        judges = {**models, **IDEAL.get(condition, {})}
        # the default first: its tables keep the physics predictions (force scale), a superset the others reuse
        for name in sorted(judges, key=lambda n: n != "default"):
            out = folder / "judgements" / name
            out.mkdir(parents=True, exist_ok=True)
            rows = []
            for i in range(args.n):
                target = out / f"stim_{i:05d}.json"
                if not target.exists():
                    stim_path = folder / "stimuli" / f"stim_{i:05d}.npz"
                    if name not in models and condition in WORLD_TOLD:  # an ideal observer told the physics
                        stim_path = world_stimulus(stim_path, folder / "stimuli_world")
                    row = judge(stim_path, judges[name], folder / "cache", args.workers)
                    tmp = target.with_suffix(".tmp")
                    tmp.write_text(json.dumps(row))
                    os.replace(tmp, target)
                    print(f"{condition} / {name} / stim {i}: {row['seconds']:.1f} s", flush=True)
                rows.append(json.loads(target.read_text()))
            measured = measures(rows)
            if name in models:
                result["conditions"].setdefault(condition, {})[name] = measured
            else:
                result.setdefault("ideal", {}).setdefault(condition, {})[name] = measured
        result["conditions"][condition] = {name: result["conditions"][condition][name] for name in models}
    result["checks"] = checks(result["conditions"]) if "default" in models else []
    # the same targets for every other model file judged (--model), to compare candidates for the default
    result["checks_by_model"] = {name: checks(result["conditions"], name) for name in models
                                 if name not in ("paper", "default")}
    result.update({
        "n": args.n, "seed": args.seed, "confident_threshold": CONFIDENT,
        "mismatches": {c: m.to_dict() for c, m in CONDITIONS.items()}, "targets": TARGETS,
        "ideal_models": {c: {k: str(v.relative_to(ROOT)) for k, v in d.items()} for c, d in IDEAL.items()},
        "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
        "command": f"benchmarks/robustness.py --n {args.n} --seed {args.seed} --workers {args.workers}"
                   + "".join(f" --model {m}" for m in args.model or []),
    })
    print(json.dumps({"conditions": result["conditions"], "ideal": result.get("ideal"), "checks": result["checks"]},
                     indent=1))
    if args.report:
        save_result("robustness", result, measures=[*EVALUATION, "benchmarks/models/**"])
        plot(result, ROOT / "docs" / "results" / "robustness.png")
    return result


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=30, help="stimuli per condition")
    parser.add_argument("--seed", type=int, default=2027, help="generator seed (one that chose no setting)")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    parser.add_argument("--results-dir", default=str(HERE / "work" / "robustness"))
    parser.add_argument("--model", action="append", help="another model file to judge with, NAME=PATH")
    parser.add_argument("--no-report", dest="report", action="store_false",
                        help="do not write benchmarks/results/robustness.json and the figure (tuning runs)")
    args = parser.parse_args()
    main(args, model_files(args.model, MODELS, parser))
