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

from typing import NamedTuple, Sequence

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


def log_kernel(distance: jnp.ndarray, observer, *, state_dims: int | None = None) -> jnp.ndarray:
    """log K(d) of the physics kernel (``Observer.kernel``); ``state_dims`` (D, the observed state's dimensions)
    for the normalised kernels. ``observer`` may be an ``Observer`` or a ``NoiseLevels`` with traced values."""
    beta = observer.beta
    if observer.kernel == "exponential":
        return -beta * distance
    if state_dims is None:
        raise SettingsError(f"the {observer.kernel!r} kernel needs the state's dimensions (state_dims)")
    sharp = state_dims * jnp.log(beta) - beta * distance
    if observer.kernel == "laplace":
        return sharp
    broad = state_dims * jnp.log(observer.broad_beta) - observer.broad_beta * distance
    return jnp.logaddexp(jnp.log1p(-observer.outlier) + sharp, jnp.log(observer.outlier) + broad)


def sample_kernel_noise(rng: np.random.Generator, observer, *, n_entities: int, velocity_weight: float
                        ) -> tuple[np.ndarray, np.ndarray]:
    """A draw of the observed state's deviation from the predicted one under a normalised kernel: (positions
    (n, 2), velocities (n, 2)) with density proportional to K(d), d = |dp| + velocity_weight |dv|.

    For exp(-beta d) the two parts are independent: each norm is Gamma(2n, beta) (resp. beta velocity_weight)
    distributed, each direction uniform; the mixture first picks its component. The simulation-based
    calibration draws its stimuli so (``flatland_ppl.evaluation.calibration``)."""
    if not observer.normalised:
        raise SettingsError("the paper's exp(-beta d) kernel is not a density over the state: nothing to sample")
    beta = float(observer.beta)
    if observer.kernel == "mixture" and rng.uniform() < observer.outlier:
        beta = float(observer.broad_beta)
    dims = 2 * n_entities
    out = []
    for rate in (beta, beta * velocity_weight):
        direction = rng.normal(size=dims)
        direction /= np.linalg.norm(direction)
        out.append((rng.gamma(dims, 1.0 / rate) * direction).reshape(n_entities, 2))
    return out[0], out[1]


class NoiseLevels(NamedTuple):
    """An observer whose beta, action temperature, lapse, objective temperature and force scale may be traced
    JAX values (the latent noise sites); the other fields are the ``Observer``'s."""

    beta: jnp.ndarray
    action_temperature: jnp.ndarray
    lapse: jnp.ndarray
    objective_temperature: jnp.ndarray
    force_scale: jnp.ndarray
    own_weight_when_social: float
    kernel: str
    outlier: float
    broad_beta: float


NOOP = 9  # physics.Action.NOOP: no push, so its predicted next state is the passive motion
PREDICTION_KEYS = ("prediction_positions", "prediction_velocities", "prediction_attached",
                   "prediction_observed_positions", "prediction_observed_velocities", "prediction_observed_attached")


def physics_distance(tables: dict, force_scale, *, velocity_weight: float | None = None) -> jnp.ndarray:
    """d(observed s^{t+1}, predicted s_hat^{t+1}) for every (a_i, a_j, f_i, f_j), shape (T, 12, 12, F, F), with
    every push's predicted effect scaled by ``force_scale``: s_hat(c f) = s_hat_0 + c (s_hat(f) - s_hat_0), s_hat_0
    the passive motion (both agents NOOP). Exact for free bodies under linear drag, whose motion is linear in the
    force; approximate through contacts. At a scale of 1 it is the table's own distance, bit for bit."""
    if not isinstance(force_scale, jax.core.Tracer) and float(force_scale) == 1.0:
        return tables["distance"]
    if "prediction_positions" not in tables:
        raise SettingsError("a force scale other than 1 needs the predicted next states (TableSettings"
                            "(keep_predictions=True))")
    if velocity_weight is None:
        raise SettingsError("a force scale other than 1 needs the velocity weight of the state distance")

    def scaled(predicted):
        passive = predicted[:, NOOP, NOOP][:, None, None]  # (T, 1, 1, F, F, n, 2)
        return passive + force_scale * (predicted - passive)

    def norm(predicted, observed):
        diff = predicted - observed[:, None, None, None, None]
        return jnp.sqrt(jnp.sum(diff * diff, axis=(-2, -1)))

    mismatches = jnp.sum(tables["prediction_attached"] != tables["prediction_observed_attached"][:, None, None, None,
                                                                                                 None], axis=-1)
    d = (norm(scaled(tables["prediction_positions"]), tables["prediction_observed_positions"])
         + velocity_weight * norm(scaled(tables["prediction_velocities"]), tables["prediction_observed_velocities"])
         + mismatches)
    d = jnp.where(jnp.isfinite(tables["distance"]), d, jnp.inf)  # entries never computed (pruning) stay out
    return jnp.where(force_scale == 1.0, tables["distance"], d)


def step_log_likelihoods(tables: dict, alphas: Sequence[float], observer: Observer = Observer(), *,
                         state_dims: int | None = None, velocity_weight: float | None = None) -> jnp.ndarray:
    """Per-step log L_t(H) (Eq. 5), shape (T, G, F, K, G, F, K) = (t, g_i, f_i, alpha_i, g_j, f_j, alpha_j)."""
    alphas = jnp.asarray(alphas, dtype=jnp.float64)
    a_i = agent_action_probs(tables, 0, alphas, observer)  # (T, X, g, k, h, a)
    a_j = agent_action_probs(tables, 1, alphas, observer)  # (T, Y, h, l, g, b)
    distance = physics_distance(tables, observer.force_scale, velocity_weight=velocity_weight)
    log_k = log_kernel(distance, observer, state_dims=state_dims)  # (T, a, b, X, Y)
    shift = jnp.max(log_k, axis=(1, 2, 3, 4), keepdims=True)  # keeps exp() from underflowing
    shift = jnp.where(jnp.isfinite(shift), shift, 0.0)
    m = jnp.einsum("tabxy,txgkha->txygkhb", jnp.exp(log_k - shift), a_i)
    lik = jnp.einsum("txygkhb,tyhlgb->txygkhl", m, a_j)
    ll = jnp.log(lik) + shift[:, 0, 0, 0, 0][:, None, None, None, None, None, None]
    return jnp.transpose(ll, (0, 3, 1, 4, 5, 2, 6))


# the observer's fields a model file may make latent sites, in the order of their axes
NOISE_SITES = ("beta", "action_temperature", "lapse", "objective_temperature", "force_scale")


def noise_combinations(observer: Observer, noise_grids: dict[str, tuple[float, ...]]) -> dict[str, np.ndarray]:
    """Every combination of the declared noise levels, flattened (C,) per field, in ``NOISE_SITES`` order with
    the last declared field varying fastest; undeclared fields keep the observer's value."""
    names = [n for n in NOISE_SITES if n in noise_grids]
    mesh = np.meshgrid(*(np.asarray(noise_grids[n], dtype=np.float64) for n in names), indexing="ij")
    size = int(np.prod([len(noise_grids[n]) for n in names])) if names else 1
    out = {n: np.full(size, float(getattr(observer, n))) for n in NOISE_SITES}
    out.update({n: m.ravel() for n, m in zip(names, mesh)})
    return out


PAIR_BATCH_CELLS = 2 ** 21


def _lapse_free_parts(kernel: jnp.ndarray, b_i: jnp.ndarray, b_j: jnp.ndarray) -> tuple[jnp.ndarray, ...]:
    """The parts of Eq. 5's bilinear sum_ab A_i(a) K(a, b) A_j(b) that do not depend on the lapse.

    With lapse lambda over n actions each agent's action probabilities are A = (1 - lambda) B + lambda / n (B:
    without lapse), so the sum is (1 - lambda)^2 B_i K B_j + (1 - lambda) lambda / n (B_i K 1 + 1 K B_j)
    + (lambda / n)^2 1 K 1: one full contraction serves every lapse. ``kernel`` (T, a, b, X, Y), ``b_i``
    (T, X, g, k, h, a), ``b_j`` (T, Y, h, l, g, b); returns, in GSPI's hypothesis order (T, g, X, k, h, Y, l),
    B_i K B_j, B_i K 1 (l of size 1), 1 K B_j (k of size 1) and 1 K 1 (T, 1, X, 1, 1, Y, 1)."""
    m = jnp.einsum("tabxy,txgkha->txygkhb", kernel, b_i)
    full = jnp.einsum("txygkhb,tyhlgb->tgxkhyl", m, b_j)
    row = jnp.transpose(jnp.sum(m, axis=-1), (0, 3, 1, 4, 5, 2))[..., None]
    col = jnp.einsum("tabxy,tyhlgb->tgxhyl", kernel, b_j)[:, :, :, None]
    total = jnp.sum(kernel, axis=(1, 2))[:, None, :, None, None, :, None]
    return full, row, col, total


# noise-major (beta, tau, tau_o, s, L, T, g, X, k, h, Y, l) -> steps first (T, g, X, k, h, Y, l, beta, tau, L, tau_o, s)
_STEPS_FIRST = (5, 6, 7, 8, 9, 10, 11, 0, 1, 4, 2, 3)


def _noise_step_log_likelihoods(tables: dict, alphas: tuple, observer: Observer, noise_grids: tuple,
                                state_dims: int | None, velocity_weight: float | None,
                                noise_major: bool = False) -> jnp.ndarray:
    """``step_log_likelihoods`` at every combination of the declared noise levels, each part computed at the
    levels it depends on: the action probabilities (without lapse) per action and objective temperature, the
    kernel per beta and force scale, one contraction per pair of those (``_lapse_free_parts``), and from it
    every lapse level. In GSPI's order, or with ``noise_major`` in the order they are made (``_STEPS_FIRST``
    undoes it), with size 1 for each undeclared level."""
    grids = dict(noise_grids)
    levels = {n: tuple(grids.get(n, (float(getattr(observer, n)),))) for n in NOISE_SITES}
    alphas = jnp.asarray(alphas, dtype=jnp.float64)
    n_actions = tables["action_values"].shape[-1]

    def observer_at(beta, tau, tau_o):
        return NoiseLevels(beta, tau, 0.0, tau_o, 1.0, observer.own_weight_when_social, observer.kernel,
                           observer.outlier, observer.broad_beta)

    taus, tau_os = (jnp.asarray(v.ravel()) for v in np.meshgrid(levels["action_temperature"],
                                                                 levels["objective_temperature"], indexing="ij"))
    b_i, b_j = jax.lax.map(lambda lv: tuple(agent_action_probs(tables, k, alphas, observer_at(1.0, *lv))
                                            for k in (0, 1)), (taus, tau_os))  # (Q, T, F, G, K, G, a)
    kernels = []  # per (beta, force scale), the force scale fastest: (exp(log K - shift), shift (T,))
    for beta in levels["beta"]:
        for scale in levels["force_scale"]:
            log_k = log_kernel(physics_distance(tables, scale, velocity_weight=velocity_weight),
                               observer_at(beta, 1.0, 1.0), state_dims=state_dims)
            shift = jnp.max(log_k, axis=(1, 2, 3, 4))  # keeps exp() from underflowing
            shift = jnp.where(jnp.isfinite(shift), shift, 0.0)
            kernels.append((jnp.exp(log_k - shift[:, None, None, None, None]), shift))
    kernel, shift = (jnp.stack(v) for v in zip(*kernels))  # (P, T, a, b, X, Y), (P, T)
    n_beta, n_tau, n_tau_o, n_scale = (len(levels[n]) for n in ("beta", "action_temperature",
                                                                "objective_temperature", "force_scale"))
    pairs = np.indices((n_beta, n_tau, n_tau_o, n_scale)).reshape(4, -1)
    physics_index = jnp.asarray(pairs[0] * n_scale + pairs[3])
    action_index = jnp.asarray(pairs[1] * n_tau_o + pairs[2])

    def one(index):  # the likelihood, scaled by exp(-shift), at each lapse: (L, T, g, X, k, h, Y, l)
        p, q = index
        full, row, col, total = _lapse_free_parts(kernel[p], b_i[q], b_j[q])
        cross = row + col
        out = jnp.stack([(1.0 - lapse) ** 2 * full + (1.0 - lapse) * lapse / n_actions * cross
                         + (lapse / n_actions) ** 2 * total for lapse in levels["lapse"]])
        if not noise_major:
            return out
        # noise-major: the log, and the kernel's shift added back, here, seen as (L, T, hypotheses): long rows,
        # no transpose (moving the steps first copies the whole result: 0.35 s for the demo), and no second
        # buffer of the whole result (the likelihoods before the log: 415 MB of fresh pages for the demo)
        return (jnp.log(out.reshape(out.shape[:2] + (-1,))) + shift[p][None, :, None]).reshape(out.shape)

    # the pairs in batches of as many as keep the largest intermediate (T, X, Y, g, k, h, b) under
    # PAIR_BATCH_CELLS: one batch of all 32 for the online filter's single step (9 ms, against 16 ms in a loop),
    # one pair at a time for a whole stimulus (batching it was no faster, and its memory grows with T)
    per_pair = int(np.prod(b_i.shape[1:-1])) * int(kernel.shape[-1]) * n_actions
    batch = int(max(1, min(len(pairs[0]), PAIR_BATCH_CELLS // per_pair)))
    out = jax.lax.map(one, (physics_index, action_index), batch_size=batch)  # (C, L, T, g, X, k, h, Y, l)
    n_lapse, n_steps = len(levels["lapse"]), out.shape[2]
    if noise_major:  # already the logs, in the pairs' own layout
        return out.reshape((n_beta, n_tau, n_tau_o, n_scale) + out.shape[1:])
    out = jnp.transpose(out.reshape((n_beta, n_tau, n_tau_o, n_scale) + out.shape[1:]), _STEPS_FIRST)
    # steps first, then the log once on the result seen as (T, hypotheses, noise levels): the transpose and the
    # log in one pass (the order the online filter's single step has always used); in the pairs' own
    # (T, X, Y, g, k, h, l) the short trailing axes made it 0.24 s slower for the demo
    shifts = jnp.broadcast_to(shift.reshape(n_beta, 1, 1, 1, n_scale, n_steps),
                              (n_beta, n_tau, n_lapse, n_tau_o, n_scale, n_steps))
    shifts = jnp.moveaxis(shifts, -1, 0).reshape(n_steps, 1, -1)
    out = (jnp.log(out.reshape(n_steps, -1, shifts.shape[-1])) + shifts).reshape(out.shape)
    return out.reshape(out.shape[:7] + tuple(len(v) for _, v in noise_grids))


def steps_first(noise_major, noise_grids: tuple, xp=jnp):
    """The per-step log-likelihoods of ``noise_major_step_log_likelihoods`` in GSPI's order (T, G, F, K, G, F, K,
    *levels), only the declared levels (``noise_grids``: ((name, levels), ...) in ``NOISE_SITES`` order) kept.
    With ``xp=np`` on a numpy array it is a view (no copy); in JAX a transpose."""
    out = xp.transpose(noise_major, _STEPS_FIRST)
    return out.reshape(out.shape[:7] + tuple(len(v) for _, v in noise_grids))


def _steps_summed(tables, alphas, observer, noise_grids, state_dims, velocity_weight):
    """(noise-major per-step log-likelihoods, their sum over the steps in GSPI's order (G, F, K, G, F, K, *levels))."""
    steps = _noise_step_log_likelihoods(tables, alphas, observer, noise_grids, state_dims, velocity_weight,
                                        noise_major=True)
    total = jnp.sum(steps, axis=5, keepdims=True)
    return steps, steps_first(total, noise_grids)[0]


_STATIC = ("alphas", "observer", "noise_grids", "state_dims", "velocity_weight")
_noise_jit = jax.jit(_noise_step_log_likelihoods, static_argnames=_STATIC)
_noise_major_jit = jax.jit(_steps_summed, static_argnames=_STATIC)


def ordered_noise_grids(noise_grids: dict[str, tuple[float, ...]]) -> tuple:
    """((name, levels), ...) of the declared noise levels in ``NOISE_SITES`` order: the axes' order."""
    return tuple((n, tuple(float(v) for v in noise_grids[n])) for n in NOISE_SITES if n in noise_grids)


def noise_major_step_log_likelihoods(tables: dict, alphas: Sequence[float], observer: Observer,
                                     noise_grids: dict[str, tuple[float, ...]], *, state_dims: int | None = None,
                                     velocity_weight: float | None = None) -> tuple[jnp.ndarray, jnp.ndarray]:
    """``noisy_step_log_likelihoods`` (with declared levels) in the order the contraction makes them, (beta, tau,
    tau_o, force scale, lapse, T, G, F, K, G, F, K) with size 1 for an undeclared level (``steps_first`` puts
    them in GSPI's order), and their sum over the steps in GSPI's order (G, F, K, G, F, K, *levels): one program."""
    return _noise_major_jit(tables, tuple(float(a) for a in alphas), observer, ordered_noise_grids(noise_grids),
                            state_dims, velocity_weight)


def noisy_step_log_likelihoods(tables: dict, alphas: Sequence[float], observer: Observer,
                               noise_grids: dict[str, tuple[float, ...]], *, state_dims: int | None = None,
                               velocity_weight: float | None = None) -> jnp.ndarray:
    """Per-step log L_t over the hypotheses and the declared noise levels: shape (T, G, F, K, G, F, K, *levels),
    the noise axes last in ``NOISE_SITES`` order (one jitted contraction, levels mapped in sequence). Without
    declared levels it is ``step_log_likelihoods``."""
    if not noise_grids:
        return step_log_likelihoods(tables, alphas, observer, state_dims=state_dims, velocity_weight=velocity_weight)
    return _noise_jit(tables, tuple(float(a) for a in alphas), observer, ordered_noise_grids(noise_grids), state_dims,
                      velocity_weight)


def log_likelihood_grid(tables: dict, alphas: Sequence[float], observer: Observer = Observer(), *,
                        state_dims: int | None = None, velocity_weight: float | None = None) -> jnp.ndarray:
    """log P(trajectory | H) = sum_t log L_t(H) for every H, shape (G, F, K, G, F, K)."""
    return jnp.sum(step_log_likelihoods(tables, alphas, observer, state_dims=state_dims,
                                        velocity_weight=velocity_weight), axis=0)


def host_arrays(fetch) -> dict:
    """The dict of host arrays ``fetch()`` returns, as JAX values through ``jax.pure_callback`` (so that jit
    does not bake them in as constants); ``fetch`` is called once up front for the shapes."""
    shapes = {k: jax.ShapeDtypeStruct(np.shape(v), np.asarray(v).dtype) for k, v in fetch().items()}
    return jax.pure_callback(lambda: {k: np.asarray(v) for k, v in fetch().items()}, shapes,
                             vmap_method="broadcast_all")


class GSPILikelihood:
    """What a model file's ``model(likelihood)`` calls: the log likelihood of enumerated hypotheses.

    The host tables are fetched through ``jax.pure_callback`` (planner + physics on the host, cached), then
    contracted in JAX. ``likelihood(goals, strengths, alphas, **noise)`` takes per-agent index arrays
    (broadcastable, as produced by enumeration) and, for each noise level the model file declares
    (``noise_grids``: ``beta``, ``action_temperature``, ``lapse``, ``objective_temperature``), an index array into its levels; it returns
    log P(trajectory | H) with their broadcast shape. With ``mass_shifts`` (the model file's ``MASS_FACTORS`` as
    strength-level shifts, ``ModelFile.mass_shifts``) and their ``mass_prior``, each agent's mass is summed out:
    log sum_{m_i, m_j} p(m_i) p(m_j) P(trajectory | H at the strength levels f + shift(m), clipped to the grid).
    """

    def __init__(self, tables_fn, *, n_goals: int, strengths: Sequence[float], alphas: Sequence[float],
                 agent_names: Sequence[str], goal_labels: Sequence[Sequence[str]], observer: Observer = Observer(),
                 noise_grids: dict[str, tuple[float, ...]] | None = None, state_dims: int | None = None,
                 velocity_weight: float | None = None, mass_shifts: Sequence[int] = (),
                 mass_prior: Sequence[float] = ()):
        if len(mass_shifts) != len(mass_prior):
            raise SettingsError(f"GSPI likelihood: {len(mass_shifts)} mass shifts for {len(mass_prior)} "
                                "probabilities")
        self._tables_fn = tables_fn
        self.mass_shifts = tuple(int(k) for k in mass_shifts)
        self.mass_prior = tuple(float(p) for p in mass_prior)
        self.n_goals = n_goals
        self.strengths = tuple(strengths)
        self.alphas = tuple(alphas)
        self.agent_names = tuple(agent_names)
        self.goal_labels = tuple(tuple(g) for g in goal_labels)
        self.observer = observer
        self.noise_grids = {n: tuple(noise_grids[n]) for n in NOISE_SITES if n in (noise_grids or {})}
        self.state_dims = state_dims
        self.velocity_weight = velocity_weight
        self._grid = None
        self._steps = None
        self._mass_grid = None
        self._host_tables: Tables | None = None
        self._host_predictions = None

    @property
    def n_agents(self) -> int:
        return len(self.agent_names)

    def host_tables(self) -> Tables:
        """The host tables (``tables_fn()`` may return ``Tables`` or ``(Tables, Predictions)``)."""
        if self._host_tables is None:
            out = self._tables_fn()
            self._host_tables, self._host_predictions = out if isinstance(out, tuple) and not isinstance(
                out, Tables) else (out, None)
        return self._host_tables

    def host_arrays(self) -> dict:
        """The tables (and the predicted next states, when kept) as one dict of host arrays."""
        arrays = self.host_tables()._asdict()
        if self._host_predictions is not None:
            arrays.update({f"prediction_{k}": v for k, v in self._host_predictions._asdict().items()})
        return arrays

    def tables(self) -> dict:
        """The tables as JAX arrays, through ``jax.pure_callback`` (computed on the host once)."""
        return host_arrays(self.host_arrays)

    def step_log_likelihoods(self) -> jnp.ndarray:
        """(T, G, F, K, G, F, K, *levels): every step, hypothesis and noise level (computed once; with noise
        levels this is a transposed copy: ``host_step_log_likelihoods`` reads the same values without one)."""
        if not self.noise_grids:
            if self._steps is None:
                self._steps = step_log_likelihoods(self.tables(), self.alphas, self.observer,
                                                   state_dims=self.state_dims, velocity_weight=self.velocity_weight)
            return self._steps
        return steps_first(self.noise_major_steps(), ordered_noise_grids(self.noise_grids))

    def noise_major_steps(self) -> jnp.ndarray:
        """With noise levels: the per-step log-likelihoods in the order the contraction makes them (beta, tau,
        tau_o, force scale, lapse, T, G, F, K, G, F, K; ``noise_major_step_log_likelihoods``), computed once."""
        if self._steps is None:
            self._steps, self._grid = noise_major_step_log_likelihoods(
                self.tables(), self.alphas, self.observer, self.noise_grids, state_dims=self.state_dims,
                velocity_weight=self.velocity_weight)
        return self._steps

    def host_step_log_likelihoods(self) -> np.ndarray:
        """``step_log_likelihoods`` as a numpy array; with noise levels a view of ``noise_major_steps`` in GSPI's
        order (no copy of the hundreds of MB)."""
        if not self.noise_grids:
            return np.asarray(self.step_log_likelihoods())
        return steps_first(np.asarray(self.noise_major_steps()), ordered_noise_grids(self.noise_grids), xp=np)

    def grid(self) -> jnp.ndarray:
        if self._grid is None:
            if self.noise_grids:
                self.noise_major_steps()  # computes the grid with the steps
            else:
                self._grid = log_likelihood_grid(self.tables(), self.alphas, self.observer, state_dims=self.state_dims,
                                                 velocity_weight=self.velocity_weight)
        return self._grid

    def release(self) -> None:
        """Drop the tables and the contracted grids. JAX's compilation caches keep the callback that fetches the
        tables, and with it this object, after the run: without this, every run's grids (hundreds of MB with
        noise sites) would stay in memory for the life of the process."""
        self._grid = self._steps = self._mass_grid = self._host_tables = self._host_predictions = None
        self._tables_fn = None

    def __call__(self, goals, strengths, alphas, **noise) -> jnp.ndarray:
        if not (len(goals) == len(strengths) == len(alphas) == 2):
            raise SettingsError("GSPI likelihood takes one goal, strength and alpha index per agent (2 agents)")
        if set(noise) != set(self.noise_grids):
            raise SettingsError(f"GSPI likelihood: the model file declares the noise levels "
                                f"{sorted(self.noise_grids) or 'none'}; the model passed {sorted(noise) or 'none'}")
        values = (goals[0], strengths[0], alphas[0], goals[1], strengths[1], alphas[1],
                  *(noise[n] for n in self.noise_grids))
        idx = jnp.broadcast_arrays(*(jnp.asarray(v, dtype=jnp.int32) for v in values))
        return self.marginal_grid()[tuple(idx)]

    def marginal_grid(self) -> jnp.ndarray:
        """``grid`` with each agent's mass summed out when the model file declares mass factors
        (``mass_marginal_grid``, computed once), else ``grid``."""
        if not self.mass_shifts:
            return self.grid()
        if self._mass_grid is None:
            self._mass_grid = jnp.asarray(mass_marginal_grid(np.asarray(self.grid()), self.mass_shifts,
                                                             self.mass_prior))
        return self._mass_grid


def mass_mixing(n_levels: int, shifts: Sequence[int], prior: Sequence[float]) -> np.ndarray:
    """(F, F) A[f, k] = sum of p(m) over the mass factors m whose shift moves strength level f to level k
    (clipped to the grid): one agent's mass mixture as a matrix over its strength levels."""
    mixing = np.zeros((n_levels, n_levels))
    for shift, p in zip(shifts, prior):
        for f in range(n_levels):
            mixing[f, min(max(f + shift, 0), n_levels - 1)] += p
    return mixing


def _mass_slabs(grid, shifts: Sequence[int], prior: Sequence[float], combine, xp):
    """``combine(terms)`` for every pair of strength levels (f_i, f_j), where ``terms`` are the (A_i[f_i, k_i]
    A_j[f_j, k_j], grid at levels (k_i, k_j)) with a non-zero weight (``mass_mixing``), the grid seen as
    (G, F, K G, F, rest): each level pair is a slab with a long last axis, so that the elementwise work runs
    over contiguous rows (on (G, F, K, G, F, K, noise levels) itself XLA's loops over the short trailing axes
    took 4-5x as long). Returns the results in the grid's shape."""
    shape = grid.shape
    n = shape[1]
    view = grid.reshape(shape[0], n, shape[2] * shape[3], n, -1)
    mixing = mass_mixing(n, shifts, prior)
    rows = []
    for f_i in range(n):
        row = []
        for f_j in range(n):
            row.append(combine([(mixing[f_i, k_i] * mixing[f_j, k_j], view[:, k_i, :, k_j])
                                for k_i in range(n) for k_j in range(n) if mixing[f_i, k_i] * mixing[f_j, k_j] > 0]))
        rows.append(xp.stack(row, axis=2))
    return xp.stack(rows, axis=1).reshape(shape)


def mass_marginal_grid(grid, shifts: Sequence[int], prior: Sequence[float]):
    """log sum_{m_i, m_j} p(m_i) p(m_j) grid[g_i, f_i + s(m_i), alpha_i, g_j, f_j + s(m_j), alpha_j, *levels] at
    every hypothesis, the strength levels clipped to the grid: each agent's mass factor summed out
    (``ModelFile.mass_shifts``); the same shape as ``grid``. A numpy grid is summed in numpy (eagerly: no JAX
    operation to compile), a JAX one (traced in a jitted function) in JAX. The largest term of each sum is
    factored out by an elementwise maximum (one fused pass in XLA, where a logsumexp over stacked terms took
    twice as long)."""
    xp = np if isinstance(grid, np.ndarray) else jnp

    def log_sum(terms):
        logs = [slab + np.log(weight) for weight, slab in terms]
        largest = logs[0]
        for term in logs[1:]:
            largest = xp.maximum(largest, term)
        safe = xp.where(xp.isfinite(largest), largest, 0.0)  # every term -inf: the sum is 0, its log -inf
        return xp.log(sum(xp.exp(term - safe) for term in logs)) + safe

    with np.errstate(divide="ignore", invalid="ignore"):
        return _mass_slabs(grid, shifts, prior, log_sum, xp)


def mass_mixture(weights, shifts: Sequence[int], prior: Sequence[float]):
    """``mass_marginal_grid`` in linear space: sum_m p(m_i) p(m_j) weights[.., f_i + s(m_i), .., f_j + s(m_j), ..]
    for non-negative ``weights`` (likelihoods scaled by one constant): no exponential per mass pair."""
    xp = np if isinstance(weights, np.ndarray) else jnp
    return _mass_slabs(weights, shifts, prior, lambda terms: sum(w * slab for w, slab in terms), xp)


def mass_read_cells(alive: np.ndarray, shifts: Sequence[int]) -> np.ndarray:
    """The cells (G, F, K, G, F, K) of the tables that the hypotheses (H, *levels, m_i, m_j) in ``alive`` read:
    H at each agent's strength level moved by its mass's shift (clipped)."""
    alive = np.asarray(alive, dtype=bool)
    core = alive.any(axis=tuple(range(6, alive.ndim - 2))) if alive.ndim > 8 else alive
    top = core.shape[1] - 1
    out = np.zeros(core.shape[:6], dtype=bool)
    for k_i, s_i in enumerate(shifts):
        for k_j, s_j in enumerate(shifts):
            live = core[..., k_i, k_j]
            for f_i in range(top + 1):
                for f_j in range(top + 1):
                    out[:, min(max(f_i + s_i, 0), top), :, :, min(max(f_j + s_j, 0), top)] |= live[:, f_i, :, :, f_j]
    return out


def log_prior_grid(log_joint: np.ndarray, step_ll: np.ndarray, masses: tuple | None = None) -> np.ndarray:
    """log p(H): the log joint less the log-likelihood, the sum of the per-step ones (T, ...), or with ``masses``
    = (shifts, prior) their mass mixture (``mass_marginal_grid``)."""
    total = np.asarray(step_ll).sum(axis=0)
    if masses:
        total = mass_marginal_grid(np.asarray(total, dtype=np.float64), *masses)
    return np.asarray(log_joint) - total
