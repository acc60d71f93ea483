"""Are two ``flatland infer`` result folders the same? Likelihood tables bit for bit, summaries and DataTrees
value for value.

Use it to show that a change of the code leaves the answers alone: run ``flatland infer`` on the same stimulus
with the code before (e.g. a ``git worktree`` of the older commit, with ``PYTHONPATH`` pointing at it) and
after, each into its own ``--out``, then

    .venv/bin/python benchmarks/compare_results.py BEFORE/ AFTER/ [--ignore KEY ...]

Every table of ``BEFORE/cache/`` is compared with the file of the same name (the same cache key) in
``AFTER/cache/`` by ``numpy.array_equal`` and dtype (the host timings, ``seconds``, are skipped); the keys of
``summary.json`` present in both (less ``--ignore``d ones) must be equal; every variable of every group of
``posterior.nc`` must be equal (less variables that are timings, ``--ignore-variable``). Exit status 0 when
everything agrees, 1 with the first difference otherwise.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

import numpy as np


def compare_tables(before: Path, after: Path) -> list[str]:
    lines = []
    for path in sorted((before / "cache").glob("*.npz")):
        other = after / "cache" / path.name
        if not other.exists():
            raise AssertionError(f"{other}: missing (the cache key differs, or the tables were not computed)")
        with np.load(path) as x, np.load(other) as y:
            if sorted(x.files) != sorted(y.files):
                raise AssertionError(f"{path.name}: arrays {sorted(x.files)} against {sorted(y.files)}")
            for key in x.files:
                if key == "seconds":
                    continue
                if not (x[key].dtype == y[key].dtype and np.array_equal(x[key], y[key], equal_nan=True)):
                    raise AssertionError(f"{path.name}: {key} differs")
                lines.append(f"{path.name} {key:30s} bit-identical {x[key].shape}")
    return lines


def compare_summaries(before: Path, after: Path, ignore: set[str]) -> list[str]:
    x, y = (json.loads((p / "summary.json").read_text()) for p in (before, after))
    for key in sorted((set(x) & set(y)) - ignore):
        if x[key] != y[key]:
            raise AssertionError(f"summary.json: {key!r} differs")
    return [f"summary.json: {len((set(x) & set(y)) - ignore)} shared keys equal; only in after: "
            f"{sorted(set(y) - set(x)) or 'none'}; only in before: {sorted(set(x) - set(y)) or 'none'}"]


def compare_trees(before: Path, after: Path, ignore: set[str]) -> list[str]:
    import xarray as xr

    x, y = xr.open_datatree(before / "posterior.nc"), xr.open_datatree(after / "posterior.nc")
    count = 0
    for group in x.groups:
        dx, dy = x[group].to_dataset(), y[group].to_dataset()
        for name in dx.data_vars:
            if name in ignore:
                continue
            if not np.array_equal(dx[name].values, dy[name].values, equal_nan=True):
                raise AssertionError(f"posterior.nc: {group}/{name} differs")
            count += 1
    return [f"posterior.nc: {count} variables in {len(x.groups)} groups equal"]


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("before", type=Path)
    parser.add_argument("after", type=Path)
    parser.add_argument("--ignore", action="append", default=[], help="summary.json key not to compare")
    parser.add_argument("--ignore-variable", action="append", default=["step_seconds"],
                        help="DataTree variable not to compare (default: step_seconds, a timing)")
    args = parser.parse_args(argv)
    try:
        lines = compare_tables(args.before, args.after)
        lines += compare_summaries(args.before, args.after, set(args.ignore))
        lines += compare_trees(args.before, args.after, set(args.ignore_variable))
    except AssertionError as err:
        print(f"different: {err}")
        return 1
    print("\n".join(lines))
    print("the same")
    return 0


if __name__ == "__main__":
    sys.exit(main())
