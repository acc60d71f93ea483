"""Behaviour check of the planning agents (issue #3): do neutral agents reach reachable goals, do helpers help
and hinderers hinder?

1. Neutral: over N generated scenes with alpha = 0, reachable goals and no conflict (both agents wanting the
   one object on different landmarks, where at most one can succeed, is resampled), the fraction of agents whose personal
   goal holds at some frame within the duration.
2. Social: over M scenes, agent 1 (purple) pursues its goal; agent 0 (orange) is idle (the scene without
   help), neutral (pursuing its own goal), a helper (alpha_01 = +1) or a hinderer (alpha_01 = -1; social agents have no personal goal term, as
   in the generator) in the *same* scene with the same seeds (one random stream per agent). We report how
   often and how fast purple's goal succeeds in each condition, and the paired fractions of scenes where help
   made it succeed no later than without help, and hindering no sooner.

Writes benchmarks/results/behaviour.json and prints a Markdown table. Usage:
    .venv/bin/python benchmarks/behaviour.py --neutral 50 --social 30 --workers 2
"""

import argparse
import json
import os
import platform
import time
from multiprocessing import get_context

import numpy as np
from results_io import AGENTS, save_result

from flatland_ppl.agents.episodes import run_episode
from flatland_ppl.agents.generator import GeneratorConfig, sample_setup, stimulus_seed
from flatland_ppl.agents.planner.hierarchical import AgentMind

CONFIG = GeneratorConfig(alpha_levels=(0.0,), require_reachable=True)


def conflicting(scene, minds) -> bool:
    """Both agents want the same object on different landmarks: at most one can succeed."""
    g0, g1 = minds[0].goal, minds[1].goal
    return (g0.kind == g1.kind == "on" and g0.entity == g1.entity and g0.entity in scene.object_indices
            and g0.landmark != g1.landmark)


def neutral_job(index):
    rng = stimulus_seed(1000, index)
    while True:
        scene, minds = sample_setup(rng, CONFIG)
        if not conflicting(scene, minds):
            break
    ep = run_episode(scene, minds, rng, n_decisions=CONFIG.n_decisions, config=CONFIG.planner())
    return [int(x) for x in ep.success_frame]


def social_job(index):
    out = {}
    rng = stimulus_seed(2000, index)
    scene, minds = sample_setup(rng, CONFIG)
    for name, alpha, own in (("idle", 0.0, 0.0), ("neutral", 0.0, 1.0), ("help", 1.0, 0.0), ("hinder", -1.0, 0.0)):
        helper = AgentMind(minds[0].goal, minds[0].strength, (0.0, alpha), own_weight=own)
        ep = run_episode(scene, (helper, minds[1]), stimulus_seed(3000, index), n_decisions=CONFIG.n_decisions,
                         config=CONFIG.planner())
        out[name] = int(ep.success_frame[1])
    return out


def main(args):
    t0 = time.perf_counter()
    with get_context("spawn").Pool(args.workers) as pool:
        neutral = pool.map(neutral_job, range(args.neutral))
        print("neutral success", float(np.mean(np.array(neutral) >= 0)), flush=True)
        social = pool.map(social_job, range(args.social))
    succ = np.array(neutral) >= 0
    result = {"neutral": {"n_agents": int(succ.size), "success_rate": float(succ.mean())}, "social": {}}
    for cond in ("idle", "neutral", "help", "hinder"):
        frames = np.array([s[cond] for s in social])
        ok = frames >= 0
        result["social"][cond] = {"n": int(len(frames)), "success_rate": float(ok.mean()),
                                  "mean_success_seconds": float(frames[ok].mean() / 30.0) if ok.any() else None}
    paired = np.array([[s["idle"], s["help"], s["hinder"]] for s in social])
    big = 10 ** 6
    t = np.where(paired < 0, big, paired)
    result["social"]["help_sooner_or_same_fraction"] = float(np.mean(t[:, 1] <= t[:, 0]))
    result["social"]["hinder_later_or_same_fraction"] = float(np.mean(t[:, 2] >= t[:, 0]))
    result["seconds"] = time.perf_counter() - t0
    result["machine"] = f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}"
    result["command"] = f"benchmarks/behaviour.py --neutral {args.neutral} --social {args.social} --workers {args.workers}"
    save_result("behaviour", result, measures=AGENTS)
    print(json.dumps(result, indent=1))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--neutral", type=int, default=50)
    parser.add_argument("--social", type=int, default=30)
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    main(parser.parse_args())
