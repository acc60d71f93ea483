"""``flatland demo`` (``make demo``): the main job on the embedded default stimulus."""

from __future__ import annotations

from pathlib import Path

from flatland_ppl.cli.options import HelpFormatter, add_quiet


def add_demo(sub) -> None:
    p = sub.add_parser("demo", help="the main job on the embedded default: generate, render, infer, plot ('make demo')",
                       formatter_class=HelpFormatter)
    p.add_argument("--out", type=Path, default=Path("demo_output"), help="output folder")
    p.add_argument("--quick", action="store_true", help="tiny settings (1 s stimulus, few simulations): a smoke test")
    add_quiet(p)
    p.set_defaults(run=cmd_demo)


def cmd_demo(args) -> int:
    """Generate the embedded default stimulus with planning agents, render it, and run GSPI on it."""
    from flatland_ppl.agents.generator import demo_stimulus
    from flatland_ppl.cli.infer import build_parser as infer_parser
    from flatland_ppl.cli.infer import cmd_infer
    from flatland_ppl.cli.world import render_video, save_keyframes
    from flatland_ppl.physics.stimulus import save_stimulus

    args.out.mkdir(parents=True, exist_ok=True)
    print("generating the default stimulus with planning agents ...")
    stim = demo_stimulus(duration=1.0, simulations=12) if args.quick else demo_stimulus()
    path = args.out / "stimulus.npz"
    save_stimulus(path, stim)
    print(f"wrote {path} ({stim.n_frames} frames, {stim.duration:.1f} s); ground truth: "
          f"{', '.join(stim.ground_truth['outcomes']['goal_labels'])}, {stim.ground_truth['relationship']}, "
          f"strengths {stim.ground_truth['strengths']}")
    render_video(stim, args.out / "stimulus.mp4", size=480, trails=0.0, time_bar=True)
    save_keyframes(stim, args.out / "keyframes.png", [round(x * (stim.n_frames - 1) / 7) for x in range(8)])
    tiny = ["--simulations", "6", "--depth", "2", "--draws", "200"] if args.quick else []
    infer_args = infer_parser().parse_args([str(path), "--out", str(args.out / "gspi"), *tiny])
    infer_args.command = "demo"
    infer_args.quiet = args.quiet
    return cmd_infer(infer_args)


__all__ = ["add_demo", "cmd_demo"]
