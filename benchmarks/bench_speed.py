"""Issue #16's speed figures, before and after in one run on the same machine.

"Before" is the code of commit ca8f0ee (the planner in Python; checked out as a git worktree), "after" this tree
(the compiled transition and search, JAX's persistent compilation cache). Each measurement runs in a fresh
subprocess whose ``PYTHONPATH`` points at the tree, with the same virtual environment:

- ``flatland infer`` on the demo stimulus, from the start of the command to the last output written, with a
  cold table cache (a new output folder); after: with a cold and with a warm compilation cache (each run's working
  directory is a temporary folder, so that ``PYTHONPATH``, not a checkout in the working directory, decides the code);
- online SMC with pruning off (1,000 particles, the default planner), decision steps per second of wall time
  from the first frame read to the last posterior, against the video's 10;
- the generator: seconds per 10 s stimulus (``generate_one``, the default settings), two stimuli;
- ``flatland infer`` on the demo run three times over in one Python process (after only, warm compilation cache;
  ``flatland_ppl.cli.main``, as a notebook or a resident process calls it; a new output folder each time, so the
  tables are computed afresh each time): what a process that stays up between runs leaves of the 5 s;
- a profile of the new tables (after only): decision steps simulated, and the share of the tables' time that
  pymunk's stepping accounts for at its measured rate.

The first three are measured in ``--rounds`` rounds (default 3), each of which runs every setting once in turn
(before, after with a cold compilation cache, after with that cache warm), so that a slow spell of the machine
slows both sides; a figure is the median over the rounds, and every round's figure is kept in the results.

    .venv/bin/python benchmarks/bench_speed.py [--before ca8f0ee] [--workers 2] [--rounds 3]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import resource
import statistics
import subprocess
import sys
import tempfile
import textwrap
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
DEMO = ROOT / "docs" / "demo" / "stimulus.npz"


def run(tree: Path, code: str, env: dict | None = None, timeout: float = 3600) -> dict:
    """The JSON a snippet prints last, run by the code in ``tree``."""
    done = subprocess.run([sys.executable, "-c", textwrap.dedent(code)], capture_output=True, text=True,
                          cwd=tempfile.gettempdir(),
                          env={**os.environ, "PYTHONPATH": str(tree), "TQDM_DISABLE": "1", **(env or {})},
                          timeout=timeout)
    if done.returncode != 0:
        raise RuntimeError(f"{tree}: {done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def infer_seconds(tree: Path, workers: int, compile_cache: str | None) -> tuple[float, float]:
    """(wall seconds, CPU seconds) of ``flatland infer`` on the demo: the CPU time, user and system, of the command
    and of every process it started and waited for (the table workers, the viewer's video and its ffmpeg)."""
    out = Path(tempfile.mkdtemp(prefix="flatland_speed_"))
    env = {"FLATLAND_COMPILE_CACHE": compile_cache or "off"}
    used = resource.getrusage(resource.RUSAGE_CHILDREN)
    started = time.perf_counter()
    done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "infer", str(DEMO), "--out", str(out / "run"),
                           "--workers", str(workers), "--quiet"], capture_output=True, text=True,
                          cwd=tempfile.gettempdir(),
                          env={**os.environ, "PYTHONPATH": str(tree), **env})
    seconds = time.perf_counter() - started
    now = resource.getrusage(resource.RUSAGE_CHILDREN)
    if done.returncode != 0:
        raise RuntimeError(done.stderr[-2000:])
    return seconds, (now.ru_utime - used.ru_utime) + (now.ru_stime - used.ru_stime)


SMC = """
import json, time, jax
jax.config.update("jax_enable_x64", True)
from flatland_ppl.agents.generator import demo_stimulus
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.online import SMCSettings, run_online, stimulus_frames
from flatland_ppl.settings import Execution, SearchBudget
if __name__ == "__main__":
    stim = demo_stimulus()
    r = run_online(stim.scene, stim.params, stimulus_frames(stim), load_model_file(None), rng_key=jax.random.PRNGKey(0),
                   budget=SearchBudget(), execution=Execution(workers={workers}, progress=False),
                   settings=SMCSettings(particles=1000, prune_margin=None))
    steps = len(r.step_seconds)
    print(json.dumps({{"steps": steps, "wall_seconds": r.wall_seconds, "steps_per_second": steps / r.wall_seconds}}))
"""

GENERATOR = """
import json, time
from flatland_ppl.agents.generator import GeneratorConfig, generate_one
seconds = []
for i in range(2):
    t = time.perf_counter()
    generate_one(i, 2026, GeneratorConfig())
    seconds.append(time.perf_counter() - t)
print(json.dumps({"seconds": seconds}))
"""

PROFILE = """
import json, time
import numpy as np
import pymunk
from flatland_ppl.agents.generator import demo_stimulus
from flatland_ppl.agents.planner import compiled
from flatland_ppl.gspi.prepare import prepare
from flatland_ppl.gspi.tables import _step_tables
from flatland_ppl.physics import DEFAULT_PARAMS, native
from flatland_ppl.physics.world import Simulator

trees = []
original = compiled.PhysicsTree.__init__
def counting(self, *args, **kwargs):
    original(self, *args, **kwargs)
    trees.append(self)
compiled.PhysicsTree.__init__ = counting
stim = demo_stimulus()
settings = prepare(stim.scene, None).tables
_step_tables((stim, 0, settings))  # the distance grid and imports, once
trees.clear()
steps = range(1, stim.n_decisions)
t = time.perf_counter()
for s in steps:
    _step_tables((stim, s, settings))
seconds = time.perf_counter() - t
searched = sum(tr.simulated for tr in trees)  # decision steps the searches simulated (shared between objectives)
F = len(settings.strengths)
predicted = len(steps) * F * F * 12 * 12  # the physics predictions: at most every action pair at every strength pair
# pymunk's own stepping rate on this scene (one decision step = steps_per_frame * frames_per_decision steps)
sim = Simulator(stim.scene)
sim.restore(stim.decision_state(0))
n = 20000
t = time.perf_counter()
for _ in range(n):
    pymunk._chipmunk.lib.cpSpaceStep(sim._cspace, DEFAULT_PARAMS.dt)
step_seconds = (time.perf_counter() - t) / n
per_decision = DEFAULT_PARAMS.steps_per_frame * DEFAULT_PARAMS.frames_per_decision
# one compiled transition (restore + boundary + 6 steps + read back), timed on its own
state = stim.decision_state(10)
t = time.perf_counter()
for _ in range(5000):
    sim.restore(state); sim.advance([0, 0], [20.0, 20.0]); sim.snapshot()
transition_seconds = (time.perf_counter() - t) / 5000
physics = (searched + predicted) * per_decision * step_seconds
print(json.dumps({"steps": len(steps), "seconds": seconds, "seconds_per_step": seconds / len(steps),
                  "decision_steps_searched": searched, "decision_steps_predicted_at_most": predicted,
                  "pymunk_step_seconds": step_seconds, "transition_seconds": transition_seconds,
                  "physics_share": physics / seconds, "compiled": native.AVAILABLE}))
"""


RESIDENT = """
import json, resource, tempfile, time
from pathlib import Path
import flatland_ppl.cli as cli

def cpu():
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime

if __name__ == "__main__":
    out = Path(tempfile.mkdtemp(prefix="flatland_resident_"))
    walls, cpus = [], []
    for k in range({runs}):
        used, started = cpu(), time.perf_counter()
        status = cli.main(["infer", {demo!r}, "--out", str(out / f"run{{k}}"), "--workers", "{workers}", "--quiet"])
        walls.append(time.perf_counter() - started)
        cpus.append(cpu() - used)
        if status:
            raise SystemExit(f"flatland infer exited with status {{status}}")
    print(json.dumps({{"seconds": walls, "cpu_seconds": cpus}}))
"""
RESIDENT_RUNS = 3


def main(argv=None):
    sys.path.insert(0, str(HERE))
    from results_io import PACKAGE, compile_bytecode, head_commit, save_result, worktree

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--before", default="ca8f0ee", help="the commit before the change (default ca8f0ee)")
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--rounds", type=int, default=3, help="rounds of every setting in turn (default 3)")
    args = parser.parse_args(argv)
    if args.rounds < 1:
        parser.error(f"--rounds must be at least 1, got {args.rounds}")
    before, after = worktree(args.before), ROOT
    compile_bytecode(after)  # both trees' bytecode compiled (worktree compiles the other's), as make setup does
    commit = head_commit()
    result = {"command": "benchmarks/bench_speed.py " + " ".join(argv if argv is not None else sys.argv[1:]),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
              "before": args.before, "after": commit, "workers": args.workers}
    result["rounds"] = args.rounds
    infer = {"before": [], "after_cold_compile_cache": [], "after_warm_compile_cache": []}
    infer_cpu = {name: [] for name in infer}
    smc = {"before": [], "after": []}
    generator = {"before": [], "after": []}
    resident = []
    for k in range(args.rounds):
        print(f"round {k + 1} of {args.rounds}: flatland infer ...", flush=True)
        cache = tempfile.mkdtemp(prefix="flatland_jax_cache_")  # cold for this round's first run after the change
        for name, tree, compile_cache in (("before", before, None), ("after_cold_compile_cache", after, cache),
                                          ("after_warm_compile_cache", after, cache)):
            wall, cpu = infer_seconds(tree, args.workers, compile_cache)
            infer[name].append(wall)
            infer_cpu[name].append(cpu)
        print({name: round(v[-1], 2) for name, v in infer.items()}, "CPU seconds",
              {name: round(v[-1], 2) for name, v in infer_cpu.items()}, flush=True)
        print(f"round {k + 1} of {args.rounds}: flatland infer {RESIDENT_RUNS} times in one process ...", flush=True)
        resident.append(run(after, RESIDENT.format(runs=RESIDENT_RUNS, demo=str(DEMO), workers=args.workers),
                            env={"FLATLAND_COMPILE_CACHE": cache}))
        print({"seconds": [round(v, 2) for v in resident[-1]["seconds"]]}, flush=True)
        print(f"round {k + 1} of {args.rounds}: online SMC, pruning off ...", flush=True)
        for name, tree in (("before", before), ("after", after)):
            smc[name].append(run(tree, SMC.format(workers=args.workers)))
        print({name: round(v[-1]["steps_per_second"], 2) for name, v in smc.items()}, flush=True)
        print(f"round {k + 1} of {args.rounds}: generator ...", flush=True)
        for name, tree in (("before", before), ("after", after)):
            generator[name].append(run(tree, GENERATOR)["seconds"])
        print({name: v[-1] for name, v in generator.items()}, flush=True)
    result["infer_seconds"] = {name: statistics.median(v) for name, v in infer.items()}
    result["infer_rounds"] = infer
    result["infer_cpu_seconds"] = {name: statistics.median(v) for name, v in infer_cpu.items()}
    result["infer_cpu_rounds"] = infer_cpu
    result["smc_no_pruning"] = {name: sorted(v, key=lambda x: x["steps_per_second"])[(len(v) - 1) // 2]
                                for name, v in smc.items()}  # the median run (the lower one of an even count)
    result["smc_rounds"] = {name: [x["steps_per_second"] for x in v] for name, v in smc.items()}
    result["resident_rounds"] = resident
    result["resident_seconds"] = [statistics.median(r["seconds"][k] for r in resident) for k in range(RESIDENT_RUNS)]
    result["resident_cpu_seconds"] = [statistics.median(r["cpu_seconds"][k] for r in resident)
                                      for k in range(RESIDENT_RUNS)]
    result["generator_seconds"] = {name: [s for r in v for s in r] for name, v in generator.items()}
    print("profile of the tables ...", flush=True)
    result["tables_profile"] = run(after, PROFILE)
    print(result["tables_profile"], flush=True)
    print(f"wrote {save_result('speed', result, measures=PACKAGE)}")


if __name__ == "__main__":
    main()
