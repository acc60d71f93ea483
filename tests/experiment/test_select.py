"""``flatland experiment select``: the greedy objective against hand computation on a hand-built pool (a new
stratum beats a duplicate, ambiguity and separation pick what they should), the scores against hand values,
determinism from the seed, the written files against each other, and every bad input -> one line, exit 2."""

import csv
import json
import math
from dataclasses import replace
from pathlib import Path

import numpy as np
import pytest

from flatland_ppl.agents.generator import GeneratorConfig, make_stimulus, stimulus_seed
from flatland_ppl.agents.goals import Goal
from flatland_ppl.agents.planner.hierarchical import AgentMind
from flatland_ppl.cli import main
from flatland_ppl.evaluation.targets import Judgement
from flatland_ppl.experiment.select import (
    FEATURES,
    OUTPUTS,
    coverage_value,
    greedy,
    js_bits,
    load_pool,
    normalised_entropy,
    select,
)
from flatland_ppl.physics import make_scene
from flatland_ppl.physics.files import file_sha256
from flatland_ppl.physics.stimulus import save_stimulus

TINY = GeneratorConfig(duration=0.4, simulations=2, depth=1)
W = sum(f.weight for f in FEATURES)  # 6.5: the coverage gain is scaled by 1/W (and 1/2 for the per-agent goal type)
R2 = math.sqrt(2) - 1  # a stratum's second stimulus


def _stimulus(index: int, *, hinder: bool):
    """Orange: self → red; purple: ball → green (or hinders orange); both of strength 30; the empty room."""
    scene = make_scene("empty", [(4.0, 4.0), (16.0, 16.0), (10.0, 10.0)], [0.9, 0.9, 1.0])
    purple = AgentMind(Goal("on", 2, landmark=1), 30.0, (-1.0, 0.0) if hinder else (0.0, 0.0),
                       own_weight=0.25 if hinder else 1.0)
    minds = (AgentMind(Goal("on", 0, landmark=0), 30.0, (0.0, 0.0)), purple)
    return make_stimulus(scene, minds, stimulus_seed(0, index), TINY, seed=0, index=index)


@pytest.fixture(scope="module")
def pool(tmp_path_factory):
    """stim_00000 and stim_00001: the same strata; stim_00002: purple hinders (new goal type and relationship)."""
    folder = tmp_path_factory.mktemp("pool")
    for i, hinder in enumerate((False, False, True)):
        save_stimulus(folder / f"stim_{i:05d}.npz", _stimulus(i, hinder=hinder))
    return folder


def _one_hot(goal=(0, 8), relation=0, comparison=1) -> Judgement:
    g = np.zeros((2, 12))
    g[[0, 1], list(goal)] = 1.0
    return Judgement(g, np.eye(3)[relation], np.eye(3)[comparison])


UNIFORM = Judgement(np.full((2, 12), 1 / 12), np.full(3, 1 / 3), np.full(3, 1 / 3))


def _write_judgements(folder, pool, judge: str, judgements: dict, *, sha=None):
    (folder / judge).mkdir(parents=True, exist_ok=True)
    for stem, j in judgements.items():
        record = {"stimulus": str(pool / f"{stem}.npz"), "sha256": sha or file_sha256(pool / f"{stem}.npz"),
                  **j.to_json()}
        (folder / judge / f"{stem}.json").write_text(json.dumps(record))


@pytest.fixture(scope="module")
def judged(pool, tmp_path_factory):
    """GSPI: uncertain about stim_00000 only; cue1: agrees with GSPI except on stim_00001 (every answer differs)."""
    folder = tmp_path_factory.mktemp("evaluation")
    _write_judgements(folder, pool, "gspi", {"stim_00000": UNIFORM, "stim_00001": _one_hot(),
                                             "stim_00002": _one_hot((0, 11), 2)})
    _write_judgements(folder, pool, "cue1", {"stim_00000": UNIFORM, "stim_00001": _one_hot((4, 9), 1, 0),
                                             "stim_00002": _one_hot((0, 11), 2)})
    return folder


# -- scores against hand values --------------------------------------------------------------------------------

def test_scores_match_hand_values():
    assert normalised_entropy([0.5, 0.5, 0.0]) == pytest.approx(math.log(2) / math.log(3))
    assert normalised_entropy([1.0, 0.0, 0.0]) == 0.0 and normalised_entropy(np.full(12, 1 / 12)) == pytest.approx(1)
    # JS((1, 0), (1/2, 1/2)): m = (3/4, 1/4); KL(p||m) = log2(4/3), KL(q||m) = (log2(2/3) + log2(2)) / 2
    assert js_bits([1.0, 0.0], [0.5, 0.5]) == pytest.approx((math.log2(4 / 3) + (math.log2(2 / 3) + 1) / 2) / 2)
    assert js_bits([1.0, 0.0], [0.0, 1.0]) == pytest.approx(1.0) and js_bits([0.3, 0.7], [0.3, 0.7]) == 0.0


def test_pool_strata_from_the_ground_truth(pool):
    stims = load_pool(pool)
    assert [s.stem for s in stims] == ["stim_00000", "stim_00001", "stim_00002"]
    assert stims[0].strata["goal_type"] == ("self → landmark", "ball → landmark")
    assert stims[2].strata["goal_type"] == ("self → landmark", "hinder")
    assert [s.strata["relationship"] for s in stims] == [("neutral",), ("neutral",), ("adversarial",)]
    assert stims[0].strata["stronger"] == ("equal",) and stims[0].strata["strength_gap"] == ("0",)
    assert stims[0].strata["layout_family"] == ("empty",)
    assert stims[0].strata == stims[1].strata


# -- the greedy choice -----------------------------------------------------------------------------------------

def test_a_new_stratum_beats_a_duplicate(pool):
    """Every seed: the first pick gains 1; the second is stim_00002 (or, after it, a duplicate pair's member),
    gaining, by hand, (goal type (R2 + 1) / 2 + relationship 1 + R2 * (4 features + layout's 0.5)) / W."""
    strata = [s.strata for s in load_pool(pool)]
    second = ((R2 + 1) / 2 + 1 + R2 * 4.5) / W
    assert second > R2  # the duplicate gains R2: every stratum is a second one
    for seed in range(6):
        picks = greedy(strata, 2, seed=seed)
        assert picks[0].index == int(np.random.default_rng(seed).permutation(3)[0])  # all tie: the permutation
        assert picks[0].coverage == pytest.approx(1.0) and len(picks[0].new_strata) == 8  # 2 goal types + 6
        assert 2 in [p.index for p in picks] and {p.index for p in picks} != {0, 1}
        assert picks[1].coverage == pytest.approx(second)
        assert sum(p.coverage for p in picks) == pytest.approx(coverage_value(strata, [p.index for p in picks]))
    picks = greedy(strata, 3, seed=0)
    assert picks[2].coverage == pytest.approx(((math.sqrt(3) - math.sqrt(2)) + R2) / 2 / W
                                              + (math.sqrt(3) - math.sqrt(2)) * 4.5 / W + R2 / W)


def test_ambiguity_picks_the_most_ambiguous(pool, judged):
    sel = select(pool, 2, judgements=judged, ambiguity_weight=5.0, seed=3)
    assert [sel.pool[p.index].stem for p in sel.picks] == ["stim_00000", "stim_00002"]
    first = sel.picks[0]
    assert first.ambiguity == pytest.approx(5.0) and first.total == pytest.approx(6.0)
    assert sel.ambiguity.tolist() == pytest.approx([1.0, 0.0, 0.0])
    assert sel.separation.tolist() == pytest.approx([0.0, 1.0, 0.0])  # known, but weight 0


def test_separation_picks_the_most_disagreed_upon(pool, judged):
    sel = select(pool, 1, judgements=judged, ambiguity_weight=0.0, separation_weight=2.0, seed=0)
    assert sel.chosen[0].stem == "stim_00001"
    assert sel.picks[0].separation == pytest.approx(2.0) and sel.picks[0].total == pytest.approx(3.0)


def test_the_same_seed_gives_the_same_files(pool, tmp_path):
    outs = []
    for k in range(2):
        assert main(["experiment", "select", "--pool", str(pool), "--n", "2", "--seed", "7", "--out",
                     str(tmp_path / str(k)), "-q"]) == 0
        outs.append({n: (tmp_path / str(k) / n).read_text() for n in OUTPUTS if n != "selection.png"})
    assert outs[0] == outs[1]
    firsts = {select(pool, 1, seed=s).chosen[0].stem for s in range(10)}
    assert len(firsts) > 1  # without judgements all three tie: the seed decides


# -- the written files -----------------------------------------------------------------------------------------

def test_written_files_agree(pool, judged, tmp_path, capsys):
    out = tmp_path / "sel"
    assert main(["experiment", "select", "--pool", str(pool), "--n", "2", "--judgements", str(judged),
                 "--separate", "1", "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "chose 2 of 3 stimuli" in printed and "report.md" in printed
    data = json.loads((out / "selection.json").read_text())
    lines = (out / "stimuli.txt").read_text().splitlines()
    with open(out / "selection.csv", newline="") as fh:
        rows = list(csv.DictReader(fh))
    report = (out / "report.md").read_text()
    assert [str((out / line).resolve()) for line in lines] == [str(Path(r["path"]).resolve()) for r in rows]
    assert [r["path"] for r in rows] == [c["path"] for c in data["chosen"]]
    assert [r["stimulus"] for r in rows] == [c["stimulus"] for c in data["chosen"]]
    assert data["n"] == 2 and data["n_pool"] == 3 and data["cue_models"] == ["cue1"]
    assert data["weights"]["ambiguity"] == 1.0 and data["weights"]["separation"] == 1.0
    # stim_00000 (a = 1) and stim_00001 (d = 1) both gain 1 + 1; after either, the other gains 0.414 + 1, more
    # than stim_00002's new strata (0.549)
    chosen = [(pool / f"stim_0000{i}.npz").resolve() for i in (0, 1)]
    assert sorted((out / line).resolve() for line in lines) == chosen
    from flatland_ppl.experiment.build import resolve_stimuli

    assert sorted(p.resolve() for p in resolve_stimuli([out / "stimuli.txt"])) == chosen  # what build reads
    for row, c in zip(rows, data["chosen"]):
        assert float(row["gain_total"]) == pytest.approx(c["gain"]["total"])
        assert c["gain"]["total"] == pytest.approx(sum(c["gain"][k] for k in ("coverage", "ambiguity", "separation")))
        assert f"| {c['rank']} | {c['stimulus']} |" in report
    for key, strata in data["coverage"].items():
        for value, counts in strata.items():
            assert counts["chosen"] == sum(value in c["strata"][key] if key != "goal_type" else
                                           c["strata"][key].count(value) for c in data["chosen"])
    assert data["summary"]["objective"] == pytest.approx(sum(c["gain"]["total"] for c in data["chosen"]))
    assert "| neutral | 2 (67%) | 2 (100%) |" in report and "| adversarial | 1 (33%) | 0 (0%) |" in report
    assert (out / "selection.png").read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    command = report.split("`")[1]  # the report names the command that makes it again
    assert command.startswith("flatland experiment select ") and "--separate 1" in command
    assert main([*command.split()[1:], "--out", str(tmp_path / "again"), "-q"]) == 0
    assert (tmp_path / "again" / "selection.json").read_text() == (out / "selection.json").read_text()


def test_without_judgements_the_report_says_ambiguity_was_not_used(pool, tmp_path):
    assert main(["experiment", "select", "--pool", str(pool), "--n", "1", "--out", str(tmp_path), "-q"]) == 0
    report = (tmp_path / "report.md").read_text()
    assert "ambiguity and separation were not used" in report
    assert json.loads((tmp_path / "selection.json").read_text())["weights"]["ambiguity"] == 0.0


# -- bad input -------------------------------------------------------------------------------------------------

def _fails(capsys, argv, *needles):
    assert main(["experiment", "select", *argv]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Traceback" not in err, err
    for needle in needles:
        assert needle in err, err


def test_bad_pools(pool, tmp_path, capsys):
    out = ["--out", str(tmp_path / "out")]
    _fails(capsys, ["--pool", str(tmp_path / "nope"), *out], "no such folder of generated stimuli")
    (tmp_path / "empty").mkdir()
    _fails(capsys, ["--pool", str(tmp_path / "empty"), *out], "no generated stimuli (stim_*.npz)")
    (tmp_path / "bare").mkdir()
    save_stimulus(tmp_path / "bare" / "stim_00000.npz", replace(_stimulus(0, hinder=False), ground_truth=None))
    _fails(capsys, ["--pool", str(tmp_path / "bare"), *out], "stim_00000.npz has no generator ground truth")
    _fails(capsys, ["--pool", str(pool), "--n", "5", *out], "--n 5: the pool", "holds only 3 stimuli")


def test_bad_judgements(pool, judged, tmp_path, capsys):
    args = ["--pool", str(pool), "--n", "2", "--out", str(tmp_path / "out")]
    _fails(capsys, [*args, "--separate", "1"], "--separate 1 needs --judgements")
    _fails(capsys, [*args, "--ambiguity", "2"], "--ambiguity 2 needs --judgements")
    _fails(capsys, [*args, "--judgements", str(pool)], "no gspi/ folder")
    gspi_only = tmp_path / "gspi_only"
    _write_judgements(gspi_only, pool, "gspi", {f"stim_{i:05d}": UNIFORM for i in range(3)})
    _fails(capsys, [*args, "--judgements", str(gspi_only), "--separate", "1"], "needs cue-model judgements")
    partial = tmp_path / "partial"
    _write_judgements(partial, pool, "gspi", {f"stim_{i:05d}": UNIFORM for i in range(2)})
    _fails(capsys, [*args, "--judgements", str(partial)], "1 of 3 pool stimuli have no GSPI judgement",
           "stim_00002")
    other = tmp_path / "other"
    _write_judgements(other, pool, "gspi", {f"stim_{i:05d}": UNIFORM for i in range(3)}, sha="0" * 64)
    _fails(capsys, [*args, "--judgements", str(other)], "was computed for another stimulus")
    cue_partial = tmp_path / "cue_partial"
    _write_judgements(cue_partial, pool, "gspi", {f"stim_{i:05d}": UNIFORM for i in range(3)})
    _write_judgements(cue_partial, pool, "cue1", {"stim_00000": UNIFORM})
    _fails(capsys, [*args, "--judgements", str(cue_partial), "--separate", "1"],
           "2 of 3 pool stimuli have no cue1 judgement")
    assert main(["experiment", "select", *args, "--judgements", str(cue_partial), "-q"]) == 0  # no separation
    assert "cue1 lacks judgements of 2" in (tmp_path / "out" / "report.md").read_text()
    labels = tmp_path / "labels"
    _write_judgements(labels, pool, "gspi", {f"stim_{i:05d}": UNIFORM for i in range(3)})
    small = Judgement(np.full((2, 5), 0.2), np.full(3, 1 / 3), np.full(3, 1 / 3))
    _write_judgements(labels, pool, "cue1", {f"stim_{i:05d}": small for i in range(3)})
    _fails(capsys, [*args, "--judgements", str(labels)], "answers 5 goal labels, GSPI 12")
    _fails(capsys, [*args, "--out", str(tmp_path / "x.json")], "--out is an output folder")
