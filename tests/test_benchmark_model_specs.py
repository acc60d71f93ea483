"""``--model NAME=PATH`` of the benchmarks that compare model files: a bad one is a one-line usage error with exit
status 2, before any run starts."""

import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).parents[1]


@pytest.mark.parametrize("script", ["robustness.py", "bench_grid.py"])
@pytest.mark.parametrize("spec, message", [
    ("mass", "--model takes NAME=PATH with a new NAME, got 'mass'"),
    ("=models/gspi.py", "--model takes NAME=PATH with a new NAME, got '=models/gspi.py'"),
    ("paper=models/gspi.py", "--model takes NAME=PATH with a new NAME, got 'paper=models/gspi.py'"),
    ("mass=benchmarks/models/nope.py", "--model mass=benchmarks/models/nope.py: no such model file"),
])
def test_a_bad_model_spec_is_a_usage_error(script, spec, message):
    done = subprocess.run([sys.executable, str(ROOT / "benchmarks" / script), "--model", spec, "--n" if script ==
                           "robustness.py" else "--repeat", "1"], capture_output=True, text=True, cwd=ROOT,
                          timeout=120)
    assert done.returncode == 2
    assert done.stderr.strip().splitlines()[-1] == f"{script}: error: {message}"
    assert "Traceback" not in done.stderr
