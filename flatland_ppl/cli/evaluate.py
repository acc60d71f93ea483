"""``flatland train-cues`` and ``flatland evaluate``: the cue-based baselines, and the paper's comparison."""

from __future__ import annotations

from pathlib import Path

from flatland_ppl.cli.options import (
    HelpFormatter,
    add_budget_flags,
    add_model_timeout,
    add_observer_flags,
    add_quiet,
    add_workers,
    apply_model_timeout,
    budget,
    execution,
    observer_overrides,
    positive,
)


def add_train_cues(sub) -> None:
    p = sub.add_parser("train-cues", help="train the cue-based baselines (Cue-1, Cue-2, Cue-3) on generated stimuli",
                       formatter_class=HelpFormatter)
    p.add_argument("--train", type=Path, required=True, help="folder of generated stimuli (stim_*.npz)")
    p.add_argument("--out", type=Path, required=True, help="output folder: cue1/, cue2/, cue3/ and cues.json")
    p.add_argument("--seed", type=int, default=0, help="training seed")
    p.add_argument("--epochs", type=positive(int), default=None,
                   help="LSTM (Cue-3) training epochs (default: LSTMConfig.epochs in "
                        "flatland_ppl/evaluation/cues/lstm.py)")
    p.add_argument("--goal-types", default=None,
                   help="comma-separated goal types of the goal labels the cue models answer, as the GOAL_TYPES of "
                        "the model file they are compared with (default: those the stimuli were generated with)")
    add_quiet(p)
    p.set_defaults(run=cmd_train_cues)


def cmd_train_cues(args) -> int:
    """Train, save, print the training accuracies."""
    from flatland_ppl.evaluation.cues.train import DEFAULT_EPOCHS, accuracy_table, train_cue_models

    epochs = DEFAULT_EPOCHS if args.epochs is None else args.epochs
    summary = train_cue_models(args.train, args.out, seed=args.seed, epochs=epochs, progress=not args.quiet,
                               goal_types=args.goal_types)
    print(f"trained cue1, cue2, cue3 on {summary['n_stimuli']} stimuli from {args.train}; wrote {args.out}")
    print("training accuracy:")
    print(accuracy_table(summary))
    return 0


def add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="GSPI and the cue models on test stimuli: Table 1, scatter and entropy figures",
                       formatter_class=HelpFormatter)
    p.add_argument("--test", type=Path, required=True, help="folder of held-out generated stimuli (stim_*.npz)")
    p.add_argument("--cues", type=Path, required=True, help="folder of trained cue models ('flatland train-cues')")
    p.add_argument("--out", type=Path, default=Path("evaluation"), help="output folder (resumable)")
    p.add_argument("--humans", type=Path, default=None,
                   help="human responses (CSV, see flatland_ppl/evaluation/humans.py; default: none)")
    p.add_argument("--model", type=Path, default=None,
                   help="NumPyro model file for GSPI, Python that runs with your rights (default: models/gspi_robust.py)")
    add_model_timeout(p)
    add_workers(p)
    p.add_argument("--scheduler", default=None,
                   help="run GSPI on the Dask cluster at this address, tcp://host:port (default: local processes; "
                        "needs pip install 'flatland-ppl[dask]')")
    p.add_argument("--cache-dir", type=Path, default=None,
                   help="GSPI likelihood-table cache, reused across runs (default: none)")
    p.add_argument("--seed", type=int, default=0, help="seed of the planner queries and the bootstrap")
    p.add_argument("--bootstrap", type=positive(int), default=1000, help="split-half resamples (with --humans)")
    add_quiet(p)
    add_observer_flags(p, "GSPI: ")
    add_budget_flags(p, "GSPI: ")
    p.set_defaults(run=cmd_evaluate)


def cmd_evaluate(args) -> int:
    from flatland_ppl.evaluation.evaluate import evaluate, table_markdown

    apply_model_timeout(args)
    table = evaluate(args.test, args.cues, args.out, model=args.model, humans=args.humans,
                     observer=observer_overrides(args), budget=budget(args),
                     execution=execution(args, args.cache_dir), scheduler=args.scheduler, n_boot=args.bootstrap)
    for line in table["warnings"]:
        print(line)
    print(table_markdown(table))
    figures = ", ".join(str(args.out / n) for n in ("table1.json", "table1.md", "scatter.png", "entropy.png"))
    folders = ", ".join(str(args.out / n) for n in table["against_truth"] if n != "humans")
    print(f"wrote {figures} and one result per stimulus in each of {folders}")
    return 0


__all__ = ["add_evaluate", "add_train_cues", "cmd_evaluate", "cmd_train_cues"]
