"""`flatland evaluate` and `flatland train-cues` killed with SIGKILL at random moments resume to the results
of an uninterrupted run (issue #15).

Generates a small test and training set, trains the cue models and evaluates once without interruption (the
reference); then, in a fresh folder, starts each command and kills it (SIGKILL, the whole process group) after a
random delay, ``--kills`` times, and finally lets it finish. Compares the interrupted run's cue models
(cues.json's accuracies and the saved arrays) and ``table1.json`` with the reference. Writes
``benchmarks/results/kill_resume.json``.

    .venv/bin/python benchmarks/kill_resume.py --kills 3
"""

from __future__ import annotations

import argparse
import hashlib
import json
import os
import platform
import signal
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
TINY = ["--simulations", "6", "--depth", "2"]


def flatland(*args) -> list[str]:
    return [sys.executable, "-m", "flatland_ppl.cli", *map(str, args)]


def run(*args) -> None:
    done = subprocess.run(flatland(*args), capture_output=True, text=True)
    if done.returncode != 0:
        raise SystemExit(f"{' '.join(map(str, args))} failed: {done.stderr[-2000:]}")


def killed(args, delay: float) -> bool:
    """Start the command, SIGKILL its process group after ``delay`` s; whether it was still running."""
    proc = subprocess.Popen(flatland(*args), stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                            start_new_session=True)
    try:
        proc.wait(timeout=delay)
        return False
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        proc.wait()
        return True


def digest(folder: Path) -> str:
    h = hashlib.sha256()
    for path in sorted(folder.rglob("*")):
        if path.is_file() and path.suffix in (".npz", ".eqx"):
            h.update(path.relative_to(folder).as_posix().encode())
            h.update(path.read_bytes())
    return h.hexdigest()


def table(folder: Path) -> dict:
    t = json.loads((folder / "table1.json").read_text())
    return {"against_truth": t["against_truth"], "stimuli": t["stimuli"]}


def main(args):
    rng = np.random.default_rng(args.seed)
    root = Path(args.work or tempfile.mkdtemp(prefix="flatland_kill_"))
    data = root / "data"
    gen = ["--duration", "0.5", "--simulations", "8", "--depth", "2", "--workers", str(args.workers), "-q"]
    run("generate", "--n", args.test, "--seed", 61, "--out", data / "test", *gen)
    run("generate", "--n", args.train, "--seed", 62, "--out", data / "train", *gen)
    started = time.perf_counter()
    run("train-cues", "--train", data / "train", "--out", root / "ref_cues", "--epochs", args.epochs, "-q")
    train_seconds = time.perf_counter() - started
    started = time.perf_counter()
    evaluate = ["evaluate", "--test", data / "test", *TINY, "--workers", args.workers, "-q"]
    run(*evaluate, "--cues", root / "ref_cues", "--out", root / "ref_eval")
    eval_seconds = time.perf_counter() - started
    kills = {"train-cues": [], "evaluate": []}
    for _ in range(args.kills):
        delay = float(rng.uniform(0.5, max(1.0, 0.9 * train_seconds)))
        if killed(["train-cues", "--train", data / "train", "--out", root / "cues", "--epochs", args.epochs, "-q"], delay):
            kills["train-cues"].append(round(delay, 2))
    run("train-cues", "--train", data / "train", "--out", root / "cues", "--epochs", args.epochs, "-q")
    for _ in range(args.kills):
        delay = float(rng.uniform(1.0, max(2.0, 0.9 * eval_seconds)))
        if killed([*evaluate, "--cues", root / "ref_cues", "--out", root / "eval"], delay):
            kills["evaluate"].append(round(delay, 2))
    run(*evaluate, "--cues", root / "ref_cues", "--out", root / "eval")
    same_cues = digest(root / "cues") == digest(root / "ref_cues")
    same_table = table(root / "eval") == table(root / "ref_eval")
    result = {"command": "benchmarks/kill_resume.py " + " ".join(sys.argv[1:]),
              "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
              "kills": kills, "uninterrupted_seconds": {"train-cues": train_seconds, "evaluate": eval_seconds},
              "same_cue_models": same_cues, "same_table1": same_table, "work": str(root)}
    sys.path.insert(0, str(HERE))
    from results_io import PACKAGE, save_result

    print(json.dumps({k: v for k, v in result.items() if k != "work"}, indent=1))
    print(f"wrote {save_result('kill_resume', result, measures=PACKAGE)}")
    return 0 if same_cues and same_table else 1


if __name__ == "__main__":
    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--kills", type=int, default=3)
    parser.add_argument("--test", type=int, default=4)
    parser.add_argument("--train", type=int, default=8)
    parser.add_argument("--epochs", type=int, default=5)
    parser.add_argument("--workers", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--work", default=None)
    raise SystemExit(main(parser.parse_args()))
