"""Declare a new prior in a model file and see what it changes: the same stimulus under the paper's uniform
prior (models/gspi.py) and under a prior in which agents rarely hinder.

The new model file is written next to the output; it is models/gspi.py with one sample site edited, which is
all a researcher needs to do to try a prior (``flatland infer STIMULUS --model my_prior.py``).

    .venv/bin/python examples/custom_prior.py --out custom_prior_output
"""

import argparse
from pathlib import Path

import flatland_ppl as fl
from flatland_ppl.gspi.model_file import ROOT_MODELS

PAPER_MODEL = ROOT_MODELS / "gspi.py"  # the paper's uniform priors
from flatland_ppl.vocabulary import RELATIONS

RARE_HINDERING = '''
ALPHA_PRIOR = jnp.array([0.05, 0.75, 0.20])  # P(hinder), P(neutral), P(help)


def model(likelihood):
    goals, strengths, alphas = [], [], []
    for name in likelihood.agent_names:
        goals.append(numpyro.sample(f"goal_{name}", uniform(likelihood.n_goals), infer=ENUM))
        strengths.append(numpyro.sample(f"strength_{name}", uniform(len(STRENGTHS)), infer=ENUM))
        alphas.append(numpyro.sample(f"alpha_{name}", dist.Categorical(probs=ALPHA_PRIOR), infer=ENUM))
    numpyro.factor("trajectory", likelihood(goals, strengths, alphas))
'''


def main(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    source = PAPER_MODEL.read_text()
    custom = out / "rare_hindering.py"
    custom.write_text(source[:source.index("def model(")] + RARE_HINDERING.lstrip())
    stim = fl.demo_stimulus(duration=args.duration, simulations=args.simulations)
    budget = fl.SearchBudget(simulations=args.simulations, depth=args.depth)
    execution = fl.Execution(workers=args.workers, cache_dir=out / "cache", progress=False)
    print("truth:", ", ".join(stim.ground_truth["outcomes"]["goal_labels"]), "|", stim.ground_truth["relationship"])
    for model in (PAPER_MODEL, custom):
        summary = fl.summarise(fl.run_exact(stim, model, budget=budget, execution=execution))
        rel = ", ".join(f"{r} {p:.2f}" for r, p in zip(RELATIONS, summary.relationship_probs))
        hinder = summary.goal_label_probs[:, -1]
        print(f"{model.name:20s} relationship: {rel}; P(hinder): "
              + ", ".join(f"{n} {p:.2f}" for n, p in zip(summary.agent_names, hinder)))
    print(f"wrote {custom}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="custom_prior_output", help="folder for the model file and the cache")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of the demo stimulus")
    parser.add_argument("--simulations", type=int, default=48, help="MCTS simulations per query")
    parser.add_argument("--depth", type=int, default=4, help="MCTS depth")
    parser.add_argument("--workers", type=int, default=None, help="processes for the likelihood tables")
    main(parser.parse_args())
