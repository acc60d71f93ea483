"""GSPI: the likelihood of every hypothesis as a tensor contraction of the host tables (JAX), and the
``GSPILikelihood`` object that model files call.

A hypothesis per agent is (goal index g, strength index f, alpha index k). The agent's candidate objectives
are its own goal (weight ``own_weight``) and, when alpha != 0, the other agent's goal helped (alpha > 0) or
hindered (alpha < 0). Plan selection (the paper's pi^o, Eq. 3) is a softmax over
U(o) = w ΔR(g_i) + alpha ΔR(g_j) along o's best plan; with ``own_weight_when_social = 0`` (the generator's
default) a social agent pursues only its social objective. The observer's noise (``Observer``: beta, the
action temperature and lapse, the objective temperature, the own weight) is applied here, in JAX, so
changing it costs a contraction, not a re-plan.

The physics distances and plan values are float64 on the host; run the contraction with JAX's 64-bit mode
on (``jax.enable_x64(True)``, which the package's entry points do) to keep them exact.
"""

from __future__ import annotations

from typing import Sequence

import jax
import jax.numpy as jnp
import numpy as np

from flatland_ppl.errors import SettingsError
from flatland_ppl.gspi.tables import Tables
from flatland_ppl.settings import Observer


def action_policy(values: jnp.ndarray, *, action_temperature: float, lapse: float) -> jnp.ndarray:
    """pi^a(a | o) = (1 - lapse) softmax(Q / tau_a) + lapse / 12 from the motion planner's action values."""
    return (1.0 - lapse) * jax.nn.softmax(values / action_temperature, axis=-1) + lapse / values.shape[-1]


def agent_action_probs(tables: dict, agent: int, alphas: jnp.ndarray, observer: Observer) -> jnp.ndarray:
    """A_i^t(a) (Eq. 3): shape (T, F, G_self, K, G_other, 12) for agent slot ``agent``."""
    own_weight_when_social = observer.own_weight_when_social
    objective_temperature = observer.objective_temperature
    pa = action_policy(tables["action_values"][agent], action_temperature=observer.action_temperature,
                       lapse=observer.lapse)
    d_own = tables["delta_own"][agent]  # (T, F, O, G)
    d_oth = tables["delta_other"][agent]  # (T, F, O, G)
    own_idx = tables["own_objective"][agent]  # (G,)
    soc_idx = jnp.where(alphas[:, None] > 0, tables["help_objective"][agent][None, :],
                        tables["hinder_objective"][agent][None, :])  # (K, G_other)
    G = own_idx.shape[0]
    ar = jnp.arange(G)
    pa_own = pa[:, :, own_idx, :]  # (T, F, Gs, 12)
    pa_soc = pa[:, :, soc_idx, :]  # (T, F, K, Go, 12)
    w = jnp.where(alphas != 0, own_weight_when_social, 1.0)  # (K,)
    # U of pursuing own goal g_i, given (k, g_j): (T, F, Gs, K, Go)
    u_own = (w[None, None, None, :, None] * d_own[:, :, own_idx, ar][:, :, :, None, None]
             + alphas[None, None, None, :, None] * d_oth[:, :, own_idx, :][:, :, :, None, :])
    # U of the social objective: (T, F, Gs, K, Go)
    d_own_soc = d_own[:, :, soc_idx, :]  # (T, F, K, Go, Gs)
    d_oth_soc = jnp.take_along_axis(d_oth[:, :, soc_idx, :], ar[None, None, None, :, None], axis=-1)[..., 0]
    u_soc = (w[None, None, None, :, None] * jnp.moveaxis(d_own_soc, -1, 2)
             + alphas[None, None, None, :, None] * d_oth_soc[:, :, None, :, :])
    both = jnp.stack([u_own, u_soc], axis=-1) / objective_temperature
    mix = jax.nn.softmax(both, axis=-1)
    social = (alphas != 0)[None, None, None, :, None]
    selfish = (w > 0)[None, None, None, :, None]
    p_own = jnp.where(social, jnp.where(selfish, mix[..., 0], 0.0), 1.0)
    p_soc = 1.0 - p_own
    return (p_own[..., None] * pa_own[:, :, :, None, None, :]
            + p_soc[..., None] * pa_soc[:, :, None])


def step_log_likelihoods(tables: dict, alphas: Sequence[float], observer: Observer = Observer()) -> jnp.ndarray:
    """Per-step log L_t(H) (Eq. 5), shape (T, G, F, K, G, F, K) = (t, g_i, f_i, alpha_i, g_j, f_j, alpha_j)."""
    alphas = jnp.asarray(alphas, dtype=jnp.float64)
    a_i = agent_action_probs(tables, 0, alphas, observer)  # (T, X, g, k, h, a)
    a_j = agent_action_probs(tables, 1, alphas, observer)  # (T, Y, h, l, g, b)
    log_k = -observer.beta * tables["distance"]  # (T, a, b, X, Y)
    shift = jnp.max(log_k, axis=(1, 2, 3, 4), keepdims=True)  # keeps exp() from underflowing
    m = jnp.einsum("tabxy,txgkha->txygkhb", jnp.exp(log_k - shift), a_i)
    lik = jnp.einsum("txygkhb,tyhlgb->txygkhl", m, a_j)
    ll = jnp.log(lik) + shift[:, 0, 0, 0, 0][:, None, None, None, None, None, None]
    return jnp.transpose(ll, (0, 3, 1, 4, 5, 2, 6))


def log_likelihood_grid(tables: dict, alphas: Sequence[float], observer: Observer = Observer()) -> jnp.ndarray:
    """log P(trajectory | H) = sum_t log L_t(H) for every H, shape (G, F, K, G, F, K)."""
    return jnp.sum(step_log_likelihoods(tables, alphas, observer), axis=0)


def host_arrays(fetch) -> dict:
    """The dict of host arrays ``fetch()`` returns, as JAX values through ``jax.pure_callback`` (so that jit
    does not bake them in as constants); ``fetch`` is called once up front for the shapes."""
    shapes = {k: jax.ShapeDtypeStruct(np.shape(v), np.asarray(v).dtype) for k, v in fetch().items()}
    return jax.pure_callback(lambda: {k: np.asarray(v) for k, v in fetch().items()}, shapes,
                             vmap_method="broadcast_all")


class GSPILikelihood:
    """What a model file's ``model(likelihood)`` calls: the log likelihood of enumerated hypotheses.

    The host tables are fetched through ``jax.pure_callback`` (planner + physics on the host, cached), then
    contracted in JAX. ``likelihood(goals, strengths, alphas)`` takes per-agent index arrays (broadcastable,
    as produced by enumeration) and returns log P(trajectory | H) with their broadcast shape.
    """

    def __init__(self, tables_fn, *, n_goals: int, strengths: Sequence[float], alphas: Sequence[float],
                 agent_names: Sequence[str], goal_labels: Sequence[Sequence[str]], observer: Observer = Observer()):
        self._tables_fn = tables_fn
        self.n_goals = n_goals
        self.strengths = tuple(strengths)
        self.alphas = tuple(alphas)
        self.agent_names = tuple(agent_names)
        self.goal_labels = tuple(tuple(g) for g in goal_labels)
        self.observer = observer
        self._grid = None
        self._host_tables: Tables | None = None

    @property
    def n_agents(self) -> int:
        return len(self.agent_names)

    def host_tables(self) -> Tables:
        if self._host_tables is None:
            self._host_tables = self._tables_fn()
        return self._host_tables

    def tables(self) -> dict:
        """The tables as JAX arrays, through ``jax.pure_callback`` (computed on the host once)."""
        return host_arrays(lambda: self.host_tables()._asdict())

    def grid(self) -> jnp.ndarray:
        if self._grid is None:
            self._grid = log_likelihood_grid(self.tables(), self.alphas, self.observer)
        return self._grid

    def __call__(self, goals, strengths, alphas) -> jnp.ndarray:
        if not (len(goals) == len(strengths) == len(alphas) == 2):
            raise SettingsError("GSPI likelihood takes one goal, strength and alpha index per agent (2 agents)")
        idx = jnp.broadcast_arrays(*(jnp.asarray(v, dtype=jnp.int32) for v in
                                     (goals[0], strengths[0], alphas[0], goals[1], strengths[1], alphas[1])))
        return self.grid()[tuple(idx)]
