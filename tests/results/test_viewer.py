"""The results viewer (``flatland view``, ``RUN/view.html``): one self-contained file whose embedded numbers are
the run's, attached to the right agent; refusals on one line; written by ``flatland infer``; and, in Chromium,
a cursor that follows the video and a chart that seeks it."""

import hashlib
import json
import re
import shutil
from pathlib import Path

import numpy as np
import pytest

from flatland_ppl.cli import main
from flatland_ppl.vocabulary import GENERIC_LABELS, RELATIONS

CHROMIUM = Path("/usr/bin/chromium")
TINY = ["--simulations", "6", "--depth", "2", "--workers", "1", "--draws", "200"]


def embedded(page: Path) -> dict:
    text = page.read_text(encoding="utf-8")
    found = re.search(r'<script type="application/json" id="viewer-data">(.*?)</script>', text, re.S)
    assert found, "no embedded data"
    return json.loads(found.group(1))


def _labels(names):
    other = {names[0]: names[1], names[1]: names[0]}
    return {n: [x.replace("approach other", f"approach {other[n]}") for x in GENERIC_LABELS] for n in names}


def _timeline(peaks: dict, steps: int) -> np.ndarray:
    """(steps, 12): the given labels' probabilities per step, the other ten sharing the rest evenly."""
    out = np.zeros((steps, 12))
    for j, values in peaks.items():
        out[:, j] = values
    rest = [j for j in range(12) if j not in peaks]
    out[:, rest] = ((1 - out.sum(axis=1)) / len(rest))[:, None]
    return out


# orange: "ball → blue" (6) rises to .875, "ball → red" (4) peaks at .3; purple: "hinder" (11) and "help" (10)
ORANGE = _timeline({6: [0.1, 0.25, 0.4, 0.625, 0.75, 0.875], 4: [0.1, 0.3, 0.25, 0.125, 0.05, 0.025]}, 6)
PURPLE = _timeline({11: [0.1, 0.2, 0.5, 0.7, 0.6, 0.55], 10: [0.1, 0.1, 0.15, 0.125, 0.3, 0.35]}, 6)
RELATIONSHIP = [0.15, 0.35, 0.5]
# the posterior's strength draws: f_orange - f_purple is -15 ten times, 0 eighty times, +10 ten times
F_ORANGE = np.full(100, 30.0)
F_PURPLE = np.array([45.0] * 10 + [30.0] * 80 + [20.0] * 10)


def build_run(folder: Path, stimulus: Path, stim, *, recorded=None) -> Path:
    """A result folder by hand: summary.json with the numbers above and posterior.nc with the strength draws."""
    import xarray as xr

    names = [stim.scene.entities[a].name for a in stim.scene.agent_indices]
    assert names == ["orange", "purple"] and stim.n_decisions == 6
    labels = _labels(names)
    timeline = {"orange": ORANGE, "purple": PURPLE}
    summary = {
        "schema": "flatland-gspi-summary/1", "log_evidence": 12.5,
        "agents": {n: {"goal_probs": dict(zip(labels[n], timeline[n][-1].tolist())),
                       "map_goal": labels[n][int(np.argmax(timeline[n][-1]))], "goal_entropy_bits": 1.0,
                       "strength_probs": {"20": p20, "30": p30, "45": p45}}
                   for n, (p20, p30, p45) in zip(names, [(0.0, 1.0, 0.0), (0.1, 0.8, 0.1)])},
        "relationship": dict(zip(RELATIONS, RELATIONSHIP)), "map_relationship": "adversarial",
        "strength": {"pair": names, "expected_difference": -0.5, "p_stronger": 0.1, "p_same": 0.8, "p_weaker": 0.1},
        "map_hypothesis": {"goal_labels": ["ball → blue", "hinder"], "strengths": [30.0, 30.0], "probability": 0.4},
        "observer_posterior": {},
        "timeline": {"times": [0.1 * (k + 1) for k in range(6)], "labels": labels,
                     "probs": {n: timeline[n].tolist() for n in names}},
        "stimulus": str(recorded or stimulus), "stimulus_sha256": hashlib.sha256(stimulus.read_bytes()).hexdigest(),
        "ground_truth": stim.ground_truth, "model_file": "gspi_robust.py",
        "observer": {"beta": 20.0}, "budget": {"simulations": 6, "depth": 2, "stride": 1, "seed": 0},
    }
    folder.mkdir(parents=True, exist_ok=True)
    (folder / "summary.json").write_text(json.dumps(summary), encoding="utf-8")
    post = xr.Dataset({"strength_orange": (("chain", "draw"), F_ORANGE[None]),
                       "strength_purple": (("chain", "draw"), F_PURPLE[None])}, attrs={"method": "enumeration"})
    xr.DataTree.from_dict({"posterior": post}).to_netcdf(folder / "posterior.nc")
    return folder


@pytest.fixture(scope="module")
def hand_run(tiny_stimulus_path, tiny_stimulus, tmp_path_factory):
    """The hand-built run, before and after ``flatland view`` wrote its page: (folder, files before, page)."""
    run = build_run(tmp_path_factory.mktemp("view") / "run", tiny_stimulus_path, tiny_stimulus)
    before = sorted(p.name for p in run.iterdir())
    assert main(["view", str(run), "--quiet"]) == 0
    return run, before, run / "view.html"


def test_the_page_is_one_self_contained_file(hand_run, tiny_stimulus, tmp_path):
    run, before, page = hand_run
    assert sorted(p.name for p in run.iterdir()) == sorted(before + ["view.html"])  # no video or temp file left
    text = page.read_text(encoding="utf-8")
    assert not re.search(r"https?://", text, re.I) and "<link" not in text.lower()
    refs = re.findall(r"""(?:src|href)\s*=\s*["']?([^"'\s>]*)""", text, re.I)
    assert refs and all(r.startswith("data:") for r in refs), refs
    assert not re.search(r"url\((?!\s*['\"]?data:)", text)
    assert str(run.parent) not in text and "/tmp/" not in text  # no machine paths
    # the embedded video is the whole stimulus, H.264 in an .mp4
    import base64

    import imageio_ffmpeg

    video = base64.b64decode(re.search(r'src="data:video/mp4;base64,([^"]+)"', text).group(1))
    assert video[4:8] == b"ftyp" and b"avc1" in video
    (tmp_path / "v.mp4").write_bytes(video)
    assert imageio_ffmpeg.count_frames_and_secs(str(tmp_path / "v.mp4"))[0] == tiny_stimulus.n_frames


def test_the_embedded_numbers_are_the_runs(hand_run, tiny_stimulus):
    data = embedded(hand_run[2])
    assert [a["name"] for a in data["agents"]] == ["orange", "purple"]
    orange, purple = data["agents"]
    assert orange["labels"][8] == "approach purple" and purple["labels"][8] == "approach orange"
    assert orange["final"] == ORANGE[-1].tolist() and purple["final"] == PURPLE[-1].tolist()
    assert orange["timeline"] == ORANGE.tolist() and purple["timeline"] == PURPLE.tolist()
    assert orange["drawn"] == [6, 4] and purple["drawn"] == [11, 10]  # ever above 20 %, by their peak
    assert orange["colour"] == "#f28e2b" and purple["colour"] == "#8e5fc2"  # the scene's colours
    assert data["times"] == pytest.approx([0.1, 0.2, 0.3, 0.4, 0.5, 0.6])
    assert data["relationship"] == {"labels": list(RELATIONS), "probs": RELATIONSHIP, "map": "adversarial"}
    s = data["strength"]
    assert s["mean"] == -0.5 and s["comparison"] == [0.1, 0.8, 0.1]
    assert s["interval"] == [-15.0, 10.0] and s["interval_source"] == "100 posterior draws"
    assert [a["mean"] for a in s["agents"]] == pytest.approx([30.0, 30.5])
    truth = tiny_stimulus.ground_truth
    assert data["truth"]["goal_labels"] == truth["outcomes"]["goal_labels"]
    assert data["truth"]["relationship"] == truth["relationship"]
    f0, f1 = truth["strengths"]
    assert data["truth"]["difference"] == f0 - f1
    assert data["truth"]["comparison"] == ("stronger" if f0 > f1 else "same" if f0 == f1 else "weaker")
    assert data["video"] == {"fps": 30.0, "n_frames": tiny_stimulus.n_frames, "duration": pytest.approx(0.6)}
    assert (data["stimulus"], data["model_file"], data["method_label"]) == ("tiny.npz", "gspi_robust.py",
                                                                            "exact enumeration")


def test_view_finds_the_recorded_stimulus_beside_the_run(tiny_stimulus_path, tiny_stimulus, tmp_path, capsys):
    shutil.copy(tiny_stimulus_path, tmp_path / "tiny.npz")
    run = build_run(tmp_path / "run", tmp_path / "tiny.npz", tiny_stimulus, recorded="moved/away/tiny.npz")
    out = tmp_path / "page.html"
    assert main(["view", str(run), "--out", str(out)]) == 0
    assert capsys.readouterr().out.strip() == str(out)
    assert embedded(out)["stimulus"] == "tiny.npz" and not (run / "view.html").exists()


@pytest.mark.parametrize("case, message", [
    ("missing", "no such folder"),
    ("empty", "not an inference run (no summary.json; 'flatland infer --out FOLDER' writes one)"),
    ("no_posterior", "not an inference run (no posterior.nc;"),
    ("not_summary", "not a GSPI summary"),
    ("lost_stimulus", "its stimulus gone/tiny.npz is not found; pass --stimulus FILE"),
    ("other_stimulus", "other.npz: not the stimulus"),
])
def test_view_refuses_on_one_line(case, message, tiny_stimulus_path, tiny_stimulus, tmp_path, capsys):
    run = tmp_path / "run"
    args = []
    if case == "empty":
        run.mkdir()
    elif case == "no_posterior":
        run.mkdir()
        (run / "summary.json").write_text("{}")
    elif case == "not_summary":
        build_run(run, tiny_stimulus_path, tiny_stimulus)
        (run / "summary.json").write_text('{"schema": "something else"}')
    elif case == "lost_stimulus":
        build_run(run, tiny_stimulus_path, tiny_stimulus, recorded="gone/tiny.npz")
    elif case == "other_stimulus":
        build_run(run, tiny_stimulus_path, tiny_stimulus)
        (tmp_path / "other.npz").write_bytes(b"not the same bytes")
        args = ["--stimulus", str(tmp_path / "other.npz")]
    assert main(["view", str(run), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("flatland view: error: ") and message in err[0], err
    assert not (run / "view.html").exists()


def test_infer_writes_the_viewer_unless_told_not_to(tiny_stimulus_path, tmp_path, capsys):
    out = tmp_path / "run"
    assert main(["infer", str(tiny_stimulus_path), "--out", str(out), *TINY, "--no-view", "--quiet"]) == 0
    assert not (out / "view.html").exists()
    assert main(["infer", str(tiny_stimulus_path), "--out", str(out), *TINY]) == 0  # the cached tables: fast
    assert f"{out / 'view.html'}" in capsys.readouterr().out.splitlines()[-1]
    data, summary = embedded(out / "view.html"), json.loads((out / "summary.json").read_text())
    assert [a["name"] for a in data["agents"]] == list(summary["agents"])
    for agent in data["agents"]:
        name = agent["name"]
        assert agent["labels"] == summary["timeline"]["labels"][name]
        assert agent["final"] == [summary["agents"][name]["goal_probs"][x] for x in agent["labels"]]
        assert agent["timeline"] == summary["timeline"]["probs"][name]
    assert data["times"] == summary["timeline"]["times"]
    assert data["relationship"]["probs"] == [summary["relationship"][r] for r in RELATIONS]
    assert data["strength"]["mean"] == summary["strength"]["expected_difference"]
    assert data["strength"]["interval_source"] == "200 posterior draws"


def test_in_chromium_the_cursor_follows_the_video_and_the_chart_seeks_it(hand_run):
    if not CHROMIUM.is_file():
        pytest.skip(f"no Chromium at {CHROMIUM} (Debian's 'chromium' package) to run the page in")
    sync = pytest.importorskip("playwright.sync_api", reason="Playwright for Python is not installed")
    fps, duration = 30.0, 0.6
    with sync.sync_playwright() as p:
        browser = p.chromium.launch(executable_path=str(CHROMIUM), headless=True)
        try:
            page = browser.new_page(viewport={"width": 1160, "height": 1000})
            errors = []
            page.on("pageerror", lambda e: errors.append(str(e)))
            page.goto(hand_run[2].as_uri())
            page.wait_for_function("document.getElementById('video').readyState >= 2", timeout=20000)
            page.evaluate("""(t) => new Promise((done) => {
                const v = document.getElementById('video');
                v.addEventListener('seeked', () => requestAnimationFrame(done), {once: true});
                v.currentTime = t;
            })""", 0.35)
            charts = page.locator("svg.chart")
            assert charts.count() == 2
            first = charts.nth(0)
            left, right = float(first.get_attribute("data-left")), float(first.get_attribute("data-right"))

            def x_at(world):
                return left + (right - left) * world / duration

            world = 11 / fps  # currentTime 0.35 s shows frame 10, the world at 11/30 s
            for k in range(2):
                assert float(charts.nth(k).locator(".cursor").get_attribute("x1")) == pytest.approx(x_at(world),
                                                                                                    abs=0.01)
            # the legends read the posterior after step 3 (t = 0.3 s), each agent its own
            blocks = page.locator(".chart-block")
            assert blocks.nth(0).locator('.val[data-j="6"]').inner_text() == ".400"
            assert blocks.nth(0).locator('.val[data-j="4"]').inner_text() == ".250"
            assert blocks.nth(1).locator('.val[data-j="11"]').inner_text() == ".500"
            # clicking the chart at 0.5 s seeks the video there (frame 14) and moves the cursor
            box = first.bounding_box()
            width = float(first.get_attribute("viewBox").split()[2])
            page.mouse.click(box["x"] + x_at(0.5) * box["width"] / width, box["y"] + box["height"] / 2)
            assert page.evaluate("document.getElementById('video').currentTime") == pytest.approx(14.5 / fps)
            assert float(first.locator(".cursor").get_attribute("x1")) == pytest.approx(x_at(0.5), abs=0.01)
            assert blocks.nth(1).locator('.val[data-j="11"]').inner_text() == ".600"  # after step 5 (0.5 s)
            # the final bars: sorted, per agent; the relationship bars in their order
            assert page.locator('.agent-goals[data-agent="orange"] .bar-label').first.inner_text() == "ball → blue"
            assert page.locator('.agent-goals[data-agent="orange"] .bar-val').first.inner_text() == ".875"
            assert page.locator('.agent-goals[data-agent="purple"] .bar-label').first.inner_text() == "hinder"
            assert page.locator('.agent-goals[data-agent="purple"] .bar-val').first.inner_text() == ".550"
            assert page.locator("#relationship .bar-val").all_inner_texts() == [".150", ".350", ".500"]
            assert errors == []
        finally:
            browser.close()


def test_the_video_encoded_ahead_is_the_viewers_own_and_a_failure_falls_back(tiny_stimulus_path, tmp_path):
    import matplotlib.pyplot as plt

    from flatland_ppl.results.ahead import OutputsAhead
    from flatland_ppl.results.viewer import stimulus_video

    ahead = OutputsAhead(tiny_stimulus_path)
    ahead.start_video()
    ahead.ready()
    assert plt.get_fignums() == []  # the throwaway figure was never pyplot's
    assert ahead.video() == stimulus_video(tiny_stimulus_path)
    broken = tmp_path / "broken.npz"
    broken.write_bytes(b"not a stimulus")
    failing = OutputsAhead(broken)
    failing.start_video()
    assert failing.video() is None  # the viewer then encodes it itself and reports its own error
    skipped = OutputsAhead(tiny_stimulus_path, video=False)
    skipped.start_video()
    assert skipped.video() is None


def test_a_video_that_cannot_be_submitted_shuts_its_process_down(tiny_stimulus_path, monkeypatch):
    from concurrent.futures import ProcessPoolExecutor

    from flatland_ppl.results.ahead import OutputsAhead

    def refuse(self, *args, **kwargs):
        raise RuntimeError("cannot start")

    monkeypatch.setattr(ProcessPoolExecutor, "submit", refuse)
    ahead = OutputsAhead(tiny_stimulus_path)
    ahead.start_video()
    assert ahead.video() is None  # the viewer encodes it itself
    assert ahead._executor._shutdown_thread  # and the executor was shut down, not left open


def test_infer_writes_the_page_flatland_view_writes(tiny_stimulus_path, tmp_path):
    out = tmp_path / "run"
    assert main(["infer", str(tiny_stimulus_path), "--out", str(out), *TINY, "--quiet"]) == 0
    written = (out / "view.html").read_bytes()
    assert main(["view", str(out), "--out", str(tmp_path / "again.html")]) == 0
    assert (tmp_path / "again.html").read_bytes() == written
