"""The public API: the README's notebook example runs as written, in a fresh process whose JAX and matplotlib
settings are the user's, leaves them so, and gives the answer the command line gives."""

import json
import os
import re
import subprocess
import sys
from pathlib import Path

import flatland_ppl
from flatland_ppl.cli import main

ROOT = Path(__file__).resolve().parent.parent


def readme_notebook_example() -> str:
    text = (ROOT / "README.md").read_text()
    block = re.search(r"<!-- notebook example -->\s*```python\n(.*?)```", text, re.S)
    assert block, "README.md has no notebook example block"
    return block.group(1)


def test_every_public_name_resolves():
    assert set(flatland_ppl.__all__) >= {"load_stimulus", "generate", "load_model_file", "run_exact", "run_online",
                                         "run_continuous", "summarise", "to_datatree", "open_results", "Observer"}
    for name in flatland_ppl.__all__:
        assert getattr(flatland_ppl, name) is not None, name


def test_the_readme_notebook_example_runs_in_a_fresh_process(tiny_stimulus_path, tmp_path):
    code = readme_notebook_example()
    assert len(code.strip().splitlines()) <= 6  # an import and five lines
    assert "demo_output/stimulus.npz" in code
    (tmp_path / "demo_output").mkdir()
    os.symlink(tiny_stimulus_path, tmp_path / "demo_output" / "stimulus.npz")
    check = ("\nimport jax, matplotlib, json\n"
             "assert not jax.config.jax_enable_x64 and matplotlib.get_backend().lower() == 'svg'\n"
             "print(json.dumps({'goals': summary.goal_label_probs.tolist(), 'evidence': summary.log_evidence,\n"
             "                  'draws': int(tree['posterior'].sizes['draw'] * tree['posterior'].sizes['chain'])}))\n")
    done = subprocess.run([sys.executable, "-c", code + check], cwd=tmp_path, capture_output=True, text=True,
                          env={**os.environ, "MPLBACKEND": "svg"}, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    notebook = json.loads(done.stdout.strip().splitlines()[-1])
    assert notebook["draws"] == 1000
    # the same stimulus and budget through the command line (x64 on globally) gives the same numbers
    out = tmp_path / "cli"
    assert main(["infer", str(tiny_stimulus_path), "--out", str(out), "--draws", "100", "--quiet"]) == 0
    summary = json.loads((out / "summary.json").read_text())
    assert summary["log_evidence"] == notebook["evidence"]
    assert [list(a["goal_probs"].values()) for a in summary["agents"].values()] == notebook["goals"]
