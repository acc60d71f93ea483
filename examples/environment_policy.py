"""Play a hand-written policy in the PettingZoo environment and let GSPI interpret it.

Orange chases purple (it pushes towards purple's position every step) and purple makes for the red landmark,
in the default scene. The minds given to the environment (orange: approach purple; purple: itself to red) set
the Eq. 1 rewards printed per agent; GSPI sees only the motion. The episode is saved as a stimulus, which
``flatland infer`` or ``flatland render`` read like any other, and GSPI's reading of each agent is printed.

    .venv/bin/python examples/environment_policy.py --out environment_output
"""

import argparse
from pathlib import Path

import numpy as np

import flatland_ppl as fl
from flatland_ppl.agents.environment import FlatlandParallelEnv
from flatland_ppl.agents.goals import ON, TOUCH, Goal
from flatland_ppl.agents.planner.hierarchical import AgentMind
from flatland_ppl.physics import DIRECTIONS, default_scene
from flatland_ppl.physics.stimulus import save_stimulus


def push_towards(position, target) -> int:
    """The push action (0..7) pointing most nearly from ``position`` to ``target``."""
    return int(np.argmax(DIRECTIONS @ (np.asarray(target) - np.asarray(position))))


def main(args):
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    scene = default_scene()
    orange, purple = scene.agent_indices
    red = scene.landmark_index("red")
    minds = (AgentMind(Goal(TOUCH, orange, target=purple), 30.0, (0.0, 0.0)),
             AgentMind(Goal(ON, purple, landmark=red), 30.0, (0.0, 0.0)))
    env = FlatlandParallelEnv(scene, minds, max_steps=args.steps)
    observations, _ = env.reset(seed=args.seed)
    returns = dict.fromkeys(env.agents, 0.0)
    n = len(scene.entities)
    red_centre = scene.landmarks[red].centre
    while env.agents:
        positions = observations["orange"][:2 * n].reshape(n, 2)
        actions = {"orange": push_towards(positions[orange], positions[purple]),
                   "purple": push_towards(positions[purple], red_centre)}
        observations, rewards, _, _, _ = env.step(actions)
        returns = {a: returns[a] + rewards[a] for a in returns}
    path = out / "chase.npz"
    save_stimulus(path, env.to_stimulus("chase"))
    print("Eq. 1 returns: " + ", ".join(f"{a} {r:+.2f}" for a, r in returns.items()))
    print(f"wrote {path}")

    stimulus = fl.load_stimulus(path)
    run = fl.run_exact(stimulus, fl.load_model_file(args.model),
                       budget=fl.SearchBudget(simulations=args.simulations, depth=args.depth),
                       execution=fl.Execution(workers=args.workers, cache_dir=out / "cache", progress=False))
    summary = fl.summarise(run)
    truth = stimulus.ground_truth["outcomes"]["goal_labels"]
    for k, name in enumerate(summary.agent_names):
        probs = np.asarray(summary.goal_label_probs[k])
        best = int(np.argmax(probs))
        print(f"{name}: GSPI reads {summary.goal_labels[k][best]!r} (p {probs[best]:.2f}); "
              f"the policy's mind: {truth[k]!r}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="environment_output", help="folder for the stimulus and the cache")
    parser.add_argument("--steps", type=int, default=40, help="decision steps (0.1 s each)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--model", default=None, help="model file (default: the default model file)")
    parser.add_argument("--simulations", type=int, default=48, help="MCTS simulations per query")
    parser.add_argument("--depth", type=int, default=4, help="MCTS depth")
    parser.add_argument("--workers", type=int, default=None, help="processes for the likelihood tables")
    main(parser.parse_args())
