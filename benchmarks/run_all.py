"""Run the benchmarks and regenerate benchmarks/RESULTS.md and the README's figures (``benchmarks/report.py``).

    .venv/bin/python benchmarks/run_all.py           every benchmark, in this order (``make bench``; about six hours
                                                     on 2 cores)
    .venv/bin/python benchmarks/run_all.py --stale   only those whose results are stale (the code they measure
                                                     changed since), not recorded (saved before results kept their
                                                     provenance) or missing
    .venv/bin/python benchmarks/run_all.py --list    each results file, its state and the command that regenerates
                                                     it; runs nothing (with --stale: only those --stale would run)
    .venv/bin/python benchmarks/run_all.py --only accuracy render   the named ones

Each benchmark is named by the results file it writes (benchmarks/results/<name>.json); its command is run from the
checkout with this Python. A failing benchmark stops the run (the report is not regenerated).
"""

import argparse
import shlex
import subprocess
import sys
from pathlib import Path

from results_io import compile_bytecode, state

HERE = Path(__file__).parent
ROOT = HERE.parent
BENCHMARKS = {  # results file -> the command (a script in benchmarks/ and its arguments) that regenerates it
    "render": ["bench_render.py", "--frames", "300", "--size", "480", "--repeat", "3"],
    "planner": ["bench_planner.py", "--stimuli", "4"],
    "behaviour": ["behaviour.py", "--neutral", "50", "--social", "30"],
    "gspi_speed": ["bench_gspi.py"],
    "accuracy": ["accuracy.py", "--n", "30"],
    "smc_speed": ["bench_smc.py"],
    "smc_speed_paper": ["bench_smc.py", "--model", "models/gspi.py", "--name", "smc_speed_paper"],
    "pruning": ["pruning.py", "--n", "30"],
    "continuous_speed": ["bench_continuous.py"],
    "paper_comparison": ["paper_comparison.py"],
    "calibration": ["calibration.py", "--n", "100", "--model", "models/gspi.py"],
    "robustness": ["robustness.py", "--n", "30", "--seed", "2027", "--model",
                   "mixture=benchmarks/models/gspi_robust_mixture.py", "--model",
                   "known_mass=benchmarks/models/gspi_robust_known_mass.py"],
    "robustness_seeds": ["robustness_seeds.py", "--n", "30", "--seeds", "2027", "5151", "6262"],
    "grid_speed": ["bench_grid.py", "--repeat", "5", "--model", "known_mass=benchmarks/models/gspi_robust_known_mass.py"],
    "calibration_robust": ["calibration.py", "--n", "100", "--model", "models/gspi_robust.py", "--issue", "issue #12",
                           "--results-dir", "benchmarks/work/calibration_robust", "--figure",
                           "docs/results/calibration_robust_ecdf_pit.png"],
    "fuzz": ["fuzz.py", "--stimuli", "2000", "--streams", "300", "--models", "300", "--csvs", "300", "--cues", "300",
             "--imports", "300"],
    "defects": ["defects.py"],
    "kill_resume": ["kill_resume.py", "--kills", "3"],
    "speed": ["bench_speed.py"],
    "scene_families": ["scene_families.py", "--objects", "1", "2", "--n-train", "60", "--n-test", "20", "--chases",
                       "20"],
    "experiment_selection": ["experiment_selection.py", "--n", "30"],
    "fresh_clone": ["fresh_clone.py"],
    "known_bugs": ["known_bugs.py"],
}


def command(name: str) -> str:
    """The command line that regenerates benchmarks/results/<name>.json, as one types it in the checkout."""
    return shlex.join([".venv/bin/python", f"benchmarks/{BENCHMARKS[name][0]}", *BENCHMARKS[name][1:]])


def needs_rerun(name: str) -> bool:
    return state(name).state != "fresh"


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0], epilog="names: " + ", ".join(BENCHMARKS),
                                     formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--stale", action="store_true", help="only the benchmarks whose results are not fresh")
    parser.add_argument("--list", action="store_true", help="list the benchmarks, their state and command; run none")
    parser.add_argument("--only", nargs="+", metavar="NAME", choices=list(BENCHMARKS), help="only these benchmarks")
    args = parser.parse_args(argv)
    names = [n for n in BENCHMARKS if not args.only or n in args.only]
    if args.stale:
        names = [n for n in names if needs_rerun(n)]
    if args.list:
        for name in names:
            s = state(name)
            when = f" at {s.commit}{' (dirty)' if s.dirty else ''}, {s.date}" if s.commit else ""
            print(f"{name:22s} {s.state}{when}\n    {command(name)}")
        return 0
    compile_bytecode()  # as make bench does: no benchmark's processes compile the sources themselves
    for name in names:
        print("$", command(name), flush=True)
        subprocess.run([sys.executable, str(HERE / BENCHMARKS[name][0]), *BENCHMARKS[name][1:]], check=True, cwd=ROOT)
    subprocess.run([sys.executable, str(HERE / "report.py")], check=True, cwd=ROOT)
    return 0


if __name__ == "__main__":
    sys.exit(main())
