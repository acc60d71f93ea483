"""``flatland compare``: model files compared on one stimulus (log evidence, Bayes factors, az.compare)."""

from __future__ import annotations

import json
from pathlib import Path

from flatland_ppl.cli.options import HelpFormatter, add_quiet


def add_compare(sub) -> None:
    p = sub.add_parser("compare", help="compare model files on one stimulus: log evidence, Bayes factors, LOO",
                       formatter_class=HelpFormatter,
                       description="Compare result folders of 'flatland infer' (different model files, the same "
                                   "stimulus): each run's log evidence and log Bayes factor against the best, and "
                                   "ArviZ's compare on the per-step log-likelihoods. Writes OUT/compare.json, "
                                   "OUT/compare.txt (what it prints) and OUT/compare.png (and OUT/compare_loo.png).")
    p.add_argument("runs", nargs="+", type=Path, help="result folders ('flatland infer --out')")
    p.add_argument("--out", type=Path, default=Path("comparison"), help="output folder")
    add_quiet(p)
    p.set_defaults(run=cmd_compare)


def cmd_compare(args) -> int:
    from flatland_ppl.physics.files import atomic_open
    from flatland_ppl.results.compare import compare_runs, comparison_text, plot_comparison

    comparison = compare_runs(args.runs)
    args.out.mkdir(parents=True, exist_ok=True)
    payload = {"stimulus": comparison["stimulus"], "runs": comparison["runs"], "warnings": comparison["warnings"],
               "loo": None if comparison["loo"] is None else
               json.loads(comparison["loo"]["table"].to_json(orient="index"))}
    with atomic_open(args.out / "compare.json", "w", encoding="utf-8") as fh:
        json.dump(payload, fh, indent=1)
    plot_comparison(comparison, args.out / "compare.png")
    text = comparison_text(comparison)
    with atomic_open(args.out / "compare.txt", "w", encoding="utf-8") as fh:
        fh.write(text + "\n")
    print(text)
    print(f"wrote {args.out / 'compare.json'}, {args.out / 'compare.txt'}, {args.out / 'compare.png'}")
    return 0


__all__ = ["add_compare", "cmd_compare"]
