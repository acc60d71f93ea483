"""Where benchmark scripts leave their figures (one JSON file each in benchmarks/results/), and the checkouts of
earlier commits that before-and-after benchmarks run."""

import json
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


def save_result(name: str, result: dict) -> Path:
    """Write ``result`` to benchmarks/results/<name>.json (read by report.py)."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(result, indent=1))
    return path
