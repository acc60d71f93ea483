"""``flatland experiment build``: what the site holds (jsPsych as pinned, one playable video per stimulus, the
questions' texts naming the right agent, the design), and the one-line refusal of every bad input."""

import json
import shutil

import imageio.v3 as iio
import pytest

import flatland_ppl.experiment.build as build
from flatland_ppl.cli import main
from flatland_ppl.physics.render import people_palette
from flatland_ppl.vocabulary import GENERIC_LABELS


def config(site) -> dict:
    text = (site / "config.js").read_text()
    return json.loads(text[text.index("=") + 1:].rstrip().rstrip(";"))


def test_the_site_holds_the_study(small_site):
    site, study = small_site["site"], small_site["study"]
    lock = json.loads((build.WEB / "package-lock.json").read_text())["packages"]
    assert study["jspsych"]["jspsych"] == lock["node_modules/jspsych"]["version"]
    assert study["jspsych"]["jspsych"].startswith("8.")
    for name in build.PACKAGES:
        assert (site / "lib" / f"{name.rsplit('/', 1)[-1]}.js").stat().st_size > 1000
    names = sorted(p.stem for p in small_site["stimuli"].glob("*.npz"))
    assert sorted(s["name"] for s in study["stimuli"]) == names and len(study["practice"]) == 1
    tests = [s["name"] for s in study["stimuli"] if s["role"] == "test"]
    assert sorted(sum(study["lists"], [])) == sorted(tests) and all(len(x) == 2 for x in study["lists"])
    for s in study["stimuli"]:
        meta = iio.immeta(site / s["video"])
        assert meta["codec"] == "h264" and meta["fps"] == 30 and meta["duration"] == pytest.approx(1.0, abs=0.05)
    html = (site / "index.html").read_text() + (site / "experiment.js").read_text()
    assert "http://" not in html and "https://" not in html  # everything is bundled: no CDN
    assert str(small_site["root"]) not in (site / "study.json").read_text() + (site / "config.js").read_text()


def test_the_questions_name_the_agents_by_the_videos_colours(small_site):
    c = config(small_site["site"])
    palette = people_palette()
    assert [a["hex"] for a in c["palette"]["agents"]] == [colour for colour, _ in palette.agents]
    first, second = (name for _, name in palette.agents)
    texts = [{x["label"]: x["text"] for x in agent} for agent in c["goal_choices"]]
    assert list(texts[0]) == list(GENERIC_LABELS) == c["labels"]
    assert texts[0]["help"] == f"help the {second} agent" and texts[1]["hinder"] == f"hinder the {first} agent"
    assert texts[0]["approach other"] == f"approach the {second} agent"
    assert texts[1]["self → red"] == "get itself to the red corner"
    assert texts[0]["ball → yellow"] == "get the ball to the yellow corner"


def test_the_corner_swatches_are_the_colours_the_video_shows(small_site):
    from flatland_ppl.physics.render import landmark_tint

    c, study = config(small_site["site"]), small_site["study"]
    people = people_palette()
    assert c["palette"]["landmarks"] == {name: landmark_tint(hex_) for name, hex_ in people.landmarks.items()}
    frame = iio.imread(small_site["site"] / study["stimuli"][0]["video"], index=0)
    h, w, _ = frame.shape
    corners = {"red": frame[h // 10, w // 10], "green": frame[h // 10, w - w // 10],
               "blue": frame[h - h // 10, w // 10], "yellow": frame[h - h // 10, w - w // 10]}
    for name, pixel in corners.items():  # NW red, NE green, SW blue, SE yellow (physics/layouts.py)
        swatch = bytes.fromhex(c["palette"]["landmarks"][name][1:])
        assert max(abs(int(a) - b) for a, b in zip(pixel, swatch)) <= 12, (name, pixel, swatch)


def one_line_error(capsys, argv) -> str:
    assert main(argv) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "Traceback" not in err[0], err
    return err[0]


def test_bad_inputs_are_refused(small_site, tmp_path, capsys, monkeypatch):
    stimuli = small_site["stimuli"]
    out = ["--out", str(tmp_path / "site")]
    assert "no such file or folder" in one_line_error(capsys, ["experiment", "build", str(tmp_path / "none"), *out])
    (tmp_path / "empty").mkdir()
    assert "no stimulus files (*.npz)" in one_line_error(capsys, ["experiment", "build", str(tmp_path / "empty"),
                                                                  *out])
    listing = tmp_path / "chosen.txt"
    listing.write_text(f"# chosen\n{stimuli / 'stim_00000.npz'}\nmissing.npz\n")
    assert "chosen.txt:3: missing.npz: no such stimulus file" in one_line_error(
        capsys, ["experiment", "build", str(listing), *out])
    (tmp_path / "twin").mkdir()
    shutil.copy(stimuli / "stim_00001.npz", tmp_path / "twin" / "stim_00000.npz")
    assert "two stimuli are both named 'stim_00000'" in one_line_error(
        capsys, ["experiment", "build", str(stimuli), str(tmp_path / "twin"), *out])
    assert "leave none for testing after 5 practice" in one_line_error(
        capsys, ["experiment", "build", str(stimuli), "--practice", "5", *out])
    assert "4 test stimuli cannot fill a list of 6" in one_line_error(
        capsys, ["experiment", "build", str(stimuli), "--practice", "1", *out])
    assert "--consent" in one_line_error(
        capsys, ["experiment", "build", str(stimuli), "--consent", str(tmp_path / "c.html"), *out])
    (tmp_path / "busy").mkdir()
    (tmp_path / "busy" / "thesis.tex").write_text("precious")
    assert "exists and is not a built experiment" in one_line_error(
        capsys, ["experiment", "build", str(stimuli), "--per-subject", "2", "--out", str(tmp_path / "busy")])
    assert (tmp_path / "busy" / "thesis.tex").read_text() == "precious"
    monkeypatch.setattr(build, "WEB", tmp_path / "web")
    (tmp_path / "web").mkdir()
    shutil.copy(build.Path(__file__).parents[2] / "flatland_ppl/experiment/web/package-lock.json",
                tmp_path / "web" / "package-lock.json")
    assert "jsPsych is not installed" in one_line_error(
        capsys, ["experiment", "build", str(stimuli), "--per-subject", "2", *out])


def test_a_scene_without_the_papers_cast_is_refused(tmp_path, capsys):
    from flatland_ppl.agents.generator import GeneratorConfig, generate

    generate(tmp_path / "two", n=1, seed=3, config=GeneratorConfig(duration=0.3, simulations=4, objects=2),
             workers=1, progress=False)
    assert "questions are for 2 agents and 1 object" in one_line_error(
        capsys, ["experiment", "build", str(tmp_path / "two"), "--practice", "0", "--per-subject", "1", "--out",
                 str(tmp_path / "site")])
