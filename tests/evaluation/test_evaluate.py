"""``flatland evaluate``: the Table 1 scores against hand computation, an end-to-end run on tiny stimuli that
resumes without recomputing, the same GSPI results on a Dask cluster, and every bad input -> one line, exit 2."""

import json
import math
import shutil

import numpy as np
import pytest

import flatland_ppl.evaluation.evaluate as ev
from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.cli import main
from flatland_ppl.evaluation.evaluate import evaluate
from flatland_ppl.evaluation.metrics import (
    accuracy,
    brier,
    check_judgement,
    entropy_bits,
    expected_comparison,
    pearson,
    score,
    truth_judgement,
)
from flatland_ppl.evaluation.targets import Judgement, Targets, true_targets
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.settings import Execution, SearchBudget
from flatland_ppl.vocabulary import COMPARISONS, GENERIC_LABELS, RELATIONS, comparison_index

TINY = GeneratorConfig(duration=0.5, simulations=4)
def gspi_settings(cache=None) -> dict:
    """GSPI's settings in these tests: a tiny planner, one process, no progress bars, the shared table cache."""
    return {"budget": SearchBudget(simulations=4, depth=2),
            "execution": Execution(workers=1, progress=False, cache_dir=cache)}
TARGETS = [Targets((3, 8), 0, 0, 10.0), Targets((11, 10), 2, 2, -25.0), Targets((4, 4), 1, 1, 0.0)]


def uniform() -> Judgement:
    return Judgement(np.full((2, 12), 1 / 12), np.full(3, 1 / 3), np.full(3, 1 / 3))


# -- scores ----------------------------------------------------------------------------------------------------

def test_perfect_model_scores_one_and_zero():
    s = score([truth_judgement(t) for t in TARGETS], TARGETS)
    for m in ("goal", "relation", "strength"):
        assert s[f"{m}_r"] == pytest.approx(1.0) and s[f"{m}_accuracy"] == 1.0 and s[f"{m}_brier"] == 0.0
    assert s["goal_entropy_bits"] == 0.0 and s["n_stimuli"] == 3


def test_uniform_model_has_the_known_brier_and_no_correlation():
    s = score([uniform()] * 3, TARGETS)
    assert s["goal_brier"] == pytest.approx(11 / 12)  # (1 - 1/12)^2 + 11 (1/12)^2 = 1 - 1/K
    assert s["relation_brier"] == pytest.approx(2 / 3) and s["strength_brier"] == pytest.approx(2 / 3)
    assert all(math.isnan(s[f"{m}_r"]) for m in ("goal", "relation", "strength"))  # a constant judge
    assert s["goal_entropy_bits"] == pytest.approx(math.log2(12))


def test_scores_match_hand_computation():
    goal = np.full((2, 12), 0.05)
    goal[0, 3], goal[0, 5], goal[1, 8], goal[1, 0] = 0.35, 0.15, 0.25, 0.25  # agent 1: a tie of 0 and 8
    a = Judgement(goal, np.array([0.5, 0.3, 0.2]), np.array([0.6, 0.3, 0.1]))
    b = Judgement(np.full((2, 12), 1 / 12), np.array([0.2, 0.2, 0.6]), np.array([0.2, 0.2, 0.6]))
    t = TARGETS[:2]
    s = score([a, b], t)
    # relation: one-hot rows (1,0,0), (0,0,1)
    assert s["relation_brier"] == pytest.approx(((0.5**2 + 0.3**2 + 0.2**2) + (0.2**2 + 0.2**2 + 0.4**2)) / 2)
    assert s["relation_r"] == pytest.approx(np.corrcoef([.5, .3, .2, .2, .2, .6], [1, 0, 0, 0, 0, 1])[0, 1])
    assert s["relation_accuracy"] == 1.0
    # strength: P(stronger) - P(weaker) = 0.5, -0.4 against the signs +1, -1
    assert s["strength_r"] == pytest.approx(1.0) and s["strength_accuracy"] == 1.0
    assert s["strength_brier"] == pytest.approx(((0.4**2 + 0.3**2 + 0.1**2) + (0.2**2 + 0.2**2 + 0.4**2)) / 2)
    # goal: agent 0 of a is right (3): 1; agent 1 of a ties 0 and 8 (truth 8): 1/2; b's uniform ties all 12
    # labels (truths 11, 10): 1/12 each
    assert s["goal_accuracy"] == pytest.approx((1 + 1 / 2 + 1 / 12 + 1 / 12) / 4)
    onehot = np.zeros((2, 2, 12))
    onehot[0, 0, 3] = onehot[0, 1, 8] = onehot[1, 0, 11] = onehot[1, 1, 10] = 1
    probs = np.stack([a.goal_probs, b.goal_probs])
    assert s["goal_r"] == pytest.approx(np.corrcoef(probs.ravel(), onehot.ravel())[0, 1])
    assert s["goal_brier"] == pytest.approx(((probs - onehot) ** 2).sum(-1).mean())
    assert brier(np.array([[1.0, 0.0]]), np.array([[0.0, 1.0]])) == 2.0  # the worst case
    assert expected_comparison(np.array([0.7, 0.2, 0.1])) == pytest.approx(0.6)
    assert math.isnan(pearson([1, 2], [3, 3])) and pearson([1, 2, 3], [2, 4, 7]) == pytest.approx(
        np.corrcoef([1, 2, 3], [2, 4, 7])[0, 1])


def test_every_metric_against_numpy_and_scipy():
    """On data with non-zero means, where an uncentred cosine is far from Pearson's r."""
    from scipy import stats

    rng = np.random.default_rng(3)
    x = rng.normal(2.0, 1.0, 40)
    y = 0.3 * x + rng.normal(1.0, 1.0, 40)
    r = stats.pearsonr(x, y).statistic
    assert abs(r - x @ y / np.sqrt((x @ x) * (y @ y))) > 0.3  # the data tell Pearson's r from a cosine
    assert pearson(x, y) == pytest.approx(r, abs=1e-12) and pearson(x, y) == pytest.approx(np.corrcoef(x, y)[0, 1])
    assert pearson(x.reshape(4, 10), y.reshape(4, 10)) == pytest.approx(r)  # flattened
    assert pearson(x, -y + 5.0) == pytest.approx(-r)

    probs = rng.dirichlet(np.ones(4), size=(6, 2))
    truth = rng.integers(0, 4, size=(6, 2))
    onehot = np.eye(4)[truth]
    by_loop = np.mean([sum((probs[i, a, k] - onehot[i, a, k]) ** 2 for k in range(4))
                       for i in range(6) for a in range(2)])
    assert brier(probs, onehot) == pytest.approx(by_loop)
    np.testing.assert_allclose(entropy_bits(probs), stats.entropy(probs, base=2, axis=-1), rtol=1e-12)
    assert entropy_bits(np.array([0.5, 0.25, 0.25, 0.0])) == pytest.approx(1.5)
    right = probs.argmax(-1) == truth
    assert accuracy(probs, truth) == pytest.approx(right.mean())  # no ties in continuous draws
    assert accuracy(np.array([[0.4, 0.4, 0.2], [0.4, 0.4, 0.2], [0.2, 0.2, 0.6]]), np.array([0, 2, 2])) == (
        pytest.approx((1 / 2 + 0 + 1) / 3))  # a tie of k answers holding the truth earns 1/k


def test_the_expected_comparison_is_the_sign_of_f0_minus_f1():
    """P(stronger) - P(weaker) of agent 0: +1 for a sure "stronger", -1 for "weaker", E[sign] for a mixture; the
    truth's comparison of forces (45, 20) is "stronger", and its correlation with a judge is Pearson's r."""
    one_hot = {c: np.eye(3)[k] for k, c in enumerate(COMPARISONS)}
    assert [expected_comparison(one_hot[c]) for c in ("stronger", "same", "weaker")] == [1.0, 0.0, -1.0]
    assert [COMPARISONS[comparison_index(*f)] for f in ((45, 20), (30, 30), (20, 45))] == [
        "stronger", "same", "weaker"]
    targets = [Targets((0, 0), 0, comparison_index(f0, f1), f0 - f1)
               for f0, f1 in ((45, 20), (20, 45), (30, 30), (45, 30), (20, 30))]
    comparisons = np.array([[0.7, 0.2, 0.1], [0.1, 0.3, 0.6], [0.3, 0.5, 0.2], [0.5, 0.1, 0.4], [0.2, 0.2, 0.6]])
    judged = [Judgement(np.full((2, 12), 1 / 12), np.full(3, 1 / 3), c) for c in comparisons]
    signs = np.sign([t.strength_difference for t in targets])
    assert score(judged, targets)["strength_r"] == pytest.approx(
        np.corrcoef(comparisons[:, 0] - comparisons[:, 2], signs)[0, 1])
    assert truth_judgement(targets[0]).comparison_probs.tolist() == one_hot["stronger"].tolist()


def test_the_truth_of_the_demo_stimulus():
    """The shipped demo: orange (20) brings the ball to blue, purple (45) hinders it."""
    from pathlib import Path

    t = true_targets(load_stimulus(Path(__file__).parents[2] / "docs" / "demo" / "stimulus.npz"))
    assert [GENERIC_LABELS[g] for g in t.goal] == ["ball → blue", "hinder"]
    assert RELATIONS[t.relationship] == "adversarial" and COMPARISONS[t.comparison] == "weaker"
    assert t.strength_difference == -25.0


def test_bad_judgements_are_refused():
    with pytest.raises(ValueError, match=r"cue9: goal_probs must have shape \(2, 12\)"):
        check_judgement(Judgement(np.ones((1, 12)) / 12, np.ones(3) / 3, np.ones(3) / 3), "cue9")
    with pytest.raises(ValueError, match="relationship_probs must hold probabilities summing to 1"):
        check_judgement(Judgement(np.ones((2, 12)) / 12, np.ones(3), np.ones(3) / 3), "cue9")


# -- fixtures: tiny stimuli, cue models ------------------------------------------------------------------------

class Uniform:
    calls = 0

    def predict(self, stim):
        Uniform.calls += 1
        return uniform()


class Oracle:
    def predict(self, stim):
        return truth_judgement(true_targets(stim))


def fake_cue_models(directory):
    return {"cue1": Uniform(), "cue2": Oracle(), "cue3": Uniform()}


def cue_index(cues, train, names):
    cues.mkdir(parents=True, exist_ok=True)
    (cues / "cues.json").write_text(json.dumps({"format": "flatland-cue-models", "version": 1,
                                                "train_dir": str(train), "stimuli": names}))
    return cues


@pytest.fixture(scope="module")
def data(tmp_path_factory):
    root = tmp_path_factory.mktemp("evaluate")
    generate(root / "test", n=2, seed=11, config=TINY, workers=1, progress=False)
    generate(root / "train", n=3, seed=12, config=TINY, workers=1, progress=False)
    cue_index(root / "fake_cues", root / "train", [f"stim_{i:05d}.npz" for i in range(3)])
    return root


@pytest.fixture
def fake_cues(monkeypatch):
    import flatland_ppl.evaluation.cues

    monkeypatch.setattr(flatland_ppl.evaluation.cues, "load_cue_models", fake_cue_models)


# -- what the responses are called -----------------------------------------------------------------------------

def figure_text(fig) -> list[str]:
    """Every piece of text in a matplotlib figure: titles, axis labels, tick labels, annotations, legends."""
    from matplotlib.text import Text

    fig.canvas.draw()  # tick labels get their text when drawn
    return [t.get_text() for t in fig.findobj(Text) if t.get_text()]


def capture_figure_text(monkeypatch) -> dict[str, list[str]]:
    """{file name: the text of the figure} of every figure evaluate() writes from now on."""
    seen = {}
    real = ev._save_figure

    def save(fig, path):
        seen[path.name] = figure_text(fig)
        real(fig, path)

    monkeypatch.setattr(ev, "_save_figure", save)
    return seen


def hand_table(synthetic: bool) -> dict:
    row = {k: 0.5 for k, _ in ev.TRUTH_COLUMNS}
    inter = {m: {"mean": 0.9, "low": 0.8, "high": 0.95} for m in ("goal", "relation", "strength")}
    return {"n_stimuli": 3, "against_truth": {"gspi": row, "cue1": row, "humans": row},
            "against_humans": {"gspi": {"goal": 0.975, "relation": 0.9, "strength": 0.8},
                               "cue1": {"goal": 0.5, "relation": 0.4, "strength": 0.3}},
            "humans": {"n_stimuli": 3, "n_subjects": 12, "synthetic": synthetic},
            "inter_subject": {**inter, "n_boot": 100}}


def test_table_says_synthetic_observers_for_synthetic_responses():
    md = ev.table_markdown(hand_table(synthetic=True))
    assert "human" not in md.lower()
    assert "| Synthetic observers | 0.500 |" in md
    assert "## Against synthetic observers (3 stimuli, 12 simulated subjects)" in md
    assert "| GSPI | 0.975 | 0.900 | 0.800 |" in md
    assert ev.CIRCULARITY_NOTE in md and "circular" in ev.CIRCULARITY_NOTE
    real = ev.table_markdown(hand_table(synthetic=False))
    assert "| Humans | 0.500 |" in real and "## Against humans (3 stimuli, 12 subjects)" in real
    assert "synthetic" not in real.lower() and "circular" not in real and "contradict" not in real
    muddled = hand_table(synthetic=False)
    muddled["humans"].update(n_responses=36, n_contradictory=5)
    assert "5 of 36 responses contradict themselves" in ev.table_markdown(muddled)
    gspi_only = {"gspi": hand_table(False)["against_truth"]["gspi"]}
    truth_only = ev.table_markdown({"n_stimuli": 3, "against_truth": gspi_only})
    assert "human" not in truth_only.lower() and "synthetic" not in truth_only.lower()


def test_figures_say_synthetic_observers_for_synthetic_responses():
    import matplotlib.pyplot as plt

    rng = np.random.default_rng(0)
    judged = [Judgement(rng.dirichlet(np.ones(12), size=2), rng.dirichlet(np.ones(3)), rng.dirichlet(np.ones(3)))
              for _ in range(4)]
    entropies = {"gspi": np.ones(8), "cue1": np.full(8, 2.0), "humans": np.full(8, 1.5)}
    for synthetic, word, absent in ((True, "synthetic observers", "human"), (False, "humans", "synthetic")):
        scatter = ev.scatter_figure({"gspi": judged, "cue1": judged}, judged,
                                    reference_name=ev.responses_label(synthetic))
        entropy = ev.entropy_figure(entropies, synthetic=synthetic)
        try:
            xlabels = [ax.get_xlabel() for ax in scatter.axes]
            assert xlabels == [word] * 6
            ticks = [t.get_text() for t in entropy.axes[0].get_xticklabels()]
            assert ticks == ["GSPI", "Cue-1", ev.judge_name("humans", synthetic=synthetic)]
            assert ticks[-1] == ("Synthetic observers" if synthetic else "Humans")
            for fig in (scatter, entropy):
                assert not [t for t in figure_text(fig) if absent in t.lower()]
        finally:
            plt.close(scatter)
            plt.close(entropy)


# -- end to end --------------------------------------------------------------------------------------------------

def test_evaluate_end_to_end_then_resume_recomputes_nothing(data, tmp_path, fake_cues, monkeypatch):
    from flatland_ppl.evaluation.humans import human_judgements, load_human_csv, simulate_observers, write_human_csv

    out = tmp_path / "evaluation"
    table = evaluate(data / "test", data / "fake_cues", out, **gspi_settings(data / "cache"))
    assert (out / "gspi" / "stim_00001.json").exists() and (out / "cue2" / "stim_00000.json").exists()
    for name in ("table1.json", "table1.md", "scatter.png", "entropy.png"):
        assert (out / name).stat().st_size > 0
    truth = table["against_truth"]
    assert list(truth) == ["gspi", "cue1", "cue2", "cue3"] and table["n_stimuli"] == 2
    assert truth["cue2"]["goal_r"] == pytest.approx(1.0) and truth["cue2"]["goal_brier"] == 0.0
    assert truth["cue1"]["goal_brier"] == pytest.approx(11 / 12) and truth["cue1"]["goal_r"] is None
    stored = json.loads((out / "table1.json").read_text())
    assert stored == table
    gspi = [json.loads((out / "gspi" / f"stim_0000{i}.json").read_text()) for i in range(2)]
    assert all(np.isclose(np.sum(g["goal_probs"], axis=1), 1).all() for g in gspi)
    targets = [true_targets(load_stimulus(data / "test" / f"stim_0000{i}.npz")) for i in range(2)]
    expected = ev._finite(score([Judgement.from_json(g) for g in gspi], targets))  # NaN -> null as in the file
    assert {k: v for k, v in truth["gspi"].items() if k != "strength_difference_r"} == pytest.approx(expected)
    md = (out / "table1.md").read_text()
    assert "| Cue-2 | 1.000 | 1.000 |" in md and md.count("\n| ") == 5  # header + 4 models

    # a rerun (with human data now) recomputes no judgement: GSPI and the cue models are not called
    def no_gspi(*args, **kwargs):
        raise AssertionError("GSPI recomputed on resume")

    monkeypatch.setattr(ev, "gspi_judgement", no_gspi)
    Uniform.calls = 0
    model = {f"stim_0000{i}": Judgement.from_json(g) for i, g in enumerate(gspi)}
    csv = write_human_csv(tmp_path / "people.csv", simulate_observers(model, n_subjects=4, seed=1),
                          comment="simulated from GSPI for a test")
    before = {p.name: p.read_bytes() for p in (out / "gspi").glob("*.json")}
    figures = capture_figure_text(monkeypatch)
    again = evaluate(data / "test", data / "fake_cues", out, humans=csv, n_boot=20, **gspi_settings())
    assert Uniform.calls == 0
    assert {p.name: p.read_bytes() for p in (out / "gspi").glob("*.json")} == before
    assert again["against_truth"]["gspi"] == table["against_truth"]["gspi"]
    hj = human_judgements(load_human_csv(csv))
    assert again["against_truth"]["humans"] == pytest.approx(ev._finite(score([hj[k] for k in model], targets)))
    assert again["humans"]["synthetic"] and again["humans"]["n_subjects"] == 4
    assert again["humans"]["label"] == "synthetic observers"
    assert (again["humans"]["n_responses"], again["humans"]["n_contradictory"]) == (8, 0)  # 4 subjects x 2 stimuli
    assert set(again["against_humans"]) == {"gspi", "cue1", "cue2", "cue3"}
    assert set(again["inter_subject"]) >= {"goal", "relation", "strength"}
    md = (out / "table1.md").read_text()
    assert "| Synthetic observers |" in md and "| inter-subject |" in md and "SYNTHETIC" in md
    assert "## Against synthetic observers" in md and "circular" in md
    assert "human" not in md.lower()
    # the figures written: scatter.png (x axis: the synthetic observers) and entropy.png (their box)
    assert set(figures) == {"scatter.png", "entropy.png"}
    assert "synthetic observers" in figures["scatter.png"] and "Synthetic observers" in figures["entropy.png"]
    assert not [t for texts in figures.values() for t in texts if "human" in t.lower()]

    # the same responses without the SYNTHETIC line are taken for people's, and called humans
    real = tmp_path / "real.csv"
    real.write_text("".join(line for line in csv.read_text().splitlines(True) if not line.startswith("#")))
    figures.clear()
    third = evaluate(data / "test", data / "fake_cues", out, humans=real, n_boot=20, **gspi_settings())
    assert not third["humans"]["synthetic"] and third["humans"]["label"] == "humans"
    md = (out / "table1.md").read_text()
    assert "| Humans |" in md and "## Against humans" in md and "synthetic" not in md.lower()
    assert "humans" in figures["scatter.png"] and "Humans" in figures["entropy.png"]
    assert not [t for texts in figures.values() for t in texts if "synthetic" in t.lower()]


def test_interrupted_evaluation_redoes_only_the_missing_stimulus(data, tmp_path, fake_cues, monkeypatch):
    out = tmp_path / "evaluation"
    evaluate(data / "test", data / "fake_cues", out, **gspi_settings(data / "cache"))
    first = json.loads((out / "gspi" / "stim_00001.json").read_text())
    (out / "gspi" / "stim_00001.json").write_text('{"goal_pr')  # cut short by a kill
    calls = []
    real = ev.gspi_judgement

    def counting(path, settings):
        calls.append(path)
        return real(path, settings)

    monkeypatch.setattr(ev, "gspi_judgement", counting)
    evaluate(data / "test", data / "fake_cues", out, **gspi_settings(data / "cache"))
    assert [p.endswith("stim_00001.npz") for p in calls] == [True]
    again = json.loads((out / "gspi" / "stim_00001.json").read_text())
    assert {k: v for k, v in again.items() if k != "seconds"} == {k: v for k, v in first.items() if k != "seconds"}


def test_gspi_on_a_dask_cluster_matches_the_local_run(data, tmp_path, fake_cues):
    from distributed import LocalCluster

    local = evaluate(data / "test", data / "fake_cues", tmp_path / "local", **gspi_settings(data / "cache"))
    with LocalCluster(n_workers=1, threads_per_worker=1, processes=False, dashboard_address=None) as cluster:
        remote = evaluate(data / "test", data / "fake_cues", tmp_path / "dask", scheduler=cluster.scheduler_address,
                          **gspi_settings(data / "cache"))
    assert remote["against_truth"] == local["against_truth"]
    for i in range(2):
        a, b = (json.loads((tmp_path / d / "gspi" / f"stim_0000{i}.json").read_text()) for d in ("local", "dask"))
        assert a["goal_probs"] == b["goal_probs"] and a["comparison_probs"] == b["comparison_probs"]


def test_cli_evaluate_with_real_cue_models(data, tmp_path, capsys):
    """The real ``flatland train-cues`` models through ``flatland evaluate``."""
    cues = tmp_path / "cues"
    assert main(["train-cues", "--train", str(data / "train"), "--out", str(cues), "--epochs", "2"]) == 0
    capsys.readouterr()
    code = main(["evaluate", "--test", str(data / "test"), "--cues", str(cues), "--out", str(tmp_path / "e"),
                 "--simulations", "4", "--depth", "2", "--workers", "1", "--cache-dir", str(data / "cache")])
    captured = capsys.readouterr()
    assert code == 0, captured.err
    assert "| GSPI |" in captured.out and "| Cue-3 |" in captured.out
    table = json.loads((tmp_path / "e" / "table1.json").read_text())
    assert set(table["against_truth"]) == {"gspi", "cue1", "cue2", "cue3"}


# -- bad input -------------------------------------------------------------------------------------------------

def _one_line_error(capsys, argv) -> str:
    code = main(argv)
    err = capsys.readouterr().err
    assert code == 2, err
    lines = err.strip().splitlines()
    assert len(lines) == 1 and "Traceback" not in err, err
    return lines[0]


def test_cli_bad_inputs_one_line_exit_2(data, tmp_path, capsys, monkeypatch):
    test, fake = str(data / "test"), str(data / "fake_cues")
    run = ["--simulations", "4", "--depth", "2", "--workers", "1", "--out", str(tmp_path / "o")]
    (tmp_path / "empty").mkdir()
    assert "no such folder of test stimuli" in _one_line_error(
        capsys, ["evaluate", "--test", str(tmp_path / "nope"), "--cues", fake, *run])
    assert "no test stimuli (stim_*.npz)" in _one_line_error(
        capsys, ["evaluate", "--test", str(tmp_path / "empty"), "--cues", fake, *run])
    assert "no such folder of cue models" in _one_line_error(
        capsys, ["evaluate", "--test", test, "--cues", str(tmp_path / "nope"), *run])
    assert "cues.json" in _one_line_error(  # the real loader: not a cue-model folder
        capsys, ["evaluate", "--test", test, "--cues", str(tmp_path / "empty"), *run])
    bare = tmp_path / "bare"
    bare.mkdir()
    assert main(["simulate", "--out", str(tmp_path / "sim"), "--duration", "0.5", "--policy", "random"]) == 0
    shutil.move(tmp_path / "sim" / "stimulus.npz", bare / "stim_00000.npz")
    capsys.readouterr()
    assert "no generator ground truth" in _one_line_error(
        capsys, ["evaluate", "--test", str(bare), "--cues", fake, *run])

    import flatland_ppl.evaluation.cues

    monkeypatch.setattr(flatland_ppl.evaluation.cues, "load_cue_models", fake_cue_models)
    # overlap with the training set: the same files, a copy, the same generator seed and index
    assert "stim_00000.npz was used to train the cue models" in _one_line_error(
        capsys, ["evaluate", "--test", str(data / "train"), "--cues", fake, *run])
    copy = tmp_path / "copy"
    copy.mkdir()
    shutil.copy(data / "train" / "stim_00002.npz", copy / "stim_00007.npz")
    assert "same content as training stimulus" in _one_line_error(
        capsys, ["evaluate", "--test", str(copy), "--cues", fake, *run])
    generate(tmp_path / "regen", n=1, seed=12, config=GeneratorConfig(duration=0.3, simulations=4), workers=1,
             progress=False)
    assert "same seed 12 and index 0" in _one_line_error(
        capsys, ["evaluate", "--test", str(tmp_path / "regen"), "--cues", fake, *run])

    bad = tmp_path / "people.csv"
    bad.write_text("stimulus,subject,agent\n")
    assert "missing column 'goals'" in _one_line_error(
        capsys, ["evaluate", "--test", test, "--cues", fake, "--humans", str(bad), *run])
    other = tmp_path / "other.csv"
    other.write_text("stimulus,subject,agent,goals,relationship,strength\nstim_09999,p1,0,help,friendly,1\n"
                     "stim_09999,p1,1,help,friendly,-1\n")
    assert "rate none of the 2 test stimuli" in _one_line_error(
        capsys, ["evaluate", "--test", test, "--cues", fake, "--humans", str(other), *run])
    assert "no such model file" in _one_line_error(
        capsys, ["evaluate", "--test", test, "--cues", fake, "--model", str(tmp_path / "m.py"), *run])

    # an output folder holding other results is refused, and left as it was
    gspi = tmp_path / "o" / "gspi"
    gspi.mkdir(parents=True)
    (gspi / "stim_00000.json").write_text(json.dumps({"sha256": "another file", "goal_probs": []}))
    assert "was computed for another stimulus" in _one_line_error(
        capsys, ["evaluate", "--test", test, "--cues", fake, *run])
    (gspi / "stim_00000.json").unlink()
    (gspi / "batch.json").write_text(json.dumps({"beta": 1.0}))
    assert "other settings" in _one_line_error(capsys, ["evaluate", "--test", test, "--cues", fake, *run])
    assert sorted(p.name for p in gspi.iterdir()) == ["batch.json"]
    assert json.loads((gspi / "batch.json").read_text()) == {"beta": 1.0}
