"""Shipped outputs hold no path of the machine that made them: the README, docs/, the examples' data and the
benchmark results (a path like /work/..., /tmp/... or /home/NAME/... says nothing to a reader elsewhere)."""

import re
import subprocess
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SHIPPED = ("README.md", "docs", "examples/data", "benchmarks/results", "benchmarks/RESULTS.md")
TEXT = {".md", ".json", ".csv", ".txt", ".html", ".js", ".svg", ".sha256"}
MACHINE_PATH = re.compile(r"""(?:^|[\s"'(=:,\[])(/(?:work|tmp|root|home/[\w.-]+|Users/[\w.-]+|private/var)/[\w.-]+)""")


def test_machine_path_pattern_finds_absolute_paths_only():
    found = [m.group(1) for m in MACHINE_PATH.finditer('a "/work/main/x" b /tmp/abc benchmarks/work/c /home/ann/y')]
    assert found == ["/work/main", "/tmp/abc", "/home/ann/y"]


def test_shipped_files_hold_no_machine_paths():
    listed = subprocess.run(["git", "ls-files", *SHIPPED], cwd=ROOT, capture_output=True, text=True, check=True)
    offenders = []
    for name in listed.stdout.split():
        path = ROOT / name
        if path.suffix not in TEXT or not path.is_file():
            continue
        text = path.read_text(encoding="utf-8", errors="replace")
        for m in MACHINE_PATH.finditer(text):
            offenders.append(f"{name}: {m.group(1)}")
    assert not offenders, offenders[:10]
