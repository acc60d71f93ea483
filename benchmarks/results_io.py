"""Where benchmark scripts leave their figures (one JSON file each in benchmarks/results/), when they were
measured, and the checkouts of earlier commits that before-and-after benchmarks run.

The results are shipped, so they hold no path of the machine that made them: ``save_result`` writes paths in this
checkout relative to it, in the temporary folder as ``$TMPDIR/...`` and in the home folder as ``~/...``
(``portable``). ``.venv/bin/python benchmarks/results_io.py`` rewrites the results already there the same way
(keeping their provenance as it is).

**Provenance.** ``save_result(name, result, measures=...)`` records, under ``"provenance"``, the commit (HEAD), whether
the code it measured had uncommitted changes (``dirty``, with those files), the date, the machine, the command and
a content hash of *the code it measured*: the files matched by ``measures`` (globs relative to the checkout, git
pathspec style: ``**`` crosses folders, ``!`` leaves files out), the running script always among them. The hash is
of the files' contents, not of the commit, so a commit that touches only other files (the README) leaves a result
fresh; ``state`` compares it with the code as it is now (``benchmarks/report.py`` and ``benchmarks/run_all.py
--stale`` use it). A benchmark declares what it measures from the layers below, each with what it stands on.

**Work folders.** What a benchmark resumes from or shares with another (stimuli, likelihood tables, judgements,
its own rows) lives in a work folder claimed with ``current_work(folder, also=...)``: the folder records the
hash of the package (and of ``also``, the files only its own benchmark reads) in ``code.json``; a folder left by
other code, or from before folders recorded it, is moved aside to ``<folder>.stale`` (replacing an older one) and
begun again. So a fresh result is never one computed partly from an earlier version's work.
"""

import datetime
import hashlib
import json
import os
import platform
import re
import shlex
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path
from typing import NamedTuple

RESULTS = Path(__file__).parent / "results"
ROOT = Path(__file__).resolve().parent.parent
PAPER_FIGURES = Path(__file__).parent / "data" / "paper_figures.json"

# what a benchmark measures, layer by layer (the package's layers, checked by import-linter in pyproject.toml)
GROUND = ("flatland_ppl/__init__.py", "flatland_ppl/errors.py", "flatland_ppl/settings.py",
          "flatland_ppl/vocabulary.py", "flatland_ppl/parallel.py")
PHYSICS = (*GROUND, "physics/**")  # physics/ is flatland_ppl.physics, its C code included
AGENTS = (*PHYSICS, "flatland_ppl/agents/**/*.py")
GSPI = (*AGENTS, "flatland_ppl/inference/**/*.py", "flatland_ppl/gspi/**/*.py", "flatland_ppl/results/**/*.py",
        "models/**")
EVALUATION = (*GSPI, "flatland_ppl/evaluation/**/*.py")
PACKAGE = ("flatland_ppl/**/*.py", "physics/**", "models/**")  # the default: all of it
UNCOMMITTED_SHOWN = 20  # at most this many uncommitted files are named in a result


def worktree(commit: str) -> Path:
    """A checkout of ``commit`` (a git worktree in the temporary folder, made once) to run as "before", its
    bytecode compiled as ``make setup`` compiles this checkout's (``compile_bytecode``)."""
    path = Path(tempfile.gettempdir()) / f"flatland_before_{commit[:12]}"
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit], check=True,
                       capture_output=True)
    compile_bytecode(path)
    return path


def compile_bytecode(root: Path = ROOT) -> None:
    """Compile the packages' bytecode in the checkout at ``root``, as the Makefile's ``bytecode`` target does (where
    PYTHONDONTWRITEBYTECODE is set no process writes it, so every process of a measurement would compile the
    sources again): "before" and "after" start the same way."""
    packages = [str(root / name) for name in ("flatland_ppl", "physics") if (root / name).is_dir()]
    if packages:
        subprocess.run([sys.executable, "-m", "compileall", "-q", *packages], check=True, capture_output=True)


def _git(root: Path, *args: str) -> str | None:
    """The output of ``git -C root ARGS``, or None when git is missing or fails (not a checkout)."""
    try:
        done = subprocess.run(["git", "-C", str(root), *args], capture_output=True, text=True)
    except OSError:
        return None
    return done.stdout if done.returncode == 0 else None


def head_commit(root: Path | None = None) -> str:
    """This checkout's commit, short."""
    return (_git(root or ROOT, "rev-parse", "--short", "HEAD") or "").strip()


def _pathspecs(measures) -> list[str]:
    """git pathspecs of the globs of ``measures`` ("!glob" leaves files out)."""
    return [f":(glob,exclude){m[1:]}" if m.startswith("!") else f":(glob){m}" for m in measures]


def measured_files(measures, root: Path | None = None) -> list[str] | None:
    """The files of the checkout ``root`` that ``measures`` matches: committed or not, but not ignored by git, and
    present; relative, sorted. None when ``root`` is not a git checkout."""
    root = Path(root or ROOT)
    if not any(not m.startswith("!") for m in measures):
        return []
    out = _git(root, "ls-files", "-z", "--cached", "--others", "--exclude-standard", "--", *_pathspecs(measures))
    if out is None:
        return None
    return sorted({name for name in out.split("\0") if name and os.path.lexists(root / name)})


def code_hash(measures, root: Path | None = None) -> str | None:
    """sha256 over the sorted (path, sha256 of content) of the measured files; a symbolic link counts as its target's
    name. It changes when a measured file is changed, added, removed or renamed, and only then."""
    root = Path(root or ROOT)
    files = measured_files(measures, root)
    if files is None:
        return None
    total = hashlib.sha256()
    for name in files:
        path = root / name
        content = os.readlink(path).encode() if path.is_symlink() else path.read_bytes()
        total.update(f"{name}\0{hashlib.sha256(content).hexdigest()}\n".encode())
    return "sha256:" + total.hexdigest()


def uncommitted(measures, root: Path | None = None) -> list[str]:
    """The measured files whose content differs from HEAD's (changed, staged, added, untracked or deleted)."""
    out = _git(Path(root or ROOT), "status", "--porcelain=v1", "-z", "--untracked-files=all", "--",
               *_pathspecs(measures))
    if not out:
        return []
    entries, names, skip = out.split("\0"), [], False
    for entry in entries:
        if skip:  # the source of a rename
            skip = False
            continue
        if len(entry) > 3:
            names.append(entry[3:])
            skip = entry[0] in "RC"
    return sorted(set(names))


def running_script(root: Path | None = None) -> str | None:
    """The script this process runs (``sys.argv[0]``), relative to the checkout, if it is one of the checkout's."""
    root = Path(root or ROOT).resolve()
    try:
        rel = Path(sys.argv[0]).resolve().relative_to(root)
    except (ValueError, OSError, IndexError):
        return None
    return None if rel.parts[:1] == (".venv",) or not (root / rel).is_file() else rel.as_posix()


def machine() -> dict:
    return {"platform": platform.platform(), "processor": platform.machine(), "cores": os.cpu_count(),
            "python": platform.python_version()}


def provenance(measures=PACKAGE, command: str | None = None, root: Path | None = None) -> dict:
    """When, where and on what code a result was measured (see the module's docstring)."""
    root = Path(root or ROOT)
    measures = list(dict.fromkeys(measures))
    script = running_script(root)
    if script and script not in measures:
        measures.append(script)
    head = (_git(root, "rev-parse", "HEAD") or "").strip() or None
    dirty = uncommitted(measures, root) if head else []
    return {"commit": head, "commit_date": (_git(root, "show", "-s", "--format=%cI", "HEAD") or "").strip() or None,
            "dirty": bool(dirty), "uncommitted": dirty[:UNCOMMITTED_SHOWN],
            "date": datetime.datetime.now(datetime.timezone.utc).isoformat(timespec="seconds"),
            "machine": machine(), "command": command, "measures": measures,
            "files": len(measured_files(measures, root) or []), "code_hash": code_hash(measures, root)}


def rerun_command(command: str | None) -> str | None:
    """A benchmark's own ``"command"`` (``benchmarks/x.py ARGS``) as one runs it: with the venv's Python."""
    if not command:
        if not running_script():
            return None
        command = shlex.join([running_script(), *sys.argv[1:]])
    command = command.strip()
    return f".venv/bin/python {command}" if command.startswith("benchmarks/") else command


def _machine_prefixes() -> list[tuple[re.Pattern, str]]:
    """(a folder of this machine, as a pattern matching it where a path starts, its portable spelling)."""
    out = []
    for folder, shown in ((ROOT, ""), (Path(tempfile.gettempdir()), "$TMPDIR/"), (Path.home(), "~/")):
        for spelling in dict.fromkeys((str(folder), os.path.realpath(folder))):
            if spelling not in ("", "/"):
                out.append((re.compile(r"(?<![\w.~$/-])" + re.escape(spelling.rstrip("/")) + r"(/|(?![\w.-]))"),
                            shown))
    return out


def portable(value):
    """``value`` (JSON data) with this machine's paths made portable: in this checkout relative to it (the checkout
    itself "."), in the temporary folder ``$TMPDIR/...``, in the home folder ``~/...``."""
    if isinstance(value, dict):
        return {portable(k): portable(v) for k, v in value.items()}
    if isinstance(value, list):
        return [portable(v) for v in value]
    if isinstance(value, str):
        for pattern, shown in _machine_prefixes():
            value = pattern.sub(lambda m: shown if m.group(1) == "/" else (shown.rstrip("/") or "."), value)
        return value
    return value


def _write(name: str, data: dict) -> Path:
    """Write ``data`` to RESULTS/<name>.json with portable paths, atomically."""
    RESULTS.mkdir(parents=True, exist_ok=True)
    path = RESULTS / f"{name}.json"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(portable(data), indent=1))
    os.replace(tmp, path)
    return path


def save_result(name: str, result: dict, *, measures=PACKAGE, command: str | None = None,
                root: Path | None = None) -> Path:
    """Write ``result`` to benchmarks/results/<name>.json (read by report.py) with its ``"provenance"``: the code
    of ``measures`` (globs; the running script is added) in the checkout ``root`` (this one by default; a benchmark
    that measures another checkout, e.g. a fresh clone, names it), the command (``command``, else the result's own
    ``"command"``), the commit, the date and the machine."""
    record = {k: v for k, v in result.items() if k != "provenance"}
    record["provenance"] = provenance(measures, rerun_command(command or result.get("command")), root)
    return _write(name, record)


def current_work(folder: Path, also=()) -> Path:
    """``folder``, made for the code as it is now (the package, and the files of ``also``): a folder whose
    ``code.json`` names other code (or that has none) is moved to ``<folder>.stale`` first. Returns ``folder``."""
    folder = Path(folder)
    digest = code_hash([*PACKAGE, *also])
    if digest is None:  # no git here: nothing to compare with
        folder.mkdir(parents=True, exist_ok=True)
        return folder
    stamp = folder / "code.json"
    wanted = {"code_hash": digest, "measures": [*PACKAGE, *also]}
    if folder.exists() and any(folder.iterdir()):
        try:
            recorded = json.loads(stamp.read_text())
        except (OSError, ValueError):
            recorded = None
        if recorded == wanted:
            return folder
        aside = folder.with_name(folder.name + ".stale")
        if aside.exists():
            shutil.rmtree(aside)
        folder.rename(aside)
        print(f"{folder}: left by other code; moved to {aside}, starting again", file=sys.stderr, flush=True)
    folder.mkdir(parents=True, exist_ok=True)
    stamp.write_text(json.dumps(wanted, indent=1))
    return folder


def load_result(name: str) -> dict | None:
    path = RESULTS / f"{name}.json"
    return json.loads(path.read_text()) if path.exists() else None


class State(NamedTuple):
    """A result's freshness: ``state`` is "fresh" (the code it measured is the code now), "stale" (it changed since),
    "unrecorded" (measured before provenance was kept), "missing" (no results file) or "unknown" (no git here)."""
    state: str
    commit: str | None = None  # short
    date: str | None = None  # YYYY-MM-DD
    dirty: bool = False
    changed: tuple[str, ...] = ()  # measured files changed since the commit (as git sees them), a few
    command: str | None = None  # the command recorded with the result


def state(name: str, root: Path | None = None) -> State:
    """Is benchmarks/results/<name>.json still a measurement of the code as it is now?"""
    result = load_result(name)
    if result is None:
        return State("missing")
    p = result.get("provenance")
    if not isinstance(p, dict) or not p.get("code_hash"):
        return State("unrecorded", command=rerun_command(result.get("command")))
    root = Path(root or ROOT)
    commit = p.get("commit")
    info = dict(commit=commit[:7] if commit else None, date=(p.get("date") or "")[:10] or None,
                dirty=bool(p.get("dirty")), command=p.get("command"))
    now = code_hash(p.get("measures") or [], root)
    if now is None:
        return State("unknown", **info)
    if now == p["code_hash"]:
        return State("fresh", **info)
    changed = ()
    if commit:
        since = _git(root, "diff", "--name-only", commit, "--", *_pathspecs(p["measures"]))
        untracked = _git(root, "ls-files", "--others", "--exclude-standard", "--", *_pathspecs(p["measures"]))
        changed = tuple(sorted({*(since or "").split(), *(untracked or "").split()}))
    return State("stale", changed=changed, **info)


def paper_figures() -> dict:
    """The paper's figures (benchmarks/data/paper_figures.json), each with where in the paper it is."""
    return json.loads(PAPER_FIGURES.read_text())


def paper_figure(key: str):
    """The values of one of the paper's figures, e.g. ``paper_figure("table1_humans_vs_truth")["goal"]``."""
    return paper_figures()["figures"][key]["values"]


if __name__ == "__main__":  # rewrite the results already saved with portable paths (their provenance unchanged)
    for saved in sorted(RESULTS.glob("*.json")):
        data = json.loads(saved.read_text())
        if portable(data) != data:
            _write(saved.stem, data)
            print(f"rewrote {saved.relative_to(ROOT)} with portable paths")
