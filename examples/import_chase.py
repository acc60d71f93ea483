"""Write a hand-animated chase in the flatland-trajectories format and import it as a stimulus.

The animation is made without Flatland's physics, as another tool would make it: a 20 x 20 room with thin
walls (0.1 thick) given as segments, purple (a square, which the import turns into a circle of equal area)
flees along a loop and orange (a circle) chases it with a lag, the ball rests, and frames come at 24 fps
with jittered timestamps and without velocities. ``examples/data/chase_trajectories.json`` is this script's
output with the default settings; ``flatland import`` reads it like this script does:

    .venv/bin/python examples/import_chase.py --out import_output
    .venv/bin/flatland import examples/data/chase_trajectories.json --out import_output --video
"""

import argparse
import json
from pathlib import Path

import numpy as np

from flatland_ppl.physics.stimulus import save_stimulus
from flatland_ppl.physics.trajectories import FORMAT, VERSION, load_trajectories

WALLS = [{"start": [10.0, 0.0], "end": [10.0, 6.0], "thickness": 0.1},
         {"start": [10.0, 14.0], "end": [10.0, 20.0], "thickness": 0.1}]
LANDMARKS = [{"name": name, "colour": colour, "position": position, "size": 3.0} for name, colour, position in
             (("red", "#d62728", [1.5, 18.5]), ("green", "#2ca02c", [18.5, 18.5]),
              ("blue", "#1f77b4", [1.5, 1.5]), ("yellow", "#e6c619", [18.5, 1.5]))]
SQUARE = [[-0.7, -0.7], [0.7, -0.7], [0.7, 0.7], [-0.7, 0.7]]  # purple's outline, about its centre


def chase(duration: float, fps: float, jitter: float, seed: int) -> dict:
    """The animation: purple loops through the door in the middle wall, orange follows 0.6 s behind."""
    rng = np.random.default_rng(seed)
    times = np.arange(0, duration + 1e-9, 1 / fps)
    times[1:] += rng.uniform(-jitter, jitter, len(times) - 1) / fps

    def loop(t):
        angle = 2 * np.pi * np.clip(t, 0, None) / duration
        return np.stack([10 + 6 * np.sin(angle), 10 + 2 * np.sin(2 * angle)], axis=-1)

    purple, orange = loop(times), loop(times - 0.6)
    orange[times < 0.6] = loop(np.zeros(1)) + np.array([-1.6, 0.0])
    frames = [{"t": float(t), "positions": {"orange": [float(v) for v in o], "purple": [float(v) for v in p],
                                            "ball": [15.0, 4.0]}}
              for t, o, p in zip(times, orange, purple)]
    frames[0]["t"] = 0.0
    return {"format": FORMAT, "version": VERSION, "room": {"width": 20.0, "height": 20.0}, "walls": WALLS,
            "landmarks": LANDMARKS,
            "entities": [{"name": "orange", "kind": "agent", "colour": "#ff7f0e",
                          "shape": {"circle": {"radius": 0.8}}},
                         {"name": "purple", "kind": "agent", "colour": "#9467bd", "shape": {"polygon": SQUARE},
                          "mass": 2.0},
                         {"name": "ball", "kind": "object", "colour": "#7f7f7f", "shape": {"circle": {"radius": 0.6}}}],
            "frames": frames}


def main(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / "chase_trajectories.json"
    path.write_text(json.dumps(chase(args.duration, args.fps, args.jitter, args.seed), indent=1) + "\n")
    print(f"wrote {path}")
    stim = load_trajectories(path, name="chase")
    target = out / "chase.npz"
    save_stimulus(target, stim)
    print(f"wrote {target} ({stim.n_frames} frames, {stim.duration:.1f} s)")
    for note in stim.metadata["import"]:
        print("  " + "; ".join(f"{k} {v}" for k, v in note.items()))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="import_output", help="folder for the JSON file and the stimulus")
    parser.add_argument("--duration", type=float, default=6.0, help="seconds of animation")
    parser.add_argument("--fps", type=float, default=24.0, help="the animation's frame rate")
    parser.add_argument("--jitter", type=float, default=0.2, help="timestamp jitter, in frames")
    parser.add_argument("--seed", type=int, default=0)
    main(parser.parse_args())
