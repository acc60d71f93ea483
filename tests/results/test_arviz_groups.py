"""Posteriors ArviZ can use: every method's posterior.nc opened and given to az.summary, plot_dist, plot_forest,
plot_prior_posterior and az.compare; labels where a person reads them; honest sample sizes for weighted
methods; `flatland compare`; key frames drawn to scale."""

from __future__ import annotations

import json
from pathlib import Path

import arviz as az
import arviz_plots as azp
import matplotlib.pyplot as plt
import numpy as np
import pytest
import xarray as xr

from flatland_ppl.cli import main
from flatland_ppl.models import __file__ as models_init
from flatland_ppl.results.compare import step_loo
from flatland_ppl.results.datatree import labelled_draws, reported_labels, weighted_draw_count
from flatland_ppl.vocabulary import GENERIC_LABELS, RELATIONS

MODELS = Path(models_init).parent
TINY = ["--simulations", "6", "--depth", "2", "--workers", "1", "-q"]
METHODS = {
    "enum": ["--draws", "400"],
    "smc": ["--method", "smc", "--particles", "400"],
    "is": ["--model", str(MODELS / "gspi_continuous.py"), "--method", "is", "--particles", "256",
           "--lattice-levels", "3"],
    "continuous_smc": ["--model", str(MODELS / "gspi_continuous.py"), "--method", "smc", "--particles", "128",
                       "--lattice-levels", "3"],
}


@pytest.fixture(scope="module")
def runs(tiny_stimulus_path, tmp_path_factory):
    root = tmp_path_factory.mktemp("methods")
    for name, args in METHODS.items():
        assert main(["infer", str(tiny_stimulus_path), "--out", str(root / name), *TINY, *args]) == 0
    return root


@pytest.mark.parametrize("method", list(METHODS))
def test_every_method_opens_in_arviz_with_the_conventional_groups(runs, method):
    dt = xr.open_datatree(runs / method / "posterior.nc")
    groups = set(dt.children)
    assert {"posterior", "prior", "observed_data", "constant_data", "probabilities"} <= groups
    if method != "enum":
        assert "sample_stats" in groups and "log_weight" in dt["sample_stats"]
    assert "log_likelihood" in groups  # smc: from the offline enumeration of the same tables
    assert dt["log_likelihood"]["trajectory"].dims == ("chain", "draw", "step")
    assert not Path(dt["posterior"].attrs["model_file"]).is_absolute()

    table = az.summary(dt)
    labels = [f"goal_orange[{label}]" for label in GENERIC_LABELS]
    assert set(labels) <= set(table.index) and "relationship[adversarial]" in table.index
    # the mean of a label's indicator is its probability: the method's own answer, up to sampling error
    means = dt["posterior"]["goal_orange"].mean(("chain", "draw")).values
    n = dt["posterior"].sizes["draw"] * dt["posterior"].sizes["chain"]
    answer = dt["probabilities"]["goal_label_prob"].sel(agent="orange").values
    assert np.abs(means - answer).max() <= 4 / np.sqrt(n) + 0.02

    strengths = ["strength_orange", "strength_purple"]
    for plot in (lambda: azp.plot_dist(dt, var_names=strengths + ["goal_orange"], backend="matplotlib"),
                 lambda: azp.plot_forest(dt, backend="matplotlib"),
                 lambda: azp.plot_prior_posterior(dt, var_names=strengths + ["alpha_orange"], backend="matplotlib")):
        plot()
        plt.close("all")
    other = xr.open_datatree(runs / "enum" / "posterior.nc")
    compared = az.compare({"this": step_loo(dt), "enum": step_loo(other)})
    assert set(compared.index) == {"this", "enum"}


def test_the_default_plot_dist_and_rank_plot_draw(runs):
    dt = xr.open_datatree(runs / "enum" / "posterior.nc")
    assert dt["posterior"].sizes["chain"] == 4  # independent draws split into chains: r_hat and ranks can be read
    azp.plot_dist(dt, backend="matplotlib")
    azp.plot_rank(dt, var_names=["strength_orange"], backend="matplotlib")
    plt.close("all")


@pytest.mark.parametrize("method", ["is", "continuous_smc", "smc"])
def test_weighted_methods_have_as_many_draws_as_their_effective_sample_size(runs, method):
    dt = xr.open_datatree(runs / method / "posterior.nc")
    stats = dt["sample_stats"]
    w = stats["weight"].values
    weights_ess = 1.0 / np.sum(w ** 2)
    n = dt["posterior"].sizes["chain"] * dt["posterior"].sizes["draw"]
    assert abs(n - weights_ess) <= max(0.05 * weights_ess, 4)
    assert stats["particle_index"].shape == (dt["posterior"].sizes["chain"], dt["posterior"].sizes["draw"])
    if method == "is":  # independent proposals: ArviZ's ESS of the draws is the weights' ESS
        reported = float(az.ess(dt, var_names=["strength_orange"])["strength_orange"])
        assert abs(reported - stats.attrs["ess"]) <= 0.2 * stats.attrs["ess"]
    if method == "continuous_smc":  # SMC's particles repeat after resampling: ArviZ sees no more than the weights
        reported = float(az.ess(dt, var_names=["strength_orange"])["strength_orange"])
        assert 0.5 * stats.attrs["ess"] <= reported <= 1.2 * stats.attrs["ess"]


def test_a_weighted_sample_stands_for_as_many_draws_as_its_effective_sample_size():
    """1 / sum of the normalised weights squared, rounded: N for equal weights, 1 for one particle."""
    assert weighted_draw_count(np.zeros(8)) == 8
    assert weighted_draw_count(np.array([0.0] + [-np.inf] * 7)) == 1
    assert weighted_draw_count(np.log([0.4, 0.3, 0.2, 0.1]) - 3.0) == 3  # 1 / 0.3 = 3.33


def test_labels_of_a_hand_built_draw_set():
    """A neutral agent reports its personal goal; alpha > 0 is help, < 0 hinder; the pair's relationship
    follows the documented rule (adversarial if either hinders, else friendly if either helps)."""
    np.testing.assert_array_equal(reported_labels([3, 3, 3], [0.0, 1.0, -1.0], n_goals=10), [3, 10, 11])

    class Prepared:
        agent_names = ("a", "b")
        generic_labels = GENERIC_LABELS
        n_goals = 10

    draws = labelled_draws(Prepared, goals=[np.array([0, 4, 4]), np.array([8, 8, 1])],
                           strengths=[np.array([20.0, 30, 45]), np.array([45.0, 45, 20])],
                           alphas=[np.array([0.0, -1.0, 1.0]), np.array([0.0, 0.0, -1.0])])
    rel = draws["relationship"][0]
    assert [RELATIONS[k] for k in rel.argmax(axis=1)] == ["neutral", "adversarial", "adversarial"]
    goal_a = draws["goal_a"][0]
    assert [GENERIC_LABELS[k] for k in goal_a.argmax(axis=1)] == ["self → red", "hinder", "help"]
    assert [GENERIC_LABELS[k] for k in draws["goal_b"][0].argmax(axis=1)] == ["approach other", "approach other",
                                                                             "hinder"]


def test_flatland_compare_prints_evidence_and_bayes_factor(tiny_stimulus_path, tmp_path, capsys):
    for name in ("gspi", "gspi_friendly"):
        assert main(["infer", str(tiny_stimulus_path), "--model", str(MODELS / f"{name}.py"), "--out",
                     str(tmp_path / name), "--draws", "200", *TINY]) == 0
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "gspi"), str(tmp_path / "gspi_friendly"), "--out",
                 str(tmp_path / "cmp")]) == 0
    out = capsys.readouterr().out
    runs = json.loads((tmp_path / "cmp" / "compare.json").read_text())["runs"]
    evidence = {r["name"]: r["log_evidence"] for r in runs}
    summaries = {n: json.loads((tmp_path / n / "summary.json").read_text())["log_evidence"] for n in evidence}
    assert evidence == pytest.approx(summaries)
    best = max(evidence, key=evidence.get)
    assert {r["name"]: r["log_bayes_factor"] for r in runs}[best] == 0.0
    assert "log p(x)" in out and f"Bayes factor {best} :" in out and "az.compare" in out
    assert (tmp_path / "cmp" / "compare.png").stat().st_size > 0


def test_compare_refuses_runs_on_different_stimuli(tiny_stimulus_path, tmp_path, capsys):
    import shutil

    assert main(["infer", str(tiny_stimulus_path), "--out", str(tmp_path / "a"), "--draws", "100", *TINY]) == 0
    shutil.copytree(tmp_path / "a", tmp_path / "b")
    summary = json.loads((tmp_path / "b" / "summary.json").read_text())
    summary.update(stimulus="other.npz", stimulus_sha256="0" * 64)
    (tmp_path / "b" / "summary.json").write_text(json.dumps(summary))
    capsys.readouterr()
    assert main(["compare", str(tmp_path / "a"), str(tmp_path / "b"), "--out", str(tmp_path / "c")]) == 2
    err = capsys.readouterr().err.strip()
    assert "the runs are on different stimuli" in err and len(err.splitlines()) == 1


def test_key_frames_keep_their_aspect_ratio():
    from flatland_ppl.results.plots import _draw_keyframes

    fig, ax = plt.subplots(figsize=(11, 2))
    frames = np.zeros((6, 40, 40, 3), dtype=np.uint8)
    _draw_keyframes(fig, ax, frames, [0.5 * k for k in range(6)], 3.0)
    fig.canvas.draw()
    for image in ax.get_images():
        box = image.get_window_extent()
        assert box.width == pytest.approx(box.height, rel=0.02)
    plt.close(fig)
