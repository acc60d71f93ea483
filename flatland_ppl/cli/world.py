"""``flatland simulate``, ``flatland render`` and ``flatland layouts``: the world without planning agents."""

from __future__ import annotations

import argparse
from pathlib import Path

from flatland_ppl.cli.options import (
    HelpFormatter,
    add_quiet,
    floats,
    ints,
    non_negative,
    positions,
    positive,
    refuse_file_out,
)
from flatland_ppl.errors import UsageError


def add_simulate(sub) -> None:
    p = sub.add_parser("simulate", help="simulate a scene with scripted or random actions into a stimulus file",
                       formatter_class=HelpFormatter,
                       description="Simulate a scene with scripted or random actions. Writes OUT/stimulus.npz and, "
                                   "with --video, OUT/stimulus.mp4.")
    p.add_argument("--out", type=Path, default=Path("simulation"), help="output folder")
    p.add_argument("--layout", default=None, help="named wall layout (see 'flatland layouts'); default: the demo scene")
    p.add_argument("--positions", type=positions, default=None,
                   help="initial entity positions 'x,y;x,y;x,y' (agents first, then the object; default: the demo "
                        "scene's)")
    p.add_argument("--policy", choices=("scripted", "random"), default="scripted",
                   help="scripted: agent 1 fetches the object to blue, agent 2 goes to green; random: held random "
                        "actions")
    p.add_argument("--strengths", type=floats, default=[20.0, 20.0], help="push force of each agent (default 20,20)")
    p.add_argument("--duration", type=positive(float), default=10.0, help="seconds to simulate")
    p.add_argument("--seed", type=int, default=0, help="seed of the random policy")
    p.add_argument("--video", action="store_true", help="also render the video OUT/stimulus.mp4")
    add_quiet(p)
    p.set_defaults(run=cmd_simulate)


def render_video(stim, out: Path, *, size: int, trails: float, time_bar: bool, labels: bool = True,
                 palette: str = "scene") -> None:
    from flatland_ppl.physics.render import render_frames, write_video

    images = render_frames(stim.scene, stim.frames, fps=stim.fps, size=size, trails=trails, time_bar=time_bar,
                           labels=labels, palette=palette)
    write_video(out, images, fps=stim.fps)
    print(f"wrote {out} ({len(images)} frames, {images.shape[2]}x{images.shape[1]})")


def save_keyframes(stim, out: Path, indices, *, labels: bool = True, palette: str = "scene") -> None:
    from flatland_ppl.physics.render import default_keyframe_indices
    from flatland_ppl.physics.render import save_keyframes as save

    indices = default_keyframe_indices(stim.n_frames) if indices is None else indices
    save(out, stim.scene, stim.frames, fps=stim.fps, frame_indices=indices, labels=labels, palette=palette)
    print(f"wrote {out} (frames {', '.join(map(str, indices))})")


def cmd_simulate(args) -> int:
    from flatland_ppl.agents.scripted import simulate_stimulus
    from flatland_ppl.physics.stimulus import save_stimulus

    refuse_file_out(args, "simulate", "the stimulus is written as OUT/stimulus.npz (and the video, with --video, "
                                      "as OUT/stimulus.mp4)")
    stim = simulate_stimulus(layout=args.layout, positions=args.positions, policy=args.policy,
                             strengths=args.strengths, duration=args.duration, seed=args.seed)
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "stimulus.npz"
    save_stimulus(path, stim)
    print(f"wrote {path} ({stim.n_frames} frames, {stim.duration:.1f} s, layout {stim.scene.layout})")
    if args.video:
        render_video(stim, args.out / "stimulus.mp4", size=480, trails=0.0, time_bar=True)
    return 0


def add_render(sub) -> None:
    p = sub.add_parser("render", help="render a stimulus file to a video and/or a PNG of key frames",
                       formatter_class=HelpFormatter)
    p.add_argument("stimulus", type=Path, help="stimulus file (.npz)")
    p.add_argument("--video", type=Path, default=None, help="video to write, .mp4 or .gif (default: none)")
    p.add_argument("--png", type=Path, default=None, help="PNG of key frames to write (default: none)")
    p.add_argument("--frames", type=ints, default=None, help="frame indices for --png (default: 4 evenly spaced)")
    p.add_argument("--size", type=positive(int), default=480, help="video width in pixels")
    p.add_argument("--trails", type=float, default=0.0, help="seconds of motion trail to draw (0: none)")
    p.add_argument("--no-time-bar", action="store_true", help="hide the time bar")
    p.add_argument("--no-labels", action="store_true", help="hide the entities' name labels")
    p.add_argument("--palette", choices=("scene", "colour-blind"), default="scene",
                   help="colours: the scene's own, or colour-blind-safe ones (Okabe-Ito) for videos shown to people "
                        "(with --no-labels); see flatland_ppl/physics/render.py")
    p.add_argument("--out", type=Path, default=None, help=argparse.SUPPRESS)  # a helpful error for the old spelling
    add_quiet(p)
    p.set_defaults(run=cmd_render)


def cmd_render(args) -> int:
    from flatland_ppl.physics.stimulus import load_stimulus

    if args.out is not None:
        raise UsageError(f"render: --out is an output folder in every command; name the video with --video "
                         f"{args.out} (and key frames with --png FILE)")
    if args.video is None and args.png is None:
        raise UsageError("nothing to do: give --video VIDEO and/or --png IMAGE")
    if args.trails < 0:
        raise UsageError(f"--trails must be >= 0, got {args.trails}")
    stim = load_stimulus(args.stimulus)
    if args.video is not None:
        render_video(stim, args.video, size=args.size, trails=args.trails, time_bar=not args.no_time_bar,
                     labels=not args.no_labels, palette=args.palette)
    if args.png is not None:
        save_keyframes(stim, args.png, args.frames, labels=not args.no_labels, palette=args.palette)
    return 0


def add_import(sub) -> None:
    p = sub.add_parser("import", help="convert trajectories made elsewhere (JSON) into a stimulus file",
                       formatter_class=HelpFormatter,
                       description="Convert a flatland-trajectories JSON file (another simulator, a hand-animated "
                                   "clip, tracked video; the format is documented in "
                                   "flatland_ppl/physics/trajectories.py) into OUT/NAME.npz: polygons become circles "
                                   "of equal area, frames are resampled to 30 fps and whole 0.1 s decision steps, "
                                   "missing velocities are estimated. What was converted is recorded in the file's "
                                   "metadata; a physically impossible recording is refused with its frame, entity "
                                   "and reason.")
    p.add_argument("trajectories", type=Path, help="trajectory file (.json)")
    p.add_argument("--out", type=Path, default=Path("imported"), help="output folder")
    p.add_argument("--name", default=None, help="stimulus name and file stem (default: the JSON file's stem)")
    p.add_argument("--tolerance", type=non_negative, default=0.15,
                   help="how far an entity may reach into a wall, beyond the room or into another entity (contact "
                        "slack, at most 0.15)")
    p.add_argument("--video", action="store_true", help="also render OUT/NAME.mp4")
    add_quiet(p)
    p.set_defaults(run=cmd_import)


def cmd_import(args) -> int:
    from flatland_ppl.physics.stimulus import save_stimulus
    from flatland_ppl.physics.trajectories import load_trajectories

    refuse_file_out(args, "import", "the stimulus is written as OUT/NAME.npz (--name NAME)")
    if not args.trajectories.is_file():
        raise UsageError(f"{args.trajectories}: no such file")
    stim = load_trajectories(args.trajectories, tolerance=args.tolerance,
                             **({"name": args.name} if args.name else {}))
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / f"{stim.metadata['name']}.npz"
    save_stimulus(path, stim)
    print(f"wrote {path} ({stim.n_frames} frames, {stim.duration:.1f} s, {len(stim.scene.entities)} entities)")
    for note in stim.metadata["import"]:
        print("  " + "; ".join(f"{k} {v}" for k, v in note.items()))
    if args.video:
        render_video(stim, args.out / f"{stim.metadata['name']}.mp4", size=480, trails=0.0, time_bar=True)
    return 0


def add_layouts(sub) -> None:
    p = sub.add_parser("layouts", help="list the named wall layouts", formatter_class=HelpFormatter)
    add_quiet(p)
    p.set_defaults(run=cmd_layouts)


def cmd_layouts(args) -> int:
    from flatland_ppl.physics import LAYOUTS

    for name, arms in LAYOUTS.items():
        desc = ", ".join(f"{arm}={state}" for arm, state in arms.items()) or "no inner walls"
        print(f"{name:22s} {desc}")
    return 0


__all__ = ["add_import", "add_layouts", "add_render", "add_simulate", "cmd_import", "cmd_layouts", "cmd_render",
           "cmd_simulate", "render_video", "save_keyframes"]
