"""Model files: what they declare (strengths, alphas, the observer), and every broken one against its message."""

import textwrap

import pytest

from flatland_ppl.errors import ModelError
from flatland_ppl.gspi.model_file import DEFAULT_MODEL, load_model_file
from flatland_ppl.gspi.run import run_exact
from flatland_ppl.settings import Execution, Observer, SearchBudget

HEAD = "import numpyro, numpyro.distributions as dist, jax.numpy as jnp\n"
GRID = "STRENGTHS = (20.0, 45.0)\nALPHAS = (0.0, 1.0)\n"
MODEL = textwrap.dedent('''
    E = {"enumerate": "parallel"}
    def model(likelihood):
        g, f, a = [], [], []
        for name in likelihood.agent_names:
            g.append(numpyro.sample(f"goal_{name}", dist.Categorical(probs=jnp.ones(likelihood.n_goals) / 10), infer=E))
            f.append(numpyro.sample(f"strength_{name}", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E))
            a.append(numpyro.sample(f"alpha_{name}", dist.Categorical(probs=jnp.array([0.5, 0.5])), infer=E))
        numpyro.factor("trajectory", likelihood(g, f, a))
    ''')


def write(tmp_path, text, name="m.py"):
    path = tmp_path / name
    path.write_text(text)
    return path


def test_the_default_model_file_is_the_robust_one_and_the_papers_stays():
    mf = load_model_file()
    assert mf.path == DEFAULT_MODEL and DEFAULT_MODEL.name == "gspi_robust.py" and DEFAULT_MODEL.parent.name == "models"
    assert mf.strengths == (20.0, 30.0, 45.0) and mf.alphas == (-1.0, 0.0, 1.0) and not mf.continuous
    assert mf.observer.normalised and mf.observer.own_weight_when_social > 0
    assert set(mf.noise) >= {"beta", "action_temperature", "lapse"}
    paper = load_model_file(DEFAULT_MODEL.parent / "gspi.py")
    assert paper.observer == Observer() and paper.noise == {}  # the paper's observer, for exact reproduction


def test_the_observer_is_declared_by_an_object_or_by_constants(tmp_path):
    declared = load_model_file(write(tmp_path, HEAD + "from flatland_ppl import Observer\n" + GRID + MODEL +
                                     "OBSERVER = Observer(beta=5.0, lapse=0.2)\n", "a.py"))
    assert declared.observer == Observer(beta=5.0, lapse=0.2)
    legacy = load_model_file(write(tmp_path, HEAD + GRID + MODEL + "BETA = 7\nACTION_TEMPERATURE = 0.3\n", "b.py"))
    assert legacy.observer == Observer(beta=7.0, action_temperature=0.3)
    assert load_model_file(write(tmp_path, HEAD + GRID + MODEL, "c.py")).observer == Observer()


BROKEN = {
    "syntax": ("def model(:\n", r"m.py:2: syntax error"),  # line 1 is HEAD
    "no_model": (GRID, "must define a function model"),
    "no_strengths": ("ALPHAS = (0.0,)\ndef model(l):\n    pass\n", "must define STRENGTHS"),
    "both_strengths": (GRID + "STRENGTH_RANGE = (1.0, 2.0)\n" + MODEL, "either STRENGTHS"),
    "bad_range": ("STRENGTH_RANGE = (5.0, 2.0)\nALPHAS = (0.0,)\n" + MODEL, "needs lo < hi"),
    "negative_strength": ("STRENGTHS = (-1.0,)\nALPHAS = (0.0,)\n" + MODEL, "must be positive forces"),
    "strengths_not_numbers": ("STRENGTHS = ('a',)\nALPHAS = (0.0,)\n" + MODEL, "must be a tuple of numbers"),
    "raises": ("raise RuntimeError('boom')\n", "RuntimeError: boom"),
    "lapse": (GRID + MODEL + "LAPSE = 1.5\n", r"LAPSE = 1.5 must be in \[0, 1\)"),
    "beta": (GRID + MODEL + "BETA = 0\n", r"BETA = 0.0 must be > 0"),
    "temperature_text": (GRID + MODEL + "ACTION_TEMPERATURE = 'hot'\n", "ACTION_TEMPERATURE must be a number"),
    "observer_and_constants": (GRID + MODEL + "from flatland_ppl import Observer\nOBSERVER = Observer()\nLAPSE = 0.1\n",
                               "not both"),
    "observer_not_an_observer": (GRID + MODEL + "OBSERVER = {'beta': 2}\n", "OBSERVER must be a flatland_ppl.Observer"),
}


@pytest.mark.parametrize("case", sorted(BROKEN))
def test_broken_model_files_are_refused_with_a_one_line_message(case, tmp_path):
    text, message = BROKEN[case]
    path = write(tmp_path, HEAD + text)
    with pytest.raises(ModelError, match=message) as err:
        load_model_file(path)
    assert "\n" not in str(err.value) and str(path) in str(err.value)


def test_missing_and_non_python_files(tmp_path):
    with pytest.raises(ModelError, match="no such model file"):
        load_model_file(tmp_path / "nope.py")
    with pytest.raises(ModelError, match="a model file is a Python file"):
        load_model_file(write(tmp_path, "x", "m.txt"))


SITES = {
    "unmarked": ('''
        def model(likelihood):
            numpyro.sample("goal_orange", dist.Categorical(probs=jnp.ones(10) / 10))
        ''', "not marked for enumeration"),
    "continuous": ('''
        def model(likelihood):
            numpyro.sample("strength_orange", dist.LogNormal(3.0, 0.5), infer={"enumerate": "parallel"})
        ''', "is not discrete"),
    "wrong_sites": ('''
        def model(likelihood):
            numpyro.sample("g", dist.Categorical(probs=jnp.ones(10) / 10), infer={"enumerate": "parallel"})
        ''', "GSPI expects exactly"),
    "goal_count": (MODEL.replace("jnp.ones(likelihood.n_goals) / 10", "jnp.ones(4) / 4"), "indexes a grid of 10"),
}


@pytest.mark.parametrize("case", sorted(SITES))
def test_sites_that_break_the_gspi_contract_are_refused_before_planning(case, tiny_stimulus, tmp_path):
    text, message = SITES[case]
    path = write(tmp_path, HEAD + GRID + textwrap.dedent(text))

    def no_planning(*args, **kwargs):
        raise AssertionError("the tables were computed before the model file was checked")

    import flatland_ppl.gspi.tables as tables

    original, tables._compute = tables._compute, no_planning  # with one worker nothing is computed ahead
    try:
        with pytest.raises(ModelError, match=message):
            run_exact(tiny_stimulus, path, budget=SearchBudget(simulations=2, depth=1),
                      execution=Execution(workers=1, progress=False))
    finally:
        tables._compute = original
