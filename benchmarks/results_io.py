"""Where benchmark scripts leave their figures: one JSON file each in benchmarks/results/."""

import json
from pathlib import Path

RESULTS = Path(__file__).parent / "results"


def save_result(name: str, result: dict) -> Path:
    """Write ``result`` to benchmarks/results/<name>.json (read by report.py)."""
    RESULTS.mkdir(exist_ok=True)
    path = RESULTS / f"{name}.json"
    path.write_text(json.dumps(result, indent=1))
    return path
