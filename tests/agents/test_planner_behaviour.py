"""The help and hinder effects on a small fixed set of scenes (the full measurement: benchmarks/behaviour.py)."""

import numpy as np

from flatland_ppl.agents.episodes import run_episode
from flatland_ppl.agents.generator import GeneratorConfig, sample_setup, stimulus_seed
from flatland_ppl.agents.planner.hierarchical import AgentMind

CONFIG = GeneratorConfig(alpha_levels=(0.0,), require_reachable=True, simulations=60, depth=5)
SCENES = (0, 1, 2, 3)
STEPS = 60


def purple_success(index, alpha, own):
    rng = stimulus_seed(2000, index)
    scene, minds = sample_setup(rng, CONFIG)
    orange = AgentMind(minds[0].goal, minds[0].strength, (0.0, alpha), own_weight=own)
    ep = run_episode(scene, (orange, minds[1]), stimulus_seed(3000, index), n_decisions=STEPS,
                     config=CONFIG.planner())
    return ep.success_frame[1]


def test_hinderer_lowers_success_and_helper_does_not():
    idle = np.array([purple_success(i, 0.0, 0.0) for i in SCENES])
    hinder = np.array([purple_success(i, -1.0, 0.0) for i in SCENES])
    help_ = np.array([purple_success(i, 1.0, 0.0) for i in SCENES])
    never = 10 ** 6
    t_idle, t_hinder, t_help = (np.where(x < 0, never, x) for x in (idle, hinder, help_))
    assert (hinder >= 0).sum() < (idle >= 0).sum(), (idle, hinder)
    assert np.all(t_hinder >= t_idle), (idle, hinder)
    assert (help_ >= 0).sum() >= (idle >= 0).sum(), (idle, help_)
