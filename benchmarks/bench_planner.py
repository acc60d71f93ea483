"""Speed of the planning agents (issue #3): planner decisions per second, seconds to generate one 10 s
two-agent stimulus at default settings on one core, and the split between physics and search overhead.

Physics time = (number of planner transitions) x (measured cost of one restore + decision step + snapshot);
everything else (tree search, potentials, symbolic planning, Python overhead) is search overhead.
Usage:  .venv/bin/python benchmarks/bench_planner.py --stimuli 3
"""

import argparse
import json
import os
import platform
import time

from results_io import AGENTS, save_result

from flatland_ppl.agents.episodes import run_episode
from flatland_ppl.agents.generator import GeneratorConfig, sample_setup, stimulus_seed
from flatland_ppl.physics import Simulator, reset


def transition_cost(scene, repeat=3000):
    sim = Simulator(scene)
    state = reset(scene)
    t = time.perf_counter()
    for i in range(repeat):
        sim.restore(state)
        sim.advance([i % 8, 9], [20.0, 20.0])
        sim.snapshot()
    return (time.perf_counter() - t) / repeat


def main(args):
    os.environ.setdefault("OMP_NUM_THREADS", "1")
    config = GeneratorConfig()
    rows = []
    for index in range(args.stimuli):
        rng = stimulus_seed(args.seed, index)
        scene, minds = sample_setup(rng, config)
        per_transition = transition_cost(scene)
        t = time.perf_counter()
        ep = run_episode(scene, minds, rng, n_decisions=config.n_decisions, config=config.planner())
        seconds = time.perf_counter() - t
        physics = ep.n_transitions * per_transition
        social = sum(m.alpha[1 - k] != 0 for k, m in enumerate(minds))
        rows.append({"seconds": seconds, "decisions": 2 * config.n_decisions, "transitions": ep.n_transitions,
                     "physics_seconds": physics, "social_agents": int(social)})
        print(f"stimulus {index}: {seconds:.2f} s, {ep.n_transitions} transitions, physics {physics:.2f} s, "
              f"{social} social agent(s)")
    total = sum(r["seconds"] for r in rows)
    result = {
        "machine": f"{platform.machine()} {platform.processor() or ''}".strip() + f", {os.cpu_count()} cores, "
                   f"Python {platform.python_version()}",
        "settings": {"simulations": config.simulations, "depth": config.depth, "duration": config.duration},
        "seconds_per_stimulus_mean": total / len(rows),
        "seconds_per_stimulus_max": max(r["seconds"] for r in rows),
        "agent_decisions_per_second": sum(r["decisions"] for r in rows) / total,
        "physics_fraction": sum(r["physics_seconds"] for r in rows) / total,
        "transition_microseconds": per_transition * 1e6,
        "rows": rows,
        "command": f"benchmarks/bench_planner.py --stimuli {args.stimuli} --seed {args.seed}",
    }
    save_result("planner", result, measures=AGENTS)
    print(json.dumps({k: v for k, v in result.items() if k != "rows"}, indent=1))


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--stimuli", type=int, default=5)
    parser.add_argument("--seed", type=int, default=0)
    main(parser.parse_args())
