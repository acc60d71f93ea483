"""Make a SYNTHETIC human-response file from GSPI judgements, with the project's simulated observers.

The simulated observers are not people: each one answers every stimulus by sampling from a GSPI judgement
made noisier (tempered by --temperature, mixed with uniform at rate --lapse; ``flatland_ppl.evaluation.humans``). The
file exercises ``flatland evaluate --humans`` end to end; correlations with it test the pipeline, not the
theory, and GSPI is of course favoured. The shipped ``examples/data/synthetic_humans.csv`` is made by

    .venv/bin/python examples/synthetic_humans.py --gspi benchmarks/work/evaluation/gspi \
        --out examples/data/synthetic_humans.csv

from the GSPI results that ``flatland evaluate`` writes (one JSON per stimulus in ``OUT/gspi``).
"""

import argparse
import json
from pathlib import Path

from flatland_ppl.evaluation.humans import load_human_csv, simulate_observers, write_human_csv
from flatland_ppl.evaluation.targets import Judgement


def main(args):
    files = sorted(Path(args.gspi).glob("stim_*.json"))
    if not files:
        raise SystemExit(f"{args.gspi}: no stim_*.json GSPI results (run flatland evaluate first)")
    judgements = {f.stem: Judgement.from_json(json.loads(f.read_text())) for f in files}
    rows = simulate_observers(judgements, n_subjects=args.subjects, seed=args.seed, temperature=args.temperature,
                              lapse=args.lapse)
    comment = (f"simulated observers (not people): {args.subjects} subjects sampling GSPI judgements from "
               f"{args.gspi} with temperature {args.temperature} and lapse {args.lapse}, seed {args.seed}; made by "
               "examples/synthetic_humans.py")
    path = write_human_csv(args.out, rows, comment=comment)
    responses = load_human_csv(path)
    print(f"wrote {path}: {len(responses.stimuli)} stimuli x {len(responses.subjects)} synthetic subjects")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gspi", required=True, help="folder of GSPI results (OUT/gspi of flatland evaluate)")
    parser.add_argument("--out", required=True, help="CSV file to write")
    parser.add_argument("--subjects", type=int, default=12, help="number of simulated subjects")
    parser.add_argument("--temperature", type=float, default=3.0, help="tempering of the judgements (> 1: noisier)")
    parser.add_argument("--lapse", type=float, default=0.15, help="probability of answering uniformly at random")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated observers")
    main(parser.parse_args())
