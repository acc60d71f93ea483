"""Results that say when they were measured (issue #18): save_result records the commit, a content hash of the code
a benchmark measures and whether it had uncommitted changes; report.py marks a result stale when that code changed
(and only then); the paper's figures live in one data file; the README's figures are what the generator writes."""

import io
import json
import subprocess
import sys
import tokenize
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parent.parent
BENCHMARKS = ROOT / "benchmarks"
sys.path.insert(0, str(BENCHMARKS))

import fresh_clone  # noqa: E402
import readme_figures  # noqa: E402
import report  # noqa: E402
import results_io  # noqa: E402
import run_all  # noqa: E402


def git(repo: Path, *args: str) -> str:
    return subprocess.run(["git", "-C", str(repo), "-c", "user.name=t", "-c", "user.email=t@example.org", *args],
                          check=True, capture_output=True, text=True).stdout.strip()


@pytest.fixture
def repo(tmp_path, monkeypatch):
    """A checkout with a measured package (pkg/) and an unmeasured README; results go to its results/."""
    root = tmp_path / "checkout"
    (root / "pkg" / "sub").mkdir(parents=True)
    (root / "pkg" / "a.py").write_text("A = 1\n")
    (root / "pkg" / "sub" / "b.py").write_text("B = 2\n")
    (root / "README.md").write_text("readme\n")
    git(root, "init", "-q")
    git(root, "add", ".")
    git(root, "commit", "-q", "-m", "first")
    monkeypatch.setattr(results_io, "ROOT", root)
    monkeypatch.setattr(results_io, "RESULTS", root / "results")
    monkeypatch.setattr(report, "RESULTS", root / "results")
    return root


def save(name="bench", **extra):
    return json.loads(results_io.save_result(name, {"command": "benchmarks/bench.py --n 3", "value": 1.5, **extra},
                                             measures=["pkg/**"]).read_text())


def test_save_result_records_commit_code_hash_machine_and_command(repo):
    saved = save()
    p = saved["provenance"]
    assert saved["value"] == 1.5
    assert p["commit"] == git(repo, "rev-parse", "HEAD") and p["dirty"] is False and p["uncommitted"] == []
    assert p["code_hash"].startswith("sha256:") and p["files"] == 2 and p["measures"] == ["pkg/**"]
    assert p["command"] == ".venv/bin/python benchmarks/bench.py --n 3"
    assert p["machine"]["cores"] >= 1 and p["machine"]["python"] and p["date"][:2] == "20"
    assert results_io.state("bench").state == "fresh"


def test_a_measurement_of_uncommitted_code_says_so(repo):
    (repo / "README.md").write_text("changed, but not measured\n")
    assert save()["provenance"]["dirty"] is False
    (repo / "pkg" / "a.py").write_text("A = 3\n")
    (repo / "pkg" / "new.py").write_text("N = 0\n")
    p = save()["provenance"]
    assert p["dirty"] is True and p["uncommitted"] == ["pkg/a.py", "pkg/new.py"]
    assert p["commit"] == git(repo, "rev-parse", "HEAD")


def test_stale_when_a_measured_file_changes_fresh_when_only_others_do(repo):
    save()
    (repo / "README.md").write_text("a commit that touches only the README\n")
    git(repo, "commit", "-q", "-am", "readme")
    assert results_io.state("bench").state == "fresh"  # a new commit, the same code
    assert "Measured at" in report.when("bench")[1] and "STALE" not in report.when("bench")[1]
    (repo / "pkg" / "sub" / "b.py").write_text("B = 4\n")
    s = results_io.state("bench")
    assert s.state == "stale" and s.changed == ("pkg/sub/b.py",)
    word, line = report.when("bench")
    assert word == "**STALE**" and "pkg/sub/b.py" in line
    assert "rerun `.venv/bin/python benchmarks/bench.py --n 3`" in line
    (repo / "pkg" / "sub" / "b.py").write_text("B = 2\n")  # the content it measured again
    assert results_io.state("bench").state == "fresh"
    (repo / "pkg" / "added.py").write_text("")  # a new file of the measured code
    assert results_io.state("bench").state == "stale"


def test_results_saved_before_provenance_are_not_recorded(repo):
    (repo / "results").mkdir()
    (repo / "results" / "old.json").write_text(json.dumps({"command": "benchmarks/old.py", "value": 2}))
    assert results_io.state("old").state == "unrecorded" and results_io.state("absent").state == "missing"
    word, line = report.when("old")
    assert word == "not recorded" and "rerun `.venv/bin/python benchmarks/old.py`" in line
    rows = report.with_provenance("old", ["## Old", "", "text"])
    assert rows[0] == "## Old" and rows[2] == line and rows[-1] == "text"


def test_rewriting_paths_keeps_provenance_as_it_was(repo):
    (repo / "results").mkdir()
    results_io._write("old", {"command": "x", "path": str(repo / "pkg")})
    assert json.loads((repo / "results" / "old.json").read_text()) == {"command": "x", "path": "pkg"}


def test_every_benchmark_of_run_all_is_a_script_and_listed(capsys):
    for name, argv in run_all.BENCHMARKS.items():
        assert (BENCHMARKS / argv[0]).is_file(), name
    assert run_all.main(["--list", "--only", "render"]) == 0
    out = capsys.readouterr().out
    assert out.startswith("render ") and ".venv/bin/python benchmarks/bench_render.py --frames 300" in out


# -- the paper's figures: one cited data file ------------------------------------------------------------------------

def paper_groups() -> list[set[float]]:
    """Table 1's rows and columns (each a set of the paper's values) and the other correlations the paper gives."""
    figures = results_io.paper_figures()["figures"]
    models, truth = figures["table1_humans_vs_models"]["values"], figures["table1_humans_vs_truth"]["values"]
    rows = [{*row.values(), truth[j]} for j, row in models.items()]
    columns = [{models[j][m] for j in models} for m in next(iter(models.values()))] + [set(truth.values())]
    inter = [{v["r"] for v in figures["inter_subject"]["values"].values()}]
    return rows + columns + inter


def typed_paper_figures(source: str) -> list[int]:
    """Lines of ``source`` (Python) that type the paper's figures: a statement holding all of one of Table 1's rows
    or columns, or a figure of Table 1 on a line that speaks of the paper or humans."""
    groups = paper_groups()
    values = set().union(*groups)
    numbers, words, offenders = [], "", []
    for token in tokenize.generate_tokens(io.StringIO(source).readline):
        if token.type == tokenize.NUMBER:
            try:
                numbers.append((float(token.string), token.start[0]))
            except ValueError:
                pass
        elif token.type in (tokenize.NAME, tokenize.STRING, tokenize.COMMENT):
            words += " " + token.string.lower()
        if token.type in (tokenize.NEWLINE, tokenize.ENDMARKER):
            found = {v for v, _ in numbers if v in values}
            if any(g <= found for g in groups) or (found and any(w in words for w in ("paper", "human", "table 1"))):
                offenders.append(numbers[0][1])
            numbers, words = [], ""
    return offenders


def test_the_check_finds_the_paper_figures_typed_into_a_script():
    assert typed_paper_figures('PAPER_HUMANS_VS_TRUTH = {"goal": 0.73, "relation": 0.77, "strength": 0.71}\n') == [1]
    assert typed_paper_figures('x = {\n "goal": 0.84,\n "relation": 0.90, "strength": 0.75}\n') == [2]  # a column
    assert typed_paper_figures('TARGETS = {"relation accuracy": 0.90, "relation": 0.75}\n') == []


def test_the_paper_figures_are_typed_only_in_their_data_file():
    data = results_io.paper_figures()
    assert data["paper"]["cite"] == "Shu, Kryven, Ullman, Tenenbaum, CogSci 2020"
    assert all(f["cited"] and f["what"] for f in data["figures"].values())
    offenders = {p.name: typed_paper_figures(p.read_text()) for p in sorted(BENCHMARKS.glob("*.py"))}
    assert not {k: v for k, v in offenders.items() if v}, offenders


# -- the README's figures ------------------------------------------------------------------------------------------

def test_the_readme_figures_are_what_the_generator_writes():
    text = (ROOT / "README.md").read_text()
    found = readme_figures.regions(text)
    assert set(found) == set(readme_figures.FIGURES)
    for name, now in found.items():
        assert now == readme_figures.region_text(name), f"README.md figure {name}: run benchmarks/report.py"
    assert readme_figures.render(text) == text


def test_a_hand_edit_of_a_readme_figure_is_found():
    text = (ROOT / "README.md").read_text()
    name, now = next(iter(readme_figures.regions(text).items()))
    edited = text.replace(f"<!-- figure:{name} -->{now}", f"<!-- figure:{name} -->{now} (about 3 s)", 1)
    assert edited != text and readme_figures.render(edited) != edited


def test_a_readme_figure_carries_its_commit(repo):
    assert "commit not recorded" in readme_figures.grid_speed({"ratio": 1.06, "machine": "x86_64, 2 cores"})
    (repo / "results").mkdir()
    results_io.save_result("grid_speed", {"ratio": 1.064, "command": "benchmarks/bench_grid.py"}, measures=["pkg/**"])
    text = readme_figures.region_text("grid_speed")
    assert text.startswith("1.06 × ") and f"measured at `{git(repo, 'rev-parse', '--short=7', 'HEAD')}`" in text
    assert readme_figures.region_text("fresh_clone").count("not measured yet") == 1  # no fresh_clone.json there


def test_fresh_clone_counts_the_tests_and_its_readme_figure():
    counts = fresh_clone.pytest_counts("....\n717 passed, 3 skipped, 2 deselected in 449.12s (0:07:29)\n")
    assert counts == {"passed": 717, "skipped": 3, "deselected": 2, "errors": 0}
    assert fresh_clone.pytest_counts("1 failed, 5 passed, 1 error in 3.0s")["errors"] == 1
    text = readme_figures.fresh_clone({"commit": "abc1234", "demo_seconds": 53.2, "test_seconds": 449.1,
                                       "tests": counts, "pip_cache_warm": True, "machine": "x86_64, 2 cores",
                                       "provenance": {"commit": "abc1234" + "0" * 33, "date": "2026-12-15T10:00"}})
    assert text == ("On a fresh clone of abc1234 it took 53 s on 2 cores, set-up and the C build included (pip's "
                    "cache warm); `make test` took 7 min 29 s there (717 passed, 3 skipped) "
                    "(`benchmarks/fresh_clone.py`, measured at `abc1234`, 2026-12-15).")


def test_a_work_folder_left_by_other_code_is_set_aside_and_begun_again(repo, monkeypatch):
    """What a benchmark resumes from was computed by the code it measures: the package (and the files of ``also``)
    as they are now; a folder of other code, or of no recorded code, is moved to <folder>.stale, not reused."""
    monkeypatch.setattr(results_io, "PACKAGE", ("pkg/**",))
    (repo / "bench.py").write_text("X = 1\n")
    work = repo / "work" / "w"
    assert results_io.current_work(work, also=("bench.py",)) == work
    (work / "row.json").write_text("{}")
    results_io.current_work(work, also=("bench.py",))  # the same code: resumed
    assert (work / "row.json").exists()
    (repo / "README.md").write_text("changed\n")  # code it does not measure
    results_io.current_work(work, also=("bench.py",))
    assert (work / "row.json").exists()
    (repo / "bench.py").write_text("X = 2\n")  # its own script changed
    results_io.current_work(work, also=("bench.py",))
    assert sorted(p.name for p in work.iterdir()) == ["code.json"]
    assert (repo / "work" / "w.stale" / "row.json").exists()
    (work / "row2.json").write_text("{}")
    (repo / "pkg" / "a.py").write_text("A = 3\n")  # the package changed: set aside, replacing the older one
    results_io.current_work(work, also=("bench.py",))
    assert sorted(p.name for p in (repo / "work" / "w.stale").iterdir()) == ["code.json", "row2.json"]
    assert sorted(p.name for p in work.iterdir()) == ["code.json"]
    legacy = repo / "work" / "old"
    legacy.mkdir()
    (legacy / "row.json").write_text("{}")  # from before folders recorded their code
    results_io.current_work(legacy)
    assert (repo / "work" / "old.stale" / "row.json").exists() and not (legacy / "row.json").exists()
    stamp = json.loads((work / "code.json").read_text())
    assert stamp["code_hash"] == results_io.code_hash(["pkg/**", "bench.py"]) and stamp["measures"][0] == "pkg/**"


def _speed_result(rounds):
    prof = {"steps": 99, "seconds_per_step": 0.05, "decision_steps_searched": 1000, "decision_steps_predicted_at_most":
            2000, "pymunk_step_seconds": 5e-7, "transition_seconds": 9e-6, "physics_share": 0.11}
    r = {"command": "benchmarks/bench_speed.py", "machine": "x86_64, 2 cores", "workers": 2, "before": "ca8f0ee",
         "after": "abc1234", "tables_profile": prof,
         "provenance": {"commit": "abc1234" + "0" * 33, "date": "2026-12-25T10:00"}}
    if rounds == 1:  # as bench_speed saved them before the rounds
        r.update(infer_seconds={"before": 50.0, "after_cold_compile_cache": 12.0, "after_warm_compile_cache": 10.0},
                 smc_no_pruning={"before": {"steps_per_second": 3.0}, "after": {"steps_per_second": 15.0}},
                 generator_seconds={"before": [3.0, 5.0], "after": [1.0, 1.0]})
        return r
    r.update(rounds=3, infer_rounds={"before": [52.0, 50.0, 60.0], "after_cold_compile_cache": [12.0, 11.0, 13.0],
                                     "after_warm_compile_cache": [10.0, 9.0, 12.0]},
             infer_seconds={"before": 52.0, "after_cold_compile_cache": 12.0, "after_warm_compile_cache": 10.0},
             smc_rounds={"before": [3.0, 2.0, 4.0], "after": [14.0, 16.0, 15.0]},
             smc_no_pruning={"before": {"steps_per_second": 3.0}, "after": {"steps_per_second": 15.0}},
             generator_seconds={"before": [3.0, 3.2, 3.4, 9.0, 3.1, 3.3], "after": [0.5, 0.4, 0.5, 0.5, 2.0, 0.45]})
    return r


def test_the_speed_figures_are_the_medians_of_the_rounds_and_older_results_their_single_runs():
    text = readme_figures.speed(_speed_result(3))
    # the generator's medians: 3.25 and 0.5 s, 6.5 times faster (its means would give 4.2 / 0.72: 5.8)
    assert ("takes 10 s instead of 52 s on 2 cores (12 s with a cold compilation cache; the target of 5 s is "
            "not met)") in text
    assert "does 15 decision steps per second instead of 3 (1.5× the video)" in text
    assert "the generator is 6.5 times faster" in text and "medians of 3 rounds" in text
    rows = "\n".join(report.section_speed(_speed_result(3)))
    assert "| 52.0 s | 10.0 s (warm compilation cache); 12.0 s (cold) | ≤ 5 s |" in rows
    assert "| 3.2 | 0.5 (6.5× faster) |" in rows and "the median of 3 rounds" in rows
    assert "before 52.0 s, 50.0 s, 60.0 s" in rows and "after 14.0, 16.0, 15.0" in rows
    old = readme_figures.speed(_speed_result(1))
    assert "the generator is 4.0 times faster" in old and "rounds" not in old  # the mean of one run each, as before
    assert "Every round" not in "\n".join(report.section_speed(_speed_result(1)))


def test_the_speed_section_gives_the_cpu_time_and_the_wall_time_it_bounds():
    r = _speed_result(3)
    r.update(infer_cpu_seconds={"before": 61.0, "after_cold_compile_cache": 16.0, "after_warm_compile_cache": 14.0},
             infer_cpu_rounds={"before": [61.0, 60.0, 62.0], "after_cold_compile_cache": [16.0, 15.0, 17.0],
                               "after_warm_compile_cache": [14.0, 13.0, 15.0]})
    rows = "\n".join(report.section_speed(r))
    assert ("before 61.0 s; after 14.0 s with a warm compilation cache and 16.0 s with a cold one. On 2 cores the "
            "command's wall time cannot fall below its CPU time divided by 2: **7.0 s** after") in rows
    assert "CPU time" not in "\n".join(report.section_speed(_speed_result(3)))  # results saved before it was measured


def test_the_speed_section_gives_the_runs_of_one_resident_process_by_their_medians():
    r = _speed_result(3)
    r.update(resident_rounds=[{"seconds": [12.0, 8.0, 6.0], "cpu_seconds": [22.0, 15.0, 11.0]},
                              {"seconds": [13.0, 7.0, 5.5], "cpu_seconds": [23.0, 14.0, 10.0]},
                              {"seconds": [11.0, 9.0, 7.0], "cpu_seconds": [21.0, 16.0, 12.0]}],
             resident_seconds=[12.0, 8.0, 6.0], resident_cpu_seconds=[22.0, 15.0, 11.0])
    rows = "\n".join(report.section_speed(r))
    assert "run 1 12.0 s (22.0 CPU-s), run 2 8.0 s (15.0 CPU-s), run 3 6.0 s (11.0 CPU-s)" in rows
    assert "**6.0 s** against the target of 5 s" in rows
    assert "12.0 s, 8.0 s, 6.0 s; 13.0 s, 7.0 s, 5.5 s; 11.0 s, 9.0 s, 7.0 s." in rows
    assert "one Python process" not in "\n".join(report.section_speed(_speed_result(3)))  # saved before it was measured


def _grid_result(**extra):
    part = {"hypotheses": 8100, "enumeration_seconds": 1.0, "summary_seconds": 0.1}
    return {"command": "benchmarks/bench_grid.py --workers 2 --repeat 3", "machine": "x86_64, 2 cores",
            "stimulus": "docs/demo/stimulus.npz", "repeat": 3, "models": {"paper": "models/gspi.py",
                                                                           "default": "models/gspi_robust.py"},
            "parts": {"paper": part, "default": {**part, "hypotheses": 518400}},
            "median_seconds": {"paper": 10.0, "default": 11.0}, "paired_ratios": {"default": [1.1, 0.9, 1.3]},
            "ratio": 1.1, "target_ratio": 1.2, **extra}


def test_the_grid_cost_section_gives_every_rounds_ratio_and_the_cpu_time_ratio():
    rows = "\n".join(report.section_grid_speed(_grid_result(
        median_cpu_seconds={"paper": 20.0, "default": 23.0}, cpu_ratios={"default": 1.15})))
    assert "Ratio default / paper: **1.10** (target ≤ 1.2). Every round's ratio, default / paper: 1.10, 0.90, 1.30." \
        in rows
    assert ("CPU time of the command and its processes (user and system, medians): paper 20.0 s, default 23.0 s; "
            "ratio default / paper (the median over rounds): **1.15**.") in rows
    assert "CPU time" not in "\n".join(report.section_grid_speed(_grid_result()))  # results saved before it
