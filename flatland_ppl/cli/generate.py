"""``flatland generate``: stimuli with planning agents and ground truth, on every core, resumable."""

from __future__ import annotations

from pathlib import Path

from flatland_ppl.cli.options import (
    HelpFormatter,
    add_quiet,
    add_workers,
    fraction,
    non_negative,
    positive,
    probability_below_one,
)


def fraction_below_one(text: str) -> float:
    return probability_below_one(text)


def add_generate(sub) -> None:
    from flatland_ppl.agents.generator import MAX_EPISODE_DRAWS, GeneratorConfig

    d = GeneratorConfig()
    p = sub.add_parser("generate", help="generate stimuli with planning agents and ground truth (resumable)",
                       formatter_class=HelpFormatter,
                       description="Generate stimuli with planning agents and ground truth into OUT/stim_00000.npz, "
                                   "... and OUT/manifest.csv; a rerun resumes where an interrupted one stopped. "
                                   "OUT/stimuli.sha256 records each file's SHA-256 as it is written (sha256sum -c "
                                   "checks it); on resume a file that differs is generated again.")
    p.add_argument("--n", type=positive(int), required=True, help="number of stimuli")
    p.add_argument("--seed", type=int, default=0, help="run seed; stimulus i uses SeedSequence([seed, i])")
    p.add_argument("--out", type=Path, required=True, help="output folder")
    add_workers(p)
    p.add_argument("--duration", type=positive(float), default=d.duration, help="seconds per stimulus")
    p.add_argument("--layouts", default=None, help="comma-separated layout names (default: all)")
    p.add_argument("--simulations", type=positive(int), default=d.simulations, help="MCTS simulations per decision")
    p.add_argument("--depth", type=positive(int), default=d.depth, help="MCTS depth (decision steps)")
    p.add_argument("--objects", type=positive(int), default=d.objects,
                   help="objects per scene, 1-4 (ball, ball2, ...)")
    p.add_argument("--goal-types", default=",".join(d.goal_types),
                   help="comma-separated goal types personal goals are drawn from: on, approach, touch, avoid")
    p.add_argument("--scenario", choices=("random", "chase"), default=d.scenario,
                   help="random goals, or chase: one agent approaches the other, which avoids it")
    p.add_argument("--reachable-only", action="store_true", help="only sample goals the rooms let agents reach")
    p.add_argument("--social-own-weight", type=non_negative, default=d.social_own_weight,
                   help="weight of a social agent's own goal in Eq. 1 (0: it only helps or hinders)")
    m = p.add_argument_group("stimuli unlike the observer (recorded in the ground truth and manifest.csv; the files "
                             "keep the nominal physics; an episode that drives a body deeper into a wall than a "
                             f"recording of the nominal scene may show is drawn again, at most {MAX_EPISODE_DRAWS} times)")
    m.add_argument("--action-temperature", type=positive(float), default=None,
                   help="the agents' action temperature (default: the planner's, 0.01)")
    m.add_argument("--lapse", type=probability_below_one, default=None,
                   help="the agents' lapse rate, a random action (default: the planner's, 0.02)")
    m.add_argument("--mass-spread", type=fraction_below_one, default=0.0,
                   help="each entity's mass times a factor drawn from U(1 - s, 1 + s)")
    m.add_argument("--drag-scale", type=positive(float), default=1.0, help="the world's linear drag rate times this")
    m.add_argument("--friction-scale", type=non_negative, default=1.0, help="contact friction times this")
    m.add_argument("--force-scale", type=positive(float), default=1.0,
                   help="every push times this (the ground truth keeps the nominal strengths)")
    m.add_argument("--position-noise", type=non_negative, default=0.0,
                   help="standard deviation of Gaussian noise on the recorded positions (room units)")
    m.add_argument("--timing-jitter", type=fraction, default=0.0,
                   help="largest offset of a recorded frame's time, in frames (interpolated)")
    add_quiet(p)
    p.set_defaults(run=cmd_generate)


def cmd_generate(args) -> int:
    from flatland_ppl.agents.generator import GeneratorConfig, generate
    from flatland_ppl.agents.mismatch import Mismatch

    mismatch = Mismatch(action_temperature=args.action_temperature, lapse=args.lapse, mass_spread=args.mass_spread,
                        drag_scale=args.drag_scale, friction_scale=args.friction_scale, force_scale=args.force_scale,
                        position_noise=args.position_noise, timing_jitter=args.timing_jitter)
    kwargs = {"duration": args.duration, "simulations": args.simulations, "depth": args.depth,
              "require_reachable": args.reachable_only, "social_own_weight": args.social_own_weight,
              "mismatch": mismatch, "objects": args.objects, "goal_types": args.goal_types,
              "scenario": args.scenario}
    if args.scenario == "chase" and args.goal_types == ",".join(GeneratorConfig().goal_types):
        kwargs["goal_types"] = "on,approach,avoid"  # what a chase needs; an explicit --goal-types is kept
    if args.layouts:
        kwargs["layouts"] = tuple(x.strip() for x in args.layouts.split(",") if x.strip())
    manifest = generate(args.out, n=args.n, seed=args.seed, config=GeneratorConfig(**kwargs), workers=args.workers,
                        progress=not args.quiet)
    print(f"wrote {args.n} stimuli and {manifest}")
    return 0


__all__ = ["add_generate", "cmd_generate"]
