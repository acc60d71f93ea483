"""The house's shape: the import-linter contracts of pyproject.toml hold, and break when an upward import or a
cycle is added; global state is chosen only by the command line; the package installs no top-level name that
another PyPI package owns; at most six modules sit beside the subpackages."""

import ast
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
PACKAGE = ROOT / "flatland_ppl"
LINT = Path(sys.executable).with_name("lint-imports")


def lint(cwd: Path) -> subprocess.CompletedProcess:
    env = {**os.environ, "PYTHONPATH": str(cwd)}
    return subprocess.run([str(LINT), "--no-cache", str(cwd / "pyproject.toml")], cwd=cwd, env=env,
                          capture_output=True, text=True, timeout=300)


def copy_of_the_house(tmp_path: Path) -> Path:
    """The package as installed (physics/ and models/ inside it), and the contracts, in a folder of its own."""
    shutil.copytree(PACKAGE, tmp_path / "flatland_ppl", symlinks=False,
                    ignore=shutil.ignore_patterns("__pycache__"))
    shutil.copy(ROOT / "pyproject.toml", tmp_path / "pyproject.toml")
    return tmp_path


def test_the_layering_contracts_hold():
    done = lint(ROOT)
    assert done.returncode == 0, done.stdout[-3000:] + done.stderr[-2000:]
    assert "0 broken" in done.stdout and "4 kept" in done.stdout


@pytest.mark.parametrize("module, line, broken", [
    ("physics/world.py", "from flatland_ppl.cli import main", "Layers"),  # an upward import
    ("gspi/tables.py", "import flatland_ppl.results.summary", "Layers"),  # results -> gspi -> results: a cycle
    ("inference/smc.py", "from flatland_ppl.vocabulary import RELATIONS", "know nothing of Flatland"),
    ("physics/render.py", "import jax", "pymunk only"),
])
def test_a_deliberate_violation_breaks_them(tmp_path, module, line, broken):
    house = copy_of_the_house(tmp_path)
    path = house / "flatland_ppl" / module
    path.write_text(path.read_text() + f"\n{line}\n")
    done = lint(house)
    assert done.returncode != 0, done.stdout[-3000:]
    summary = " ".join(done.stdout[done.stdout.index("Contracts\n"):done.stdout.index("Broken contracts")].split())
    assert f"{broken}" in summary and "BROKEN" in summary.split(broken, 1)[1].split(" KEPT")[0], summary


def _calls(tree: ast.AST):
    for node in ast.walk(tree):
        if isinstance(node, ast.Call):
            yield ast.unparse(node.func)


def test_only_the_command_line_chooses_global_state():
    offenders = []
    for path in sorted(PACKAGE.rglob("*.py")):
        if PACKAGE / "cli" in path.parents:
            continue
        for call in _calls(ast.parse(path.read_text())):
            if call in ("jax.config.update", "matplotlib.use", "config.update"):
                offenders.append(f"{path.relative_to(ROOT)}: {call}")
    assert offenders == []


def test_importing_the_package_changes_no_global_state(tmp_path):
    code = ("import jax, matplotlib; before = matplotlib.get_backend()\n"
            "import flatland_ppl, flatland_ppl.gspi.run, flatland_ppl.results.plots, flatland_ppl.evaluation.evaluate\n"
            "assert not jax.config.jax_enable_x64, 'x64 switched on by an import'\n"
            "assert matplotlib.get_backend() == before, 'backend changed by an import'\n"
            "print('ok')")
    env = {**os.environ, "MPLBACKEND": "svg"}
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True, env=env)
    assert done.returncode == 0 and done.stdout.strip() == "ok", done.stderr[-2000:]


def test_no_top_level_physics_or_models_is_installed(tmp_path):
    code = ("import importlib.util as u; import flatland_ppl.physics, flatland_ppl.models\n"
            "print(u.find_spec('physics'), u.find_spec('models'))")
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True, text=True)
    assert done.returncode == 0 and done.stdout.strip() == "None None", done.stdout + done.stderr[-2000:]


def test_at_most_six_modules_beside_the_subpackages():
    modules = sorted(p.name for p in PACKAGE.glob("*.py"))
    assert len(modules) <= 6, modules
    subpackages = sorted(p.name for p in PACKAGE.iterdir() if (p / "__init__.py").exists())
    assert subpackages == ["agents", "cli", "evaluation", "experiment", "gspi", "inference", "models", "physics",
                           "results"]
