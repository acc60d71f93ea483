"""``flatland experiment select``: choose stimuli for the human experiment from a generated pool."""

from __future__ import annotations

from pathlib import Path

from flatland_ppl.cli.options import HelpFormatter, add_quiet, non_negative, positive, refuse_file_out

DESCRIPTION = (
    "Choose N stimuli from a pool made by 'flatland generate', as the paper chose its 30 by hand: for variety and "
    "for ambiguity, and optionally for how strongly they separate GSPI from the cue models. A greedy choice "
    "maximises F = C + AMBIGUITY * (sum of a) + SEPARATE * (sum of d). C, variety, covers the strata of the ground "
    "truth as evenly as it can (each agent's goal type, the relationship, the stronger agent, the strength "
    "difference, the layout family and layout, the object's mass against the agents'): the square root of each "
    "stratum's count, scaled so that a stimulus whose strata are all new gains (at most) 1. a is GSPI's ambiguity "
    "(the mean normalised entropy of its goal, relationship and strength posteriors, 0-1) and d the separation (the "
    "Jensen-Shannon divergence in bits, 0-1, between GSPI's and the cue models' judgements, averaged), both from "
    "--judgements, the output folder of 'flatland evaluate' on this pool; without it the choice is by variety alone "
    "and the report says so. Ties go to the first stimulus of a permutation drawn from --seed. Writes "
    "OUT/selection.json, OUT/selection.csv, OUT/stimuli.txt (the chosen files, one per line, in the order picked), "
    "OUT/report.md (what was chosen and why: each pick's strata, which were new, its ambiguity and separation, the "
    "gain of each term; pool-vs-chosen coverage) and OUT/selection.png. See flatland_ppl/experiment/select.py.")


def add_select(sub) -> None:
    p = sub.add_parser("select", help="choose N stimuli from a generated pool for variety, ambiguity and model "
                                      "separation, with a report", description=DESCRIPTION,
                       formatter_class=HelpFormatter)
    p.add_argument("--pool", type=Path, required=True, help="folder of generated stimuli (stim_*.npz)")
    p.add_argument("--n", type=positive(int), default=30, help="stimuli to choose")
    p.add_argument("--judgements", type=Path, default=None,
                   help="a 'flatland evaluate --out' folder of this pool: gspi/ (ambiguity) and cue1/ ... "
                        "(separation) (default: none, variety alone)")
    p.add_argument("--ambiguity", type=non_negative, default=None,
                   help="weight of GSPI's ambiguity (default: 1 with --judgements, which it needs)")
    p.add_argument("--separate", type=non_negative, default=0.0,
                   help="weight of the separation of GSPI from the cue models (needs --judgements with cue-model "
                        "judgements; default: 0, off)")
    p.add_argument("--seed", type=int, default=0, help="seed of the permutation that breaks ties")
    p.add_argument("--out", type=Path, default=Path("selection"), help="output folder")
    add_quiet(p)
    p.set_defaults(run=cmd_select)


def cmd_select(args) -> int:
    from flatland_ppl.experiment.select import OUTPUTS, select, summary, write_selection

    refuse_file_out(args, "experiment select", "give a folder for selection.json, report.md, ...")
    selection = select(args.pool, args.n, judgements=args.judgements, ambiguity_weight=args.ambiguity,
                       separation_weight=args.separate, seed=args.seed)
    write_selection(selection, args.out)
    sm = summary(selection)
    print(f"chose {len(selection.picks)} of {len(selection.pool)} stimuli in {args.pool}: "
          f"{sm['strata_covered']} of the pool's {sm['strata_in_pool']} strata covered")
    for name in ("ambiguity", "separation"):
        st = sm[name]
        if st is not None:
            print(f"{name}: chosen mean {st['chosen_mean']:.3f}, pool mean {st['pool_mean']:.3f}")
    for note in selection.notes:
        print(note)
    print("wrote " + ", ".join(str(args.out / name) for name in OUTPUTS))
    return 0


__all__ = ["add_select", "cmd_select"]
