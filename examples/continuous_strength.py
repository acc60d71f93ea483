"""Continuous strengths: infer each agent's force as a real number, not a level on a grid.

Uses ``models/gspi_continuous.py`` (strength_<agent> ~ a continuous prior over STRENGTH_RANGE; goals and
alphas enumerated exactly for every particle) on a generated stimulus, by importance sampling with the
adaptive proposal and by SMC, and prints both strength posteriors beside the truth with the weights'
diagnostics (ESS, Pareto k).

    .venv/bin/python examples/continuous_strength.py --duration 2 --particles 500
"""

import argparse

import flatland_ppl as fl
from flatland_ppl.gspi.model_file import ROOT_MODELS


def main(args):
    stim = fl.generate_one(args.index, args.seed, fl.GeneratorConfig(duration=args.duration,
                                                                     simulations=args.simulations))
    truth = stim.ground_truth["strengths"]
    names = [stim.scene.entities[a].name for a in stim.scene.agent_indices]
    print("true strengths:", ", ".join(f"{n} {f:g}" for n, f in zip(names, truth)))
    common = dict(particles=args.particles, lattice_levels=args.lattice_levels,
                  budget=fl.SearchBudget(simulations=args.simulations, depth=args.depth, seed=args.seed),
                  execution=fl.Execution(workers=args.workers, cache_dir=args.cache, progress=False))
    for method in ("is", "smc"):
        run = fl.run_continuous(stim, ROOT_MODELS / "gspi_continuous.py", method=method, proposal="adaptive", **common)
        summary = fl.summarise_continuous(run)
        est = ", ".join(f"{n} {m:.1f} ± {s:.1f}" for n, m, s in zip(names, summary.strength_mean, summary.strength_sd))
        print(f"{summary.method:14s} {est}   ESS {summary.ess:.0f}/{summary.n_particles}, Pareto k "
              f"{summary.pareto_k:.2f}, log evidence {summary.log_evidence:.2f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=2.0, help="seconds of stimulus")
    parser.add_argument("--particles", type=int, default=500, help="particles of IS and SMC")
    parser.add_argument("--lattice-levels", type=int, default=5, help="strength levels the tables are computed on")
    parser.add_argument("--simulations", type=int, default=24, help="MCTS simulations per query")
    parser.add_argument("--depth", type=int, default=3, help="MCTS depth of the inference's planner queries")
    parser.add_argument("--workers", type=int, default=None, help="processes for the likelihood tables")
    parser.add_argument("--cache", default=None, help="folder to cache the likelihood tables in")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--index", type=int, default=3, help="which stimulus of the seed's run")
    main(parser.parse_args())
