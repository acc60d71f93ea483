"""``--model NAME=PATH`` of the benchmarks that judge or time several model files (``robustness.py``,
``bench_grid.py``): the fixed ones and each candidate, or a one-line usage error (exit status 2)."""

import argparse
from pathlib import Path

ROOT = Path(__file__).parent.parent


def model_files(specs: list[str] | None, fixed: dict[str, Path], parser: argparse.ArgumentParser) -> dict[str, Path]:
    """``fixed`` and each ``NAME=PATH`` of ``specs`` (PATH relative to the checkout); a spec without a new NAME or
    naming no file is ``parser.error``, before any run starts."""
    models = dict(fixed)
    for spec in specs or []:
        name, _, path = spec.partition("=")
        if not name or not path or name in models:
            parser.error(f"--model takes NAME=PATH with a new NAME, got {spec!r}")
        if not (ROOT / path).is_file():
            parser.error(f"--model {spec}: no such model file")
        models[name] = (ROOT / path).resolve()
    return models
