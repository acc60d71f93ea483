"""Online GSPI: watch a stimulus arrive frame by frame and print what the model believes as it goes.

A writer thread plays a generated stimulus into a stream file (``flatland_ppl.physics.stream``, one JSON line per frame)
at video speed; the SMC follows that file while it is being written and, after every simulated second,
prints each agent's most probable goal and the relationship. At the end it prints the exact answer computed
from the same likelihood tables, for comparison.

    .venv/bin/python examples/online_smc.py --duration 3 --particles 1000
"""

import argparse
import tempfile
import threading
from pathlib import Path

import jax
import numpy as np

import flatland_ppl as fl
from flatland_ppl.gspi.online import offline_exact
from flatland_ppl.physics.stream import read_stream, write_stream
from flatland_ppl.vocabulary import GENERIC_LABELS, RELATIONS


def main(args):
    stim = fl.generate_one(args.index, args.seed, fl.GeneratorConfig(duration=args.duration,
                                                                     simulations=args.simulations))
    print("truth:", ", ".join(stim.ground_truth["outcomes"]["goal_labels"]), "|", stim.ground_truth["relationship"])
    names = [stim.scene.entities[a].name for a in stim.scene.agent_indices]
    path = Path(tempfile.mkdtemp()) / "live.jsonl"
    path.write_text("")
    pace = 1.0 / stim.fps if args.realtime else 0.0
    writer = threading.Thread(target=write_stream, args=(path, stim), kwargs={"frame_seconds": pace})
    writer.start()
    header, frames = read_stream(path, follow=True, timeout=60)
    def on_step(t, seconds, probs, info):
        if round(seconds * 10) % 10 == 0:  # once per simulated second
            best = [f"{n}: {lab[int(np.argmax(p))]} ({p.max():.2f})"
                    for n, p in zip(names, probs) for lab in [GENERIC_LABELS]]
            print(f"t = {seconds:4.1f} s  ESS {float(info.ess):6.0f}  " + "; ".join(best))

    result = fl.run_online(header.scene, header.params, frames, fl.load_model_file(args.model),
                           rng_key=jax.random.PRNGKey(args.seed), settings=fl.SMCSettings(particles=args.particles),
                           budget=fl.SearchBudget(simulations=args.simulations, depth=args.depth),
                           execution=fl.Execution(workers=args.workers, progress=False), on_step=on_step)
    writer.join()
    online = fl.summarise(result)
    offline = fl.summarise(offline_exact(result)[0])
    for k, name in enumerate(names):
        print(f"{name}: online '{online.goal_labels[k][int(np.argmax(online.goal_label_probs[k]))]}', exact "
              f"'{offline.goal_labels[k][int(np.argmax(offline.goal_label_probs[k]))]}'")
    print(f"relationship: online {RELATIONS[int(np.argmax(online.relationship_probs))]}, exact "
          f"{RELATIONS[int(np.argmax(offline.relationship_probs))]}; log evidence SMC {online.log_evidence:.2f}, "
          f"exact {offline.log_evidence:.2f}")


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--duration", type=float, default=3.0, help="seconds of stimulus")
    parser.add_argument("--particles", type=int, default=1000, help="SMC particles")
    parser.add_argument("--simulations", type=int, default=24, help="MCTS simulations (generation and inference)")
    parser.add_argument("--depth", type=int, default=3, help="MCTS depth of the inference's planner queries")
    parser.add_argument("--workers", type=int, default=None, help="processes for the likelihood tables")
    parser.add_argument("--model", default=None, help="model file (default models/gspi.py)")
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--index", type=int, default=3, help="which stimulus of the seed's run")
    parser.add_argument("--realtime", action="store_true", help="write the stream at video speed")
    main(parser.parse_args())
