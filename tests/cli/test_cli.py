"""Every world command with tiny settings, the conventions of the command line (--version, defaults in --help,
one meaning of --out, --quiet, a closed pipe), and bad input -> one line, exit status 2."""

import json
import re
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from flatland_ppl.cli import build_parser, main
from flatland_ppl.physics.stimulus import load_stimulus


def run_cli(*args, cwd=None, **kwargs):
    return subprocess.run([sys.executable, "-m", "flatland_ppl.cli", *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, **kwargs)


def test_simulate_then_render(tmp_path):
    out = tmp_path / "sim"
    assert main(["simulate", "--out", str(out), "--duration", "1", "--policy", "random", "--seed", "3", "--video"]) == 0
    loaded = load_stimulus(out / "stimulus.npz")
    assert loaded.n_frames == 30 and loaded.actions.shape == (10, 2)
    assert (out / "stimulus.mp4").stat().st_size > 0
    assert main(["render", str(out / "stimulus.npz"), "--video", str(tmp_path / "v.gif"), "--png",
                 str(tmp_path / "k.png"), "--frames", "0,29", "--size", "96", "--trails", "0.5", "--no-labels"]) == 0
    assert (tmp_path / "v.gif").stat().st_size > 0 and (tmp_path / "k.png").stat().st_size > 0


def test_simulate_is_reproducible(tmp_path):
    for name in ("a", "b"):
        assert main(["simulate", "--out", str(tmp_path / name), "--duration", "1", "--policy", "random",
                     "--seed", "5", "--layout", "cross-doors-inner", "--positions", "3,3;17,17;3,17"]) == 0
    a, b = (load_stimulus(tmp_path / name / "stimulus.npz") for name in ("a", "b"))
    assert np.array_equal(a.frames.positions, b.frames.positions)


def test_render_labels_can_be_hidden(tmp_path):
    from flatland_ppl.physics import default_scene
    from flatland_ppl.physics.render import render_frames

    assert main(["simulate", "--out", str(tmp_path), "--duration", "0.2", "--policy", "random"]) == 0
    stim = load_stimulus(tmp_path / "stimulus.npz")
    labelled, bare = (render_frames(default_scene(), stim.frames, fps=stim.fps, size=96, frame_indices=[0],
                                    labels=flag) for flag in (True, False))
    assert not np.array_equal(labelled, bare)


def test_demo_quick(tmp_path, capsys):
    """The quick demo (1 s of the default stimulus) shows who is stronger, not yet who hinders: GSPI must read
    purple (45) as stronger than orange (20). The default sums each agent's mass out, so equal strengths of 30
    with orange heavier and purple lighter (mass prior 1/4 x 1/4) explain the motion too: P(stronger) 15/16, E[f_orange - f_purple] -18.75."""
    assert main(["demo", "--out", str(tmp_path), "--quick"]) == 0
    for name in ("stimulus.npz", "stimulus.mp4", "keyframes.png", "gspi/summary.json", "gspi/posterior.png",
                 "gspi/timeline.png", "gspi/posterior.nc"):
        assert (tmp_path / name).stat().st_size > 0
    truth = load_stimulus(tmp_path / "stimulus.npz").ground_truth
    assert truth["relationship"] == "adversarial" and truth["strengths"] == [20.0, 45.0]
    strength = json.loads((tmp_path / "gspi" / "summary.json").read_text())["strength"]
    assert strength["pair"] == ["orange", "purple"] and strength["p_weaker"] == pytest.approx(15 / 16, abs=1e-6)
    # orange 20 (P 3/4: nominal or heavier, clipped) or 30 (heavier); purple 45 (3/4) or 30 (lighter)
    by_hand = (0.75 * 20.0 + 0.25 * 30.0) - (0.75 * 45.0 + 0.25 * 30.0)
    assert strength["expected_difference"] == pytest.approx(by_hand, abs=0.01)
    assert any(line.startswith("purple stronger p = .94") for line in capsys.readouterr().out.splitlines())


def test_gspi_reads_the_demo_stimulus(tmp_path, capsys):
    """The shipped demo stimulus (10 s: orange brings the ball to blue; purple, stronger, hinders it), inferred with
    the paper's model file and a tiny planner: orange 'ball → blue', purple 'hinder', adversarial, purple stronger."""
    from flatland_ppl.models import __file__ as models_init

    stimulus = Path(__file__).parents[2] / "docs" / "demo" / "stimulus.npz"
    assert main(["infer", str(stimulus), "--model", str(Path(models_init).parent / "gspi.py"), "--out",
                 str(tmp_path), "--simulations", "6", "--depth", "2", "--draws", "50", "--no-view"]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert {name: a["map_goal"] for name, a in summary["agents"].items()} == {"orange": "ball → blue",
                                                                            "purple": "hinder"}
    assert summary["agents"]["purple"]["goal_probs"]["hinder"] > 0.99
    assert summary["map_relationship"] == "adversarial" and summary["relationship"]["adversarial"] > 0.99
    assert summary["strength"]["p_weaker"] > 0.99 and summary["strength"]["expected_difference"] < -20.0
    printed = capsys.readouterr().out.splitlines()
    assert "orange–purple: adversarial p = 1.00" in printed
    assert any(line.startswith("purple stronger p = 1.00") for line in printed)


def test_layouts_lists_catalogue(capsys):
    assert main(["layouts"]) == 0
    assert "cross-doors-outer" in capsys.readouterr().out


def test_version():
    out = run_cli("--version")
    assert out.returncode == 0 and re.fullmatch(r"flatland-ppl \d+\.\d+\.\d+\S*\n", out.stdout), out.stdout


def test_every_option_shows_its_default_in_help():
    """Each option with a default value says what it is: the formatter's "(default: ...)" or its own words."""
    parser = build_parser()
    commands = parser._subparsers._group_actions[0].choices
    for name, sub in commands.items():
        text = " ".join(sub.format_help().split())
        for action in sub._actions:
            if action.help in (None, "==SUPPRESS==") or action.required or not action.option_strings:
                continue
            if action.nargs == 0:  # a flag (--quiet, --help, --version): off unless given
                continue
            help_text = " ".join(sub._get_formatter()._expand_help(action).split())
            assert "default" in help_text, f"flatland {name} {action.option_strings[0]}: {help_text!r}"
        if name == "infer":
            for method in ("enum", "smc", "is"):
                assert f"{method}:" in text


def test_a_closed_pipe_ends_quietly():
    out = subprocess.run(f"{sys.executable} -m flatland_ppl.cli layouts | head -2", shell=True, capture_output=True,
                         text=True)
    assert out.returncode == 0 and len(out.stdout.splitlines()) == 2
    assert out.stderr == "", out.stderr


def test_quiet_prints_nothing_but_errors(tmp_path):
    out = run_cli("simulate", "--out", tmp_path, "--duration", "0.2", "--quiet")
    assert out.returncode == 0 and out.stdout == "" and out.stderr == ""
    assert (tmp_path / "stimulus.npz").exists()
    bad = run_cli("simulate", "--out", tmp_path, "--layout", "nope", "--quiet")
    assert bad.returncode == 2 and "unknown layout 'nope'" in bad.stderr


@pytest.mark.parametrize("args, message", [
    (["render", "missing.npz", "--video", "x.mp4"], "missing.npz"),
    (["render", "{stim}", "--video", "x.avi"], "unsupported video format"),
    (["render", "{stim}"], "nothing to do"),
    (["render", "{stim}", "--png", "k.png", "--frames", "0,999"], "999"),
    (["render", "{text}", "--video", "x.mp4"], "not a Flatland stimulus"),
    (["render", "{stim}", "--out", "x.mp4"], "--out is an output folder in every command; name the video with --video"),
    (["simulate", "--out", "o", "--layout", "nope"], "unknown layout 'nope'"),
    (["simulate", "--out", "o", "--strengths", "1,2,3"], "3 strengths"),
    (["simulate", "--out", "o", "--positions", "0.2,0.2;10,10;15,15"], "outside"),
    (["simulate", "--out", "o.npz"], "--out is an output folder in every command; the stimulus is written as"),
])
def test_bad_input_one_line_exit_2(tmp_path, args, message):
    assert main(["simulate", "--out", str(tmp_path / "good"), "--duration", "0.5", "--policy", "random"]) == 0
    stim = tmp_path / "good" / "stimulus.npz"
    text = tmp_path / "text.npz"
    text.write_text("hello")
    args = [a.format(stim=stim, text=text) for a in args]
    out = run_cli(*args, cwd=tmp_path)
    assert out.returncode == 2, out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in out.stderr
    assert message in lines[0]


def test_argparse_errors_exit_2():
    out = run_cli("simulate", "--out", "x", "--duration", "-1")
    assert out.returncode == 2 and "must be positive" in out.stderr


def test_the_compilation_cache_folder_follows_the_environment(monkeypatch, tmp_path):
    from flatland_ppl.cli import compile_cache_dir

    monkeypatch.delenv("FLATLAND_COMPILE_CACHE", raising=False)
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path))
    assert compile_cache_dir() == str(tmp_path / "flatland" / "jax")
    monkeypatch.setenv("FLATLAND_COMPILE_CACHE", "off")
    assert compile_cache_dir() is None
    monkeypatch.setenv("FLATLAND_COMPILE_CACHE", str(tmp_path / "mine"))
    assert compile_cache_dir() == str(tmp_path / "mine")
