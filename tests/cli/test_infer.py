"""``flatland infer`` with tiny settings: each method's outputs, the observer flags, and bad input (one line,
exit status 2)."""

import json

import pytest
import xarray as xr

from flatland_ppl.cli import main
from flatland_ppl.physics.stimulus import load_stimulus
from flatland_ppl.physics.stream import write_stream

TINY = ["--simulations", "6", "--depth", "2", "--workers", "1"]


def test_cli_infer_tiny(tiny_stimulus_path, tmp_path, capsys):
    out = tmp_path / "out"
    assert main(["infer", str(tiny_stimulus_path), "--out", str(out), *TINY, "--draws", "200"]) == 0
    printed = capsys.readouterr().out
    assert "goal '" in printed and "log evidence" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["schema"] == "flatland-gspi-summary/1"
    from flatland_ppl.gspi.model_file import load_model_file

    assert summary["observer"] == load_model_file().observer.to_dict()
    assert set(summary["observer_posterior"]) >= {"beta", "action_temperature", "lapse"}
    assert summary["budget"] == {"simulations": 6, "depth": 2, "stride": 1, "seed": 0}
    for agent in summary["agents"].values():
        assert len(agent["goal_probs"]) == 12 and sum(agent["goal_probs"].values()) == pytest.approx(1.0)
    assert sum(summary["relationship"].values()) == pytest.approx(1.0)
    assert len(summary["timeline"]["times"]) == 6
    tree = xr.open_datatree(out / "posterior.nc")
    assert {"posterior", "prior", "log_likelihood", "probabilities"} <= set(tree.children)
    assert tree["probabilities"]["goal_label_prob"].dims == ("agent", "goal_label")
    assert tree["probabilities"].attrs["exact"] == 1
    assert tree["posterior"]["strength_orange"].shape == (4, 50)  # 200 independent draws in 4 chains
    assert tree["posterior"].attrs["observer_beta"] == 20.0 and tree["posterior"].attrs["budget_simulations"] == 6
    for png in ("posterior.png", "timeline.png"):
        assert (out / png).stat().st_size > 0
    # a second run reuses the cached tables
    assert len(list((out / "cache").glob("tables_*.npz"))) == 1


def test_observer_flags_override_the_model_file(tiny_stimulus_path, tmp_path):
    runs = {}
    for name, flags in (("default", []), ("vague", ["--beta", "2", "--lapse", "0.3"])):
        out = tmp_path / name
        assert main(["infer", str(tiny_stimulus_path), "--out", str(out), *TINY, "--draws", "50",
                     "--model", "models/gspi.py", *flags]) == 0
        runs[name] = json.loads((out / "summary.json").read_text())
    assert runs["vague"]["observer"]["beta"] == 2.0 and runs["vague"]["observer"]["lapse"] == 0.3
    assert runs["vague"]["observer"]["action_temperature"] == 0.05  # unset flags keep the model file's
    # a vaguer observer explains the same motion with less sharply peaked beliefs
    top = {k: max(max(a["goal_probs"].values()) for a in r["agents"].values()) for k, r in runs.items()}
    assert top["vague"] < top["default"]


@pytest.mark.parametrize("args, message", [
    (["--model", "nope.py"], "no such model file"),
    (["--model", "models/README.txt"], "no such model file"),
    (["--method", "is"], "--method is samples continuous strengths, but this model file has a strength grid"),
])
def test_infer_bad_options(args, message, tiny_stimulus_path, tmp_path, capsys):
    assert main(["infer", str(tiny_stimulus_path), "--out", str(tmp_path / "o"), *args]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and message in err[0]


@pytest.mark.parametrize("args, message", [
    (["--beta", "0"], "must be positive"),
    (["--lapse", "1"], "must be in [0, 1)"),
    (["--own-weight-when-social", "-1"], "must be >= 0"),
])
def test_observer_flags_are_checked(args, message, tiny_stimulus_path, tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(["infer", str(tiny_stimulus_path), "--out", str(tmp_path), *args])
    assert err.value.code == 2 and message in capsys.readouterr().err


def test_cli_smc_writes_online_and_offline_outputs(tiny_stimulus_path, tmp_path, capsys):
    out = tmp_path / "smc"
    assert main(["infer", str(tiny_stimulus_path), "--method", "smc", "--out", str(out), "--particles", "3000", "--simulations", "6",
                 "--depth", "2", "--workers", "1"]) == 0
    printed = capsys.readouterr().out
    assert "steps/s" in printed and "log evidence: SMC" in printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["method"] == "smc" and len(summary["smc"]["ess"]) == load_stimulus(tiny_stimulus_path).n_decisions
    # the default model's 518,400 hypotheses: the SMC estimate's sd is about 0.23 nats with 3000 particles here
    assert abs(summary["log_evidence"] - summary["offline"]["log_evidence"]) < 1.0
    for name in ("posterior.nc", "posterior.png", "timeline.png", "smc_diagnostics.png"):
        assert (out / name).stat().st_size > 0
    import arviz as az

    dt = az.from_netcdf(out / "posterior.nc")
    ess = round(1 / float((dt["sample_stats"]["weight"].values ** 2).sum()))
    assert dt["posterior"]["goal_orange"].sizes["chain"] * dt["posterior"]["goal_orange"].sizes["draw"] in (
        ess, ess - ess % 4) and "ess" in dt["sample_stats"] and "exact" in dt.children
    dt.close()
    # the tables the online run computed are the ones enumeration uses: a second run hits the cache
    assert len(list((out / "cache").glob("tables_*.npz"))) == 1
    assert main(["infer", str(tiny_stimulus_path), "--out", str(out), "--simulations", "6", "--depth", "2", "--workers", "1",
                 "--draws", "100"]) == 0
    enum = json.loads((out / "summary.json").read_text())
    assert enum["log_evidence"] == pytest.approx(summary["offline"]["log_evidence"], abs=1e-9)


@pytest.mark.parametrize("args, message", [
    (["--particles", "0"], "must be positive"),
    (["--ess-threshold", "2"], "must be in [0, 1]"),
    (["--resampler", "best"], "invalid choice"),
])
def test_cli_smc_bad_options(args, message, tiny_stimulus_path, tmp_path, capsys):
    with pytest.raises(SystemExit) as err:
        main(["infer", str(tiny_stimulus_path), "--method", "smc", "--out", str(tmp_path), *args])
    assert err.value.code == 2
    assert message in capsys.readouterr().err


def test_cli_enum_refuses_a_stream_file(tiny_stimulus_path, tmp_path, capsys):
    path = write_stream(tmp_path / "s.jsonl", load_stimulus(tiny_stimulus_path))
    assert main(["infer", str(path), "--out", str(tmp_path / "o")]) == 2
    assert "a stream file is read by --method smc" in capsys.readouterr().err


def test_infer_starts_its_tables_before_the_libraries_only_later_steps_need(tiny_stimulus_path, tmp_path):
    """What ``flatland infer`` (enumeration) has imported when it hands its tables to the workers: not the SMC
    library (blackjax, optax), the planner's scipy (the workers build the maps), the plotting libraries or the
    output writers (the warm-up thread imports those during the tables; stopped here)."""
    import subprocess
    import sys

    code = f"""
import json, sys
import flatland_ppl.gspi.tables as T
import flatland_ppl.results.ahead as A
LATER = ("blackjax", "optax", "scipy.ndimage", "scipy.sparse.csgraph", "matplotlib", "arviz_plots",
         "flatland_ppl.results.outputs", "flatland_ppl.results.plots")
class Stop(Exception):
    pass
def tables_ahead(self, *args, **kwargs):
    with open("imported.json", "w") as fh:  # --quiet silences stdout
        json.dump(sorted(m for m in LATER if m in sys.modules), fh)
    raise Stop
T.TablesAhead.__init__ = tables_ahead
A.OutputsAhead.__init__ = lambda self, *args, **kwargs: None
from flatland_ppl.cli import main
try:
    main(["infer", {str(tiny_stimulus_path)!r}, "--out", {str(tmp_path / "out")!r}, "--quiet", "--workers", "1"])
except Stop:
    pass
"""
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path)
    assert done.returncode == 0, done.stderr[-2000:]
    assert json.loads((tmp_path / "imported.json").read_text()) == []
