"""benchmarks/mutation.py --rescore (issue #18): the equivalents file applied again to the verdicts a run saved —
an argued survivor leaves the denominator, a withdrawn argument puts it back, and the kills are the tool's."""

import json
import sys
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT / "benchmarks"))

import mutation  # noqa: E402

MODULE = "flatland_ppl/agents/planner/potentials.py"


def _record(number, before, after, why=None):
    record = {"mutant": f"flatland_ppl.agents.planner.potentials.x_f__mutmut_{number}", "function": "f",
              "status": "survived", "diff": f"@@ -1 +1 @@\n-    {before}\n+    {after}"}
    return {**record, "why": why} if why else record


def test_rescore_moves_argued_survivors_out_of_the_denominator_and_withdrawn_ones_back(tmp_path, monkeypatch):
    saved = {"tool": "mutmut 3.10.0", "children": 2, "modules": {"potentials": {
        "total": 10, "killed": 6, "not_checked": 1, "equivalent": 1, "surviving": 2, "score": 6 / 8,
        "surviving_mutants": [_record(3, "a = 1", "a = 2"), _record(1, "b = 1", "b = 2")],
        "equivalent_mutants": [_record(2, "c = 1", "c = 2", why="old argument")]}}}
    equivalents = tmp_path / "equivalent.json"
    equivalents.write_text(json.dumps({"mutants": [
        {"module": MODULE, "function": "f", "before": "a = 1", "after": "a = 2", "why": "a is never read"}]}))
    monkeypatch.setattr(mutation, "EQUIVALENT", equivalents)
    monkeypatch.setattr(mutation.results_io, "load_result", lambda name: saved)
    written = {}
    monkeypatch.setattr(mutation, "save", lambda name, m, took, version, children: written.update(
        {name: (m, took, version, children)}))
    monkeypatch.setattr(mutation, "WORK", tmp_path / "work")

    assert mutation.main(["--rescore", "--only", "potentials", "summary"]) == 0  # summary: nothing saved, skipped

    m, took, version, children = written["potentials"]
    assert set(written) == {"potentials"} and took == 0.0 and version == "mutmut 3.10.0" and children == 2
    assert [r["mutant"][-1] for r in m["surviving_mutants"]] == ["1", "2"]  # the withdrawn one is back, in order
    assert "why" not in m["surviving_mutants"][1]
    assert [(r["mutant"][-1], r["why"]) for r in m["equivalent_mutants"]] == [("3", "a is never read")]
    assert (m["killed"], m["surviving"], m["equivalent"]) == (6, 2, 1)
    assert m["score"] == 6 / (10 - 1 - 1)
