"""``flatland generate``: stimuli with planning agents and ground truth, on every core, resumable."""

from __future__ import annotations

from pathlib import Path

from flatland_ppl.cli.options import HelpFormatter, add_quiet, add_workers, positive


def add_generate(sub) -> None:
    from flatland_ppl.agents.generator import GeneratorConfig

    d = GeneratorConfig()
    p = sub.add_parser("generate", help="generate stimuli with planning agents and ground truth (resumable)",
                       formatter_class=HelpFormatter,
                       description="Generate stimuli with planning agents and ground truth into OUT/stim_00000.npz, "
                                   "... and OUT/manifest.csv; a rerun resumes where an interrupted one stopped.")
    p.add_argument("--n", type=positive(int), required=True, help="number of stimuli")
    p.add_argument("--seed", type=int, default=0, help="run seed; stimulus i uses SeedSequence([seed, i])")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    add_workers(p)
    p.add_argument("--duration", type=positive(float), default=d.duration, help="seconds per stimulus")
    p.add_argument("--layouts", default=None, help="comma-separated layout names (default: all)")
    p.add_argument("--simulations", type=positive(int), default=d.simulations, help="MCTS simulations per decision")
    p.add_argument("--depth", type=positive(int), default=d.depth, help="MCTS depth (decision steps)")
    p.add_argument("--reachable-only", action="store_true", help="only sample goals the rooms let agents reach")
    add_quiet(p)
    p.set_defaults(run=cmd_generate)


def cmd_generate(args) -> int:
    from flatland_ppl.agents.generator import GeneratorConfig, generate

    kwargs = {"duration": args.duration, "simulations": args.simulations, "depth": args.depth,
              "require_reachable": args.reachable_only}
    if args.layouts:
        kwargs["layouts"] = tuple(x.strip() for x in args.layouts.split(",") if x.strip())
    manifest = generate(args.out, n=args.n, seed=args.seed, config=GeneratorConfig(**kwargs), workers=args.workers,
                        progress=not args.quiet)
    print(f"wrote {args.n} stimuli and {manifest}")
    return 0


__all__ = ["add_generate", "cmd_generate"]
