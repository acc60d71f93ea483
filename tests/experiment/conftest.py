"""Shared by the experiment's tests: a small built site (5 one-second stimuli), built once per session."""

import pytest

from flatland_ppl.agents.generator import GeneratorConfig, generate
from flatland_ppl.experiment.build import BuildOptions, build_site

OPTIONS = BuildOptions(per_subject=2, practice=1, attention_checks=1, seed=4)


@pytest.fixture(scope="session")
def small_site(tmp_path_factory):
    root = tmp_path_factory.mktemp("site")
    generate(root / "stimuli", n=5, seed=31, config=GeneratorConfig(duration=1.0, simulations=4), workers=1,
             progress=False)
    study = build_site([root / "stimuli"], root / "site", OPTIONS, progress=False)
    return {"root": root, "stimuli": root / "stimuli", "site": root / "site", "study": study}
