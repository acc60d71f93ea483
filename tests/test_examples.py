"""Every example runs with tiny settings (as a user would run it, in a subprocess)."""

import subprocess
import sys
from pathlib import Path

EXAMPLES = Path(__file__).resolve().parent.parent / "examples"


def run(script, *args, cwd=None):
    done = subprocess.run([sys.executable, str(EXAMPLES / script), *map(str, args)], capture_output=True, text=True,
                          cwd=cwd, timeout=900)
    assert done.returncode == 0, done.stderr[-2000:]
    return done.stdout


def test_every_example_has_a_test():
    tested = {"online_smc.py", "custom_prior.py", "synthetic_humans.py", "continuous_strength.py",
              "environment_policy.py", "import_chase.py", "compare_models.py", "arviz_gallery.py"}
    assert {p.name for p in EXAMPLES.glob("*.py")} <= tested


def test_online_smc(tmp_path):
    out = run("online_smc.py", "--duration", "1", "--particles", "300", "--simulations", "4", "--depth", "2",
              "--workers", "1", cwd=tmp_path)
    assert "t =  1.0 s" in out and "log evidence SMC" in out


def test_custom_prior(tmp_path):
    out = run("custom_prior.py", "--out", tmp_path, "--duration", "0.6", "--simulations", "4", "--depth", "2",
              "--workers", "1")
    assert "gspi.py" in out and "rare_hindering.py" in out
    assert (tmp_path / "rare_hindering.py").exists()


def test_synthetic_humans(tmp_path):
    import json

    from flatland_ppl.evaluation.humans import load_human_csv

    gspi = tmp_path / "gspi"
    gspi.mkdir()
    for k in range(3):
        goal = [[1.0 if i == k else 0.0 for i in range(12)], [1 / 12] * 12]
        (gspi / f"stim_{k:05d}.json").write_text(json.dumps(
            {"goal_probs": goal, "relationship_probs": [0.2, 0.5, 0.3], "comparison_probs": [0.6, 0.3, 0.1]}))
    out = run("synthetic_humans.py", "--gspi", gspi, "--out", tmp_path / "h.csv", "--subjects", "4")
    assert "3 stimuli x 4 simulated subjects" in out
    assert load_human_csv(tmp_path / "h.csv").synthetic


def test_shipped_synthetic_file_is_valid_and_labelled():
    from flatland_ppl.evaluation.humans import inter_subject_correlations, load_human_csv

    responses = load_human_csv(EXAMPLES / "data" / "synthetic_humans.csv")
    assert responses.synthetic and len(responses.subjects) >= 10 and len(responses.stimuli) >= 30
    isc = inter_subject_correlations(responses, n_boot=50, seed=0)
    assert 0.5 < isc["goals"]["mean"] <= 1.0


def test_continuous_strength(tmp_path):
    out = run("continuous_strength.py", "--duration", "0.5", "--particles", "100", "--lattice-levels", "3",
              "--simulations", "4", "--depth", "2", "--workers", "1", "--cache", tmp_path)
    assert "true strengths" in out and "is (adaptive)" in out and "smc" in out and "Pareto k" in out


def test_environment_policy(tmp_path):
    from flatland_ppl.physics.stimulus import load_stimulus

    out = run("environment_policy.py", "--out", tmp_path, "--steps", "6", "--simulations", "4", "--depth", "2",
              "--workers", "1")
    assert "Eq. 1 returns: orange" in out and "orange: GSPI reads" in out and "purple: GSPI reads" in out
    stim = load_stimulus(tmp_path / "chase.npz")
    assert stim.actions.shape == (6, 2)
    assert stim.ground_truth["outcomes"]["goal_labels"] == ["approach purple", "self → red"]


def test_import_chase(tmp_path):
    from flatland_ppl.physics.stimulus import load_stimulus

    out = run("import_chase.py", "--out", tmp_path, "--duration", "3", "--fps", "12")
    assert "polygon -> circle of equal area" in out and "finite differences" in out
    assert load_stimulus(tmp_path / "chase.npz").n_frames == 87  # 2.99 s recorded: 29 whole decision steps


def test_compare_models(tmp_path):
    out = run("compare_models.py", "--out", tmp_path, "--duration", "0.6", "--agent-simulations", "8",
              "--simulations", "4", "--depth", "2", "--draws", "100", "--workers", "1")
    assert "log p(x)" in out and "Bayes factor" in out and (tmp_path / "comparison" / "compare.json").exists()


def test_arviz_gallery(tmp_path):
    out = run("arviz_gallery.py", "--out", tmp_path, "--duration", "0.6", "--agent-simulations", "8",
              "--simulations", "4", "--depth", "2", "--draws", "100", "--workers", "1")
    for name in ("summary.txt", "plot_dist.png", "plot_forest.png", "plot_prior_posterior.png", "compare.txt",
                 "plot_compare.png"):
        assert (tmp_path / name).stat().st_size > 0, name
    assert "goal_orange[" in (tmp_path / "summary.txt").read_text() and "wrote" in out
