"""Every CLI command with tiny settings, and bad input -> one line, exit status 2."""

import subprocess
import sys

import numpy as np
import pytest

from flatland_ppl.cli import main
from physics.stimulus import load_stimulus


def run_cli(*args):
    return subprocess.run([sys.executable, "-m", "flatland_ppl.cli", *map(str, args)], capture_output=True, text=True)


def test_simulate_then_render(tmp_path):
    stim = tmp_path / "s.npz"
    assert main(["simulate", "--out", str(stim), "--duration", "1", "--policy", "random", "--seed", "3"]) == 0
    loaded = load_stimulus(stim)
    assert loaded.n_frames == 30 and loaded.actions.shape == (10, 2)
    assert main(["render", str(stim), "--out", str(tmp_path / "v.gif"), "--png", str(tmp_path / "k.png"),
                 "--frames", "0,29", "--size", "96", "--trails", "0.5"]) == 0
    assert (tmp_path / "v.gif").stat().st_size > 0 and (tmp_path / "k.png").stat().st_size > 0


def test_simulate_is_reproducible(tmp_path):
    for name in ("a", "b"):
        assert main(["simulate", "--out", str(tmp_path / f"{name}.npz"), "--duration", "1", "--policy", "random",
                     "--seed", "5", "--layout", "cross-doors-inner",
                     "--positions", "3,3;17,17;3,17"]) == 0
    a, b = load_stimulus(tmp_path / "a.npz"), load_stimulus(tmp_path / "b.npz")
    assert np.array_equal(a.frames.positions, b.frames.positions)


def test_demo_quick(tmp_path):
    assert main(["demo", "--out", str(tmp_path), "--quick"]) == 0
    for name in ("stimulus.npz", "stimulus.mp4", "keyframes.png", "gspi/summary.json", "gspi/posterior.png",
                 "gspi/timeline.png", "gspi/posterior.nc"):
        assert (tmp_path / name).stat().st_size > 0
    assert load_stimulus(tmp_path / "stimulus.npz").ground_truth["relationship"] == "adversarial"


def test_layouts_lists_catalogue(capsys):
    assert main(["layouts"]) == 0
    assert "cross-doors-outer" in capsys.readouterr().out


@pytest.mark.parametrize("args, message", [
    (["render", "missing.npz", "--out", "x.mp4"], "missing.npz"),
    (["render", "{stim}", "--out", "x.avi"], "unsupported video format"),
    (["render", "{stim}"], "nothing to do"),
    (["render", "{stim}", "--png", "k.png", "--frames", "0,999"], "999"),
    (["render", "{text}", "--out", "x.mp4"], "not a Flatland stimulus"),
    (["simulate", "--out", "o.npz", "--layout", "nope"], "unknown layout 'nope'"),
    (["simulate", "--out", "o.npz", "--strengths", "1,2,3"], "3 strengths"),
    (["simulate", "--out", "o.npz", "--positions", "0.2,0.2;10,10;15,15"], "outside"),
    (["simulate", "--out", "o.txt"], ".npz"),
])
def test_bad_input_one_line_exit_2(tmp_path, args, message):
    stim = tmp_path / "good.npz"
    assert main(["simulate", "--out", str(stim), "--duration", "0.5", "--policy", "random"]) == 0
    text = tmp_path / "text.npz"
    text.write_text("hello")
    args = [a.format(stim=stim, text=text) for a in args]
    out = subprocess.run([sys.executable, "-m", "flatland_ppl.cli", *args], capture_output=True, text=True,
                         cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert message in lines[0]


def test_argparse_errors_exit_2():
    out = run_cli("simulate", "--out", "x.npz", "--duration", "-1")
    assert out.returncode == 2 and "must be positive" in out.stderr
