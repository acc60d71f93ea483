"""What online pruning (issue #5, ``--prune-margin``) changes in the answer, on the held-out test stimuli of
the paper comparison (seed 200; generated, and their tables computed, if benchmarks/work/accuracy lacks them).

Pruning depends only on the exact filtered posterior of the pruned target, so it can be replayed from each
stimulus's full tables without the planner: for each margin, the exact posterior of the pruned target after
every step against the exact (unpruned) one, the share of the planner queries an online run would compute,
whether the final MAP hypothesis survives, the exact posterior mass the pruned hypotheses hold at the end, and
the largest change of a final site marginal (goal, strength or alpha of either agent).
For the default margin, SMC (1000 particles) on the pruned target and on the full one, against exact, and on
the pruned target with the per-agent Gibbs blocks only (without the joint goals-and-alphas block).
The replay uses the paper's model file (``models/gspi.py``): its hypotheses are the six sites the pruning acts
on, without the observer-noise sites of the default.
Usage:  .venv/bin/python benchmarks/pruning.py --n 30 --workers 2
"""

import argparse
import json
import os
import platform
from pathlib import Path

import jax
import jax.numpy as jnp
import numpy as np
from results_io import GSPI, current_work, save_result
from tqdm import tqdm

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.gspi.contraction import step_log_likelihoods
from flatland_ppl.gspi.labels import label_probs
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.online import AGENT_BLOCKS, GIBBS_BLOCKS, masked_step_log_likelihood, needed_entries, prune
from flatland_ppl.gspi.prepare import prepare
from flatland_ppl.gspi.run import prior_grid
from flatland_ppl.gspi.tables import TableSettings, compute_tables, objective_indices, objective_lists
from flatland_ppl.inference import smc
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.settings import Execution

jax.config.update("jax_enable_x64", True)  # this script is an entry point: it chooses JAX's precision

WORK = Path(__file__).parent / "work" / "accuracy"
MODEL = Path(__file__).parent.parent / "models" / "gspi.py"
MARGINS = (10.0, 20.0, 30.0, 50.0)
DEFAULT = 30.0


def normalise(log_grid: np.ndarray) -> np.ndarray:
    p = np.exp(log_grid - log_grid.max())
    return p / p.sum()


def replay(log_prior, step_ll, margin, index, mf, n_objectives):
    """The pruned target step by step: its exact posteriors, the queries computed, the masked increments."""
    alive = np.isfinite(log_prior)
    target = log_prior.copy()
    posts, fractions, masked = [], [], []
    for ll in step_ll:
        fractions.append(needed_entries(alive, *index, mf.alphas, mf.observer.own_weight_when_social,
                                        n_objectives).fraction())
        m = np.asarray(masked_step_log_likelihood(jnp.asarray(ll), jnp.asarray(alive)))
        masked.append(m)
        target = target + m
        posts.append(normalise(target))
        alive = prune(alive, target, margin)
    return np.array(posts), np.array(fractions), np.array(masked), alive


def max_marginal_change(a: np.ndarray, b: np.ndarray) -> float:
    """The largest change of any latent site's marginal (goals, strengths, alphas of both agents)."""
    axes = range(a.ndim)
    return float(max(np.abs(a.sum(axis=tuple(x for x in axes if x != k)) - b.sum(axis=tuple(x for x in axes if x != k))).max()
                     for k in axes))


def timeline(posts, alphas):
    return np.array([label_probs(p, alphas)[0] for p in posts])


def smc_timeline(key, log_prior, lls, alphas, blocks=GIBBS_BLOCKS):
    run = smc.run(key, jnp.asarray(log_prior), jnp.asarray(lls), n_particles=1000, blocks=blocks)
    return timeline(np.asarray(run.posteriors), alphas)


def main(args):
    current_work(WORK)  # shared with accuracy.py and paper_comparison.py
    generate(WORK / "stimuli", n=args.n, seed=200, config=GeneratorConfig(), workers=args.workers, progress=False)
    mf = load_model_file(MODEL)
    settings = TableSettings(strengths=mf.strengths)
    rows = []
    paths = sorted((WORK / "stimuli").glob("stim_*.npz"))[:args.n]
    for k, path in enumerate(tqdm(paths, desc="stimuli")):
        stim = load_stimulus(path)
        tables = compute_tables(stim, settings, Execution(workers=args.workers, cache_dir=WORK / "cache",
                                                          progress=False))
        step_ll = np.asarray(step_log_likelihoods({f: jnp.asarray(v) for f, v in tables._asdict().items()},
                                                  mf.alphas, mf.observer))
        log_prior = prior_grid(prepare(stim.scene, mf))
        index = objective_indices(stim.scene, objective_lists(stim.scene))
        n_objectives = max(len(o) for o in objective_lists(stim.scene))
        exact_posts = np.array([normalise(g) for g in log_prior[None] + np.cumsum(step_ll, axis=0)])
        exact_timeline = timeline(exact_posts, mf.alphas)
        row = {"stimulus": path.name, "margins": {}}
        for margin in MARGINS:
            posts, fractions, masked, alive = replay(log_prior, step_ll, margin, index, mf, n_objectives)
            final_exact = exact_posts[-1]
            row["margins"][str(margin)] = {
                "query_fraction": float(fractions.mean()),
                "max_abs_timeline_change": float(np.abs(timeline(posts, mf.alphas) - exact_timeline).max()),
                "final_pruned_mass": float(final_exact[~alive].sum()),
                "max_abs_final_marginal_change": max_marginal_change(posts[-1], final_exact),
                "map_survives": bool(alive.ravel()[np.argmax(final_exact)]),
            }
            if margin == DEFAULT:
                key = jax.random.PRNGKey(k)
                row["smc_pruned_max_abs_error"] = float(np.abs(smc_timeline(key, log_prior, masked, mf.alphas)
                                                               - exact_timeline).max())
                row["smc_full_max_abs_error"] = float(np.abs(smc_timeline(key, log_prior, step_ll, mf.alphas)
                                                             - exact_timeline).max())
                row["smc_agent_blocks_max_abs_error"] = float(np.abs(
                    smc_timeline(key, log_prior, masked, mf.alphas, AGENT_BLOCKS) - exact_timeline).max())
        rows.append(row)
    summary = {}
    for margin in MARGINS:
        xs = [r["margins"][str(margin)] for r in rows]
        summary[str(margin)] = {
            "mean_query_fraction": float(np.mean([x["query_fraction"] for x in xs])),
            "max_abs_timeline_change": float(np.max([x["max_abs_timeline_change"] for x in xs])),
            "median_abs_timeline_change": float(np.median([x["max_abs_timeline_change"] for x in xs])),
            "max_final_pruned_mass": float(np.max([x["final_pruned_mass"] for x in xs])),
            "max_abs_final_marginal_change": float(np.max([x["max_abs_final_marginal_change"] for x in xs])),
            "map_lost": int(sum(not x["map_survives"] for x in xs)),
        }
    out = {"n": len(rows), "margins": summary, "default_margin": DEFAULT,
           "smc_pruned_max_abs_error": {"median": float(np.median([r["smc_pruned_max_abs_error"] for r in rows])),
                                        "max": float(np.max([r["smc_pruned_max_abs_error"] for r in rows]))},
           "smc_full_max_abs_error": {"median": float(np.median([r["smc_full_max_abs_error"] for r in rows])),
                                      "max": float(np.max([r["smc_full_max_abs_error"] for r in rows]))},
           "smc_agent_blocks_max_abs_error": {
               "median": float(np.median([r["smc_agent_blocks_max_abs_error"] for r in rows])),
               "max": float(np.max([r["smc_agent_blocks_max_abs_error"] for r in rows]))},
           "rows": rows,
           "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
           "model": "models/gspi.py", "command": f"benchmarks/pruning.py --n {args.n} --workers {args.workers}"}
    save_result("pruning", out, measures=GSPI)
    print(json.dumps({k: v for k, v in out.items() if k != "rows"}, indent=1))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", type=int, default=30, help="test stimuli (the first n of the seed-200 set)")
    parser.add_argument("--workers", type=int, default=os.cpu_count())
    main(parser.parse_args())
