"""Issue #18's plausible bugs in what users read, each put into a copy of this tree and run against default tests.

A ``Bug`` is a small textual patch of one package file (each ``old`` text must occur exactly once) and the default
tests that should notice it. The script copies this checkout (the working tree as it is, without .git, .venv,
caches and benchmarks/work) into a temporary folder once, checks that Python run there with ``PYTHONPATH`` set to
the copy imports the copy's ``flatland_ppl`` (not the editable install), and then, per phase:

- ``before``: the test files named below as they are at HEAD (the suite that let the issue's four bugs through);
- ``after``: the test files of the working tree (issue #18's tests of meaning);

runs every bug's tests once with no bug (the baseline: they must pass), then for every bug applies its patch,
runs ``python -m pytest -q`` on its tests (the default selection, ``-m 'not slow'``), restores the file, and records
the tests that failed. A bug is *caught* when a test that passed in the baseline fails. Results go to
``benchmarks/results/known_bugs.json`` with a Markdown table (``--only`` reruns some bugs and replaces their rows)::

    .venv/bin/python benchmarks/known_bugs.py [--phase before] [--phase after] [--only NAME ...] [--keep]
"""

from __future__ import annotations

import argparse
import json
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from dataclasses import dataclass
from pathlib import Path

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
sys.path.insert(0, str(HERE))
from results_io import head_commit, save_result  # noqa: E402

PYTHON = ROOT / ".venv" / "bin" / "python"
TIMEOUT = 1800  # seconds per pytest run


@dataclass(frozen=True)
class Bug:
    name: str
    group: str  # the kind of mistake (``ISSUE_GROUPS``: the four kinds the issue found passing the default suite)
    file: str  # the package file patched, relative to the repository
    patches: tuple[tuple[str, str], ...]  # (old, new), each old text once in the file
    tests: tuple[str, ...]  # test files or node ids (default selection)
    what: str


SMC_TESTS = ("tests/inference/test_smc.py",)
SUMMARY_TESTS = ("tests/results/test_summary.py",)
ONLINE_TEST = "tests/gspi/test_online.py::test_online_smc_agrees_with_exact_enumeration_on_a_real_stimulus"
DEMO_TESTS = ("tests/cli/test_cli.py::test_demo_quick", "tests/cli/test_cli.py::test_gspi_reads_the_demo_stimulus")
HUMAN_TESTS = ("tests/evaluation/test_humans.py",)
METRIC_TESTS = ("tests/evaluation/test_evaluate.py::test_perfect_model_scores_one_and_zero",
                "tests/evaluation/test_evaluate.py::test_uniform_model_has_the_known_brier_and_no_correlation",
                "tests/evaluation/test_evaluate.py::test_scores_match_hand_computation",
                "tests/evaluation/test_evaluate.py::test_every_metric_against_numpy_and_scipy",
                "tests/evaluation/test_evaluate.py::test_the_expected_comparison_is_the_sign_of_f0_minus_f1",
                "tests/evaluation/test_evaluate.py::test_the_truth_of_the_demo_stimulus")
ISSUE_GROUPS = ("ESS / N", "friendly <-> adversarial", "uncentred Pearson", "stronger <-> weaker")
SWAP_RELATIONS = "[[0, 2, 1]]"  # (neutral, friendly, adversarial) -> (neutral, adversarial, friendly)

BUGS = (
    # -- the effective sample size divided by the number of particles
    Bug("ess_over_n_grid_smc", "ESS / N", "flatland_ppl/inference/smc.py",
        (("    ess = blackjax_ess(log_weights)\n", "    ess = blackjax_ess(log_weights) / n\n"),),
        SMC_TESTS, "grid SMC (online GSPI) reports ESS / N"),
    Bug("ess_over_n_importance", "ESS / N", "flatland_ppl/inference/importance.py",
        (("np.logaddexp.reduce(2 * lw)))\n", "np.logaddexp.reduce(2 * lw))) / len(lw)\n"),),
        ("tests/gspi/test_continuous.py::test_diagnostics_on_known_weights",),
        "importance sampling's effective_sample_size returns ESS / N"),
    Bug("ess_over_n_continuous_smc", "ESS / N", "flatland_ppl/inference/smc_continuous.py",
        (("        ess = effective_sample_size(log_w)\n",
          "        ess = effective_sample_size(log_w) / n_particles\n"),),
        ("tests/gspi/test_continuous.py::test_continuous_smc_agrees_with_importance_sampling",),
        "SMC over continuous strengths reports ESS / N per step"),
    Bug("ess_over_n_draw_count", "ESS / N", "flatland_ppl/results/datatree.py",
        (("int(round(1.0 / float(np.sum(w ** 2)))))", "int(round(1.0 / float(np.sum(w ** 2)) / len(w))))"),),
        ("tests/results/test_arviz_groups.py::test_a_weighted_sample_stands_for_as_many_draws_as_its_effective_"
         "sample_size",
         "tests/results/test_arviz_groups.py::test_weighted_methods_have_as_many_draws_as_their_effective_sample_size"),
        "the DataTree of a weighted sample holds ESS / N draws"),
    # -- friendly and adversarial exchanged
    Bug("relationship_swapped_grid_summary", "friendly <-> adversarial", "flatland_ppl/results/summary.py",
        (("probs, entropy, rel, tuple(strengths),", f"probs, entropy, rel{SWAP_RELATIONS}, tuple(strengths),"),),
        SUMMARY_TESTS + (ONLINE_TEST,), "summarise_posterior (enumeration, online SMC) exchanges the two"),
    Bug("relationship_swapped_particle_summary", "friendly <-> adversarial", "flatland_ppl/results/particles.py",
        (("probs, entropy, rel, tuple(float(x) for x in lattice)",
          f"probs, entropy, rel{SWAP_RELATIONS}, tuple(float(x) for x in lattice)"),),
        SUMMARY_TESTS, "summarise_particles (continuous strengths: IS, SMC) exchanges the two"),
    Bug("relationship_swapped_summary_json", "friendly <-> adversarial", "flatland_ppl/results/summary.py",
        (('"relationship": dict(zip(RELATIONS, map(float, s.relationship_probs))),',
          '"relationship": dict(zip(RELATIONS, map(float, s.relationship_probs' + SWAP_RELATIONS + '))),'),),
        SUMMARY_TESTS + DEMO_TESTS, "summary.json names the probabilities of the two the wrong way round"),
    Bug("relationship_swapped_draws", "friendly <-> adversarial", "flatland_ppl/results/datatree.py",
        (('out["relationship"] = np.eye(len(RELATIONS))[relation][None]',
          'out["relationship"] = np.eye(len(RELATIONS))' + SWAP_RELATIONS + '[relation][None]'),),
        ("tests/results/test_arviz_groups.py::test_labels_of_a_hand_built_draw_set",),
        "the DataTree's relationship draws exchange the two"),
    Bug("relationship_rule_swapped", "friendly <-> adversarial", "flatland_ppl/vocabulary.py",
        (('        return "adversarial"\n    if alpha_ij > 0 or alpha_ji > 0:\n        return "friendly"\n',
          '        return "friendly"\n    if alpha_ij > 0 or alpha_ji > 0:\n        return "adversarial"\n'),),
        SUMMARY_TESTS, "pair_relationship names a hinderer's pair friendly and a helper's adversarial"),
    # -- an uncentred Pearson correlation (a cosine)
    Bug("pearson_uncentred_metrics", "uncentred Pearson", "flatland_ppl/evaluation/metrics.py",
        (("    x, y = x - x.mean(), y - y.mean()\n", ""),),
        METRIC_TESTS + HUMAN_TESTS, "metrics.pearson without centring (Table 1 and every human comparison)"),
    Bug("pearson_uncentred_model_human", "uncentred Pearson", "flatland_ppl/evaluation/humans.py",
        (('{"r": pearson(m[k], h[k]),', '{"r": float(m[k] @ h[k] / np.sqrt((m[k] @ m[k]) * (h[k] @ h[k]))),'),),
        HUMAN_TESTS, "model_human_correlations uses a cosine"),
    Bug("pearson_uncentred_split_half", "uncentred Pearson", "flatland_ppl/evaluation/humans.py",
        (("spearman_brown(pearson(va[k], vc[k]))",
          "spearman_brown(float(va[k] @ vc[k] / np.sqrt((va[k] @ va[k]) * (vc[k] @ vc[k]))))"),),
        HUMAN_TESTS, "inter_subject_correlations uses a cosine"),
    # -- P(stronger) and P(weaker) exchanged
    Bug("comparison_swapped_grid_summary", "stronger <-> weaker", "flatland_ppl/results/summary.py",
        (("np.array([pf[diff > 0].sum(), pf[diff == 0].sum(), pf[diff < 0].sum()])",
          "np.array([pf[diff < 0].sum(), pf[diff == 0].sum(), pf[diff > 0].sum()])"),),
        SUMMARY_TESTS + DEMO_TESTS, "summarise_posterior exchanges P(stronger) and P(weaker)"),
    Bug("comparison_swapped_particle_summary", "stronger <-> weaker", "flatland_ppl/results/particles.py",
        (("np.array([w[diff >= tol].sum(), w[np.abs(diff) < tol].sum(), w[diff <= -tol].sum()])",
          "np.array([w[diff <= -tol].sum(), w[np.abs(diff) < tol].sum(), w[diff >= tol].sum()])"),),
        SUMMARY_TESTS, "summarise_particles exchanges P(stronger) and P(weaker)"),
    Bug("comparison_swapped_truth", "stronger <-> weaker", "flatland_ppl/vocabulary.py",
        (("    return 0 if f0 > f1 else 1 if f0 == f1 else 2\n",
          "    return 0 if f0 < f1 else 1 if f0 == f1 else 2\n"),),
        METRIC_TESTS + ("tests/evaluation/test_calibration.py",),
        "comparison_index (the ground truth's comparison) is reversed"),
    Bug("comparison_swapped_expected", "stronger <-> weaker", "flatland_ppl/evaluation/metrics.py",
        (('comparison[..., COMPARISONS.index("stronger")] - comparison[..., COMPARISONS.index("weaker")]',
          'comparison[..., COMPARISONS.index("weaker")] - comparison[..., COMPARISONS.index("stronger")]'),),
        METRIC_TESTS + SUMMARY_TESTS, "expected_comparison is P(weaker) - P(stronger)"),
    Bug("comparison_swapped_human_csv", "stronger <-> weaker", "flatland_ppl/evaluation/humans.py",
        (('{1: COMPARISONS.index("stronger"), 0: COMPARISONS.index("same"),\n'
          '                           -1: COMPARISONS.index("weaker")}',
          '{1: COMPARISONS.index("weaker"), 0: COMPARISONS.index("same"),\n'
          '                           -1: COMPARISONS.index("stronger")}'),),
        HUMAN_TESTS, "strength 1 on agent 0's row of a human CSV read as agent 0 weaker"),
    Bug("comparison_swapped_words", "stronger <-> weaker", "flatland_ppl/results/summary.py",
        (('words = {0: f"{s.agent_names[0]} stronger", 1: "equally strong", 2: f"{s.agent_names[1]} stronger"}',
          'words = {0: f"{s.agent_names[1]} stronger", 1: "equally strong", 2: f"{s.agent_names[0]} stronger"}'),),
        SUMMARY_TESTS + DEMO_TESTS, "the plain-language summary names the weaker agent as the stronger"),
    Bug("difference_sign_flipped", "stronger <-> weaker", "flatland_ppl/results/summary.py",
        (("float((pf * diff).sum()), comparison,", "float((pf * -diff).sum()), comparison,"),),
        SUMMARY_TESTS, "E[f_0 - f_1] reported as E[f_1 - f_0]"),
    # -- other plausible mistakes in what users read
    Bug("help_hinder_swapped", "label order", "flatland_ppl/gspi/labels.py",
        (("[ga[:, alphas > 0].sum(), ga[:, alphas < 0].sum()]", "[ga[:, alphas < 0].sum(), ga[:, alphas > 0].sum()]"),),
        SUMMARY_TESTS, "P(help) and P(hinder) exchanged in the goal labels"),
    Bug("relationship_threshold_off", "relationship rule", "flatland_ppl/vocabulary.py",
        (("    if alpha_ij < 0 or alpha_ji < 0:\n", "    if alpha_ij <= 0 or alpha_ji <= 0:\n"),),
        SUMMARY_TESTS, "a neutral agent (alpha = 0) counted as hindering"),
    Bug("relationship_both_must_help", "relationship rule", "flatland_ppl/vocabulary.py",
        (("    if alpha_ij > 0 or alpha_ji > 0:\n", "    if alpha_ij > 0 and alpha_ji > 0:\n"),),
        SUMMARY_TESTS, "friendly only when both agents help"),
    Bug("entropy_in_nats", "metric", "flatland_ppl/evaluation/metrics.py",
        (("np.log2(np.clip(p, 1e-300, 1.0))", "np.log(np.clip(p, 1e-300, 1.0))"),),
        METRIC_TESTS, "entropy_bits in nats"),
    Bug("brier_mean_over_classes", "metric", "flatland_ppl/evaluation/metrics.py",
        (("** 2).sum(axis=-1).mean())", "** 2).mean())"),),
        METRIC_TESTS, "Brier score averaged over the classes instead of summed"),
    Bug("tie_credit_full", "metric", "flatland_ppl/vocabulary.py",
        (("    return 1.0 / len(top) if truth in top else 0.0\n", "    return 1.0 if truth in top else 0.0\n"),),
        METRIC_TESTS + SUMMARY_TESTS, "a tie of k answers holding the truth credited 1 instead of 1/k"),
    Bug("spearman_brown_wrong", "metric", "flatland_ppl/evaluation/humans.py",
        (("return 2 * np.asarray(r) / (1 + np.asarray(r))", "return 2 * np.asarray(r) / (1 + 2 * np.asarray(r))"),),
        HUMAN_TESTS, "Spearman-Brown as 2r / (1 + 2r)"),
)

IGNORED_AT_ROOT = {".git", ".venv", "demo_output", ".pytest_cache", ".ruff_cache", ".import_linter_cache", "build"}


def _ignore(folder: str, names: list[str]) -> set[str]:
    here = Path(folder).resolve()
    out = {n for n in names if n == "__pycache__" or n.endswith(".pyc")}
    if here == ROOT:
        out |= IGNORED_AT_ROOT & set(names)
    if here == ROOT / "benchmarks":
        out |= {"work"} & set(names)
    if here.parent == ROOT / "docs" / "demo":
        out |= {"cache"} & set(names)
    return out


def copy_tree(dest: Path) -> Path:
    """The working tree as it is, copied to ``dest`` (links kept: flatland_ppl/physics -> ../physics)."""
    shutil.copytree(ROOT, dest, symlinks=True, ignore=_ignore)
    return dest


def environment(tree: Path) -> dict:
    env = dict(os.environ, PYTHONPATH=str(tree), PYTHONDONTWRITEBYTECODE="1")
    env.pop("PYTEST_ADDOPTS", None)
    return env


def check_imports_the_copy(tree: Path) -> str:
    """The file of the ``flatland_ppl`` that Python run in the copy imports (it must be the copy's)."""
    done = subprocess.run([str(PYTHON), "-c", "import flatland_ppl, flatland_ppl.results.summary as s; "
                           "print(flatland_ppl.__file__); print(s.__file__)"], cwd=tree, env=environment(tree),
                          capture_output=True, text=True, check=True)
    files = done.stdout.split()
    if not all(Path(f).resolve().is_relative_to(tree.resolve()) for f in files):
        raise SystemExit(f"the copy does not import its own package: {files}")
    return files[0]


FAILED = re.compile(r"^(FAILED|ERROR) (.+?)(?: - .*)?$")


def run_tests(tree: Path, tests: tuple[str, ...]) -> dict:
    """``pytest -q`` on ``tests`` in the copy: the exit status, the failing node ids and the wall time."""
    start = time.perf_counter()
    try:
        done = subprocess.run([str(PYTHON), "-m", "pytest", "-q", "-p", "no:cacheprovider", "-rfE", "--tb=no",
                               *tests], cwd=tree, env=environment(tree), capture_output=True, text=True,
                              timeout=TIMEOUT)
        status, output = done.returncode, done.stdout + done.stderr
    except subprocess.TimeoutExpired as err:
        output = err.stdout or ""
        status, output = "timeout", output.decode(errors="replace") if isinstance(output, bytes) else output
    failed = sorted({m.group(2) for line in output.splitlines() if (m := FAILED.match(line))})
    last = [line for line in output.splitlines() if line.strip()][-1:] or [""]
    return {"status": status, "failed": failed, "seconds": round(time.perf_counter() - start, 1),
            "last_line": last[0].strip("= ")}


def apply(text: str, bug: Bug) -> str:
    for old, new in bug.patches:
        if text.count(old) != 1:
            raise ValueError(f"{bug.name}: the text to replace occurs {text.count(old)} times in {bug.file}")
        text = text.replace(old, new)
    return text


def head_version(path: str) -> str | None:
    done = subprocess.run(["git", "-C", str(ROOT), "show", f"HEAD:{path}"], capture_output=True, text=True)
    return done.stdout if done.returncode == 0 else None


def selection_at_head(tests: tuple[str, ...]) -> tuple[str, ...]:
    """The node ids that exist in HEAD's test files (a test this issue added is not there)."""
    out = []
    for t in tests:
        path, _, name = t.partition("::")
        text = head_version(path)
        if text is not None and (not name or re.search(rf"^def {re.escape(name)}\b", text, re.M)):
            out.append(t)
    return tuple(out)


def run_phase(tree: Path, phase: str, bugs: list[Bug]) -> dict:
    """The baseline and every bug with the test files of ``phase`` (``before``: HEAD's; ``after``: this tree's)."""
    test_files = sorted({t.partition("::")[0] for b in bugs for t in b.tests})
    saved = {f: (tree / f).read_text() for f in test_files}
    try:
        if phase == "before":
            for f in test_files:
                text = head_version(f)
                if text is not None:
                    (tree / f).write_text(text)
        def select(b):
            return selection_at_head(b.tests) if phase == "before" else b.tests

        union = tuple(dict.fromkeys(t for b in bugs for t in select(b)))
        print(f"[{phase}] baseline: {len(union)} test selections ...", flush=True)
        baseline = run_tests(tree, union)
        print(f"[{phase}] baseline: {baseline['last_line']} ({baseline['seconds']} s)", flush=True)
        results = {}
        for bug in bugs:
            tests = select(bug)
            if not tests:
                results[bug.name] = {"caught": False, "tests": [], "failed": [], "note": "no test at HEAD"}
                continue
            target = tree / bug.file
            pristine = target.read_text()
            try:
                target.write_text(apply(pristine, bug))
                run = run_tests(tree, tests)
            finally:
                target.write_text(pristine)
            new_failures = [f for f in run["failed"] if f not in baseline["failed"]]
            results[bug.name] = {"caught": bool(new_failures), "tests": list(tests), **run, "failed": new_failures}
            print(f"[{phase}] {bug.name}: {'caught' if new_failures else 'NOT caught'} by {len(new_failures)} "
                  f"({run['seconds']} s) {', '.join(new_failures[:3])}", flush=True)
        return {"baseline": baseline, "bugs": results}
    finally:
        for f, text in saved.items():
            (tree / f).write_text(text)


def table(entries: list[dict]) -> str:
    """Markdown: one row per bug, whether each phase's tests caught it, and the tests that did (after)."""
    cols = [p for p in ("before", "after") if any(p in e for e in entries)]
    lines = ["| bug | kind | issue's kind | file | " + " | ".join(f"caught {p}" for p in cols)
             + " | caught by (after) |",
             "|---|---|---|---|" + "---|" * len(cols) + "---|"]
    for e in entries:
        marks = ["yes" if e.get(p, {}).get("caught") else ("**no**" if p in e else "") for p in cols]
        catchers = e.get("after", {}).get("failed", [])
        shown = ", ".join(f"`{c.split('::')[-1]}`" for c in catchers[:3]) + (" ..." if len(catchers) > 3 else "")
        kind = "yes" if e["issue_kind"] else ""
        lines.append(f"| {e['name']} | {e['group']} | {kind} | `{e['file']}` | " + " | ".join(marks) + f" | {shown} |")
    return "\n".join(lines)


def entry(bug: Bug, results: dict) -> dict:
    return {"name": bug.name, "group": bug.group, "issue_kind": bug.group in ISSUE_GROUPS, "file": bug.file,
            "what": bug.what, "patch": [{"old": o, "new": n} for o, n in bug.patches],
            **{p: results[p]["bugs"][bug.name] for p in results}}


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--phase", action="append", choices=("before", "after"),
                        help="which test files to run against (default: both)")
    parser.add_argument("--only", action="append",
                        help="run only these bugs (by name); their rows replace those of the saved results")
    parser.add_argument("--keep", action="store_true", help="keep the temporary copy")
    parser.add_argument("--list", action="store_true", help="list the bugs and exit")
    args = parser.parse_args(argv)
    bugs = [b for b in BUGS if not args.only or b.name in args.only]
    if args.list or not bugs:
        for b in BUGS:
            print(f"{b.name:40s} {b.group:26s} {b.file}: {b.what}")
        return 0 if bugs else 2
    for b in bugs:  # every patch applies to this tree
        apply((ROOT / b.file).read_text(), b)
    phases = args.phase or ["before", "after"]
    folder = Path(tempfile.mkdtemp(prefix="flatland_known_bugs_"))
    start = time.perf_counter()
    try:
        tree = copy_tree(folder / "tree")
        imported = check_imports_the_copy(tree)
        print(f"copied the working tree to {tree}; it imports {imported}", flush=True)
        results = {p: run_phase(tree, p, bugs) for p in phases}
    finally:
        if not args.keep:
            shutil.rmtree(folder, ignore_errors=True)
    run = {"bugs": [b.name for b in bugs], "phases": phases, "seconds": round(time.perf_counter() - start, 1),
           "commit": head_commit(), "baseline": {p: results[p]["baseline"] for p in results}}
    saved_path = HERE / "results" / "known_bugs.json"
    earlier = json.loads(saved_path.read_text()) if args.only and saved_path.exists() else {}
    rows = {e["name"]: e for e in earlier.get("bugs", [])}
    for b in bugs:
        rows[b.name] = {**rows.get(b.name, {}), **entry(b, results)}
    entries = [rows[b.name] for b in BUGS if b.name in rows]
    payload = {
        "what": "plausible bugs in what users read (issue #18), each patched into a copy of the working tree; a "
                "phase caught a bug when at least one of the bug's selected default tests that pass without it "
                "fails with it",
        "phases": {"before": "the bug's selected tests that exist at HEAD, in HEAD's test files (a subset of HEAD's "
                             "suite: 'no' means these tests miss it, not necessarily the whole suite)",
                   "after": "the bug's selected tests in the working tree's test files (issue #18's tests)"},
        "python": platform.python_version(), "machine": platform.machine(),
        "runs": earlier.get("runs", []) + [run],
        "bugs": entries,
        "n_bugs": len(entries),
        "caught": {p: sum(bool(e.get(p, {}).get("caught")) for e in entries) for p in ("before", "after")},
        "issue_kinds_all_caught_after": all(e.get("after", {}).get("caught") for e in entries if e["issue_kind"]),
        "table": table(entries),
    }
    path = save_result("known_bugs", payload)
    print(payload["table"])
    print(f"wrote {path.relative_to(ROOT)}")
    after = [e["after"] for e in entries if "after" in e]
    return 0 if all(r["caught"] for r in after) else 1


if __name__ == "__main__":
    sys.exit(main())
