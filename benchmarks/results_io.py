"""Where benchmark scripts leave their figures (one JSON file each in benchmarks/results/), and the checkouts of
earlier commits that before-and-after benchmarks run.

The results are shipped, so they hold no path of the machine that made them: ``save_result`` writes paths in this
checkout relative to it, in the temporary folder as ``$TMPDIR/...`` and in the home folder as ``~/...``
(``portable``). ``.venv/bin/python benchmarks/results_io.py`` rewrites the results already there the same way.
"""

import json
import os
import re
import subprocess
import tempfile
from pathlib import Path

RESULTS = Path(__file__).parent / "results"
ROOT = Path(__file__).resolve().parent.parent


def worktree(commit: str) -> Path:
    """A checkout of ``commit`` (a git worktree in the temporary folder, made once) to run as "before"."""
    path = Path(tempfile.gettempdir()) / f"flatland_before_{commit[:12]}"
    if not path.exists():
        subprocess.run(["git", "-C", str(ROOT), "worktree", "add", "--detach", str(path), commit], check=True,
                       capture_output=True)
    return path


def head_commit() -> str:
    """This checkout's commit, short."""
    return subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                          text=True).stdout.strip()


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


def save_result(name: str, result: dict) -> Path:
    """Write ``result`` to benchmarks/results/<name>.json (read by report.py), with portable paths, atomically."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    tmp = path.with_name(f".{path.name}.{os.getpid()}.tmp")
    tmp.write_text(json.dumps(portable(result), indent=1))
    os.replace(tmp, path)
    return path


if __name__ == "__main__":  # rewrite the results already saved with portable paths
    for saved in sorted(RESULTS.glob("*.json")):
        data = json.loads(saved.read_text())
        if portable(data) != data:
            save_result(saved.stem, data)
            print(f"rewrote {saved.relative_to(ROOT)} with portable paths")
