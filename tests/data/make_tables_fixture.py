"""Write the likelihood-table fixture (issue #16): a short generated stimulus and its tables and predicted states
as the reference implementation computes them, committed before the planner's inner loop was compiled, so that
``tests/gspi/test_tables_fixture.py`` can tell whether any later implementation changes a single bit.

    .venv/bin/python tests/data/make_tables_fixture.py      # only to record a deliberate change of the tables
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
STIMULUS = HERE / "tables_fixture_stimulus.npz"
TABLES = HERE / "tables_fixture_tables.npz"
GENERATOR = dict(duration=1.0, simulations=12, depth=3)
SEED, INDEX = 16, 3


def settings():
    from flatland_ppl.gspi.tables import TableSettings
    from flatland_ppl.settings import SearchBudget

    return TableSettings(strengths=(20.0, 30.0, 45.0), budget=SearchBudget(simulations=24, depth=3),
                         keep_predictions=True)


def compute(stim):
    from flatland_ppl.gspi.tables import compute_tables_with_predictions
    from flatland_ppl.settings import Execution

    tables, predictions = compute_tables_with_predictions(stim, settings(), Execution(workers=1, progress=False))
    arrays = {k: v for k, v in tables._asdict().items() if k != "seconds"}  # host seconds vary run to run
    arrays.update({f"prediction_{k}": v for k, v in predictions._asdict().items()})
    return arrays


def main():
    from flatland_ppl.agents.generator import GeneratorConfig, generate_one
    from flatland_ppl.physics.stimulus import save_stimulus

    stim = generate_one(INDEX, SEED, GeneratorConfig(**GENERATOR))
    save_stimulus(STIMULUS, stim)
    np.savez_compressed(TABLES, **compute(stim))
    print(f"wrote {STIMULUS} and {TABLES}")


if __name__ == "__main__":
    main()
