"""Which model file explains an animation better? The paper's (models/gspi.py) against one that favours
friendly pairs (models/gspi_friendly.py), on the embedded demo stimulus, with `flatland compare`.

Both use the paper's physics kernel, so their log evidence is on one scale and the Bayes factor compares
their priors. (Comparing a normalised kernel, e.g. the default models/gspi_robust.py, with the paper's is
flagged by `flatland compare`: exp(-beta d) is not a density.)

    .venv/bin/python examples/compare_models.py --out compare_demo/
"""

import argparse
from pathlib import Path

from flatland_ppl.agents.generator import demo_stimulus
from flatland_ppl.cli import main as flatland
from flatland_ppl.physics.stimulus import save_stimulus

MODELS = Path(__file__).resolve().parent.parent / "models"


def main(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    stimulus = out / "stimulus.npz"
    save_stimulus(stimulus, demo_stimulus(duration=args.duration, simulations=args.agent_simulations))
    budget = ["--simulations", str(args.simulations), "--depth", str(args.depth), "--draws", str(args.draws),
              "-q", *(["--workers", str(args.workers)] if args.workers else [])]
    for name in ("gspi", "gspi_friendly"):
        assert flatland(["infer", str(stimulus), "--model", str(MODELS / f"{name}.py"), "--out", str(out / name),
                         *budget]) == 0
    return flatland(["compare", str(out / "gspi"), str(out / "gspi_friendly"), "--out", str(out / "comparison")])


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--out", default="compare_demo", help="output folder")
    parser.add_argument("--duration", type=float, default=10.0, help="seconds of the demo stimulus")
    parser.add_argument("--agent-simulations", type=int, default=100, help="the agents' MCTS simulations")
    parser.add_argument("--simulations", type=int, default=48, help="MCTS simulations of the likelihood tables")
    parser.add_argument("--depth", type=int, default=4, help="MCTS depth of the likelihood tables")
    parser.add_argument("--draws", type=int, default=2000)
    parser.add_argument("--workers", type=int, default=None)
    raise SystemExit(main(parser.parse_args()))
