"""A few hundred fuzzed inputs through the loaders (issue #15; benchmarks/fuzz.py runs the full counts): no
traceback, no hang, every rejection one line naming its file, every accepted input valid."""

import importlib.util
from pathlib import Path

import numpy as np

SPEC = importlib.util.spec_from_file_location("fuzz", Path(__file__).resolve().parent.parent / "benchmarks" / "fuzz.py")
fuzz = importlib.util.module_from_spec(SPEC)
SPEC.loader.exec_module(fuzz)


def test_fuzzed_inputs_get_one_line_errors_naming_their_file(tmp_path, monkeypatch):
    monkeypatch.setenv("FLATLAND_MODEL_TIMEOUT", "3")
    result = fuzz.fuzz({"stimulus": 200, "stream": 60, "model": 8, "csv": 60, "import": 60}, seed=2026, work=tmp_path,
                       progress=False)
    for kind, tally in result.items():
        assert tally["uncaught"] == tally["unnamed"] == tally["hang"] == 0, (kind, tally["examples"])
        assert tally["rejected"] > 0  # the mutations do break files
    assert result["stimulus"]["accepted"] > 0  # and some leave a valid one


def test_the_mutator_is_seeded(tmp_path):
    base = tmp_path / "base.py"
    base.write_text("x = 1.5\n\ndef model(likelihood):\n    return 2\n")
    a = fuzz.model_case(base, tmp_path / "a.py", np.random.default_rng(4)).read_text()
    b = fuzz.model_case(base, tmp_path / "b.py", np.random.default_rng(4)).read_text()
    assert a == b and a != base.read_text()
