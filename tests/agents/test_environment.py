"""The PettingZoo environment: PettingZoo's API and seed tests, Eq. 1 rewards against hand-built cases, the
Gymnasium wrapper, bad input, and an environment episode saved as a stimulus and inferred by GSPI."""

import numpy as np
import pytest
from pettingzoo.test import parallel_api_test, parallel_seed_test

from flatland_ppl.agents.environment import FlatlandParallelEnv, single_agent_env
from flatland_ppl.agents.goals import ACTION_COSTS, Goal
from flatland_ppl.agents.planner.hierarchical import AgentMind
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import DIRECTIONS, Action, default_scene, reset


def test_pettingzoo_api_and_seed_tests_pass():
    parallel_api_test(FlatlandParallelEnv(max_steps=15), num_cycles=20)
    parallel_seed_test(lambda: FlatlandParallelEnv(max_steps=15))


def test_the_same_seed_and_actions_give_the_same_episode_and_another_seed_another_scene():
    def play(seed):
        env = FlatlandParallelEnv(max_steps=4)
        obs, _ = env.reset(seed=seed)
        out = [obs["orange"]]
        for a in (Action.E, Action.N, Action.GRAB, Action.S):
            obs, rewards, *_ = env.step({name: int(a) for name in env.agents})
            out += [obs["orange"], np.array(list(rewards.values()))]
        return out, env.scene

    (a, scene_a), (b, _), (_, scene_c) = play(5), play(5), play(6)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert scene_a != scene_c


def toward(scene, agent: int, point) -> tuple[int, int]:
    """The push action pointing most nearly from the agent to ``point``, and its opposite."""
    d = np.asarray(point) - np.asarray(reset(scene).positions[agent])
    best = int(np.argmax(DIRECTIONS @ d))
    return best, int(np.argmin(DIRECTIONS @ d))


def test_eq1_rewards_have_the_right_signs_for_a_neutral_agent_and_its_hinderer():
    scene = default_scene()
    landmark = 3
    orange = AgentMind(Goal("on", 0, landmark=landmark), 30.0, (0.0, 0.0))
    purple = AgentMind(Goal("on", 1, landmark=0), 30.0, (-1.0, 0.0), own_weight=0.0)  # hinders orange only
    env = FlatlandParallelEnv(scene, (orange, purple), max_steps=3)
    to, away = toward(scene, 0, scene.landmarks[landmark].centre)

    env.reset(seed=0)
    _, rewards, *_ = env.step({"orange": Action.NOOP, "purple": Action.NOOP})
    assert rewards == {"orange": 0.0, "purple": 0.0}  # nothing moves from rest, no-op costs nothing

    def pushed(action):
        """Both agents' summed rewards over 3 steps of orange pushing with ``action`` (purple idle)."""
        env.reset(seed=0)
        total = {"orange": 0.0, "purple": 0.0}
        for _ in range(3):
            _, rewards, *_ = env.step({"orange": action, "purple": Action.NOOP})
            total = {k: total[k] + rewards[k] for k in total}
        return total

    r_to, r_away = pushed(to), pushed(away)
    assert r_to["orange"] > 0 > r_away["orange"]
    # purple's reward is minus orange's progress (alpha -1, own weight 0), and it paid nothing for its no-ops
    assert r_to["purple"] == pytest.approx(-(r_to["orange"] + 3 * ACTION_COSTS[to]), abs=1e-12)
    assert r_away["purple"] == pytest.approx(-(r_away["orange"] + 3 * ACTION_COSTS[away]), abs=1e-12)


def test_bad_settings_and_steps_are_refused_with_their_reason():
    scene = default_scene()
    with pytest.raises(SettingsError, match="both scene and minds"):
        FlatlandParallelEnv(scene=scene)
    with pytest.raises(SettingsError, match="max_steps"):
        FlatlandParallelEnv(max_steps=0)
    with pytest.raises(SettingsError, match="render_mode"):
        FlatlandParallelEnv(render_mode="human")
    env = FlatlandParallelEnv(max_steps=1)
    env.reset(seed=1)
    with pytest.raises(SettingsError, match="no action for"):
        env.step({"orange": 0})
    with pytest.raises(SettingsError, match="outside 0..11"):
        env.step({"orange": 0, "purple": 12})
    env.step({"orange": 0, "purple": 0})
    with pytest.raises(SettingsError, match="episode is over"):
        env.step({"orange": 0, "purple": 0})


def test_rendering_gives_an_rgb_frame():
    env = FlatlandParallelEnv(max_steps=2, render_mode="rgb_array", render_size=120)
    env.reset(seed=2)
    image = env.render()
    assert image.dtype == np.uint8 and image.ndim == 3 and image.shape[2] == 3 and image.std() > 0


def test_gymnasium_wrapper_passes_the_env_checker_and_is_seeded():
    from gymnasium.utils.env_checker import check_env

    from flatland_ppl.agents.planner.hierarchical import PlannerConfig
    from flatland_ppl.agents.planner.mcts import MCTSConfig

    tiny = PlannerConfig(mcts=MCTSConfig(simulations=2, depth=1))
    check_env(single_agent_env(0, planner=tiny, max_steps=3), skip_render_check=True)

    def play():
        env = single_agent_env(1, planner=tiny, max_steps=3)
        obs, _ = env.reset(seed=4)
        out = [obs]
        for _ in range(3):
            obs, reward, terminated, truncated, _ = env.step(Action.W)
            out.append(obs)
        assert truncated and not terminated
        return out

    assert all(np.array_equal(x, y) for x, y in zip(play(), play()))
    with pytest.raises(SettingsError, match="agent slot 2"):
        single_agent_env(2)


def test_an_environment_episode_is_a_stimulus_gspi_infers(tmp_path):
    from flatland_ppl.gspi.run import run_exact
    from flatland_ppl.physics.stimulus import load_stimulus, save_stimulus
    from flatland_ppl.results.summary import summarise
    from flatland_ppl.settings import Execution, SearchBudget

    env = FlatlandParallelEnv(max_steps=4)
    env.reset(seed=7)
    with pytest.raises(SettingsError, match="no step was played"):
        env.to_stimulus()
    for a in (Action.E, Action.E, Action.N, Action.N):
        env.step({"orange": int(a), "purple": int(Action.S)})
    save_stimulus(tmp_path / "env.npz", env.to_stimulus("env"))
    stim = load_stimulus(tmp_path / "env.npz")
    assert stim.n_frames == 4 * stim.params.frames_per_decision
    played = [int(Action.E), int(Action.E), int(Action.N), int(Action.N)]
    assert stim.actions.tolist() == [[a, int(Action.S)] for a in played]
    run = run_exact(stim, "models/gspi.py", budget=SearchBudget(simulations=4, depth=2),
                    execution=Execution(workers=1, progress=False))
    summary = summarise(run)
    np.testing.assert_allclose(np.asarray(summary.goal_label_probs).sum(axis=1), 1.0, rtol=1e-9)
    np.testing.assert_allclose(np.sum(summary.relationship_probs), 1.0, rtol=1e-9)
    assert stim.ground_truth["outcomes"]["goal_labels"][0] in summary.goal_labels[0]
