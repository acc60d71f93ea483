"""Every defect issue #15 lists, reproduced (``benchmarks/defects.py``, which also runs each case against the code
before the fixes, where they fail): here each case must be refused on one line naming its input, without a
traceback, a hang, a warning or an exit status 0."""

from __future__ import annotations

import contextlib
import importlib.util
import io
import sys
import traceback
from pathlib import Path

import pytest

SPEC = importlib.util.spec_from_file_location("defects", Path(__file__).resolve().parent.parent / "benchmarks"
                                              / "defects.py")
defects = importlib.util.module_from_spec(SPEC)
sys.modules["defects"] = defects  # its dataclasses look their module up
SPEC.loader.exec_module(defects)


def run_in_process(snippet: str) -> tuple[int, str]:
    """(exit status, stderr) of the snippet as the command line would end (in this process: quicker)."""
    err = io.StringIO()
    code = 0
    with contextlib.redirect_stderr(err):
        try:
            exec(compile(defects.wrapped(snippet), "<defect>", "exec"), {"__name__": "__defect__"})
        except SystemExit as done:
            code = done.code if isinstance(done.code, int) else 1
            if not isinstance(done.code, int) and done.code is not None:
                print(done.code, file=err)
        except BaseException:  # noqa: BLE001 (a traceback is what the case must not give)
            traceback.print_exc(file=err)
            code = 1
    return code, err.getvalue()


@pytest.mark.parametrize("case", defects.CASES, ids=[f"{c.defect}-{c.name}" for c in defects.CASES])
def test_every_defect_of_issue_15_is_refused(case, tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    snippet, word = case.make(tmp_path)
    monkeypatch.setenv("FLATLAND_MODEL_TIMEOUT", "2" if word == "took longer" else "60")  # the loops, quickly
    code, stderr = run_in_process(snippet)
    assert defects.classify(code, stderr, word) == "refused", stderr[-2000:]


def test_the_classification_tells_a_defect_from_a_refusal():
    assert defects.classify(2, "x.npz: positions: frame 3: ...\n", "x.npz") == "refused"
    assert defects.classify(0, "", "x.npz") == "accepted"
    assert defects.classify(None, "", "x.npz").startswith("hang")
    assert defects.classify(1, "Traceback (most recent call last):\n  ...\nOverflowError: big\n", "x").startswith(
        "traceback: OverflowError")
    assert defects.classify(2, "a message without the file\n", "x.npz").startswith("wrong message")
    assert defects.classify(2, "RuntimeWarning: overflow\nx.npz: bad\n", "x.npz").startswith("wrong message")
