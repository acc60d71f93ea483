"""Flatland as a multi-agent environment: a PettingZoo ``ParallelEnv`` and a Gymnasium single-agent wrapper.

The world is the one the generator and GSPI use (``flatland_ppl.physics``): every ``step`` holds each agent's
action (one of the 12: eight pushes, stop, no-op, grab, release) for one decision step (0.1 s) with the agent's
strength. Each agent has a mind (``AgentMind``: a personal goal, a strength, alpha towards the other, the
weight w on its own goal) and is rewarded by the paper's Eq. 1 as the planner values plans,

    r_i = w_i ΔR(s, g_i) + Σ_j alpha_ij ΔR(s, g_j) - C(a_i),

ΔR the change over the step of R(s, g) = phi_g(s) (the planner's cost-to-go potential, ``planner/potentials``,
built at the step's start) and C the action cost (``goals.ACTION_COSTS``). Observations are the world state:
positions and velocities of every entity and what each agent holds (-1: nothing), one float32 vector, the same
for every agent (the world is fully observed); ``render_mode="rgb_array"`` renders the current frame.

The scene and minds are given, or drawn by the generator's scene sampling at every ``reset(seed=...)``
(``flatland_ppl.agents.generator.sample_setup``), so an episode is a pure function of the seed and the actions.
An episode is truncated after ``max_steps`` decision steps; ``to_stimulus()`` packages what was played, with the
minds as ground truth, as a stimulus that ``flatland infer`` reads: GSPI can interpret any policy's behaviour.
"""

from __future__ import annotations

import numpy as np
from gymnasium import spaces
from pettingzoo import ParallelEnv

from flatland_ppl.agents.goals import ACTION_COSTS
from flatland_ppl.agents.planner.hierarchical import DISTANCE_SCALE, AgentMind, PlannerConfig, plan, sample_action
from flatland_ppl.agents.planner.mcts import MCTSConfig
from flatland_ppl.agents.planner.potentials import Objective, Potential
from flatland_ppl.errors import SettingsError
from flatland_ppl.physics import DEFAULT_PARAMS, N_ACTIONS, Frames, SceneSpec, Simulator, reset

ENV_NAME = "flatland_v0"


def eq1_reward(scene: SceneSpec, slot: int, minds, before, after, action: int) -> float:
    """Agent ``slot``'s reward for one step from state ``before`` to ``after`` (Eq. 1, see the module)."""
    agents = scene.agent_indices
    me = minds[slot]
    reward = -float(ACTION_COSTS[int(action)])
    weights = {slot: me.own_weight}
    for j in range(len(minds)):
        if j != slot and j < len(me.alpha) and me.alpha[j] != 0:
            weights[j] = me.alpha[j]
    for j, weight in weights.items():
        if weight == 0:
            continue
        r = Potential(scene, agents[j], Objective(minds[j].goal, agents[j]), before.positions, before.attached)
        reward += weight * (r(after.positions, after.attached) - r(before.positions, before.attached)) / DISTANCE_SCALE
    return float(reward)


class FlatlandParallelEnv(ParallelEnv):
    """The PettingZoo ``ParallelEnv`` over Flatland (see the module docstring).

    ``scene`` and ``minds`` fix the set-up (both or neither); without them each ``reset`` draws one with the
    generator's sampling from its seed. ``max_steps``: decision steps before truncation (100 = 10 s).
    """

    metadata = {"name": ENV_NAME, "render_modes": ["rgb_array"], "is_parallelizable": True, "render_fps": 10}

    def __init__(self, scene: SceneSpec | None = None, minds: tuple[AgentMind, ...] | None = None, *,
                 max_steps: int = 100, render_mode: str | None = None, render_size: int = 240):
        if (scene is None) != (minds is None):
            raise SettingsError("FlatlandParallelEnv: give both scene and minds, or neither (drawn at reset)")
        if scene is not None and len(minds) != len(scene.agent_indices):
            raise SettingsError(f"FlatlandParallelEnv: the scene has {len(scene.agent_indices)} agents, "
                                f"got {len(minds)} minds")
        if int(max_steps) < 1:
            raise SettingsError(f"FlatlandParallelEnv: max_steps must be >= 1, got {max_steps}")
        if render_mode not in (None, "rgb_array"):
            raise SettingsError(f"FlatlandParallelEnv: render_mode must be None or 'rgb_array', got {render_mode!r}")
        self._fixed = (scene, tuple(minds)) if scene is not None else None
        self.max_steps, self.render_mode, self.render_size = int(max_steps), render_mode, int(render_size)
        self.scene, self.minds = self._fixed or self._draw(np.random.default_rng(0))
        self.possible_agents = [self.scene.entities[i].name for i in self.scene.agent_indices]
        n, m = len(self.scene.entities), len(self.possible_agents)
        self.observation_spaces = {a: spaces.Box(low=-np.inf, high=np.inf, shape=(4 * n + m,), dtype=np.float32)
                                   for a in self.possible_agents}
        self.action_spaces = {a: spaces.Discrete(N_ACTIONS) for a in self.possible_agents}
        self.agents: list[str] = []
        self._world: Simulator | None = None
        self._frames: list[Frames] = []
        self._actions: list[list[int]] = []
        self._seed: int | None = None

    @staticmethod
    def _draw(rng: np.random.Generator):
        from flatland_ppl.agents.generator import GeneratorConfig, sample_setup

        return sample_setup(rng, GeneratorConfig())

    def observation_space(self, agent: str):
        return self.observation_spaces[agent]

    def action_space(self, agent: str):
        return self.action_spaces[agent]

    def _observation(self) -> np.ndarray:
        s = self._world.snapshot()
        return np.concatenate([s.positions.ravel(), s.velocities.ravel(), s.attached]).astype(np.float32)

    def _observations(self) -> dict:
        obs = self._observation()
        return {a: obs.copy() for a in self.agents}

    def reset(self, seed: int | None = None, options: dict | None = None):
        if seed is not None:
            self._seed = int(seed)
        if self._fixed is None:
            scene, minds = self._draw(np.random.default_rng(self._seed))
            if len(scene.agent_indices) != len(self.possible_agents):  # pragma: no cover - the generator's 2 agents
                raise SettingsError("the drawn scene changed the number of agents")
            self.scene, self.minds = scene, minds
        self.agents = list(self.possible_agents)
        self._world = Simulator(self.scene, DEFAULT_PARAMS)
        self._world.restore(reset(self.scene, DEFAULT_PARAMS))
        self._frames, self._actions = [], []
        return self._observations(), {a: {"goal": self.minds[k].goal.label(self.scene, self.scene.agent_indices[k])}
                                      for k, a in enumerate(self.agents)}

    def step(self, actions: dict):
        if not self.agents:
            raise SettingsError("FlatlandParallelEnv.step: the episode is over; call reset() first")
        missing = [a for a in self.agents if a not in actions]
        if missing:
            raise SettingsError(f"FlatlandParallelEnv.step: no action for {missing}")
        acts = []
        for a in self.agents:
            act = int(actions[a])
            if not 0 <= act < N_ACTIONS:
                raise SettingsError(f"FlatlandParallelEnv.step: action {act} of {a} is outside 0..{N_ACTIONS - 1}")
            acts.append(act)
        before = self._world.snapshot()
        self._frames.append(self._world.advance(acts, [m.strength for m in self.minds], record=True))
        self._actions.append(acts)
        after = self._world.snapshot()
        rewards = {a: eq1_reward(self.scene, k, self.minds, before, after, acts[k]) for k, a in enumerate(self.agents)}
        done = len(self._actions) >= self.max_steps
        observations = self._observations()
        terminations = {a: False for a in self.agents}
        truncations = {a: done for a in self.agents}
        infos = {a: {} for a in self.agents}
        if done:
            self.agents = []
        return observations, rewards, terminations, truncations, infos

    def render(self):
        if self.render_mode is None:
            return None
        from flatland_ppl.physics.render import render_frames

        s = self._world.snapshot() if self._world is not None else reset(self.scene, DEFAULT_PARAMS)
        frame = Frames(*(np.asarray(v)[None] for v in s))
        return render_frames(self.scene, frame, fps=DEFAULT_PARAMS.fps, size=self.render_size, time_bar=False,
                             supersample=1)[0]

    def close(self):
        self._world = None

    def state(self) -> np.ndarray:
        return self._observation()

    def to_stimulus(self, name: str = "environment"):
        """The episode played so far as a ``Stimulus`` (frames, actions, the minds as ground truth)."""
        from flatland_ppl.agents.generator import ground_truth
        from flatland_ppl.physics.stimulus import Stimulus

        if not self._actions:
            raise SettingsError("FlatlandParallelEnv.to_stimulus: no step was played")
        frames = Frames.concatenate(self._frames)
        success = [next((f for f in range(len(frames.positions)) if m.goal.achieved(self.scene, frames.positions[f])),
                        -1) for m in self.minds]
        truth = ground_truth(self.scene, self.minds, seed=self._seed,
                             generator={"source": f"flatland_ppl.agents.environment ({ENV_NAME})",
                                        "own_weight": [m.own_weight for m in self.minds]},
                             outcomes={"success_frame": success})
        return Stimulus(scene=self.scene, params=DEFAULT_PARAMS, frames=frames,
                        actions=np.array(self._actions, dtype=np.int64), ground_truth=truth,
                        metadata={"name": name, "created_by": f"flatland_ppl.agents.environment ({ENV_NAME})"})


def single_agent_env(agent: int = 0, *, planner: PlannerConfig | None = None, **kwargs):
    """A Gymnasium ``Env`` in which the learner controls agent ``agent`` (a slot) and the other agent follows the
    hierarchical planner with its mind (``planner``: a small default budget, 16 simulations of depth 3)."""
    import gymnasium

    class FlatlandSingleAgentEnv(gymnasium.Env):
        metadata = {"render_modes": ["rgb_array"], "render_fps": 10}

        def __init__(self):
            self.parallel = FlatlandParallelEnv(**kwargs)
            if not 0 <= agent < len(self.parallel.possible_agents):
                raise SettingsError(f"single_agent_env: agent slot {agent} is outside "
                                    f"0..{len(self.parallel.possible_agents) - 1}")
            self.me = self.parallel.possible_agents[agent]
            self.observation_space = self.parallel.observation_space(self.me)
            self.action_space = self.parallel.action_space(self.me)
            self.render_mode = self.parallel.render_mode
            self.planner = planner or PlannerConfig(mcts=MCTSConfig(simulations=16, depth=3))
            self._rng = np.random.default_rng(0)

        def reset(self, *, seed=None, options=None):
            super().reset(seed=seed)
            observations, infos = self.parallel.reset(seed=seed, options=options)
            self._rng = np.random.default_rng(np.random.SeedSequence([0 if seed is None else int(seed), 1]))
            return observations[self.me], infos[self.me]

        def step(self, action):
            p = self.parallel
            state = p._world.snapshot()
            actions = {self.me: int(action)}
            for k, name in enumerate(p.possible_agents):
                if name != self.me:
                    result = plan(p.scene, state, k, p.minds, self._rng, config=self.planner)
                    actions[name] = sample_action(result, self._rng)[0]
            observations, rewards, terminations, truncations, infos = p.step(actions)
            return (observations[self.me], rewards[self.me], terminations[self.me], truncations[self.me],
                    infos[self.me])

        def render(self):
            return self.parallel.render()

        def to_stimulus(self, name: str = "environment"):
            return self.parallel.to_stimulus(name)

    return FlatlandSingleAgentEnv()


__all__ = ["ENV_NAME", "FlatlandParallelEnv", "eq1_reward", "single_agent_env"]
