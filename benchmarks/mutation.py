"""Mutation testing (issue #18) of the modules whose output users read, with mutmut 3: the score per module, the
surviving mutants with their diffs, and the reviewed equivalent ones.

    .venv/bin/python benchmarks/mutation.py                     every module, one after the other (resumable)
    .venv/bin/python benchmarks/mutation.py --only metrics humans
    .venv/bin/python benchmarks/mutation.py --report-only       re-read the tool's results, run nothing
    .venv/bin/python benchmarks/mutation.py --rescore           apply the equivalents file to the saved verdicts

**The tool.** mutmut 3 (pinned below): it writes every mutant of a function into one copy of the module behind a
trampoline, learns from one instrumented run which tests call which function, and tests each mutant with only
those tests (``-x``), in a process forked from a warm server. cosmic-ray was the other candidate; it runs one
fresh test command per mutant, and a cold pytest session that imports the project and JAX takes 4.5 s here
against 0.5-0.8 s for a warm one: several times slower on 2 cores. mutmut needs three things of this project,
all arranged here:

- it is not installed into the project's venv: it lives in its own venv (``benchmarks/work/mutation/venv``,
  made on the first run) that sees the project's packages through a ``.pth`` line — and so not the editable
  install's finder, which would import /work/main's code instead of the mutants;
- it mutates a copy, never this checkout (``$TMPDIR/flatland_mutation/<module>``, one per module, refreshed from
  the working tree on every run, the compiled ``physics/_native*.so`` included). In the copy ``physics/`` and
  ``models/`` are moved into ``flatland_ppl/`` (here they are links from it): mutmut names a mutant after its
  module's file path, and its trampoline compares that name with the function's ``__module__``, which is
  ``flatland_ppl.physics.validation``, not ``physics.validation``;
- ``process_isolation = "forkserver"``: JAX deadlocks in a child forked after its backend has started, and
  mutmut's default forks its workers from the process that ran the tests. For the modules whose tests compute
  with JAX (``jax=True`` below) the server imports only ``PRELOAD``, libraries that leave the backend alone, and
  each worker imports the rest (about 5 s a mutant here); mutmut's "collect" warm-up would import the test
  modules, and through them blackjax, which starts the backend. The other modules' tests never compute with
  JAX, so their server collects the tests once and a worker only runs them (well under a second a mutant).

Each module has its own mutants folder and its own ``[tool.mutmut]`` (written into the copy's pyproject.toml from
``MODULES`` below: the file, the tests that check its answers, the slow end-to-end tests left out, and
``tests/mutation/``). mutmut keeps its verdicts there, so a rerun tests only what changed: an edited function its
mutants, a new test file the survivors it covers. An edited test file makes mutmut re-test every mutant of the
functions its tests call, and a changed selection every mutant: so the tests written for survivors go into new
files in ``tests/mutation/`` (in the default suite like any other). A mutant counts as killed when mutmut says
``killed``, ``timeout`` or ``segfault``; ``survived``, ``no tests`` (no selected test calls the function) and
``suspicious`` count as surviving. Mutants argued equivalent (``benchmarks/data/equivalent_mutants.json``: the
module, the function, the mutated line before and after, and why no input the function is given tells them
apart) leave the denominator: score = killed / (total - equivalent - not checked). mutmut does not mutate
decorated functions (``@jax.jit``: ``smc.step``), so they are not counted. The result is
``benchmarks/results/mutation.json``; ``report.py`` renders it into RESULTS.md.

A run of every module takes hours on 2 cores (the JAX modules: about 5 s a mutant); ``--only`` runs some, and
two runs on different modules can go at once (each module's copy is locked by the run on it).
"""

from __future__ import annotations

import argparse
import fcntl
import fnmatch
import json
import os
import re
import shutil
import subprocess
import sys
import sysconfig
import time
from pathlib import Path

import results_io

HERE = Path(__file__).resolve().parent
ROOT = HERE.parent
MUTMUT = "mutmut==3.10.0"
WORK = HERE / "work" / "mutation"
VENV = WORK / "venv"
COPIES = Path(os.environ.get("TMPDIR", "/tmp")) / "flatland_mutation"  # one copy per module: <name>/
EQUIVALENT = HERE / "data" / "equivalent_mutants.json"
KILLED = ("killed", "timeout", "segfault")
# what the fork server imports before it forks a worker per mutant: the heavy libraries, none of which starts JAX's
# backend (blackjax does, and so the project's inference package: a child forked after that may deadlock)
PRELOAD = ("numpy", "scipy", "scipy.sparse", "scipy.sparse.csgraph", "scipy.special", "scipy.stats", "jax",
           "jax.numpy", "jax.scipy.special", "numpyro", "numpyro.distributions", "numpyro.infer", "numpyro.infer.util",
           "pymunk", "cffi", "matplotlib", "matplotlib.pyplot", "xarray", "arviz", "PIL", "imageio", "tqdm", "sklearn")
DATA = ("docs/demo/stimulus.npz",)
KILL_TESTS = "tests/mutation/"  # files the tests read from the checkout, besides tests/ and examples/

# name -> the file mutated, the mutants scored (fnmatch of mutmut's names, default all of the file), the test
# files that check its answers, and the tests left out (slow end-to-end runs: they check plumbing, not answers)
MODULES = {
    "metrics": dict(path="flatland_ppl/evaluation/metrics.py",
                    tests=["tests/evaluation/test_metrics.py", "tests/evaluation/test_evaluate.py",
                           "tests/results/test_summary.py"],
                    skip=["end_to_end", "dask", "real_cue_models", "interrupted", "figures_say"]),
    "humans": dict(path="flatland_ppl/evaluation/humans.py", tests=["tests/evaluation/test_humans.py"],
                   skip=["example_script"]),
    "summary": dict(jax=True, path="flatland_ppl/results/summary.py", tests=["tests/results/test_summary.py"]),
    "validation": dict(path="flatland_ppl/physics/validation.py",
                       tests=["tests/physics/test_stimulus.py", "tests/physics/test_hostile_streams.py"]),
    "stimulus_validate": dict(path="flatland_ppl/physics/stimulus.py",
                              only=["x_validate_*", "x__check_*"],
                              tests=["tests/physics/test_stimulus.py"]),
    "enumerate": dict(jax=True, path="flatland_ppl/inference/enumerate.py",
                      tests=["tests/inference/test_enumerate.py", "tests/gspi/test_contraction.py"]),
    "smc": dict(jax=True, path="flatland_ppl/inference/smc.py", tests=["tests/inference/test_smc.py"]),
    # the sampler's answers are checked in closed form on a toy model (tests/mutation/test_importance_toy.py, 15 s);
    # the GSPI runs of test_continuous.py that also call it take 5-30 s each, minutes per surviving mutant
    "importance": dict(jax=True, path="flatland_ppl/inference/importance.py", tests=["tests/gspi/test_continuous.py"],
                       skip=["cli_continuous", "run_continuous_on", "continuous_smc_agrees", "sampling_converges",
                             "agrees_with_quadrature", "same_seed_same_answer", "bad_proposals_warn",
                             "timeline_is_independent", "flat_likelihood", "paired_likelihood", "site_contract",
                             "enumerate_given_matches", "interpolation_is_monotone", "under_jit_matches",
                             "real_stimulus_lattice"]),
    "contraction": dict(jax=True, path="flatland_ppl/gspi/contraction.py", tests=["tests/gspi/test_contraction.py"]),
    "particles": dict(jax=True, path="flatland_ppl/results/particles.py",  # hand-built particles: test_particles_summary
                      tests=["tests/results/test_summary.py", "tests/gspi/test_continuous.py"],
                      skip=["cli_continuous", "continuous_smc_agrees", "run_continuous_on", "sampling_converges",
                            "agrees_with_quadrature", "same_seed_same_answer", "bad_proposals_warn",
                            "timeline_is_independent", "flat_likelihood", "paired_likelihood", "site_contract",
                            "enumerate_given_matches", "interpolation_is_monotone", "under_jit_matches",
                            "real_stimulus_lattice"]),
    "distance": dict(path="flatland_ppl/agents/planner/distance.py", tests=["tests/agents/test_planner.py"],
                     skip=["agent_reaches", "fetches_the_ball", "run_episode"]),
    "potentials": dict(path="flatland_ppl/agents/planner/potentials.py",
                       tests=["tests/agents/test_planner.py", "tests/agents/test_symbolic.py"],
                       skip=["agent_reaches", "fetches_the_ball", "run_episode"]),
}


def original(path: str) -> str:
    """A copy's path as it is in this checkout (physics/ and models/ are not inside flatland_ppl/ here)."""
    for sub in ("physics", "models"):
        if path.startswith(f"flatland_ppl/{sub}/"):
            return path[len("flatland_ppl/"):]
    return path


# -- the tool and the copy --------------------------------------------------------------------------------------

def ensure_venv() -> Path:
    """mutmut's own venv, seeing the project's packages (not its editable finder) through a .pth line."""
    mutmut = VENV / "bin" / "mutmut"
    if not mutmut.exists():
        subprocess.run([sys.executable, "-m", "venv", str(VENV)], check=True)
        subprocess.run([str(VENV / "bin" / "pip"), "install", "-q", "--disable-pip-version-check", MUTMUT], check=True)
    pure = sysconfig.get_paths()["purelib"]
    site = subprocess.run([str(VENV / "bin" / "python"), "-c", "import sysconfig; print(sysconfig.get_paths()"
                           "['purelib'])"], capture_output=True, text=True, check=True).stdout.strip()
    (Path(site) / "zz_flatland_project.pth").write_text(pure + "\n")
    return mutmut


def _sync(src: Path, dst: Path, skip=()) -> None:
    """Copy the tree ``src`` onto ``dst``: files whose content differs (others keep their times), links followed."""
    for root, dirs, files in os.walk(src, followlinks=False):
        rel = Path(root).relative_to(src)
        dirs[:] = [d for d in dirs if d not in ("__pycache__", ".pytest_cache", "node_modules", "mutants")
                   and (rel / d).as_posix() not in skip]
        for d in list(dirs):
            if (Path(root) / d).is_symlink():
                dirs.remove(d)
        for name in files:
            s, d = Path(root) / name, dst / rel / name
            if s.is_symlink() or name.endswith((".pyc", ".o")):
                continue
            if not d.exists() or d.read_bytes() != s.read_bytes():
                d.parent.mkdir(parents=True, exist_ok=True)
                shutil.copy2(s, d)


def copy_of(name: str) -> Path:
    return COPIES / name


def refresh_copy(name: str) -> Path:
    """The module's copy: this checkout's working tree, physics/ and models/ moved into flatland_ppl/ (see the
    docstring). Each module has its own, so that two modules can be run at once."""
    copy = copy_of(name)
    copy.mkdir(parents=True, exist_ok=True)
    _sync(ROOT / "flatland_ppl", copy / "flatland_ppl")
    for sub in ("physics", "models"):
        _sync(ROOT / sub, copy / "flatland_ppl" / sub)
        link = copy / sub
        if not link.is_symlink():
            link.symlink_to(f"flatland_ppl/{sub}")
    _sync(ROOT / "tests", copy / "tests")
    _sync(ROOT / "examples", copy / "examples")
    for file in ("setup.py", "README.md"):
        shutil.copy2(ROOT / file, copy / file)
    return copy


def _toml_list(values) -> str:
    return "[" + ", ".join(json.dumps(v) for v in values) + "]"


def test_selection(name: str) -> list[str]:
    """The module's test files, and tests/mutation/ (the tests written for survivors: a new batch is a new file
    there, so that mutmut re-tests only the survivors it covers; a changed selection would reset every verdict)."""
    return [*MODULES[name]["tests"], KILL_TESTS]


def configure(name: str) -> Path:
    """Write the module's [tool.mutmut] into the copy's pyproject.toml; its mutants folder, made ready."""
    spec = MODULES[name]
    text = (ROOT / "pyproject.toml").read_text().split("\n[tool.mutmut]")[0]
    args = ["-p", "no:cacheprovider", "-W", "ignore::DeprecationWarning"]
    if spec.get("skip"):
        args += ["-k", "not (" + " or ".join(spec["skip"]) + ")"]
    text += ("\n[tool.mutmut]\nsource_paths = [\"flatland_ppl\"]\nmutants_dir = \"mutants\"\n"
             f"only_mutate = {_toml_list([spec['path']])}\n"
             f"pytest_add_cli_args = {_toml_list(args)}\n"
             f"pytest_add_cli_args_test_selection = {_toml_list(test_selection(name))}\n"
             "also_copy = [\"examples\"]\nprocess_isolation = \"forkserver\"\n")
    if spec.get("jax"):  # tests that compute with JAX: a fork server that has not started JAX's backend
        text += f"forkserver_warmup = \"import\"\npreload_modules = {_toml_list(PRELOAD)}\n"
    else:  # the fork server imports the tests (and their JAX, unused by them), each worker only runs them
        text += "forkserver_warmup = \"collect\"\n"
    copy = copy_of(name)
    if not (copy / "pyproject.toml").exists() or (copy / "pyproject.toml").read_text() != text:
        (copy / "pyproject.toml").write_text(text)
    mutants = copy / "mutants"
    mutants.mkdir(parents=True, exist_ok=True)
    for sub in ("physics", "models"):  # the tests read models/ and physics/ files by their path in the repository
        if not (mutants / sub).is_symlink():
            (mutants / sub).symlink_to(f"flatland_ppl/{sub}")
    for data in DATA:  # and the demo stimulus
        (mutants / data).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy2(ROOT / data, mutants / data)
    return mutants


def tool_env() -> dict:
    """One core per mutant and a persistent JAX compilation cache (a mutant recompiles only what it changed)."""
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "MUTANT_UNDER_TEST")}
    env.update(JAX_PLATFORMS="cpu", OMP_NUM_THREADS="1", OPENBLAS_NUM_THREADS="1", MKL_NUM_THREADS="1",
               XLA_FLAGS="--xla_cpu_multi_thread_eigen=false intra_op_parallelism_threads=1",
               JAX_COMPILATION_CACHE_DIR=str(COPIES / "jax_cache"),
               JAX_PERSISTENT_CACHE_MIN_COMPILE_TIME_SECS="0", JAX_PERSISTENT_CACHE_MIN_ENTRY_SIZE_BYTES="0")
    return env


# -- the tool's verdicts ----------------------------------------------------------------------------------------

def verdicts(mutmut: Path, name: str) -> dict[str, str]:
    """mutmut's own verdict of every mutant of the module (``mutmut results --all true``)."""
    out = subprocess.run([str(mutmut), "results", "--all", "true"], cwd=copy_of(name), env=tool_env(),
                         capture_output=True, text=True, check=True).stdout
    found = (re.match(r"\s*(\S+): (.+)$", line) for line in out.splitlines())
    return {m.group(1): m.group(2).strip() for m in found if m and "__mutmut_" in m.group(1)}


def show(mutmut: Path, name: str, mutant: str) -> str:
    """The mutant's diff, as ``mutmut show`` prints it (its hunk lines)."""
    out = subprocess.run([str(mutmut), "show", mutant], cwd=copy_of(name), env=tool_env(), capture_output=True,
                         text=True, check=True).stdout
    lines = [ln for ln in out.split("\n") if ln.startswith(("-", "+", "@@")) and not ln.startswith(("---", "+++"))]
    return "\n".join(lines)


def changed_lines(diff: str) -> tuple[str, str]:
    """(the removed lines, the added lines) of a diff, stripped: what an equivalence entry names."""
    lines = diff.split("\n")  # not splitlines(): a mutated string literal may hold a carriage return
    removed = " ".join(ln[1:].strip() for ln in lines if ln.startswith("-"))
    added = " ".join(ln[1:].strip() for ln in lines if ln.startswith("+"))
    return removed, added


def function_of(mutant: str) -> str:
    """``flatland_ppl.m.x_func__mutmut_3`` -> ``func``; ``xǁClassǁmethod`` -> ``Class.method``."""
    mangled = mutant.rsplit(".", 1)[1].split("__mutmut_")[0]
    return mangled[2:].replace("ǁ", ".") if mangled.startswith("xǁ") else mangled[2:]


def load_equivalent() -> list[dict]:
    return json.loads(EQUIVALENT.read_text())["mutants"] if EQUIVALENT.exists() else []


def is_equivalent(entry: dict, module: str, function: str, diff: str) -> bool:
    removed, added = changed_lines(diff)
    return (entry["module"] == module and entry["function"] == function and entry["before"] == removed
            and entry["after"] == added)


def score_module(name: str, mutmut: Path, equivalent: list[dict]) -> dict:
    """Counts, the score and the surviving and equivalent mutants of one module, from mutmut's verdicts."""
    spec = MODULES[name]
    found = verdicts(mutmut, name)
    patterns = [f"*.{p}__mutmut_*" for p in spec.get("only", ["*"])]
    found = {k: v for k, v in found.items() if any(fnmatch.fnmatch(k, p) for p in patterns)}
    counts: dict[str, int] = {}
    for status in found.values():
        counts[status] = counts.get(status, 0) + 1
    surviving, equivalents = [], []
    module = original(spec["path"])
    for mutant, status in sorted(found.items(), key=lambda kv: _order(kv[0])):
        if status in KILLED or status == "not checked":
            continue
        diff = show(mutmut, name, mutant)
        function = function_of(mutant)
        entry = next((e for e in equivalent if is_equivalent(e, module, function, diff)), None)
        record = {"mutant": mutant, "function": function, "status": status, "diff": diff}
        if entry:
            equivalents.append({**record, "why": entry["why"]})
        else:
            surviving.append(record)
    killed = sum(counts.get(s, 0) for s in KILLED)
    total = len(found)
    scored = total - len(equivalents) - counts.get("not checked", 0)
    return {"module": module, "scored_mutants": spec.get("only", ["all"]), "tests": test_selection(name),
            "tests_left_out": spec.get("skip", []), "total": total, "statuses": counts, "killed": killed,
            "not_checked": counts.get("not checked", 0), "equivalent": len(equivalents),
            "surviving": len(surviving), "score": killed / scored if scored else None,
            "surviving_mutants": surviving, "equivalent_mutants": equivalents}


def meta(name: str) -> Path:
    """mutmut's verdicts of the module's mutants (written by its first run)."""
    return copy_of(name) / "mutants" / (MODULES[name]["path"] + ".meta")


def _order(mutant: str):
    head, _, number = mutant.rpartition("__mutmut_")
    return head, int(number) if number.isdigit() else 0


def run_module(name: str, mutmut: Path, children: int, log) -> float:
    """Run mutmut on one module (only the mutants without a verdict, and those the changes reset)."""
    spec = MODULES[name]
    configure(name)
    names: list[str] = []
    if spec.get("only"):
        prefix = "flatland_ppl." + spec["path"][len("flatland_ppl/"):-3].replace("/", ".")
        names = [f"{prefix}.{p}__mutmut_*" for p in spec["only"]]
        done = verdicts(mutmut, name) if meta(name).exists() else {}
        if done:  # named mutants are all re-tested: name those without a kill (as mutmut re-tests the survivors
            # that new tests cover, and keeps the kills)
            names = [k for k, v in done.items() if v not in KILLED and any(fnmatch.fnmatch(k, p) for p in names)]
            if not names:
                return 0.0
    start = time.time()
    done = subprocess.run([str(mutmut), "run", "--max-children", str(children), *names], cwd=copy_of(name),
                          env=tool_env(), stdout=log, stderr=subprocess.STDOUT)
    if done.returncode:
        raise SystemExit(f"mutmut run failed on {name} (exit {done.returncode}): see {log.name}")
    return time.time() - start


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--only", nargs="+", choices=list(MODULES), metavar="MODULE", help="only these modules")
    parser.add_argument("--children", type=int, default=1, help="mutants tested at once (default 1: a shared "
                        "machine)")
    parser.add_argument("--report-only", action="store_true", help="read the tool's verdicts, run nothing")
    parser.add_argument("--rescore", action="store_true", help="apply the equivalents file again to the verdicts "
                        "saved in benchmarks/results/mutation.json (no mutmut folders needed: another machine's run)")
    args = parser.parse_args(argv)
    if args.rescore:
        return rescore(args.only or list(MODULES))
    mutmut = ensure_venv()
    version = "mutmut " + subprocess.run([str(VENV / "bin" / "python"), "-c", "import importlib.metadata as m; "
                                          "print(m.version('mutmut'))"], capture_output=True, text=True,
                                         check=True).stdout.strip()
    equivalent = load_equivalent()
    WORK.mkdir(parents=True, exist_ok=True)
    for name in args.only or list(MODULES):
        copy_of(name).mkdir(parents=True, exist_ok=True)
        with open(copy_of(name).with_suffix(".lock"), "w") as lock:
            try:  # one run of a module at a time (another run of this script may be on it)
                fcntl.flock(lock, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                print(f"{name}: another run of benchmarks/mutation.py is on it; skipped", flush=True)
                continue
            refresh_copy(name)
            took = 0.0
            if not args.report_only:
                with open(WORK / f"{name}.log", "a") as log:
                    took = run_module(name, mutmut, args.children, log)
            configure(name)
            if not meta(name).exists():
                continue
            m = score_module(name, mutmut, equivalent)
        print(f"{name:18s} {m['total']:4d} mutants: {m['killed']} killed, {m['surviving']} surviving, "
              f"{m['equivalent']} equivalent, {m['not_checked']} not checked; score "
              f"{m['score'] if m['score'] is None else format(m['score'], '.1%')}", flush=True)
        m["children"] = args.children  # the run that gave the verdicts (a rescore keeps it)
        save(name, m, took, version, args.children)
    return 0


def rescore(names) -> int:
    """Re-read the equivalents file against the survivors and equivalents a run saved (the tool's verdicts are
    kept; an argued mutant leaves the denominator, a withdrawn argument puts it back)."""
    saved = (results_io.load_result("mutation") or {}).get("modules", {})
    equivalent = load_equivalent()
    for name in names:
        if name not in saved:
            continue
        m = dict(saved[name])
        module = original(MODULES[name]["path"])
        surviving, equivalents = [], []
        for record in m["surviving_mutants"] + m["equivalent_mutants"]:
            record = {k: v for k, v in record.items() if k != "why"}
            entry = next((e for e in equivalent if is_equivalent(e, module, record["function"], record["diff"])), None)
            (equivalents if entry else surviving).append({**record, "why": entry["why"]} if entry else record)
        surviving.sort(key=lambda r: _order(r["mutant"]))
        equivalents.sort(key=lambda r: _order(r["mutant"]))
        scored = m["total"] - len(equivalents) - m["not_checked"]
        m.update(surviving_mutants=surviving, equivalent_mutants=equivalents, surviving=len(surviving),
                 equivalent=len(equivalents), score=m["killed"] / scored if scored else None)
        print(f"{name:18s} rescored: {m['killed']} killed, {m['surviving']} surviving, {m['equivalent']} "
              f"equivalent; score {m['score'] if m['score'] is None else format(m['score'], '.1%')}", flush=True)
        WORK.mkdir(parents=True, exist_ok=True)
        previous = results_io.load_result("mutation") or {}
        save(name, m, 0.0, previous.get("tool", "mutmut"), previous.get("children", 1))
    return 0


def save(name: str, scored: dict, took: float, version: str, children: int) -> None:
    """Merge one module's figures into benchmarks/results/mutation.json (read again first: another run of this
    script may have saved another module meanwhile)."""
    with open(WORK / "save.lock", "w") as lock:
        fcntl.flock(lock, fcntl.LOCK_EX)
        _save(name, scored, took, version, children)


def _save(name: str, scored: dict, took: float, version: str, children: int) -> None:
    previous = results_io.load_result("mutation") or {}
    modules = {**previous.get("modules", {}), name: scored}
    seconds = dict(previous.get("seconds", {}))
    seconds[name] = round(seconds.get(name, 0.0) + took, 1)
    result = {"tool": version, "command": "benchmarks/mutation.py", "children": children,
              "equivalent_file": EQUIVALENT.relative_to(ROOT).as_posix(),
              "modules": {n: modules[n] for n in MODULES if n in modules}, "seconds": seconds,
              "not_run": [original(MODULES[n]["path"]) + (f" ({', '.join(MODULES[n]['only'])})" if "only" in MODULES[n]
                                                          else "") for n in MODULES if n not in modules]}
    measured = sorted({original(MODULES[n]["path"]) for n in modules}
                      | {t for n in modules for t in MODULES[n]["tests"]} | {f"{KILL_TESTS}*.py"}
                      | {"tests/conftest.py", EQUIVALENT.relative_to(ROOT).as_posix()})
    results_io.save_result("mutation", result, measures=measured, command="benchmarks/mutation.py")


if __name__ == "__main__":
    sys.exit(main())
