"""Make a SYNTHETIC response file from GSPI judgements, with the project's simulated observers (not people).

The simulated observers are not people: each one answers every stimulus by sampling from a GSPI judgement
made noisier (tempered by --temperature, mixed with uniform at rate --lapse), each answer drawn on condition that
it does not contradict itself (``simulate_observers`` in ``flatland_ppl.evaluation.humans``). The file, in the
format of human responses, exercises ``flatland evaluate --humans`` end to end; correlations with it test the
pipeline, not the theory, and GSPI's are circular. The comment line it starts with names the GSPI folder
relative to the repository (or by its last two parts, outside it), never as a path of the machine that made it.
The shipped ``examples/data/synthetic_humans.csv`` is made by

    .venv/bin/python examples/synthetic_humans.py --gspi benchmarks/work/evaluation/gspi \
        --out examples/data/synthetic_humans.csv

from the GSPI results that ``flatland evaluate`` writes (one JSON per stimulus in ``OUT/gspi``).
"""

import argparse
import json
from pathlib import Path

from flatland_ppl.evaluation.humans import load_human_csv, simulate_observers, write_human_csv
from flatland_ppl.evaluation.targets import Judgement

ROOT = Path(__file__).resolve().parent.parent


def shown(folder) -> str:
    """``folder`` as the file's comment names it: relative to the repository, or its last two parts outside it."""
    path = Path(folder).resolve()
    try:
        return path.relative_to(ROOT).as_posix()
    except ValueError:
        return "/".join(path.parts[-2:]) if path.parent.name else path.name


def main(args):
    files = sorted(Path(args.gspi).glob("stim_*.json"))
    if not files:
        raise SystemExit(f"{args.gspi}: no stim_*.json GSPI results (run flatland evaluate first)")
    judgements = {f.stem: Judgement.from_json(json.loads(f.read_text())) for f in files}
    rows = simulate_observers(judgements, n_subjects=args.subjects, seed=args.seed, temperature=args.temperature,
                              lapse=args.lapse)
    comment = (f"simulated observers (not people): {args.subjects} subjects sampling GSPI judgements from "
               f"{shown(args.gspi)} with temperature {args.temperature} and lapse {args.lapse}, seed {args.seed}, "
               "each answer drawn on condition that it does not contradict itself; made by "
               "examples/synthetic_humans.py")
    path = write_human_csv(args.out, rows, comment=comment)
    responses = load_human_csv(path)
    print(f"wrote {path}: {len(responses.stimuli)} stimuli x {len(responses.subjects)} simulated subjects")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--gspi", required=True, help="folder of GSPI results (OUT/gspi of flatland evaluate)")
    parser.add_argument("--out", required=True, help="CSV file to write")
    parser.add_argument("--subjects", type=int, default=12, help="number of simulated subjects")
    parser.add_argument("--temperature", type=float, default=3.0, help="tempering of the judgements (> 1: noisier)")
    parser.add_argument("--lapse", type=float, default=0.15, help="probability of answering uniformly at random")
    parser.add_argument("--seed", type=int, default=0, help="seed of the simulated observers")
    main(parser.parse_args())
