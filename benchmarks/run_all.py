"""Run every benchmark (long: about six hours on 2 cores) and regenerate benchmarks/RESULTS.md."""

import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).parent
COMMANDS = [
    ["bench_render.py", "--frames", "300", "--size", "480", "--repeat", "3"],
    ["bench_planner.py", "--stimuli", "4"],
    ["behaviour.py", "--neutral", "50", "--social", "30"],
    ["bench_gspi.py"],
    ["accuracy.py", "--n", "30"],
    ["bench_smc.py"],
    ["bench_smc.py", "--model", "models/gspi.py", "--name", "smc_speed_paper"],
    ["pruning.py", "--n", "30"],
    ["bench_continuous.py"],
    ["paper_comparison.py"],
    ["calibration.py", "--n", "100", "--model", "models/gspi.py"],
    ["robustness.py", "--n", "30", "--seed", "2027", "--model", "mixture=benchmarks/models/gspi_robust_mixture.py"],
    ["bench_grid.py", "--repeat", "3"],
    ["calibration.py", "--n", "100", "--model", "models/gspi_robust.py", "--issue", "issue #12",
     "--results-dir", "benchmarks/work/calibration_robust", "--figure", "docs/results/calibration_robust_ecdf_pit.png"],
    ["fuzz.py", "--stimuli", "2000", "--streams", "300", "--models", "300", "--csvs", "300", "--cues", "300",
     "--imports", "300"],
    ["defects.py"],
    ["kill_resume.py", "--kills", "3"],
    ["scene_families.py", "--objects", "1", "2", "--n-train", "60", "--n-test", "20", "--chases", "20"],
]

for cmd in COMMANDS:
    print("$", " ".join(cmd), flush=True)
    subprocess.run([sys.executable, str(HERE / cmd[0]), *cmd[1:]], check=True)
subprocess.run([sys.executable, str(HERE / "report.py")], check=True)
