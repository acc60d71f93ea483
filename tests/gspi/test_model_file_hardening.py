"""Model files are code (issue #15): what they raise, exit or loop on is one line naming the file and line,
under a time limit, never a traceback, an exit status 0 or a hang; a NaN factor is named."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

import pytest

from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.model_file import load_model_file
from flatland_ppl.gspi.prepare import prepare
from flatland_ppl.gspi.run import prior_grid
from flatland_ppl.models import __file__ as models_init
from flatland_ppl.physics import default_scene

PAPER = (Path(models_init).parent / "gspi.py").read_text()


def model_file(tmp_path, *, top: str = "", body: str = "") -> Path:
    """The paper's model file with ``top`` run at import and ``body`` at the start of model()."""
    text = PAPER.replace("def model(likelihood):\n", "def model(likelihood):\n" + textwrap.indent(body, "    ") + "\n"
                         ) if body else PAPER
    path = tmp_path / "broken.py"
    path.write_text(top + "\n" + text)
    return path


def traced(path):
    return prior_grid(prepare(default_scene(), load_model_file(path)))


def test_sys_exit_at_import_is_refused_with_its_line(tmp_path):
    path = model_file(tmp_path, top="import sys\nsys.exit(0)")
    with pytest.raises(ModelError, match=r"broken.py:2: the model file called sys.exit\(0\)"):
        load_model_file(path)


def test_os_exit_at_import_is_refused_with_its_line(tmp_path):
    path = model_file(tmp_path, top="import os\nos._exit(0)")
    with pytest.raises(ModelError, match=r"broken.py:2: the model file called os._exit\(0\) while it was imported"):
        load_model_file(path)


def test_os_exit_inside_model_is_refused_even_if_imported_by_name(tmp_path):
    path = model_file(tmp_path, top="from os import _exit", body="_exit(4)")
    with pytest.raises(ModelError, match=r"broken.py:\d+: model\(\) called os._exit\(4\)"):
        traced(path)
    import os

    assert os._exit.__module__ == "posix"  # the guard put the real one back


def test_an_exception_inside_model_names_the_line(tmp_path):
    path = model_file(tmp_path, body="x = 1 / 0")
    line = path.read_text().splitlines().index("    x = 1 / 0") + 1
    with pytest.raises(ModelError, match=rf"broken.py:{line}: model\(\) failed: ZeroDivisionError"):
        traced(path)


def test_sys_exit_inside_model_is_refused(tmp_path):
    path = model_file(tmp_path, body="import sys\nsys.exit(3)")
    with pytest.raises(ModelError, match=r"model\(\) called sys.exit\(3\)"):
        traced(path)


def test_an_endless_loop_hits_the_time_limit(tmp_path, monkeypatch):
    monkeypatch.setenv("FLATLAND_MODEL_TIMEOUT", "1")
    with pytest.raises(ModelError, match="importing the model file took longer than 1 s"):
        load_model_file(model_file(tmp_path, top="while True:\n    pass"))
    with pytest.raises(ModelError, match=r"tracing model\(\) took longer than 1 s"):
        traced(model_file(tmp_path, body="while True:\n    pass"))


def test_a_bad_time_limit_is_named(tmp_path, monkeypatch):
    monkeypatch.setenv("FLATLAND_MODEL_TIMEOUT", "soon")
    with pytest.raises(ModelError, match="FLATLAND_MODEL_TIMEOUT must be a number"):
        load_model_file(model_file(tmp_path))


def test_a_nan_factor_is_named(tmp_path):
    path = model_file(tmp_path, body='numpyro.factor("nan", jnp.nan)')
    with pytest.raises(ModelError, match=r"log density is NaN for .* hypotheses \(the first: goal_orange=0"):
        traced(path)


@pytest.mark.parametrize("exit_call", ["sys.exit(0)", "os._exit(0)"])
def test_the_command_exits_2_not_0_on_a_model_file_that_exits(tmp_path, tiny_stimulus_path, exit_call):
    path = model_file(tmp_path, top=f"import sys, os\n{exit_call}")
    done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "infer", str(tiny_stimulus_path), "--model",
                           str(path), "--out", str(tmp_path / "out")], capture_output=True, text=True)
    assert done.returncode == 2 and exit_call in done.stderr and "Traceback" not in done.stderr
    assert len(done.stderr.strip().splitlines()) == 1


def test_the_model_timeout_flag_sets_the_limit(tmp_path, tiny_stimulus_path):
    path = model_file(tmp_path, top="while True:\n    pass")
    done = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", "infer", str(tiny_stimulus_path), "--model",
                           str(path), "--model-timeout", "1", "--out", str(tmp_path / "out")], capture_output=True,
                          text=True, timeout=120)
    assert done.returncode == 2 and "took longer than 1 s" in done.stderr and "Traceback" not in done.stderr
