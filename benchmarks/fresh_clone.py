"""The README's two commands timed on a fresh clone: ``make demo`` from nothing, then ``make test``.

``make demo``'s time includes the set-up (``.venv``, the C build, npm's packages); ``make test`` runs after it, and
its passed, failed and skipped tests are counted.

Clones a commit of this checkout (HEAD by default: the committed code, not the working tree's changes) into the
temporary folder, runs ``make demo`` and then ``make test`` there with a clean environment (no active venv), and
writes ``benchmarks/results/fresh_clone.json``, its provenance taken from the clone. The clone is removed afterwards
(``--keep`` keeps it). Takes about ten minutes of both cores; pip's cache (warm or not) is noted with the result.

Usage:  .venv/bin/python benchmarks/fresh_clone.py              (``--dry-run``: clone and say what it would run)
"""

import argparse
import os
import platform
import re
import shutil
import subprocess
import sys
import tempfile
import time
from pathlib import Path

from results_io import PACKAGE, ROOT, code_hash, save_result

# what the two commands build, run and test (the README, whose figures these are, left out)
MEASURES = (*PACKAGE, "!flatland_ppl/experiment/web/node_modules/**", "flatland_ppl/experiment/web/**", "tests/**",
            "examples/**", "tools/**", "Makefile", "pyproject.toml", "setup.py", "benchmarks/fresh_clone.py")
STEPS = (("demo", ["make", "demo"]), ("test", ["make", "test"]))


def clean_environment() -> dict:
    """This process's environment without its virtual environment, so that the clone makes and uses its own."""
    env = {k: v for k, v in os.environ.items() if k not in ("VIRTUAL_ENV", "PYTHONPATH", "PYTHONHOME")}
    venv_bin = str(ROOT / ".venv" / "bin")
    env["PATH"] = os.pathsep.join(p for p in env.get("PATH", "").split(os.pathsep) if p.rstrip("/") != venv_bin)
    return env


def pip_cache_warm() -> bool:
    """Whether pip's cache already holds files (then the set-up installs from it rather than downloading)."""
    done = subprocess.run([sys.executable, "-m", "pip", "cache", "dir"], capture_output=True, text=True)
    folder = Path(done.stdout.strip()) if done.returncode == 0 and done.stdout.strip() else None
    return bool(folder and folder.is_dir() and any(folder.iterdir()))


def pytest_counts(output: str) -> dict:
    """The counts of pytest's last summary line ("717 passed, 3 skipped in 449.12s")."""
    lines = [line for line in output.splitlines() if re.search(r"\b(passed|failed|error|errors)\b", line)]
    last = lines[-1] if lines else ""
    counts = {word: int(n) for n, word in re.findall(r"(\d+) (passed|failed|skipped|deselected|xfailed|xpassed)", last)}
    counts["errors"] = sum(int(n) for n in re.findall(r"(\d+) errors?\b", last))
    return counts


def clone(commit: str, into: Path) -> str:
    subprocess.run(["git", "clone", "--quiet", "--no-checkout", str(ROOT), str(into)], check=True)
    subprocess.run(["git", "-C", str(into), "checkout", "--quiet", "--detach", commit], check=True)
    return subprocess.run(["git", "-C", str(into), "rev-parse", "--short", "HEAD"], capture_output=True, text=True,
                          check=True).stdout.strip()


def run_step(argv: list[str], cwd: Path, env: dict, log: Path) -> tuple[float, int, str]:
    started = time.perf_counter()
    with log.open("w") as out:
        done = subprocess.run(argv, cwd=cwd, env=env, stdout=out, stderr=subprocess.STDOUT)
    return time.perf_counter() - started, done.returncode, log.read_text(errors="replace")


def main(argv=None):
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--commit", default="HEAD", help="the commit to clone (default: HEAD)")
    parser.add_argument("--skip-test", action="store_true", help="time make demo only")
    parser.add_argument("--dry-run", action="store_true", help="clone, print the steps and the code's hash; run "
                        "nothing and save nothing")
    parser.add_argument("--keep", action="store_true", help="keep the clone (and its logs) in the temporary folder")
    args = parser.parse_args(argv)
    folder = Path(tempfile.mkdtemp(prefix="flatland_fresh_clone_"))
    work = folder / "clone"
    try:
        short = clone(args.commit, work)
        steps = [(name, cmd) for name, cmd in STEPS if not (args.skip_test and name == "test")]
        if args.dry_run:
            print(f"cloned {short} into {work}; the code measured: {code_hash(MEASURES, work)}")
            for name, cmd in steps:
                print(f"would run in the clone: {' '.join(cmd)}")
            return 0
        warm, env, code = pip_cache_warm(), clean_environment(), code_hash(MEASURES, work)
        result = {"commit": short, "pip_cache_warm": warm}
        for name, cmd in steps:
            print(f"$ {' '.join(cmd)}   (in a fresh clone of {short})", flush=True)
            seconds, status, output = run_step(cmd, work, env, folder / f"{name}.log")
            result[f"{name}_seconds"], result[f"{name}_returncode"] = seconds, status
            print(f"  {seconds:.0f} s, exit status {status}", flush=True)
            if name == "demo" and status != 0:
                sys.exit(f"fresh_clone: make demo failed (exit status {status}); its output ends:\n"
                         + "\n".join(output.splitlines()[-30:]))
            if name == "test":
                result["tests"] = pytest_counts(output)
        result.update({
            "run_changed_measured_files": code_hash(MEASURES, work) != code,  # then the provenance is of the after
            "machine": f"{platform.machine()}, {os.cpu_count()} cores, Python {platform.python_version()}",
            "command": "benchmarks/fresh_clone.py" + (f" --commit {args.commit}" if args.commit != "HEAD" else "")
                       + (" --skip-test" if args.skip_test else ""),
        })
        print(f"wrote {save_result('fresh_clone', result, measures=MEASURES, root=work)}")
        return 0
    finally:
        if args.keep:
            print(f"kept {folder}")
        else:
            shutil.rmtree(folder, ignore_errors=True)


if __name__ == "__main__":
    sys.exit(main())
